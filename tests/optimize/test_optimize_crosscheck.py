"""Force optimiser against independent formulations on random grasps.

- the Clarabel standard form against the cvxpy formulation (every model and objective,
  mixed point / soft / very-soft contacts, Coulomb and power-law friction, torque limits);
- the Dinkelbach iteration against a bisection on λ over feasibility SOCPs written here;
- global optimality of min_alpha along the internal forces null(G);
- soft-contact refinement against the conservative A and each contact's own A(f_n);
- the robust objective at the vertices and inside the disturbance polytope.

Every returned force vector is re-checked here: G f + w_ext, f_n bounds, |Jᵀf|, and
slip.alpha with each contact's own A(f_n).
"""

import cvxpy as cp
import numpy as np
import pytest
from scipy.linalg import null_space

from grasp_planner.io.reference_grasps import random_grasp
from grasp_planner.mechanics import slip
from grasp_planner.mechanics.limit_surface import MODELS
from grasp_planner.optimize import ForceOptions, optimize_forces

OBJECTIVES = ("min_alpha", "max_margin", "min_force")


def check_forces(grasp, sol, model, alpha_limit=1.0):
    """Independent feasibility checks of a returned solution."""
    f = sol.forces
    assert np.max(np.abs(grasp.G @ f + grasp.w_ext)) < 1e-7
    fn = f[grasp.normal_index]
    lim = grasp.limits
    assert np.all(fn >= lim.min_normal - 1e-7) and np.all(fn <= lim.max_normal + 1e-7)
    if grasp.J is not None and lim.joint_torque is not None:
        assert np.all(np.abs(grasp.J.T @ f) <= np.asarray(lim.joint_torque) + 1e-7)
    alpha = slip.alpha(f, grasp.contacts, model)
    assert np.all(alpha <= alpha_limit * (1 + 1e-6))
    assert np.allclose(alpha, sol.alpha)
    return alpha


def grasp_for(seed):
    rng = np.random.default_rng(seed)
    return random_grasp(rng, power_law=seed % 3 == 2, torque_limits=seed % 4 == 1)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_backends_agree(seed):
    grasp = grasp_for(seed)
    for model in MODELS:
        for objective in OBJECTIVES:
            a = optimize_forces(grasp, model, objective, "clarabel")
            b = optimize_forces(grasp, model, objective, "cvxpy")
            where = f"seed {seed} {model} {objective}"
            assert a.status == b.status, where
            assert a.status in ("optimal", "slips", "infeasible"), (where, a.reason)
            if a.status != "optimal":
                assert a.reason == b.reason, where
                if objective == "min_alpha":
                    assert a.best_max_alpha == pytest.approx(b.best_max_alpha, abs=1e-6)
                    assert a.best_max_alpha > 1.0
                continue
            assert a.objective_value == pytest.approx(b.objective_value, rel=1e-6, abs=1e-7), where
            assert a.max_alpha == pytest.approx(b.max_alpha, abs=1e-6) or objective != "min_alpha"
            for sol in (a, b):
                alpha = check_forces(grasp, sol, model)
                if objective == "min_alpha":
                    assert np.max(alpha) == pytest.approx(sol.objective_value, abs=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_conservative_soft_backends_agree_tightly(seed):
    """One convex program per objective: the two backends agree to solver precision."""
    grasp = random_grasp(np.random.default_rng(100 + seed), kinds=["soft", "soft", "point", "soft"])
    for model in ("linear", "ellipse"):
        for objective in OBJECTIVES:
            a = optimize_forces(grasp, model, objective, soft="conservative")
            b = optimize_forces(grasp, model, objective, "cvxpy", soft="conservative")
            assert a.status == b.status
            if a.feasible:
                assert a.objective_value == pytest.approx(b.objective_value, rel=1e-7, abs=1e-8)


def bisection_alpha(grasp, model, hi, tol=1e-9):
    """min max α by bisection on λ: is {f : g_i(f) ≤ λ f_max,i(f), limits} non-empty?

    Asked as max s s.t. g_i + s ≤ λ f_max,i (s ≤ 1): non-empty iff s* ≥ 0 (a strictly
    feasible program at every λ, which an interior-point solver handles well).
    """
    lam = cp.Parameter(nonneg=True)
    f = cp.Variable(grasp.m)
    slack = cp.Variable()
    lim = grasp.limits
    fn = f[grasp.normal_index]
    cons = [grasp.G @ f + grasp.w_ext == 0, fn >= lim.min_normal, fn <= lim.max_normal]
    if grasp.J is not None and lim.joint_torque is not None:
        cons.append(cp.abs(grasp.J.T @ f) <= lim.joint_torque)
    for c, sl in zip(grasp.contacts, grasp.slices, strict=True):
        fi = f[sl]
        kappa, gamma = c.model.capacity_law()
        cap = kappa * fi[2] if gamma == 1 else kappa * cp.power(fi[2], gamma)
        shear = cp.norm(fi[:2])
        if not c.model.has_torsion:
            cons.append(shear + slack <= lam * cap)
            continue
        A = float(c.model.torsion_shear_ratio(1.0))  # constant A only
        twist = cp.abs(A * fi[3])
        g = {"linear": shear + twist, "box": cp.maximum(shear, twist),
             "ellipse": cp.norm(cp.hstack([fi[0], fi[1], A * fi[3]]))}[model]
        cons.append(g + slack <= lam * cap)
    problem = cp.Problem(cp.Maximize(slack), cons + [slack <= 1.0])
    lo = 0.0
    while hi - lo > tol:
        lam.value = 0.5 * (lo + hi)
        problem.solve(solver="CLARABEL")
        if problem.status in ("optimal", "optimal_inaccurate") and slack.value >= 0.0:
            hi = lam.value
        else:
            lo = lam.value
    return hi


@pytest.mark.parametrize("seed", range(6))
def test_dinkelbach_matches_bisection(seed):
    """Constant-A contacts only: the bisection writes each A as a number."""
    rng = np.random.default_rng(200 + seed)
    grasp = random_grasp(rng, kinds=list(rng.choice(["point", "very_soft"], 4)),
                         power_law=seed % 2 == 1)
    for model in ("linear", "ellipse", "box"):
        sol = optimize_forces(grasp, model, "min_alpha")
        start = optimize_forces(grasp, model, "max_margin")
        if not start.feasible:  # the bracket needs a feasible point
            continue
        assert sol.feasible
        ref = bisection_alpha(grasp, model, hi=float(np.max(start.alpha)) + 1e-6)
        assert sol.max_alpha == pytest.approx(ref, abs=1e-6), (seed, model)
        assert sol.cone_solves <= 12


@pytest.mark.parametrize("seed", range(5))
def test_min_alpha_is_optimal_along_internal_forces(seed):
    """No direction in null(G) that keeps the bounds lowers max α (it is a global minimum)."""
    rng = np.random.default_rng(300 + seed)
    grasp = random_grasp(rng, n=4, kinds=["point", "very_soft", "point", "very_soft"])
    for model in ("linear", "ellipse", "box"):
        sol = optimize_forces(grasp, model, "min_alpha")
        if not sol.feasible:
            continue
        basis = null_space(grasp.G)
        lim = grasp.limits
        tried = 0
        for _ in range(60):
            d = basis @ rng.normal(size=basis.shape[1])
            for eps in (1e-2, 1e-4):
                f = sol.forces + eps * d / np.linalg.norm(d)
                fn = f[grasp.normal_index]
                if np.any(fn < lim.min_normal) or np.any(fn > lim.max_normal):
                    continue
                tried += 1
                assert np.max(slip.alpha(f, grasp.contacts, model)) >= sol.max_alpha - 1e-8
        assert tried > 0


@pytest.mark.parametrize("seed", range(5))
def test_soft_refinement_is_verified_and_not_worse(seed):
    rng = np.random.default_rng(400 + seed)
    grasp = random_grasp(rng, kinds=["soft", "soft", "soft", "point"][: 3 + seed % 2],
                         power_law=seed == 4)
    for model in ("linear", "ellipse", "box"):
        for objective in OBJECTIVES:
            ref = optimize_forces(grasp, model, objective, soft="refine")
            cons = optimize_forces(grasp, model, objective, soft="conservative")
            if cons.feasible:
                assert ref.feasible
            if not ref.feasible:
                continue
            # each contact's criterion with its own A(f_n) (slip.alpha) holds
            check_forces(grasp, ref, model)
            assert ref.soft_method in ("refine", "refine-fallback")
            assert ref.refine_iterations >= 1
            if not cons.feasible:
                continue
            check_forces(grasp, cons, model)
            slack = 1e-8 * max(1.0, abs(cons.objective_value))  # ties within solver noise
            if objective == "min_alpha":
                assert cons.max_alpha >= ref.max_alpha - slack
            elif objective == "max_margin":
                assert cons.objective_value <= ref.objective_value + slack
            else:
                assert cons.objective_value >= ref.objective_value - slack


@pytest.mark.parametrize("seed", range(4))
def test_first_order_model_program_backends_agree(seed):
    """The refinement's model program at an anchor (here the conservative answer): the
    Clarabel standard form and the cvxpy formulation give the same optimum."""
    from grasp_planner.optimize.clarabel_backend import ClarabelStep
    from grasp_planner.optimize.cvxpy_backend import CvxpyStep
    from grasp_planner.optimize.problem import assemble
    from grasp_planner.optimize.spec import make_spec

    rng = np.random.default_rng(700 + seed)
    grasp = random_grasp(rng, kinds=["soft", "soft", "soft", "point"][: 3 + seed % 2])
    for model in ("linear", "ellipse", "box"):
        cons = optimize_forces(grasp, model, "max_margin", soft="conservative")
        if not cons.feasible:
            continue
        spec = make_spec(grasp, model, "max_margin").linearized_copy()
        params = spec.linearization(cons.forces)
        a = ClarabelStep(assemble(spec, params, grasp.w_ext)).solve()
        b = CvxpyStep(spec, params, grasp.w_ext, parametrize=seed % 2 == 0).solve()
        assert a.status == b.status == "solved", (seed, model)
        assert a.tau == pytest.approx(b.tau, rel=1e-6, abs=1e-7), (seed, model)
        # the anchor is feasible for the model, and exact there
        assert a.tau <= spec.model_tau(cons.forces, params) + 1e-7


@pytest.mark.parametrize("seed", range(6))
def test_model_steps_end_at_a_proven_stationary_point(seed):
    """What refinement guarantees, checked at its answer: the first-order model cannot gain
    on it and neither can a majorisation round (both by at most the noise), and it is no
    worse than the conservative answer. On these grasps it is also where plain
    majorisation from the conservative answer ends (in general two stationary points of
    the non-convex problem may differ)."""
    from grasp_planner.optimize import optimizer
    from grasp_planner.optimize.iterate import Iterate
    from grasp_planner.optimize.refine import Refinement

    rng = np.random.default_rng(800 + seed)
    grasp = random_grasp(rng, kinds=["soft", "soft", "soft", "point"][: 3 + seed % 2],
                         power_law=seed == 4)
    for model in ("linear", "ellipse", "box"):
        for objective in ("min_alpha", "max_margin"):
            where = (seed, model, objective)
            opt = optimizer.ForceOptimizer(grasp, model, objective)
            sol = opt.solve()
            cons = optimize_forces(grasp, model, objective, soft="conservative")
            if sol.status != "optimal":
                assert sol.status == cons.status, where
                continue
            better = -1 if objective == "min_alpha" else 1
            assert better * (sol.objective_value - cons.objective_value) >= -1e-8, where
            w, f = grasp.w_ext, sol.forces
            noise = opt._noise * max(1.0, abs(sol.objective_value))
            opt._solves = opt._iterations = opt._rounds = 0
            refinement = Refinement(opt, w)
            gain, _ = refinement.model_step(f, opt.spec.linearization(f))
            assert gain <= noise, where
            start = Iterate(f, opt.spec.linearization(f))
            mm = refinement.majorized_round(f)
            params = opt.spec.linearization(mm.forces)
            assert refinement.program_value(start, opt.spec.linearization(f)) <= \
                refinement.program_value(mm, params) + noise, where
            plain = optimize_forces(grasp, model, objective, cache=False,
                                    options=ForceOptions(model_steps=False))
            assert plain.status == sol.status, where
            assert sol.objective_value == pytest.approx(plain.objective_value, rel=1e-6,
                                                        abs=1e-8), where


def test_robust_model_steps_do_not_crawl():
    """A robust grasp where accepted model steps realised only 10–20 % of their promise and
    crawled to MAX_REFINE: with the ratio test the refinement ends well before the cap and
    no worse than plain majorisation."""
    from grasp_planner.optimize import refine

    rng = np.random.default_rng(10_017)
    n = int(rng.integers(3, 6))
    kinds = [str(k) for k in rng.choice(["soft", "soft", "soft", "point", "very_soft"], n)]
    grasp = random_grasp(rng, kinds=kinds, power_law=True, torque_limits=True)
    S, W = random_sensitivity(grasp, rng), cross_polytope(0.1, 0.003)
    sol = optimize_forces(grasp, "linear", "robust", disturbances=W, sensitivity=S,
                          cache=False)
    plain = optimize_forces(grasp, "linear", "robust", disturbances=W, sensitivity=S,
                            cache=False, options=ForceOptions(model_steps=False))
    assert sol.status == plain.status and sol.forces is not None
    assert sol.refine_iterations < refine.MAX_REFINE // 2
    slack = 1e-8 * max(1.0, abs(plain.objective_value))
    assert sol.objective_value >= plain.objective_value - slack


def cross_polytope(force=0.3, torque=0.01):
    """The 12 vertices ±force e_k, ±torque e_k of a disturbance cross-polytope (12, 6)."""
    radii = np.array([force] * 3 + [torque] * 3)
    return np.vstack([np.diag(radii), -np.diag(radii)])


def random_sensitivity(grasp, rng):
    """A random S with G S = −I (the property a compliant force change has)."""
    pinv = np.linalg.pinv(grasp.G)
    return -pinv + (np.eye(grasp.m) - pinv @ grasp.G) @ rng.normal(scale=0.3, size=(grasp.m, 6))


@pytest.mark.parametrize("seed", range(3))
def test_robust_objective(seed):
    rng = np.random.default_rng(500 + seed)
    grasp = random_grasp(rng, n=4, kinds=["point", "very_soft", "point", "very_soft"])
    S, W = random_sensitivity(grasp, rng), cross_polytope(0.1, 0.003)
    for model in ("linear", "ellipse"):
        a = optimize_forces(grasp, model, "robust", disturbances=W, sensitivity=S)
        b = optimize_forces(grasp, model, "robust", "cvxpy", disturbances=W, sensitivity=S)
        assert a.status == b.status
        if not a.feasible:
            assert "disturbances" in a.reason or "friction" in a.reason
            continue
        assert a.objective_value == pytest.approx(b.objective_value, rel=1e-6, abs=1e-7)
        t = a.objective_value
        margins = slip.margin(a.forces + W @ S.T, grasp.contacts, model)  # (12, n)
        nominal = slip.margin(a.forces, grasp.contacts, model)
        assert min(margins.min(), nominal.min()) == pytest.approx(t, abs=1e-6)
        # any disturbance inside the polytope (convex combinations of the vertices) is safe
        inside = rng.dirichlet(np.ones(len(W)), size=200) @ W
        assert slip.margin(a.forces + inside @ S.T, grasp.contacts, model).min() >= t - 1e-7
        assert np.all((a.forces + W @ S.T)[:, grasp.normal_index] >= grasp.limits.min_normal
                      - 1e-7)
        # the robust forces are at least as safe under the disturbances as max-margin ones
        mm = optimize_forces(grasp, model, "max_margin")
        worst_mm = slip.margin(mm.forces + W @ S.T, grasp.contacts, model).min()
        assert t >= min(worst_mm, nominal.min()) - 1e-7


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("objective", ["max_margin", "min_alpha", "min_force", "robust"])
def test_verifier_matches_direct_evaluation(seed, objective):
    """The optimiser's vectorised checks (checks.Verifier) against slip.alpha / slip.margin,
    G f + w_ext, Jᵀ f and the bounds written out directly, on random (often violating) forces."""
    from grasp_planner.optimize.checks import ALPHA_TOL, Verifier
    from grasp_planner.optimize.spec import make_spec

    rng = np.random.default_rng(700 + seed)
    grasp = random_grasp(rng, power_law=seed % 2 == 1, torque_limits=True)
    S, W = random_sensitivity(grasp, rng), cross_polytope(0.1, 0.003)
    lim, n = grasp.limits, len(grasp.contacts)
    for model in MODELS:
        spec = make_spec(grasp, model, objective, disturbances=W, sensitivity=S)
        verifier = Verifier(spec)
        for trial in range(8):
            # trials 6, 7: small shear and torsion, so that some forces hold
            f = rng.normal(scale=0.5 if trial < 6 else 1e-3, size=grasp.m)
            f[grasp.normal_index] = rng.uniform(-0.2, 1.5 * lim.max_normal, n) \
                if trial % 3 == 0 else rng.uniform(lim.min_normal, 5.0, n)
            if trial in (1, 3, 5):  # balance the load exactly: move f onto G f = −w_ext
                f -= np.linalg.pinv(grasp.G) @ (grasp.G @ f + grasp.w_ext)
            ev = verifier.evaluate(f, grasp.w_ext)
            states = f + spec.deltas  # (n_scenarios, m)
            alpha = slip.alpha(states, grasp.contacts, model, spec.n_facets)
            np.testing.assert_allclose(ev.alpha, alpha, rtol=1e-12, atol=1e-12)
            fn = states[:, grasp.normal_index]
            scale = max(1.0, np.abs(grasp.w_ext).max(), np.abs(f).max())
            expect = {
                "equilibrium": np.abs(grasp.G @ f + grasp.w_ext).max() > 1e-7 * scale,
                "< min_normal": fn.min() < lim.min_normal - 1e-7 * max(1.0, lim.min_normal),
                "> max_normal": fn[0].max() > lim.max_normal * (1 + 1e-7),
                "joint torque": np.any(np.abs(grasp.J.T @ f) > np.asarray(lim.joint_torque)
                                       * (1 + 1e-7) + 1e-9),
            }
            for key, violated in expect.items():
                assert any(key in p for p in ev.problems) == violated, (key, ev.problems)
            if objective == "min_force":
                assert ev.value == pytest.approx(fn[0].sum(), rel=1e-12)
            elif objective == "min_alpha":
                assert ev.value == pytest.approx(alpha[0].max(), rel=1e-12)
            else:
                margin = slip.margin(states, grasp.contacts, model, spec.n_facets)
                worst = -np.inf if np.any(fn <= 0) else margin.min()
                assert ev.value == pytest.approx(-worst, rel=1e-9, abs=1e-12)
            holds = bool(np.all(alpha <= spec.alpha_limit * (1 + ALPHA_TOL)))
            assert ev.holds(spec.alpha_limit) == holds
