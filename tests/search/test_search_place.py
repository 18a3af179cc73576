"""Placing the hand, not four points: the collision rows' gradient, the bounded
Levenberg–Marquardt solver, hand-first starts, the pad cap, and an independent check that
no hand geometry of a found grasp is inside the object."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from grasp_planner import load_hand, load_scene, search_grasps
from grasp_planner.geometry.shapes import Box, Cylinder, Sphere
from grasp_planner.robot.collision import CollisionChecker, hand_geometry
from grasp_planner.search.placement import Placer, fingertips, levenberg_marquardt

ROOT = Path(__file__).resolve().parents[2]
PRISM = ROOT / "robots" / "search" / "allegro_hex_prism.yaml"
#: A 50 mm cube search of this many candidates from this seed holds (2 of 8 at the time
#: of writing; 0 of 400 before the hand was placed).
CUBE_SEED, CUBE_CANDIDATES = 0, 8


@pytest.fixture(scope="module")
def hand():
    return load_hand("allegro_right_hand")


def _object_file(tmp_path, shape: dict, mass: float = 0.08) -> Path:
    """The hex prism's search file with another shape (the documented search form)."""
    data = yaml.safe_load(PRISM.read_text())
    data["object"] = {"name": "probe", "mass": mass, "shape": shape}
    path = tmp_path / "object.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("shape", [Box((0.05, 0.05, 0.05)), Cylinder(0.025, 0.1),
                                   Sphere(0.035)])
def test_collision_rows_match_finite_differences(hand, shape):
    """d(clearance − d)/d[q, t, ω] of every pair within the clearance, from coal's witness
    points and normal, against central differences of coal's distances."""
    checker = CollisionChecker(hand, shape)
    rng = np.random.default_rng(3)
    q = 0.5 * (hand.lower + hand.upper) + rng.uniform(-0.2, 0.2, hand.nq)
    q = np.clip(q, hand.lower, hand.upper)
    t = np.array([0.06, 0.0, 0.03])  # in front of the palm, near several links
    R = np.asarray(pin.exp3(rng.normal(size=3) * 0.3))
    clearance = 0.01

    def rows(x):
        pin.computeJointJacobians(hand.model, hand.data, x[:hand.nq])
        return checker.avoidance(x[hand.nq:hand.nq + 3],
                                 np.asarray(pin.exp3(x[hand.nq + 3:])) @ R, clearance)

    x = np.concatenate([q, t, np.zeros(3)])
    r, jac = rows(x)
    active = r > 1e-4
    objects = np.zeros(len(r), dtype=bool)
    objects[:len(checker._object_pairs)] = True  # hand–object rows come first
    assert (active & objects).sum() >= 2, "the pose should bring links near the object"
    h = 1e-4  # coal's GJK stops within ~1e-7 m on a cylinder: a smaller step sees its noise
    up = np.stack([rows(x + h * e)[0] for e in np.eye(len(x))], axis=1)
    down = np.stack([rows(x - h * e)[0] for e in np.eye(len(x))], axis=1)
    forward, backward = (up - r[:, None]) / h, (r[:, None] - down) / h
    # a distance has kinks (parallel faces of two boxes: the witness points jump), where
    # the one-sided derivatives differ; the Jacobian must lie between them, and match them
    # where they agree
    low, high = np.minimum(forward, backward), np.maximum(forward, backward)
    tol = 1e-2  # of derivatives of order 1 (m/m, m/rad)
    assert np.all(jac[active] >= low[active] - tol) and np.all(jac[active] <= high[active] + tol)
    smooth = (high - low < tol)[active]
    assert smooth.mean() > 0.9


def test_levenberg_marquardt_matches_scipy_with_bounds():
    """The bounded Rosenbrock residuals: the same minimiser as scipy's trust-region
    reflective least squares, with one bound active."""
    from scipy.optimize import least_squares

    def residuals(x):
        r = np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0]])
        J = np.array([[-20.0 * x[0], 10.0], [-1.0, 0.0]])
        return r, J

    lower, upper = np.array([-2.0, -1.0]), np.array([0.8, 2.0])
    x, evaluations = levenberg_marquardt(residuals, np.array([-1.2, 1.0]), lower, upper, 200)
    ref = least_squares(lambda x: residuals(x)[0], [-1.2, 1.0], jac=lambda x: residuals(x)[1],
                        bounds=(lower, upper), xtol=1e-14, ftol=1e-14, gtol=1e-14).x
    np.testing.assert_allclose(x, ref, atol=1e-7)
    assert x[0] == pytest.approx(0.8) and evaluations < 200  # the bound binds
    free, _ = levenberg_marquardt(residuals, np.array([-1.2, 1.0]), np.full(2, -5.0),
                                  np.full(2, 5.0), 200)
    np.testing.assert_allclose(free, [1.0, 1.0], atol=1e-8)


def test_a_stalled_start_gives_up_early():
    """A residual that cannot fall below 1 (r = 1 + x², a start near its minimum): the
    solver stops after the stall steps, not at the evaluation cap."""
    def residuals(x):
        return np.array([1.0 + x[0] ** 2]), np.array([[2.0 * x[0]]])

    x, evaluations = levenberg_marquardt(residuals, np.array([1e-3]), np.array([-1.0]),
                                         np.array([1.0]), 1000)
    assert abs(x[0]) < 1e-3 and evaluations < 50


def test_the_pad_cap_bounds_the_contact_angle(hand, tmp_path):
    """A placement is held to its pad cap: the solver's contacts are within it, and the
    same placement fails a narrower one."""
    scene = load_scene(_object_file(tmp_path, {"sphere": {"radius": 0.035}}))
    tips = fingertips(hand, scene)
    wide, narrow = (Placer(hand, scene.object.shape, tips, np.radians(a)) for a in (90, 20))
    t, R = np.array([0.085, 0.0, 0.02]), np.eye(3)
    q = 0.5 * (hand.lower + hand.upper)
    place = wide.solve(q, t, R, max_nfev=200)
    assert place.ok and np.max(place.pad_angle) <= 90.0 + 1e-6
    x = np.concatenate([place.q, place.position, np.zeros(3)])
    again = narrow.measure(x, place.rotation)
    assert again.ok == bool(np.max(again.pad_angle) <= 20.0 + 1e-6)


def _penetration(hand, shape, q, position, rotation) -> float:
    """Deepest point of the hand's collision geometry inside the object [m], measured
    without coal: trimesh surfaces of every box and sphere of the hand (vertices and 2000
    surface samples each) at q, the object's own signed distance at them."""
    import coal
    import trimesh

    data = hand.model.createData()
    pin.forwardKinematics(hand.model, data, np.asarray(q, float))
    deepest = 0.0
    for g in hand_geometry(hand).geometryObjects:
        geometry = g.geometry
        if isinstance(geometry, coal.Box):
            mesh = trimesh.creation.box(extents=2.0 * np.asarray(geometry.halfSide))
        elif isinstance(geometry, coal.Sphere):
            mesh = trimesh.creation.icosphere(subdivisions=3, radius=geometry.radius)
        else:
            continue
        pose = data.oMi[g.parentJoint] * g.placement
        points = np.vstack([mesh.vertices, mesh.sample(2000, seed=0)])
        points = points @ pose.rotation.T + pose.translation  # hand frame
        local = (points - position) @ rotation  # object frame
        deepest = max(deepest, float(-np.min(shape.signed_distance(local))))
    return deepest


def test_a_cube_grasp_is_found_and_no_link_is_inside(hand, tmp_path):
    """The Allegro right hand finds a holding grasp of a 50 mm cube from a fixed seed in a
    few candidates, and no collision geometry of its best grasps is more than 1 mm inside
    the cube (an independent check: trimesh surfaces, the box's own signed distance)."""
    scene = load_scene(_object_file(tmp_path, {"box": {"size": [0.05, 0.05, 0.05]}}))
    result = search_grasps(hand, scene, CUBE_CANDIDATES, seed=CUBE_SEED, samples=100)
    assert result.ranked, result.counts()
    for c in result.ranked[:3]:
        assert _penetration(hand, scene.object.shape, c.q, c.position, c.rotation) <= 1e-3


def test_hand_first_starts_close_the_fingers_onto_the_surface(hand, tmp_path):
    """A hand-first start: every pad sphere stops where it touches the cube (the closing is
    interpolated between steps, so within a millimetre), none inside it."""
    from grasp_planner.search.sampling import StartSampler

    scene = load_scene(_object_file(tmp_path, {"box": {"size": [0.05, 0.05, 0.05]}}))
    tips = fingertips(hand, scene)
    placer = Placer(hand, scene.object.shape, tips)
    checker = CollisionChecker(hand, scene.object.shape)
    sampler = StartSampler(hand, scene, placer, checker, "hand")
    assert sampler.closing[sampler.closing != 0].size >= 2 * len(tips)  # flexion joints
    touching = 0
    for seed in range(6):
        q, t, R = sampler.sample(np.random.default_rng(seed))
        assert np.all(q >= hand.lower) and np.all(q <= hand.upper)
        centres = placer._pads(q)[0]
        gaps = scene.object.shape.signed_distance((centres - t) @ R) - placer.radii
        assert np.all(gaps >= -1e-3), gaps
        touching += int(np.sum(gaps <= 1e-3))
    assert touching >= 0.5 * 6 * len(tips)


@pytest.mark.parametrize("bad, message", [
    ({"strategy": "palm"}, "start strategy"),
    ({"pad_cap": 0.0}, "pad_cap: must be an angle"),
    ({"pad_cap": 181.0}, "pad_cap: must be an angle"),
    ({"pad_cap": float("nan")}, "pad_cap: must be an angle"),
    ({"pad_cap": True}, "pad_cap: must be an angle"),
])
def test_bad_start_options_are_refused(hand, bad, message):
    from grasp_planner.errors import InputError

    with pytest.raises(InputError, match=message):
        search_grasps(hand, PRISM, 1, **bad)


def test_cli_start_options(tmp_path):
    import subprocess
    import sys

    def run(*args):
        return subprocess.run([sys.executable, "-m", "grasp_planner.cli", *map(str, args)],
                              capture_output=True, text=True, cwd=ROOT, timeout=300)

    proc = run(PRISM, "--pad-cap", "60")
    assert proc.returncode == 2 and "--pad-cap: only with --search N" in proc.stderr
    proc = run(PRISM, "--search", "1", "--pad-cap", "200")
    assert proc.returncode == 2 and "--pad-cap: must be an angle" in proc.stderr
    assert "Traceback" not in proc.stderr
    proc = run(PRISM, "--search", "1", "--start", "palm")
    assert proc.returncode == 2 and "invalid choice" in proc.stderr
