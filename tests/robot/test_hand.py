"""Hands: loading by name and path, caching, names, limits, configurations, errors."""

from __future__ import annotations

import math
import threading
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from grasp_planner.errors import InputError, UnknownNameError
from grasp_planner.robot.hand import Hand, known_robots, load_hand, resolve_robot

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
TRI = ROBOTS / "tri_hand.urdf"


def urdf_joint_limits(path: Path) -> dict[str, tuple[float, float, float]]:
    """(lower, upper, effort) of every revolute joint, read straight from the XML."""
    out = {}
    for joint in ET.parse(path).getroot().iter("joint"):
        if joint.get("type") == "revolute":
            lim = joint.find("limit")
            out[joint.get("name")] = (float(lim.get("lower")), float(lim.get("upper")),
                                      float(lim.get("effort")))
    return out


def test_load_by_name_matches_the_urdf_file():
    hand = load_hand("allegro_right_hand")
    assert isinstance(hand, Hand) and hand.name == "allegro_right_hand"
    assert hand.urdf_path.name == "allegro_right_hand.urdf" and hand.urdf_path.is_file()
    limits = urdf_joint_limits(hand.urdf_path)
    assert sorted(hand.joint_names) == sorted(limits)  # 16 one-dof joints, nothing else
    assert hand.nq == hand.nv == 16
    for k, name in enumerate(hand.joint_names):
        lower, upper, effort = limits[name]
        assert hand.lower[k] == pytest.approx(lower)
        assert hand.upper[k] == pytest.approx(upper)
        assert hand.effort[k] == pytest.approx(effort)
    for tip in ("link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip"):
        assert tip in hand.frame_names
        assert hand.model.frames[hand.frame_id(tip)].name == tip


def test_joint_names_are_the_velocity_coordinates_in_order():
    hand = load_hand("allegro_right_hand")
    model = hand.model
    by_v = {model.joints[j].idx_v: model.names[j] for j in range(1, model.njoints)}
    assert hand.joint_names == [by_v[i] for i in range(hand.nv)]


def test_known_robots_lists_the_example_robot_data_urdfs():
    names = known_robots()
    assert {"allegro_right_hand", "allegro_left_hand"} <= set(names)
    assert names == sorted(names) and len(names) == len(set(names))
    for name in names:
        resolved_name, path = resolve_robot(name)
        assert resolved_name == name and path.suffix == ".urdf" and path.is_file()


def test_unknown_robot_name_lists_close_names():
    with pytest.raises(UnknownNameError, match="allegro_right_hand") as info:
        load_hand("allegro_right")
    assert "unknown robot 'allegro_right'" in str(info.value)
    assert "\n" not in str(info.value)


def test_load_by_path_and_cache():
    by_path = load_hand(TRI)
    assert by_path.name == "tri_hand" and by_path.urdf_path == TRI
    assert load_hand(str(TRI)) is by_path  # cached: same parsed model
    fresh = load_hand(TRI, cache=False)
    assert fresh is not by_path and fresh.joint_names == by_path.joint_names
    assert load_hand("allegro_right_hand") is load_hand("allegro_right_hand")


def test_tri_hand_urdf_matches_its_description():
    hand = load_hand(TRI)
    limits = urdf_joint_limits(TRI)
    assert hand.joint_names == [f"f{k}_{j}" for k in (1, 2, 3) for j in ("abd", "mcp", "pip")]
    for k in (1, 2, 3):
        assert limits[f"f{k}_abd"] == (-0.35, 0.35, 1.0)
        assert limits[f"f{k}_mcp"] == (-0.5, 1.6, 1.5)
        assert limits[f"f{k}_pip"] == (0.0, 1.7, 1.0)
        assert f"f{k}_tip" in hand.frame_names


@pytest.mark.parametrize("finger, angle", [(1, 90.0), (2, 210.0), (3, 330.0)])
def test_tri_hand_fingertip_position_closed_form(finger, angle):
    """Tip centre = base + Rz(φ) Rx(abd) (planar two-link finger in the x–z plane)."""
    hand = load_hand(TRI)
    rng = np.random.default_rng(finger)
    for _ in range(5):
        abd, mcp, pip = rng.uniform([-0.35, -0.5, 0.0], [0.35, 1.6, 1.7])
        q = hand.configuration({f"f{finger}_abd": abd, f"f{finger}_mcp": mcp,
                                f"f{finger}_pip": pip})
        pin.framesForwardKinematics(hand.model, hand.data, q)
        got = hand.data.oMf[hand.frame_id(f"f{finger}_tip")].translation
        # Flexion about −y tilts the finger toward −x (the palm axis).
        radial = -0.045 * math.sin(mcp) - 0.035 * math.sin(mcp + pip)
        height = 0.01 + 0.045 * math.cos(mcp) + 0.035 * math.cos(mcp + pip)
        local = np.array([radial, -math.sin(abd) * height, math.cos(abd) * height])
        phi = math.radians(angle)
        rz = np.array([[math.cos(phi), -math.sin(phi), 0], [math.sin(phi), math.cos(phi), 0],
                       [0, 0, 1]])
        base = 0.03 * np.array([math.cos(phi), math.sin(phi), 0.0])
        np.testing.assert_allclose(got, base + rz @ local, atol=1e-12)


def test_frame_id_suggests_close_names():
    hand = load_hand("allegro_right_hand")
    with pytest.raises(UnknownNameError, match=r"did you mean 'link_3\.0_tip'") as info:
        hand.frame_id("link_3_tip")
    assert info.value.name == "link_3_tip"


def test_neutral_is_inside_the_limits():
    hand = load_hand("allegro_right_hand")
    q0 = hand.neutral()
    assert np.all(q0 >= hand.lower) and np.all(q0 <= hand.upper)
    # joint_12.0 (thumb) has limits [0.263, 1.396]: zero is clipped to the lower limit
    assert q0[hand.joint_names.index("joint_12.0")] == pytest.approx(0.263)
    assert q0[hand.joint_names.index("joint_1.0")] == 0.0


def test_configuration_sets_named_joints_only():
    hand = load_hand("allegro_right_hand")
    q = hand.configuration({"joint_1.0": 0.7, "joint_14.0": -0.1})
    expected = hand.neutral()
    expected[hand.joint_names.index("joint_1.0")] = 0.7
    expected[hand.joint_names.index("joint_14.0")] = -0.1
    np.testing.assert_array_equal(q, expected)


def test_configuration_errors():
    hand = load_hand("allegro_right_hand")
    with pytest.raises(UnknownNameError, match=r"unknown joint 'joint_1'.*'joint_1\.0'"):
        hand.configuration({"joint_1": 0.2})
    with pytest.raises(InputError, match=r"joint_1\.0: 3 is outside the joint limits "
                                         r"\[-0\.196, 1\.61\]"):
        hand.configuration({"joint_1.0": 3.0})
    with pytest.raises(InputError, match=r"expected shape \(16,\)"):
        hand.check_configuration(np.zeros(3))


def test_missing_and_invalid_files(tmp_path):
    missing = tmp_path / "nope.urdf"
    with pytest.raises(InputError, match=r"nope\.urdf: URDF file not found"):
        load_hand(missing)
    bad_xml = tmp_path / "bad.urdf"
    bad_xml.write_text("<robot name=")
    with pytest.raises(InputError, match=r"bad\.urdf: not valid XML"):
        load_hand(bad_xml)
    no_limits = tmp_path / "nolimits.urdf"
    no_limits.write_text('<robot name="x"><link name="a"/><link name="b"/>'
                         '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
                         '<axis xyz="0 0 1"/></joint></robot>')
    with pytest.raises(InputError, match=r"nolimits\.urdf: not a valid URDF model"):
        load_hand(no_limits)


def test_each_thread_gets_its_own_data():
    hand = load_hand(TRI)
    datas = []

    def grab():
        datas.append(hand.data)

    threads = [threading.Thread(target=grab) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len({id(d) for d in datas + [hand.data]}) == 4
    assert hand.data is hand.data
