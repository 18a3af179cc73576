"""The refinement's dual certificate (optimize/certificate.py) against independent solves.

The bound a repaired dual gives must never exceed the optimum of the program it bounds
(weak duality), here the optimum cvxpy finds for the same first-order model program; where
the refinement uses it to stop, the answers must be those of solving that program.
"""

from __future__ import annotations

from pathlib import Path

import clarabel
import numpy as np
import pytest
from test_optimize_fastpath import moved

from grasp_planner.analysis.kinematics import build_grasp
from grasp_planner.mechanics.contact import PointContact, SoftContact
from grasp_planner.mechanics.friction import Coulomb
from grasp_planner.mechanics.grasp import ForceLimits, Grasp
from grasp_planner.numerics.conic import CscMatrix
from grasp_planner.optimize import ForceOptions, clear_cache, optimize_forces
from grasp_planner.optimize import optimizer as optimizer_module
from grasp_planner.optimize.certificate import DualRepair
from grasp_planner.optimize.clarabel_backend import clarabel_cones, clarabel_settings
from grasp_planner.optimize.cvxpy_backend import CvxpyStep
from grasp_planner.optimize.iterate import Failure
from grasp_planner.optimize.problem import assemble
from grasp_planner.optimize.spec import initial_parameters, make_spec
from grasp_planner.optimize.step import StepResult

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "robots").glob("*.yaml"))
TOL = 1e-9


def solve_dual(problem):
    """(forces, dual z) of the program as its arrays stand, by a fresh Clarabel solver."""
    n = problem.layout.n
    P = CscMatrix(np.zeros(0), np.zeros(0, dtype=int), np.zeros(n + 1, dtype=int), (n, n))
    sol = clarabel.DefaultSolver(P, problem.q, problem.csc, problem.b,
                                 clarabel_cones(problem.cones), clarabel_settings(TOL)).solve()
    assert str(sol.status) in ("Solved", "AlmostSolved")
    return problem.forces_of(np.asarray(sol.x)), np.asarray(sol.z)


def cvxpy_optimum(spec, params, w) -> float:
    """The model program's optimum τ* as cvxpy builds and solves it (the independent truth)."""
    result = CvxpyStep(spec, params, w, TOL).solve()
    assert result.status == "solved"
    return result.tau


def model_chain(grasp):
    """The refinement's first two anchors, computed here: the conservative answer f₀ and the
    model program's answer f₁ at f₀; (linearised spec, problem, params at f₀, f₁, duals)."""
    spec = make_spec(grasp, "linear", "max_margin")
    lin = spec.linearized_copy()
    problem = assemble(lin, initial_parameters(spec), grasp.w_ext)
    f0, z0 = solve_dual(problem)
    p0 = spec.linearization(f0)
    problem.set_parameters(p0)
    f1, z1 = solve_dual(problem)
    return spec, lin, problem, p0, spec.linearization(f1), f1, z0, z1


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_repaired_dual_bounds_the_model_program(path):
    """Weak duality against cvxpy: the bound from the last solve's dual, repaired for the
    model at the new anchor, is at most that program's optimum; on the ball (the thumb's f_n
    pinned at f_max, the other m_n at 0) it is within the noise of it."""
    rng = np.random.default_rng(7)
    base = build_grasp(None, path)
    tight = 0
    for k in range(4):
        grasp = base if k == 0 else moved(base, rng)
        spec, lin, problem, p0, p1, f1, _, z1 = model_chain(grasp)
        problem.set_parameters(p1)
        bound = DualRepair(problem).bound(z1, TOL)
        truth = cvxpy_optimum(lin, p1, grasp.w_ext)
        scale = max(1.0, abs(truth))
        if bound is not None:
            assert bound <= truth + 1e-7 * scale
            tight += bound >= truth - 1e-7 * scale
            # the anchor's own value: the certificate compares with it
            assert spec.model_tau(f1, p1) >= bound - 1e-7 * scale
    if path.stem == "allegro_sphere":
        assert tight == 4


def test_unrelated_duals_never_overstate():
    """Duals of other programs (the conservative solve, other grasps) repaired for a model
    program: no bound, or one below its optimum (cvxpy) — whatever the repair is handed."""
    rng = np.random.default_rng(3)
    base = build_grasp(None, ROOT / "robots" / "allegro_sphere.yaml")
    chains = [model_chain(base if k == 0 else moved(base, rng)) for k in range(3)]
    for _, lin, problem, p0, p1, _, z0, _ in chains:
        truth = {0: cvxpy_optimum(lin, p0, problem.w_ext), 1: cvxpy_optimum(lin, p1,
                                                                          problem.w_ext)}
        for target, params in ((0, p0), (1, p1)):
            problem.set_parameters(params)
            for z in [z0] + [other[7] for other in chains if other[2] is not problem]:
                bound = DualRepair(problem).bound(z, TOL)
                if bound is not None:
                    assert bound <= truth[target] + 1e-7 * max(1.0, abs(truth[target]))
    # the conservative dual certifies nothing here: its model gains ~0.2 N at f₀
    problem = chains[0][2]
    problem.set_parameters(chains[0][3])
    bound = DualRepair(problem).bound(chains[0][6], TOL)
    f0_value = chains[0][0].model_tau(
        optimize_forces(base, "linear", "max_margin", soft="conservative").forces, chains[0][3])
    assert bound is None or f0_value - bound > 0.1


def test_a_residual_it_cannot_repair_gives_no_bound():
    """Half the last dual (still in the dual cone) leaves half of q unbalanced in τ's column,
    which no linearised contact's rows touch: no bound (it would exceed the optimum)."""
    base = build_grasp(None, ROOT / "robots" / "allegro_sphere.yaml")
    _, lin, problem, _, p1, _, _, z1 = model_chain(base)
    problem.set_parameters(p1)
    assert DualRepair(problem).bound(z1, TOL) is not None
    assert -(problem.b @ (0.5 * z1)) > cvxpy_optimum(lin, p1, base.w_ext)
    assert DualRepair(problem).bound(0.5 * z1, TOL) is None


def test_programs_it_does_not_cover_get_no_bound():
    """Disturbance scenarios (robust) and a spec without linearised contacts: None."""
    rng = np.random.default_rng(1)
    grasp = build_grasp(None, ROOT / "robots" / "allegro_sphere.yaml")
    robust = make_spec(grasp, "linear", "robust", disturbances=rng.normal(scale=0.2,
                                                                          size=(3, 6)),
                       sensitivity=rng.normal(scale=0.1, size=(grasp.m, 6)))
    fixed = make_spec(grasp, "linear", "max_margin")
    for spec in (robust.linearized_copy(), fixed):
        problem = assemble(spec, initial_parameters(spec), grasp.w_ext)
        _, z = solve_dual(problem)
        assert DualRepair(problem).bound(z, TOL) is None


@pytest.mark.parametrize("model", ["linear", pytest.param("exact", marks=pytest.mark.slow),
                                   "ellipse"])
def test_certified_answers_are_those_of_solving(model):
    """With and without the certificate (from the conservative start): the same forces bit
    for bit and the same method on fresh Allegro ball grasps; with it, fewer solves (linear:
    2 per call, the certificate in place of the third solve, on nearly all of them). Each
    answer is what a proof claims: the model program at it (solved by cvxpy) gains no more
    than the noise, 1e-8 relative."""
    rng = np.random.default_rng(11)
    base = build_grasp(None, ROOT / "robots" / "allegro_sphere.yaml")
    grasps = [moved(base, rng) for _ in range(12)]
    out = {}
    for flag in (False, True):
        options = ForceOptions(optimistic_start=False, dual_certificate=flag)
        clear_cache()
        out[flag] = [optimize_forces(g, model, "max_margin", options=options) for g in grasps]
    for off, on in zip(out[False], out[True], strict=True):
        assert on.status == off.status and on.soft_method == off.soft_method
        assert np.array_equal(on.forces, off.forces)
        assert on.cone_solves <= off.cone_solves
        assert_stationary(on, model)
    if model == "linear":
        assert sum(s.cone_solves == 2 for s in out[True]) >= 10
        assert sum(s.cone_solves for s in out[True]) < sum(s.cone_solves for s in out[False])


def assert_stationary(sol, model: str) -> None:
    """The model program at the answer (cvxpy) gains at most 1e-8 relative on it."""
    spec = make_spec(sol.grasp, model, "max_margin")
    params = spec.linearization(sol.forces)
    value = spec.model_tau(sol.forces, params)
    gain = value - cvxpy_optimum(spec.linearized_copy(), params, sol.grasp.w_ext)
    assert abs(gain) <= 1e-8 * max(1.0, abs(value))


def test_optimistic_start_proves_the_ball_optimal():
    """Linear model, Allegro ball: the relaxation (A at f_max, solved here by cvxpy) bounds
    every force's margin; the answer reaches the bound (optimal, one solve), and the
    conservative start's answer does not exceed it."""
    rng = np.random.default_rng(13)
    base = build_grasp(None, ROOT / "robots" / "allegro_sphere.yaml")
    for grasp in [base] + [moved(base, rng) for _ in range(5)]:
        clear_cache()
        sol = optimize_forces(grasp, "linear", "max_margin")
        assert sol.status == "optimal" and sol.soft_method == "refine"
        assert sol.cone_solves == 1
        spec = make_spec(grasp, "linear", "max_margin")
        A = spec.own_A(np.full(spec.m, spec.max_normal))  # A(f_max) everywhere
        bound = -cvxpy_optimum(spec, initial_parameters(spec, A), grasp.w_ext)
        scale = 1e-8 * max(1.0, abs(bound))
        assert sol.objective_value >= bound - scale
        clear_cache()
        old = optimize_forces(grasp, "linear", "max_margin",
                              options=ForceOptions(optimistic_start=False))
        assert old.objective_value <= bound + scale


@pytest.mark.parametrize("model", ["ellipse", "box", "exact"])
def test_optimistic_start_is_for_the_linear_model_only(model):
    """Other models: the same call bit for bit with the optimistic start on and off."""
    base = build_grasp(None, ROOT / "robots" / "allegro_sphere.yaml")
    out = []
    for flag in (True, False):
        clear_cache()
        out.append(optimize_forces(base, model, "max_margin",
                                   options=ForceOptions(optimistic_start=flag)))
    assert np.array_equal(out[0].forces, out[1].forces)
    assert out[0].cone_solves == out[1].cone_solves


@pytest.mark.parametrize("example", ["allegro_sphere", "allegro_cylinder"])
def test_both_starts_reach_the_same_margin(example):
    """max_margin refinement from the optimistic start (A at f_max) and from the conservative
    one (A at f_min) end at the same margin within 1e-8 relative on fresh grasps of the soft
    examples (linear model), the optimistic one with fewer solves in all."""
    rng = np.random.default_rng(5)
    base = build_grasp(None, ROOT / "robots" / f"{example}.yaml")
    grasps = [base] + [moved(base, rng) for _ in range(7)]
    out = {}
    for flag in (False, True):
        clear_cache()
        out[flag] = [optimize_forces(g, "linear", "max_margin",
                                     options=ForceOptions(optimistic_start=flag))
                     for g in grasps]
    for cons, opt in zip(out[False], out[True], strict=True):
        assert cons.soft_method == opt.soft_method == "refine"
        assert opt.objective_value == pytest.approx(cons.objective_value, rel=1e-8, abs=1e-8)
    assert sum(s.cone_solves for s in out[True]) < sum(s.cone_solves for s in out[False])


def test_a_failed_optimistic_solve_falls_back_to_the_conservative_start(monkeypatch):
    """If the optimistic program fails, the call is the conservative start's, bit for bit,
    one solve more."""
    base = build_grasp(None, ROOT / "robots" / "allegro_sphere.yaml")
    want = optimizer_module.ForceOptimizer(
        base, "linear", "max_margin", options=ForceOptions(optimistic_start=False)).solve()
    opt = optimizer_module.ForceOptimizer(base, "linear", "max_margin")
    real_run = optimizer_module.ForceOptimizer._run

    def run(self, step, params):
        if params is self._optimistic:
            real_run(self, step, params)  # (counted as the solve it is)
            raise Failure(StepResult("failed", None, float("nan"), 0, 0.0, "test"))
        return real_run(self, step, params)

    monkeypatch.setattr(optimizer_module.ForceOptimizer, "_run", run)
    got = opt.solve()
    assert np.array_equal(got.forces, want.forces) and got.soft_method == want.soft_method
    assert got.cone_solves == want.cone_solves + 1


def test_an_optimistic_answer_short_of_optimal_is_not_returned():
    """A slipping grasp (a point and a soft contact) whose optimistic answer is stationary
    but below the relaxation's bound: the call is the conservative start's, bit for bit, one
    solve more (that answer's margin, −3743 N, is far below the −634 N found from there)."""
    grasp = Grasp.from_contacts(
        np.array([[-0.0590384, -0.0129356, -0.0035192], [-0.0593156, 0.0118246, 0.0026617]]),
        np.array([[0.9751759, 0.2136657, 0.0581285], [0.9797548, -0.1953144, -0.0439643]]),
        [PointContact(Coulomb(0.8774)),
         SoftContact(Coulomb(0.5566), fingertip_radius=0.02445, modulus=3.992e6)],
        np.zeros(3), np.array([0.1243, 0.1103, -4.4289, 4.04e-4, 1.49e-4, -2.504e-3]),
        limits=ForceLimits(0.05, 20.0))
    out = {}
    for flag in (False, True):
        out[flag] = optimizer_module.ForceOptimizer(
            grasp, "linear", "max_margin", options=ForceOptions(optimistic_start=flag)).solve()
    assert out[True].status == "slips"
    assert np.array_equal(out[True].forces, out[False].forces)
    assert out[True].cone_solves == out[False].cone_solves + 1
    optimistic = optimizer_module.ForceOptimizer(grasp, "linear", "max_margin")
    optimistic._solves = optimistic._iterations = 0
    first = optimistic._run(optimistic._linear_step(optimistic._optimistic, grasp.w_ext),
                            optimistic._optimistic)[0]
    assert -optimistic.verifier.evaluate(first, grasp.w_ext).value < out[True].objective_value - 1


def test_a_slipping_optimal_answer_is_diagnosed_with_its_own_A():
    """The ball under 8× its load slips; the relaxation's answer is optimal (one solve) and
    its reason is found with the answer's own A, as from the conservative start."""
    base = build_grasp(None, ROOT / "robots" / "allegro_sphere.yaml")
    heavy = Grasp.from_contacts(np.array([c.position for c in base.contacts]),
                                np.array([c.normal for c in base.contacts]), base.models,
                                base.com, 8.0 * base.w_ext, J=base.J, limits=base.limits,
                                frames=[c.frame for c in base.contacts])
    out = {}
    for flag in (True, False):
        out[flag] = optimizer_module.ForceOptimizer(
            heavy, "linear", "max_margin", options=ForceOptions(optimistic_start=flag)).solve()
    assert out[True].status == out[False].status == "slips"
    assert out[True].cone_solves == 1 and out[True].soft_method == "refine"
    assert out[True].reason == out[False].reason
    assert out[True].objective_value >= out[False].objective_value - 1e-8 * abs(
        out[False].objective_value)
