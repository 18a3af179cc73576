"""Force-scale invariance: a grasp at kN loads gets the answer it gets at newton loads.

Independent truth: multiplying every force quantity of a grasp by s — the load, the
normal-force and joint-torque limits, and for a Hertz pad its modulus, which keeps the
patch radius a = (3 f_n R* / 4 E*)^⅓ and so A(f_n) at the scaled forces
(:func:`grasp_planner.io.reference_grasps.force_scaled`) — multiplies the optimal forces by s and
leaves every α unchanged (Coulomb friction: capacity μ f_n).
So min_alpha's optimum must be the same number at every s, max_margin's margin and
min_force's Σ f_n must scale by s: checked at mN (s = 10⁻³, solved in the spec's force
unit) and kN loads on random grasps and, end to end through the planner, on the Allegro
ball at 1000× its forces.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grasp_planner.errors import InputError
from grasp_planner.io.reference_grasps import force_scaled, random_grasp
from grasp_planner.mechanics import slip
from grasp_planner.mechanics.grasp import Grasp
from grasp_planner.optimize import ForceOptimizer, optimize_forces

SCALES = (1e-3, 1e3, 1e4)
ROOT = Path(__file__).resolve().parents[2]


def _grasps(kinds: list[str], seeds) -> list[Grasp]:
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        n = int(rng.integers(3, 7))
        out.append(random_grasp(rng, kinds=[str(k) for k in rng.choice(kinds, n)],
                                torque_limits=seed % 3 == 0))
    return out


def _compare(grasps, model: str, objective: str) -> None:
    power = 0 if objective == "min_alpha" else 1  # α is invariant; margins and Σ f_n scale
    for g in grasps:
        ref = optimize_forces(g, model, objective, cache=False)
        assert ref.status == "optimal"
        for s in SCALES:
            sol = optimize_forces(force_scaled(g, s), model, objective, cache=False)
            assert sol.status == "optimal", (s, sol.reason)
            if objective == "min_alpha" and s > 1:  # the refinement's proof holds at kN too
                # (at mN its model steps are less exact: an answer may be "refine-unproven")
                assert sol.soft_method == ref.soft_method, s
            expected = ref.objective_value * s**power
            # (only the optimum is unique: the forces of the contacts that do not bind it
            # are not; min_alpha's Dinkelbach loop stops within 1e-8 max(1, λ) of it)
            slack = 1e-7 if objective == "min_alpha" else 1e-12 * s
            assert sol.objective_value == pytest.approx(expected, rel=1e-6, abs=slack), s


@pytest.mark.parametrize("model", ["linear", "ellipse", "box"])
@pytest.mark.parametrize("objective", ["min_alpha", "max_margin", "min_force"])
def test_constant_A_contacts_scale(model, objective):
    # points and very soft pads: A independent of f_n, the program exactly homogeneous
    _compare(_grasps(["point", "very_soft"], range(4)), model, objective)


@pytest.mark.parametrize("objective", ["min_alpha", "max_margin"])
def test_hertz_contacts_scale_with_their_modulus(objective):
    # the default soft="refine" path (A(f_n) linearised, Dinkelbach model steps)
    _compare(_grasps(["soft", "soft", "point"], range(4)), "linear", objective)


def test_force_scaled_grasp_is_the_same_problem_in_other_units():
    g = _grasps(["soft", "very_soft", "point"], [3])[0]
    big = force_scaled(g, 1e3)
    f = optimize_forces(g, "linear", "max_margin").forces
    # s f balances s w_ext with the same α under every model (Hertz A at s f_n, s E equals
    # A at f_n, E)
    np.testing.assert_allclose(big.G @ (1e3 * f) + big.w_ext, 0.0, atol=1e-9)
    for model in ("linear", "ellipse", "exact"):
        np.testing.assert_allclose(slip.alpha(1e3 * f, big.contacts, model),
                                   slip.alpha(f, g.contacts, model), rtol=1e-12)
    assert big.limits.max_normal == 1e3 * g.limits.max_normal


def test_force_scaled_refuses_power_law_friction():
    g = random_grasp(np.random.default_rng(0), kinds=["soft", "soft", "soft"], power_law=True)
    with pytest.raises(InputError, match="Coulomb"):
        force_scaled(g, 10.0)


def _heavy(data: dict, s: float) -> dict:
    """An Allegro object file with every force quantity × s: mass, load, force limits,
    joint-torque limits, the pads' modulus (patch radii kept), every joint's stiffness (so
    the compliance shares between joints and pads are kept) and the disturbance sizes."""
    out = {**data, "object": {**data["object"], "mass": data["object"]["mass"] * s},
           "external_wrench": [s * x for x in data["external_wrench"]],
           "limits": {"max_normal_force": s * data["limits"]["max_normal_force"],
                      "min_normal_force": s * data["limits"]["min_normal_force"],
                      "joint_torque": s * 0.7},
           "disturbances": {**data["disturbances"], "force": s * data["disturbances"]["force"],
                            "torque": s * data["disturbances"]["torque"]}}
    out["contacts"] = [{**c, "patch": {**c["patch"], "modulus": s * c["patch"]["modulus"]}}
                       for c in data["contacts"]]
    named = data["stiffness"]["joint"]
    out["stiffness"] = {"joint": {j: s * named.get(j, 2.0) for j in data["configuration"]}}
    return out


@pytest.mark.parametrize("objective", ["min_alpha", "max_margin"])
def test_a_heavy_allegro_ball_is_planned_as_the_light_one(objective):
    # the whole plan — kinematics, forces, disturbances — of the ball at 1000× every force
    # quantity (a 120 kg "ball") is the 0.12 kg ball's in other units
    import yaml

    from grasp_planner.analysis import planner
    from grasp_planner.io.object_file import load_scene

    data = yaml.safe_load((ROOT / "robots" / "allegro_sphere.yaml").read_text())
    light = planner.analyse(None, load_scene(_heavy(data, 1.0)), objective=objective,
                            redistribute=False, samples=2000).report.to_dict()
    heavy = planner.analyse(None, load_scene(_heavy(data, 1e3)), objective=objective,
                            redistribute=False, samples=2000).report.to_dict()
    assert light["status"] == heavy["status"] == "holds"
    assert heavy["max_alpha"] == pytest.approx(light["max_alpha"], rel=1e-6)
    assert heavy["min_margin"] == pytest.approx(1e3 * light["min_margin"], rel=1e-6)
    assert heavy["solver"]["soft_contacts"] == light["solver"]["soft_contacts"]
    d_light, d_heavy = light["disturbances"], heavy["disturbances"]
    assert d_heavy["slip_fraction"] == d_light["slip_fraction"]
    assert d_heavy["alpha_max"] == pytest.approx(d_light["alpha_max"], rel=1e-5)


def test_a_kept_solver_in_another_force_unit_answers_as_a_fresh_one():
    # the unit S = f_max = 8–20 mN here; a grasp written into the kept program and solver
    # gets bit for bit a fresh build's answer
    from grasp_planner.optimize import clear_cache

    clear_cache()
    g = _grasps(["soft", "very_soft", "point"], [5])[0]
    small = force_scaled(g, 1e-3)
    assert small.limits.max_normal < 1.0
    optimize_forces(small, "linear", "max_margin")  # the layout is now kept
    for k, scale in enumerate((0.8, 1.3)):
        other = Grasp(small.contacts, small.com, small.w_ext * scale, J=small.J,
                      limits=small.limits, name=f"other_{k}")
        kept = optimize_forces(other, "linear", "max_margin")
        fresh = optimize_forces(other, "linear", "max_margin", cache=False)
        assert kept.status == fresh.status == "optimal"
        np.testing.assert_array_equal(kept.forces, fresh.forces)
    # a new load for the same grasp goes into the kept solver as a partial update
    opt = ForceOptimizer(small, "linear", "max_margin")
    opt.solve()
    for scale in (0.8, 1.3):
        w = small.w_ext * scale
        again = ForceOptimizer(small, "linear", "max_margin").solve(w)
        np.testing.assert_array_equal(opt.solve(w).forces, again.forces)
