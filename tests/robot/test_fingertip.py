"""Contact points must lie on the fingertip's own surface (issue 8, wrong verdicts)."""

from __future__ import annotations

import glob
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from grasp_planner.analysis.kinematics import build_grasp
from grasp_planner.errors import InputError
from grasp_planner.io.object_file import load_scene
from grasp_planner.robot.fingertip import PROBE, check_pads, contact_check

ROOT = Path(__file__).resolve().parents[2]
SPHERE = ROOT / "robots" / "allegro_sphere.yaml"


def farfinger(tmp_path: Path) -> tuple[Path, float]:
    """allegro_sphere.yaml with index joints 1.0 and 2.0 bent back 0.5 rad and the offset
    recomputed (Pinocchio) so that p stays at the same point of the ball; also the
    distance [m] of the new p from the tip sphere's centre (its radius is 12 mm)."""
    data = yaml.safe_load(SPHERE.read_text())
    data["robot"] = "allegro_right_hand"
    grasp = build_grasp(None, SPHERE)
    hand, p = grasp.hand, grasp.contacts[0].position
    for joint in ("joint_1.0", "joint_2.0"):
        data["configuration"][joint] -= 0.5
    scene = load_scene(data)
    q = scene.configuration_for(hand)
    model = hand.model
    mdata = pin.Data(model)
    pin.framesForwardKinematics(model, mdata, q)
    M = mdata.oMf[model.getFrameId("link_3.0_tip")]
    offset = M.rotation.T @ (p - M.translation)
    data["contacts"][0]["offset"] = offset.tolist()
    path = tmp_path / "farfinger.yaml"
    path.write_text(yaml.safe_dump(data))
    return path, float(np.linalg.norm(offset))


def test_farfinger_is_an_input_error(tmp_path):
    path, reach = farfinger(tmp_path)
    assert reach > 0.05  # the point is far out of the 12 mm tip: the case the reviewer built
    run = subprocess.run([sys.executable, "-m", "grasp_planner.cli", "allegro_right_hand",
                          str(path)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stdout + run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr
    assert str(path) in lines[0] and "contacts[0].offset" in lines[0]
    assert "link_3.0_tip" in lines[0] and "fingertip" in lines[0]
    # the figure in the message: the point's distance from the tip sphere (R = 12 mm)
    mm = float(lines[0].split(" is ")[1].split(" mm")[0])
    assert mm == pytest.approx((reach - 0.012) * 1e3, abs=0.05)


def test_bundled_examples_are_on_their_fingertips():
    for file in sorted(glob.glob(str(ROOT / "robots" / "*.yaml"))):
        grasp = build_grasp(None, file)
        checks = check_pads(grasp.hand, grasp.q, [c.frame for c in grasp.contacts],
                            np.array([c.position for c in grasp.contacts]),
                            np.array([c.normal for c in grasp.contacts]))
        for check in checks:
            assert check.checked and abs(check.distance) < 1e-6, (file, check)
            assert check.tilt is not None and check.tilt < np.deg2rad(1.0), (file, check)
        assert contact_check(grasp.hand, grasp.scene) == ("surface", None)


def test_distance_against_a_closed_form():
    """p moved 3 mm out along the tip sphere's radius: d = 3 mm; p turned 0.7 rad about the
    sphere's centre stays on it (d = 0) but the pad no longer faces n."""
    grasp = build_grasp(None, SPHERE)
    hand, c = grasp.hand, grasp.contacts[0]
    mdata = pin.Data(hand.model)
    pin.framesForwardKinematics(hand.model, mdata, grasp.q)
    centre = mdata.oMf[hand.frame_id(c.frame)].translation
    radial = (c.position - centre) / np.linalg.norm(c.position - centre)
    out = check_pads(hand, grasp.q, [c.frame], [c.position + 0.003 * radial], [c.normal])[0]
    assert out.distance == pytest.approx(0.003, abs=1e-7)
    axis = np.cross(radial, [0.0, 0.0, 1.0])
    R = pin.exp3(0.7 * axis / np.linalg.norm(axis))  # 40° about the sphere's centre
    turned = centre + R @ (c.position - centre)
    check = check_pads(hand, grasp.q, [c.frame], [turned], [c.normal])[0]
    # the normal is the sphere's at the point nearest the probe x = p + h n: the angle of
    # x − centre = r ν_p + h n to n, with θ = 0.7 between ν_p and n
    r, h = 0.012, PROBE
    expected = np.arctan2(r * np.sin(0.7), r * np.cos(0.7) + h)
    assert abs(check.distance) < 1e-7 and check.tilt == pytest.approx(expected, abs=1e-6)
    data = yaml.safe_load(SPHERE.read_text())
    offset = mdata.oMf[hand.frame_id(c.frame)].rotation.T @ (turned - centre)
    data["contacts"][0]["offset"] = offset.tolist()
    for contact, spec in zip(grasp.contacts, data["contacts"], strict=True):
        spec["normal"] = contact.normal.tolist()
    data["object"]["shape"] = None  # explicit normal: only the fingertip check applies
    with pytest.raises(InputError, match=r"contacts\[0\]\.offset.*faces 3[45].\d° away"):
        build_grasp(None, data)


def test_mujoco_export_refuses_a_floating_pad(tmp_path):
    """A grasp built with a loose tolerance (the API allows it) still may not be exported
    with a pad away from its link; the bundled grasp exports."""
    pytest.importorskip("mujoco")
    import grasp_planner as gp
    from grasp_planner.sim import export_mjcf

    path, reach = farfinger(tmp_path)
    grasp = gp.build_grasp("allegro_right_hand", path, surface_tolerance=0.2)
    forces = gp.optimize_forces(grasp, model="linear", objective="min_alpha").forces
    out = tmp_path / "far.xml"
    with pytest.raises(InputError, match=r"contacts\[0\]\.offset: the contact point of "
                       r"link_3\.0_tip is [\d.]+ mm outside the fingertip's surface.*"
                       r"would not be on its link"):
        export_mjcf(grasp, forces, out)
    assert not out.exists()
    good = gp.build_grasp("allegro_right_hand", SPHERE)
    export_mjcf(good, gp.optimize_forces(good, model="linear", objective="min_alpha").forces,
                tmp_path / "good.xml")
    assert (tmp_path / "good.xml").stat().st_size > 0
