"""Pads found from the collision geometry (grasp_planner.robot.pad_geometry), on hands the
test writes.

tri_hand's fingertip is a 10 mm sphere on the tip frame; its last joint ``f*_pip`` turns
about −y with a range [0, 1.7] rad, so flexion moves the tip along −x of the tip frame:
the pad is at (−10, 0, 0) mm facing −x. The tests change the tip's geometry and the
joint's range and check that the pad follows.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

from grasp_planner import load_hand, load_scene
from grasp_planner.errors import InputError
from grasp_planner.io.catalog import finger_tips
from grasp_planner.robot.pad_geometry import find_pads
from grasp_planner.search.placement import fingertips

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
TRI = ROBOTS / "tri_hand.urdf"


def _write(tmp_path: Path, tip_geometry: str | None = None, flip: bool = False) -> Path:
    """tri_hand with every fingertip's collision geometry replaced by ``tip_geometry``
    (URDF geometry XML; None: no collision on the tip and distal links) and, with
    ``flip``, each f*_pip range mirrored to [−1.7, 0] (flexion the other way)."""
    tree = ET.parse(TRI)
    root = tree.getroot()
    for link in root.iter("link"):
        name = link.get("name", "")
        if name.endswith("_tip") or (tip_geometry is None and name.endswith("_distal")):
            for c in link.findall("collision"):
                link.remove(c)
            if tip_geometry is not None and name.endswith("_tip"):
                c = ET.SubElement(link, "collision")
                c.append(ET.fromstring(f"<geometry>{tip_geometry}</geometry>"))
    if flip:
        for joint in root.iter("joint"):
            if joint.get("name", "").endswith("_pip"):
                limit = joint.find("limit")
                limit.set("lower", "-1.7")
                limit.set("upper", "0.0")
    path = tmp_path / "hand.urdf"
    tree.write(path)
    return path


def test_sphere_tip_pad_faces_the_flexion():
    hand = load_hand(TRI)
    pads = find_pads(hand, finger_tips(hand))
    assert sorted(pads) == ["f1_tip", "f2_tip", "f3_tip"]
    for pad in pads.values():
        assert np.allclose(pad.point, [-0.010, 0.0, 0.0], atol=2e-4)
        assert np.allclose(pad.normal, [-1.0, 0.0, 0.0], atol=1e-6)
        assert pad.radius == pytest.approx(0.010, rel=0.02)
        assert np.allclose(pad.centre, 0.0, atol=2e-4)  # the sphere's centre: the frame
        # the region: vertices of the facets facing −x within 45° (a facet spans ~15°)
        cosines = (pad.points / np.linalg.norm(pad.points, axis=1, keepdims=True)) @ pad.normal
        assert cosines.min() > np.cos(np.deg2rad(60.0))
        assert 0.6 < pad.half_angle < 0.85


def test_flexion_sign_follows_the_joint_range(tmp_path):
    pad = find_pads(load_hand(_write(tmp_path, '<sphere radius="0.01"/>', flip=True)),
                    ["f1_tip"])["f1_tip"]
    assert np.allclose(pad.normal, [1.0, 0.0, 0.0], atol=1e-6)
    assert pad.point[0] == pytest.approx(0.010, abs=2e-4)


@pytest.mark.parametrize("geometry, point_x, radius", [
    ('<box size="0.016 0.016 0.01"/>', -0.008, np.inf),  # a flat pad: the box's −x face
    ('<cylinder radius="0.007" length="0.02"/>', -0.007, 0.007),  # along z: curved across
])
def test_primitive_tips(tmp_path, geometry, point_x, radius):
    pad = find_pads(load_hand(_write(tmp_path, geometry)), ["f2_tip"])["f2_tip"]
    assert pad.point[0] == pytest.approx(point_x, abs=3e-4)
    assert np.allclose(pad.normal, [-1.0, 0.0, 0.0], atol=1e-6)
    if np.isinf(radius):
        assert pad.flat and np.allclose(pad.centre, pad.point)
    else:
        assert pad.radius == pytest.approx(radius, rel=0.05)


def test_mesh_tip(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.icosphere(subdivisions=3, radius=0.011).export(tmp_path / "tip.stl")
    pad = find_pads(load_hand(_write(tmp_path, '<mesh filename="tip.stl"/>')),
                    ["f3_tip"])["f3_tip"]
    assert pad.point[0] == pytest.approx(-0.011, abs=3e-4)
    assert pad.radius == pytest.approx(0.011, rel=0.05)


def _search_doc(urdf: Path) -> dict:
    doc = yaml.safe_load((ROBOTS / "tri_hand_sphere.yaml").read_text())
    doc["robot"] = str(urdf)
    doc["configuration"] = "auto"
    del doc["object"]["pose"]
    for c in doc["contacts"]:
        del c["offset"], c["normal"]
    return doc


def test_search_without_offsets_uses_the_pads(tmp_path):
    path = tmp_path / "search.yaml"
    path.write_text(yaml.safe_dump(_search_doc(TRI)))
    tips = fingertips(load_hand(TRI), load_scene(path))
    for tip in tips:
        assert tip.radius == pytest.approx(0.010, rel=0.02)
        assert np.allclose(tip.centre, 0.0, atol=2e-4)
        assert np.allclose(tip.axis, [-1.0, 0.0, 0.0], atol=1e-6)


def test_no_pad_without_geometry_is_one_line(tmp_path):
    urdf = _write(tmp_path, None)
    path = tmp_path / "search.yaml"
    path.write_text(yaml.safe_dump(_search_doc(urdf)))
    with pytest.raises(InputError, match=r"search\.yaml: contacts\[0\]\.offset: no pad "
                                         r"found on f1_tip"):
        fingertips(load_hand(urdf), load_scene(path))
