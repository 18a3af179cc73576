"""Hands as MJCF as well as URDF, and their mesh files found one way for every output.

The hands are written by the tests: robots/tri_hand.urdf converted to MJCF by MuJoCo's
own URDF import, and tri_hand with STL meshes named ``package://``.
"""

from __future__ import annotations

import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

from grasp_planner import build_grasp, load_hand, load_scene, plan
from grasp_planner.cli.command import main
from grasp_planner.errors import InputError
from grasp_planner.robot.mesh_paths import set_package_path

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
TRI = ROBOTS / "tri_hand.urdf"


def write_mjcf(urdf: Path, path: Path) -> Path:
    """The MJCF of ``urdf`` written by MuJoCo (its URDF import, then MjSpec.to_xml)."""
    mujoco = pytest.importorskip("mujoco")
    text = urdf.read_text()
    compiler = '<mujoco><compiler fusestatic="false" discardvisual="false"/></mujoco>'
    text = re.sub(r"(<robot\b[^>]*>)", lambda m: m.group(1) + compiler, text, count=1)
    spec = mujoco.MjSpec.from_string(text)
    spec.compile()
    path.write_text(spec.to_xml())
    return path


def _ball(robot: Path) -> dict:
    doc = yaml.safe_load((ROBOTS / "tri_hand_sphere.yaml").read_text())
    doc["robot"] = str(robot)
    return doc


@pytest.fixture(autouse=True)
def _no_package_path():
    yield
    set_package_path([])


def test_mjcf_hand_gives_the_urdf_grasp(tmp_path):
    """The same hand as URDF and as MJCF: same joints, grasp matrix, forces and verdict.
    The MJCF is saved with a .urdf suffix: the format comes from the content."""
    mjcf = write_mjcf(TRI, tmp_path / "tri_hand_mjcf.urdf")
    urdf_hand, mjcf_hand = load_hand(TRI), load_hand(mjcf)
    assert (urdf_hand.file_format, mjcf_hand.file_format) == ("urdf", "mjcf")
    assert mjcf_hand.joint_names == urdf_hand.joint_names
    np.testing.assert_allclose(mjcf_hand.lower, urdf_hand.lower)
    np.testing.assert_allclose(mjcf_hand.effort, urdf_hand.effort)
    a = build_grasp(None, load_scene(_ball(TRI)))
    b = build_grasp(None, load_scene(_ball(mjcf)))
    # MuJoCo writes 6 significant digits (a quaternion 0.707107): agreement to 1e-6
    np.testing.assert_allclose(b.G, a.G, atol=1e-6)
    np.testing.assert_allclose(b.J, a.J, atol=1e-6)
    ra = plan(scene=load_scene(_ball(TRI)), samples=0)
    rb = plan(scene=load_scene(_ball(mjcf)), samples=0)
    assert rb.verdict == ra.verdict
    assert rb.max_alpha == pytest.approx(ra.max_alpha, rel=1e-5)
    # the collision geometry and the pads found on it are the same too
    from grasp_planner.robot.pad_geometry import find_pads

    tips = ["f1_tip", "f2_tip", "f3_tip"]
    pa, pb = find_pads(urdf_hand, tips), find_pads(mjcf_hand, tips)
    assert sorted(pb) == sorted(pa)
    for frame in pa:
        np.testing.assert_allclose(pb[frame].point, pa[frame].point, atol=1e-6)
        assert pb[frame].radius == pytest.approx(pa[frame].radius, rel=1e-5)


def test_mjcf_couplings_are_mimic_joints(tmp_path):
    """tri_hand with every f*_pip = 0.5 f*_mcp + 0.1: MuJoCo writes the couplings as joint
    equalities; the MJCF hand has the URDF hand's mimic joints, limits and Jacobians."""
    from grasp_planner.analysis.kinematics import contact_kinematics

    tree = ET.parse(TRI)
    for joint in tree.getroot().iter("joint"):
        name = joint.get("name", "")
        if name.endswith("_pip"):
            ET.SubElement(joint, "mimic", joint=name.replace("_pip", "_mcp"),
                          multiplier="0.5", offset="0.1")
    tree.write(tmp_path / "mimic.urdf")
    urdf = load_hand(tmp_path / "mimic.urdf")
    mjcf = load_hand(write_mjcf(tmp_path / "mimic.urdf", tmp_path / "mimic.xml"))
    assert (mjcf.nq, mjcf.joint_names) == (6, urdf.joint_names)
    assert mjcf.mimic == urdf.mimic
    np.testing.assert_allclose(mjcf.lower, urdf.lower)  # the primaries' narrowed limits
    np.testing.assert_allclose(mjcf.upper, urdf.upper)
    q = urdf.configuration({"f1_mcp": 0.6, "f2_mcp": -0.2, "f3_abd": 0.1})
    frames, offsets = ["f1_tip", "f2_tip"], np.array([[-0.01, 0.0, 0.0], [-0.01, 0, 0]])
    for a, b in zip(contact_kinematics(urdf, q, frames, offsets),
                    contact_kinematics(mjcf, q, frames, offsets), strict=True):
        np.testing.assert_allclose(b, a, atol=1e-6)


def test_unknown_format_is_one_line(tmp_path):
    path = tmp_path / "hand.sdf"
    path.write_text("<sdf version='1.6'><model name='x'/></sdf>")
    nonlinear = tmp_path / "quadratic.xml"
    nonlinear.write_text(write_mjcf(TRI, tmp_path / "t.xml").read_text().replace(
        "</mujoco>", '<equality><joint joint1="f1_pip" joint2="f1_mcp" '
                     'polycoef="0 1 2 0 0"/></equality></mujoco>'))
    with pytest.raises(InputError, match=r"quadratic\.xml: equality joint f1_pip = "
                                         r"f\(f1_mcp\): polycoef '0 1 2 0 0' is not linear"):
        load_hand(nonlinear)
    with pytest.raises(InputError, match=r"hand\.sdf: neither a URDF \(<robot>\) nor an MJCF "
                                         r"\(<mujoco>\) file \(root element <sdf>\)"):
        load_hand(path)


def write_package_hand(tmp_path: Path) -> tuple[Path, Path]:
    """tri_hand with STL fingertips named package://my_hand/meshes/tip.stl; the package
    folder my_hand is in tmp/src, the URDF in tmp/urdf (not below the package).
    Returns (URDF, the folder holding the package)."""
    trimesh = pytest.importorskip("trimesh")
    meshes = tmp_path / "src" / "my_hand" / "meshes"
    meshes.mkdir(parents=True)
    trimesh.creation.icosphere(subdivisions=2, radius=0.01).export(meshes / "tip.stl")
    tree = ET.parse(TRI)
    for link in tree.getroot().iter("link"):
        if link.get("name", "").endswith("_tip"):
            for kind in ("collision", "visual"):
                for element in link.findall(kind):
                    link.remove(element)
                element = ET.SubElement(link, kind)
                ET.SubElement(ET.SubElement(element, "geometry"), "mesh",
                              filename="package://my_hand/meshes/tip.stl")
    (tmp_path / "urdf").mkdir()
    tree.write(tmp_path / "urdf" / "pkg_hand.urdf")
    return tmp_path / "urdf" / "pkg_hand.urdf", tmp_path / "src"


def test_package_meshes_resolved_one_way(tmp_path, monkeypatch):
    from grasp_planner.robot.collision import hand_geometry

    urdf, src = write_package_hand(tmp_path)
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    hand = load_hand(urdf, cache=False)
    with pytest.raises(InputError, match=r"pkg_hand\.urdf: mesh package://my_hand/meshes/"
                                         r"tip\.stl not found .*--package-path DIR"):
        hand_geometry(hand)
    # ROS_PACKAGE_PATH, or --package-path: the package folder, or the package itself
    for how in ("ros", "given", "package"):
        hand = load_hand(urdf, cache=False)
        monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
        set_package_path([])
        if how == "ros":
            monkeypatch.setenv("ROS_PACKAGE_PATH", str(src))
        else:
            set_package_path([src if how == "given" else src / "my_hand"])
        tips = [g for g in hand_geometry(hand).geometryObjects if "tip" in g.name]
        assert len(tips) == 3
        assert all(Path(g.meshPath) == src / "my_hand" / "meshes" / "tip.stl" for g in tips)
        pytest.importorskip("plotly")
        from grasp_planner.viz.html_view import hand_meshes

        visual = [name for name, _, _ in hand_meshes(hand, hand.neutral()) if "tip" in name]
        assert len(visual) == 3


def test_exported_scene_is_portable(tmp_path):
    """--export-mujoco of a grasp with a package:// hand compiles after the scene and its
    meshes are moved to another folder and the hand's own files are gone."""
    mujoco = pytest.importorskip("mujoco")
    urdf, src = write_package_hand(tmp_path)
    set_package_path([src])
    doc = _ball(urdf)
    doc["contacts"] = [{**c, "model": "soft", "patch": {"fingertip_radius": 0.01}}
                       for c in doc["contacts"]]
    scene_path = tmp_path / "ball.yaml"
    scene_path.write_text(yaml.safe_dump(doc))
    out = tmp_path / "export" / "scene.xml"
    out.parent.mkdir()
    code = main([str(scene_path), "--export-mujoco", str(out), "--no-disturbances",
                 "--package-path", str(src)])
    assert code == 0
    text = out.read_text()
    assert str(tmp_path) not in text  # no absolute path left
    moved = tmp_path / "elsewhere"
    shutil.move(out.parent, moved)
    shutil.rmtree(src)
    model = mujoco.MjModel.from_xml_path(str(moved / "scene.xml"))
    assert (model.geom_type == mujoco.mjtGeom.mjGEOM_MESH).sum() >= 3  # the three tips
    assert sorted(p.name for p in (moved / "scene_meshes").iterdir()) == ["tip.stl"]


def test_the_export_mesh_folder_is_written_whole_or_refused(tmp_path, capsys):
    """<stem>_meshes beside the scene: a file or a foreign entry there is exit 2, one line,
    before any work and with nothing written; an earlier export's folder is replaced
    whole (a stale mesh goes), and no staging folder is left."""
    pytest.importorskip("mujoco")
    urdf, src = write_package_hand(tmp_path)
    set_package_path([src])
    doc = _ball(urdf)
    scene_path = tmp_path / "ball.yaml"
    scene_path.write_text(yaml.safe_dump(doc))
    out = tmp_path / "export" / "scene.xml"
    out.parent.mkdir()
    args = [str(scene_path), "--export-mujoco", str(out), "--no-disturbances",
            "--package-path", str(src)]
    blocker = out.parent / "scene_meshes"
    blocker.write_text("not a folder")
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scene_meshes exists and is not a folder" in err[0]
    assert not out.exists() and blocker.read_text() == "not a folder"
    blocker.unlink()
    blocker.mkdir()
    (blocker / "sub").mkdir()
    assert main(args) == 2 and "holds sub, not a mesh" in capsys.readouterr().err
    (blocker / "sub").rmdir()
    (blocker / "stale.stl").write_text("old")
    assert main(args) == 0
    assert sorted(p.name for p in blocker.iterdir()) == ["tip.stl"]
    assert sorted(p.name for p in out.parent.iterdir()) == ["scene.xml", "scene_meshes"]


def test_list_hands_of_a_file(tmp_path, capsys):
    mjcf = write_mjcf(TRI, tmp_path / "tri.xml")
    assert main(["--list-hands", str(mjcf)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("tri (MJCF ") and "3 fingertips" in out[0]
    assert [line.split(":")[0].strip() for line in out[1:]] == ["f1_tip", "f2_tip", "f3_tip"]
    assert all("pad at [-10, 0, 0] mm, normal [-1.00, 0.00, 0.00], radius 10 mm" in line
               for line in out[1:])
    assert main(["--list-hands", str(tmp_path / "missing.urdf")]) == 2
    assert "missing.urdf: URDF file not found" in capsys.readouterr().err
    assert main(["--list-hands", "--package-path", str(tmp_path / "nope")]) == 2
    assert "--package-path:" in capsys.readouterr().err


def test_html_shows_the_pads():
    pytest.importorskip("plotly")
    pytest.importorskip("trimesh")
    import pinocchio as pin

    from grasp_planner.analysis.planner import analyse
    from grasp_planner.viz.html_view import figure

    result = analyse(scene=load_scene(_ball(TRI)), samples=0)
    (pads,) = [t for t in figure(result).data if t.name == "pads found (normal)"]
    hand, q = result.grasp.hand, result.grasp.q
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    for k, frame in enumerate(("f1_tip", "f2_tip", "f3_tip")):
        M = data.oMf[hand.frame_id(frame)]  # the pad: 10 mm along the tip frame's −x
        expected = M.translation - 0.010 * M.rotation[:, 0]
        got = np.array([pads.x[3 * k], pads.y[3 * k], pads.z[3 * k]])
        np.testing.assert_allclose(got, expected, atol=3e-4)
