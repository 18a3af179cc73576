"""Hands the project did not write: the LEAP hand (tests/data, MIT) and example-robot-data's
Allegro hand, with no pad offsets given: the pads found from their collision geometry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from grasp_planner import load_hand, load_scene
from grasp_planner.io.catalog import finger_tips, hand_text
from grasp_planner.robot.fingertip import check_pads
from grasp_planner.robot.pad_geometry import find_pads
from grasp_planner.search.placement import fingertips

DATA = Path(__file__).resolve().parents[1] / "data"
LEAP = DATA / "leap_hand" / "leap_hand_right.urdf"
LEAP_TIPS = ["index_tip_head", "thumb_tip_head", "middle_tip_head", "ring_tip_head"]


def _flexes_along_normal(hand, frame: str, pad) -> float:
    """cos of the angle between the pad normal and the pad point's motion when the last
    joint of the finger turns into its larger range (finite differences of FK)."""
    model = hand.model
    joint = model.joints[model.frames[hand.frame_id(frame)].parentJoint]
    lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
    q = hand.neutral()
    q[joint.idx_q] = np.clip(0.0, lo + 0.01, hi - 0.01)
    step = 1e-3 if abs(hi) >= abs(lo) else -1e-3
    points = []
    for dq in (0.0, step):
        qq = q.copy()
        qq[joint.idx_q] += dq
        data = model.createData()
        pin.framesForwardKinematics(model, data, qq)
        points.append(data.oMf[hand.frame_id(frame)].act(pad.point))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    n = data.oMf[hand.frame_id(frame)].rotation @ pad.normal
    move = points[1] - points[0]
    return float(move @ n / np.linalg.norm(move))


def test_leap_pads_found():
    hand = load_hand(LEAP)
    assert finger_tips(hand) == LEAP_TIPS
    pads = find_pads(hand, LEAP_TIPS)
    q = hand.neutral()
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    for frame, pad in pads.items():
        assert pad is not None and pad.flat  # the LEAP tip mesh has a flat face 13-19 mm wide
        M = data.oMf[hand.frame_id(frame)]
        (check,) = check_pads(hand, q, [frame], [M.act(pad.point)],
                              [-(M.rotation @ pad.normal)])
        assert abs(check.distance) < 1e-4  # on the collision surface
        # the pad faces the way the finger flexes (within the 45° of the region)
        assert _flexes_along_normal(hand, frame, pad) > np.cos(np.deg2rad(45.0))
    text = hand_text(LEAP)
    assert "4 fingertips" in text and text.count("flat") == 4


def test_leap_search_file_without_offsets(tmp_path):
    doc = {"robot": str(LEAP), "configuration": "auto",
           "object": {"name": "can", "mass": 0.15,
                      "shape": {"cylinder": {"radius": 0.033, "length": 0.12}}},
           "contacts": [{"frame": f, "friction": {"mu": 0.8}} for f in LEAP_TIPS]}
    path = tmp_path / "leap_can.yaml"
    path.write_text(yaml.safe_dump(doc))
    hand = load_hand(LEAP)
    tips = fingertips(hand, load_scene(path))
    pads = find_pads(hand, LEAP_TIPS)
    for tip in tips:
        assert tip.flat
        np.testing.assert_allclose(tip.centre, pads[tip.frame].point)
        np.testing.assert_allclose(tip.axis, pads[tip.frame].normal)


def test_allegro_pads_match_the_measured_offsets():
    """robots/search/allegro_hex_prism.yaml gives each Allegro fingertip the pad measured by
    hand: offset [0.012, 0, 0] from the 12 mm tip sphere's centre (the tip frame)."""
    doc = yaml.safe_load((Path(__file__).resolve().parents[2] / "robots" / "search"
                          / "allegro_hex_prism.yaml").read_text())
    hand = load_hand(doc["robot"])
    frames = [c["frame"] for c in doc["contacts"]]
    for c, (frame, pad) in zip(doc["contacts"], find_pads(hand, frames).items(), strict=True):
        offset = np.array(c["offset"])
        assert pad.radius == pytest.approx(np.linalg.norm(offset), rel=0.02)
        np.testing.assert_allclose(pad.point, offset, atol=3e-4)
        np.testing.assert_allclose(pad.centre, 0.0, atol=3e-4)
        assert _flexes_along_normal(hand, frame, pad) > np.cos(np.deg2rad(45.0))


def test_franka_finger_pad_faces_the_other_finger():
    """A prismatic finger closes toward its lower limit: the Franka's left finger's pad is
    its inner face, facing the right finger (which mimics it: no pad of its own yet)."""
    hand = load_hand("panda")
    pads = find_pads(hand, ["panda_leftfinger", "panda_rightfinger"])
    pad = pads["panda_leftfinger"]
    assert pad is not None and pad.flat
    data = hand.model.createData()
    q = hand.configuration({"panda_finger_joint1": 0.02})
    pin.framesForwardKinematics(hand.model, data, q)
    left = data.oMf[hand.frame_id("panda_leftfinger")]
    right = data.oMf[hand.frame_id("panda_rightfinger")]
    n = left.rotation @ pad.normal
    gap = right.translation - left.translation  # the finger frames: at one height
    assert n @ gap / np.linalg.norm(gap) > 0.99  # toward the other finger
    assert pads["panda_rightfinger"] is None
