"""What soft-contact refinement claims about its answer, checked independently.

``soft_method="refine"`` claims the returned forces are a proven stationary point: the
first-order model program at them, solved here by cvxpy, must not improve on them by more
than the noise. Random sphere grasps (point contacts mixed in, f_min from 0, f_max up to ∞,
light to heavy loads) give the awkward cases: slipping grasps, contacts at the A floor,
refinements that end on a majorisation round.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grasp_planner.analysis.kinematics import build_grasp
from grasp_planner.io.reference_grasps import sphere_grasp
from grasp_planner.mechanics.contact import PointContact, SoftContact
from grasp_planner.mechanics.friction import Coulomb
from grasp_planner.mechanics.grasp import ForceLimits, Grasp
from grasp_planner.optimize import ForceOptions, optimize_forces
from grasp_planner.optimize import refine as refine_module
from grasp_planner.optimize.cvxpy_backend import CvxpyStep
from grasp_planner.optimize.spec import make_spec


def random_grasps(seed: int, n: int) -> list[Grasp]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        k = int(rng.integers(2, 6))
        directions = rng.normal(size=(k, 3))
        models = [PointContact(Coulomb(float(rng.uniform(0.3, 1.0)))) if rng.random() < 0.2
                  else SoftContact(Coulomb(float(rng.uniform(0.3, 1.0))),
                                   fingertip_radius=float(rng.uniform(0.005, 0.03)),
                                   modulus=float(10 ** rng.uniform(5, 7)))
                  for _ in range(k)]
        limits = ForceLimits(float(rng.choice([0.0, 0.05, 0.2, 1.0])),
                             float(rng.choice([2.0, 5.0, 20.0, np.inf])))
        w = np.array([0, 0, -float(rng.uniform(0.02, 0.5)) * 9.81, 0, 0, 0]) + rng.normal(
            scale=0.1, size=6) * np.r_[1, 1, 1, 0.01, 0.01, 0.01]
        out.append(sphere_grasp(k, radius=float(rng.uniform(0.02, 0.08)), models=models,
                                w_ext=w, limits=limits, directions=directions))
    return out


def model_gain(sol, model: str) -> float:
    """What the model program at the answer gains on it (cvxpy), relative to max(1, |τ|)."""
    spec = make_spec(sol.grasp, model, "max_margin")
    params = spec.linearization(sol.forces)
    value = spec.model_tau(sol.forces, params)
    result = CvxpyStep(spec.linearized_copy(), params, sol.grasp.w_ext, 1e-10).solve()
    assert result.status == "solved"
    return (value - result.tau) / max(1.0, abs(value))


@pytest.mark.parametrize("model", ["linear", "ellipse",
                                   pytest.param("exact", marks=pytest.mark.slow), "box"])
def test_refine_answers_are_stationary(model):
    """Every answer labelled ``refine`` on 30 random grasps: the model gains ≤ 1e-8."""
    labelled = 0
    for grasp in random_grasps(1, 30):
        sol = optimize_forces(grasp, model, "max_margin")
        if sol.soft_method == "refine" and sol.forces is not None:
            labelled += 1
            assert abs(model_gain(sol, model)) <= 1e-8
    assert labelled >= 15


def test_an_earlier_iterate_is_not_labelled_proven():
    """exact model: the verifier (the exact curve) rates the conservative start above the
    proven anchor (stationary for the program's polygon), and it is returned; it is then
    labelled ``refine-fallback``, and the model program still gains on it."""
    grasp = Grasp.from_contacts(
        np.array([[0.050358, -0.019685, -0.033449], [-0.051439, 0.037161, -0.003922]]),
        np.array([[-0.792058, 0.309611, 0.526104], [0.809052, -0.584492, 0.061679]]),
        [SoftContact(Coulomb(0.49866), fingertip_radius=0.0076926, modulus=2.953e6),
         SoftContact(Coulomb(0.32728), fingertip_radius=0.0083407, modulus=4.0926e6)],
        np.zeros(3), np.array([-0.12773, -0.0038163, -1.25765, 3.0761e-4, -3.9425e-5,
                               -2.0062e-4]),
        limits=ForceLimits(1.0, np.inf))
    sol = optimize_forces(grasp, "exact", "max_margin")
    assert sol.status == "optimal" and sol.soft_method != "refine"
    assert model_gain(sol, "exact") > 1e-4


def test_a_finite_iterate_beats_a_last_one_judged_infinite():
    """f_min = 0, ellipse: the refinement's later iterates leave a contact at f_n = 0
    (margin −inf); the finite start is returned."""
    grasp = Grasp.from_contacts(
        np.array([[-0.0331156, -0.0148707, -0.0255600], [-0.0382317, -0.0216361, -0.0064269]]),
        np.array([[0.7458965, 0.3349488, 0.5757150], [0.8611333, 0.4873334, 0.1447603]]),
        [SoftContact(Coulomb(0.88642), fingertip_radius=0.0215995, modulus=1.46636e5),
         SoftContact(Coulomb(0.54090), fingertip_radius=0.0226261, modulus=1.23061e5)],
        np.zeros(3), np.array([0.0611292, 0.0280769, -3.9458839, 3.8429e-4, -8.2835e-4,
                               6.2738e-4]),
        limits=ForceLimits(0.0, 20.0))
    sol = optimize_forces(grasp, "ellipse", "max_margin")
    cons = optimize_forces(grasp, "ellipse", "max_margin", soft="conservative")
    assert np.isfinite(sol.objective_value)
    assert sol.objective_value == pytest.approx(cons.objective_value, rel=1e-3)


def test_min_force_refinement_ends_on_its_proven_anchor():
    """min_force refines by majorisation rounds only and ends at a fixed point of the bound:
    the answer is its proven anchor (``refine``) on nearly every random grasp it holds, and
    every answer keeps α ≤ α_target with each contact's own A."""
    methods = []
    for grasp in random_grasps(2, 40):
        sol = optimize_forces(grasp, "linear", "min_force")
        if sol.status == "optimal":
            methods.append(sol.soft_method)
            assert sol.max_alpha <= 1.0 + 1e-6
    assert len(methods) >= 15 and methods.count("refine") >= 0.8 * len(methods)


def test_a_stalled_majorisation_round_is_not_taken_for_a_proof(monkeypatch):
    """With a bound of huge curvature (θ_min = 1e6) a majorisation round barely moves, and
    with every model step failing the ratio test (RHO = 2) such a round follows each one:
    the stall must not end the loop as proven while the model still gains; the answer
    labelled ``refine`` is stationary (cvxpy) and as good as the unhindered refinement's."""
    grasp = build_grasp(None, Path(__file__).resolve().parents[2] / "robots"
                        / "allegro_sphere.yaml")
    conservative_start = ForceOptions(optimistic_start=False)
    free = optimize_forces(grasp, "linear", "max_margin", options=conservative_start,
                           cache=False)
    monkeypatch.setattr(refine_module, "THETA_MIN", 1e6)
    monkeypatch.setattr(refine_module, "RHO", 2.0)
    sol = optimize_forces(grasp, "linear", "max_margin", options=conservative_start,
                          cache=False)
    assert sol.soft_method == "refine"
    assert abs(model_gain(sol, "linear")) <= 1e-8
    assert sol.objective_value == pytest.approx(free.objective_value, rel=1e-8)
