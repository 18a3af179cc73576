"""Parallel-jaw grippers: a generated two-jaw URDF and the Franka hand (example-robot-data's
panda) pinch a bar; the report's gripper section against the closed forms for two flat pads
and against the optimiser over a sweep of offsets."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import grasp_planner as gp
from grasp_planner.analysis.gripper import pinch
from grasp_planner.cli import command as cli
from grasp_planner.errors import InputError
from grasp_planner.io import catalog
from grasp_planner.mechanics.contact import rectangle_radius

ROOT = Path(__file__).resolve().parents[2]
G = 9.81

# A two-jaw gripper: jaws slide along ±y from z = 50 mm above the palm; each jaw carries a
# rubber pad, a 20 x 6 x 20 mm box whose inner face is the jaw frame's y = 0 plane,
# centred 20 mm up the jaw (the pad's centre is the jaw frame's (0, 0, 0.02)).
JAW = """
  <link name="{name}">
    <collision><origin xyz="0 {y} 0.02"/><geometry><box size="0.02 0.006 0.02"/></geometry>
    </collision>
  </link>
  <joint name="{name}_joint" type="prismatic">
    <parent link="palm"/><child link="{name}"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 {axis} 0"/><limit lower="0" upper="0.05" effort="{effort}" velocity="0.1"/>
    {mimic}
  </joint>"""


def gripper_urdf(folder: Path, jaws: int = 2, effort: float = 200.0) -> Path:
    parts = ['<robot name="two_jaw">',
             '  <link name="palm"><collision><origin xyz="0 0 0.02"/><geometry>'
             '<box size="0.04 0.12 0.04"/></geometry></collision></link>']
    parts.append(JAW.format(name="left_jaw", y=0.003, axis=1, effort=effort, mimic=""))
    if jaws == 2:
        parts.append(JAW.format(name="right_jaw", y=-0.003, axis=-1, effort=effort,
                                mimic='<mimic joint="left_jaw_joint"/>'))
    path = folder / ("two_jaw.urdf" if jaws == 2 else "one_jaw.urdf")
    path.write_text("\n".join([*parts, "</robot>"]))
    return path


def bar_scene(urdf: Path, offset: float, *, mass=0.2, mu=0.6, radius=0.008, fmax=10.0,
              width=0.02, gravity=(0.0, 0.0, -G), model="very_soft", **extra) -> dict:
    """The gripper pinching a 200 mm bar across its width, the bar's COM ``offset`` [m]
    along x from the pads' centres (0, ±w/2, 0.07)."""
    patch = {"radius": radius} if model == "very_soft" else {"fingertip_radius": radius}
    contact = {"model": model, "friction": {"mu": mu}, "patch": patch}
    return {
        "robot": str(urdf), "configuration": {"left_jaw_joint": width / 2},
        "object": {"name": "bar", "mass": mass,
                   "pose": {"position": [offset, 0.0, 0.07]},
                   "shape": {"box": {"size": [0.2, width, 0.02]}}},
        "gravity": list(gravity), "limits": {"max_normal_force": fmax},
        "contacts": [{"frame": "left_jaw", "offset": [0, 0, 0.02], **contact},
                     {"frame": "right_jaw", "offset": [0, 0, 0.02], **contact}],
        **extra}


@pytest.fixture(scope="module")
def urdf(tmp_path_factory):
    return gripper_urdf(tmp_path_factory.mktemp("gripper"))


def closed_form(mass, mu, A, fmax, offset, safety=2.0):
    """Two equal Coulomb flat pads, the weight across the pinch axis: (α, d*, grip force)."""
    w = mass * G
    alpha = w * (1 + A * offset) / (2 * mu * fmax)
    return alpha, (2 * mu * fmax / w - 1) / A, safety * w * (1 + A * offset) / (2 * mu)


def test_the_closed_form_of_two_flat_pads(urdf):
    mass, mu, a, fmax, d = 0.2, 0.6, 0.008, 10.0, 0.02
    A = 1 / (2 / 3 * a)  # uniform pressure: ζ = 2/3
    result = gp.analyse(None, bar_scene(urdf, d), disturbances=False)
    section = result.report.gripper
    alpha, max_offset, grip = closed_form(mass, mu, A, fmax, d)
    assert section is not None and section.exact
    assert section.contacts == ["left_jaw", "right_jaw"]
    assert section.width == pytest.approx(0.02, abs=1e-12)
    assert section.offset == pytest.approx(d, rel=1e-9)
    assert section.torsion == pytest.approx(mass * G * d, rel=1e-9)
    assert section.alpha == pytest.approx(alpha, rel=1e-9)
    assert section.max_offset == pytest.approx(max_offset, rel=1e-9)
    assert section.grip_force == pytest.approx(grip, rel=1e-7)
    # the optimiser's best α (min_alpha, linear) is the closed form's
    assert result.report.best_max_alpha == pytest.approx(alpha, rel=1e-6)
    assert np.allclose(section.offset_axis, [1, 0, 0])  # along the bar, towards the COM


def test_alpha_reaches_one_at_the_closed_form_offset(urdf):
    """A sweep of offsets with the optimiser: α < 1 inside d*, = 1 at d*, > 1 beyond."""
    d_star = pinch(gp.build_grasp(None, bar_scene(urdf, 0.0))).max_offset
    assert 0.02 < d_star < 0.09  # within the bar (±100 mm), the pads on it
    alphas = {}
    for k in (0.0, 0.5, 0.99, 1.0, 1.01):
        for side in (1, -1):
            grasp = gp.build_grasp(None, bar_scene(urdf, side * k * d_star))
            alphas[side * k] = gp.optimize_forces(grasp, model="linear").max_alpha
    assert alphas[1.0] == pytest.approx(1.0, abs=1e-6)
    assert alphas[-1.0] == pytest.approx(1.0, abs=1e-6)
    assert max(alphas[k] for k in (0.0, 0.5, 0.99, -0.5, -0.99)) < 1.0 - 1e-4
    assert min(alphas[1.01], alphas[-1.01]) > 1.0 + 1e-4
    assert alphas[0.0] < alphas[0.5] < alphas[0.99]


def test_the_grip_force_holds_the_load_times_the_safety_factor(urdf):
    scene = bar_scene(urdf, 0.03, gripper={"safety_factor": 3.0})
    section = gp.plan(None, scene, disturbances=False).gripper
    assert section.safety_factor == 3.0
    # at that squeeze, three times the weight is just held
    heavy = bar_scene(urdf, 0.03, mass=0.6, fmax=section.grip_force)
    assert gp.plan(None, heavy, disturbances=False).best_max_alpha == pytest.approx(1, abs=1e-6)


@pytest.mark.parametrize("case", ["soft", "tilted"])
def test_alpha_matches_the_optimiser_beyond_the_simple_case(urdf, case):
    """Soft (Hertz) pads, whose A falls with f_n, and gravity partly along the pinch axis
    (the pads' normal forces differ): the closed form's α is still the optimiser's."""
    if case == "soft":
        scene = bar_scene(urdf, 0.02, model="soft", radius=0.01)
    else:
        tilt = math.radians(20)
        scene = bar_scene(urdf, 0.02, gravity=(0.0, -G * math.sin(tilt), -G * math.cos(tilt)))
    report = gp.plan(None, scene, disturbances=False)
    assert report.gripper.alpha == pytest.approx(report.best_max_alpha, rel=1e-5)
    assert report.gripper.exact == (case == "soft")


def test_the_generated_gripper_is_a_hand_and_one_jaw_is_not(urdf, tmp_path):
    assert catalog.finger_tips(gp.load_hand(urdf)) == ["left_jaw", "right_jaw"]
    assert catalog.finger_tips(gp.load_hand(gripper_urdf(tmp_path, jaws=1))) == []
    hand = gp.load_hand(urdf)
    assert hand.nv == 1 and hand.is_prismatic("right_jaw_joint")  # a mimic of a slider
    # a jaw's effort limit is a force [N]: not judged against the 50 N·m of a finger joint
    assert hand.effort_problems() == ([], [])


def test_bad_gripper_input_is_one_line(urdf, tmp_path, capsys):
    def run(data) -> tuple[int, str]:
        path = tmp_path / "bad.yaml"
        path.write_text(yaml.safe_dump(data))
        code = cli.main([str(path), "--no-disturbances"])
        return code, capsys.readouterr().err

    one = bar_scene(urdf, 0.0, gripper={})
    one["contacts"] = one["contacts"][:1]
    code, err = run(one)
    assert code == 2 and err.count("\n") == 1
    assert "bad.yaml: gripper: a pinch needs exactly two contacts, one per jaw (got 1)" in err
    # a one-jaw URDF: the second contact names a frame it does not have
    code, err = run(bar_scene(gripper_urdf(tmp_path, jaws=1), 0.0, gripper={}))
    assert code == 2 and err.count("\n") == 1 and "right_jaw" in err
    code, err = run(bar_scene(urdf, 0.0, gripper={"safety_factor": 0.5}))
    assert code == 2 and err.count("\n") == 1 and "gripper.safety_factor" in err
    # without the gripper field, a grasp that is not a pinch simply has no section
    data = bar_scene(urdf, 0.0)
    data["contacts"] = data["contacts"][:1]
    with pytest.raises(InputError, match="gripper: a pinch needs exactly two contacts"):
        pinch(gp.build_grasp(None, data))


def test_a_rectangular_pad_has_the_torsion_of_its_mean_radius():
    # mean distance from the centre of a square of side b: b (√2 + ln(1 + √2)) / 6
    b = 0.018
    assert rectangle_radius([b, b]) == pytest.approx(1.5 * b * (math.sqrt(2)
                                                     + math.asinh(1)) / 6, rel=1e-12)
    # a long thin strip of length L: mean distance L / 4
    assert rectangle_radius([0.1, 1e-7]) == pytest.approx(1.5 * 0.1 / 4, rel=1e-5)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.5, 0.5, (200000, 2)) * [0.0175, 0.0185]
    assert rectangle_radius([0.0175, 0.0185]) == pytest.approx(
        1.5 * np.hypot(*pts.T).mean(), rel=2e-3)


def test_the_franka_pads_touch_the_bar():
    """The rubber tips' faces (URDF collision boxes) lie on the bar's sides, facing it."""
    from grasp_planner.robot.fingertip import check_pads

    grasp = gp.build_grasp(None, ROOT / "robots" / "panda_bar.yaml")
    positions = np.array([c.position for c in grasp.contacts])
    normals = np.array([c.normal for c in grasp.contacts])
    assert np.abs(grasp.scene.object.signed_distance(positions)).max() < 1e-6
    for check in check_pads(grasp.hand, grasp.q, [c.frame for c in grasp.contacts],
                            positions, normals):
        assert abs(check.distance) < 1e-6 and check.tilt < 1e-6
    np.testing.assert_allclose(normals, [[0, 1, 0], [0, -1, 0]], atol=1e-12)


def test_the_franka_hand_pinches_the_bar_off_its_centre(tmp_path):
    """plan-grasp panda_bar: the report says how far off its centre the bar may be pinched."""
    data = yaml.safe_load((ROOT / "robots" / "panda_bar.yaml").read_text())
    out = tmp_path / "report.json"
    assert cli.main(["panda", "panda_bar", "--samples", "200", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    g = report["gripper"]
    a = rectangle_radius(data["contacts"][0]["patch"]["size"])
    A = 1 / (2 / 3 * a)
    d = data["object"]["pose"]["position"][0] - report["contacts"][0]["position"][0]
    alpha, max_offset, grip = closed_form(0.2, 0.6, A, 20.0, d)
    assert g["offset"] == pytest.approx(0.03, abs=1e-6) and d == pytest.approx(0.03, abs=1e-6)
    assert g["max_offset"] == pytest.approx(max_offset, rel=1e-9)
    assert 0.07 < g["max_offset"] < 0.1  # within the bar's 100 mm half-length
    assert g["alpha"] == pytest.approx(alpha, rel=1e-9) == report["best_max_alpha"]
    assert g["grip_force"] == pytest.approx(grip, rel=1e-7) and g["grip_force"] < 20
    assert report["contacts"][0]["A"] == pytest.approx(A, rel=1e-12)
    assert report["contact_check"] == "surface" and report["verdict"]["passed"]
    assert not any("implausibly large" in n for n in report.get("notes", []))


def test_an_unbounded_squeeze_holds_at_any_offset_and_a_rectangle_is_checked(urdf):
    from grasp_planner.mechanics.contact import VerySoftContact
    from grasp_planner.mechanics.grasp import ForceLimits, Grasp

    pad = VerySoftContact(radius=0.008)
    grasp = Grasp.from_contacts([[0, -0.01, 0], [0, 0.01, 0]], [[0, 1, 0], [0, -1, 0]],
                                [pad, pad], [0.03, 0, 0], [0, 0, -1.962, 0, 0, 0],
                                limits=ForceLimits(max_normal=math.inf))
    section = pinch(grasp)
    assert (section.alpha, section.max_offset) == (0.0, math.inf)
    assert section.grip_force == pytest.approx(closed_form(0.2, 0.5, 187.5, 1, 0.03)[2],
                                               rel=1e-7)
    for patch, where in (({"size": [0.02, 0.02], "radius": 0.01}, "patch.size"),
                         ({"size": [0.02, 0.02], "pressure": "hertz"}, "patch.pressure"),
                         ({"size": [0.02, -0.02]}, "patch.size")):
        data = bar_scene(urdf, 0.0)
        data["contacts"][0]["patch"] = patch
        with pytest.raises(InputError, match=rf"contacts\[0\]\.{where}") as info:
            gp.load_scene(data)
        assert "\n" not in str(info.value)


def test_a_search_places_the_one_joint_gripper(urdf, tmp_path):
    """The search's placement and collision Jacobians stay (6, nv) for nv = 1. (A pinch
    fails the search's force-closure check, which has no torsion: no candidate holds yet.)"""
    data = bar_scene(urdf, 0.02, configuration="auto",
                     search={"pose_guess": {"position": [0.0, 0.0, 0.07]}})
    data["object"].pop("pose")
    for c, normal in zip(data["contacts"], ([0, -1, 0], [0, 1, 0]), strict=True):
        c["pad_normal"] = normal
    path = tmp_path / "search.yaml"
    path.write_text(yaml.safe_dump(data))
    result = gp.search_grasps(None, path, 6, seed=0, samples=0)
    fates = {c.fate for c in result.candidates}
    assert fates - {"unreachable"}, fates  # some candidate was placed on the bar


@pytest.mark.parametrize("gravity", [(0.0, 0.0, -G), (2.0, -3.0, -G)])
def test_the_closed_form_forces_balance_the_load(urdf, gravity):
    """The section's forces (shears from equilibrium, torsion shared in proportion to the
    pads' capacities) balance the load, and with the weight across the axis reach α*."""
    from grasp_planner.analysis.gripper import _forces, _Pinch
    from grasp_planner.mechanics import slip

    grasp = gp.build_grasp(None, bar_scene(urdf, 0.02, gravity=gravity))
    forces = _forces(grasp, _Pinch(grasp), grasp.limits.max_normal)
    assert np.abs(grasp.equilibrium_residual(forces)).max() < 1e-12
    if gravity[0] == gravity[1] == 0.0:
        assert slip.alpha(forces, grasp.contacts).max() == pytest.approx(pinch(grasp).alpha,
                                                                          rel=1e-12)


def test_joint_torque_limits_that_bind_first_are_noted(tmp_path):
    """Jaws of 12 N: the mimic joint carries both normal forces, 2 × 10 N > 12 N."""
    weak = gripper_urdf(tmp_path, effort=12.0)
    report = gp.plan(None, bar_scene(weak, 0.02, limits={"max_normal_force": 10.0,
                                                         "joint_torque": "urdf"}),
                     disturbances=False)
    assert any("joint torque limits bind" in n for n in report.gripper.notes)
    assert report.best_max_alpha > report.gripper.alpha * 1.5  # the squeeze is 6 N, not 10
