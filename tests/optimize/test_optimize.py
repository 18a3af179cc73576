"""Force optimiser: closed-form grasps, infeasibility, the standard-form matrices, the API.

Independent truth: the symmetric pinch solved by hand (Hertz A computed here from the
contact parameters), cone membership of s = b − A x for a point built from the forces
alone, and slip.alpha recomputed on the returned forces.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from grasp_planner.errors import InputError, UnknownNameError
from grasp_planner.io.reference_grasps import GRAVITY, pinch, sphere_grasp
from grasp_planner.mechanics import slip
from grasp_planner.mechanics.contact import PointContact, SoftContact, VerySoftContact
from grasp_planner.mechanics.friction import Coulomb, PowerLaw
from grasp_planner.mechanics.grasp import ForceLimits, Grasp
from grasp_planner.mechanics.limit_surface import get_surface
from grasp_planner.optimize import (
    ForceOptimizer,
    build_force_problem,
    optimize_forces,
    solve_force_problem,
)
from grasp_planner.optimize.clarabel_backend import ClarabelStep, StepResult

ROOT = Path(__file__).resolve().parents[2]
MASS, RADIUS, MU, FMAX = 0.2, 0.03, 0.8, 10.0


def gauge(model, x, y):
    """The model's α at normalised loads, written out by hand (no library code)."""
    return {"linear": x + y, "ellipse": math.hypot(x, y), "box": max(x, y)}[model]


def hertz_A(f_n, R=0.012, E=2e6, nu=0.5):
    """A = 1/(ζ a) with a = (3 f_n R / (4 E*))^(1/3) and ζ = 3π/16 (Hertz pressure)."""
    a = (3.0 * f_n * R / (4.0 * E / (1.0 - nu**2))) ** (1.0 / 3.0)
    return 1.0 / (3.0 * math.pi / 16.0 * a)


def pinch_parts(sol, grasp):
    """(‖f_t‖, f_n, |m_n|) per contact of a solution."""
    out = []
    for sl in grasp.slices:
        f = sol.forces[sl]
        out.append((math.hypot(f[0], f[1]), f[2], abs(f[3]) if len(f) == 4 else 0.0))
    return np.array(out)


def soft_pinch_anchors(seed, n=20):
    """A soft-contact pinch's spec and n anchors (f̄_n, m̄_n) on its first contact, half of
    them at the |m_n| kink (m̄_n = 0): (spec, f̄_n, m̄_n, anchor forces (m,))."""
    soft = SoftContact(Coulomb(MU), fingertip_radius=0.012, modulus=2e6, poisson=0.5)
    spec = build_force_problem(pinch([soft, soft], RADIUS, MASS, 0.004), "linear",
                               "max_margin").spec
    rng = np.random.default_rng(seed)
    for _ in range(n):
        fbar, mbar = rng.uniform(0.3, 9.0), rng.choice([0.0, rng.normal(scale=0.003)])
        anchor = np.zeros(spec.m)
        anchor[2], anchor[3] = fbar, mbar
        yield spec, fbar, mbar, anchor


# ---------------------------------------------------------------- closed forms
@pytest.mark.parametrize("model", ["linear", "ellipse", "box"])
@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_pinch_min_alpha_closed_form(model, backend):
    A, T = 300.0, 0.004
    grasp = pinch([VerySoftContact(Coulomb(MU), A=A)] * 2, RADIUS, MASS, T)
    sol = optimize_forces(grasp, model, "min_alpha", backend)
    # by symmetry and equilibrium: f_t = m g / 2, |m_n| = T / 2 each, f_n at its maximum
    want = gauge(model, MASS * GRAVITY / 2, A * T / 2) / (MU * FMAX)
    assert sol.status == "optimal" and sol.feasible
    assert sol.max_alpha == pytest.approx(want, abs=1e-7)
    assert np.allclose(sol.alpha, want, atol=1e-6)
    parts = pinch_parts(sol, grasp)
    assert np.allclose(parts[:, 1], FMAX, atol=1e-6)
    if model != "box":  # the box leaves slack in the smaller of the two loads
        assert np.allclose(parts[:, 0], MASS * GRAVITY / 2, atol=1e-6)
        assert np.allclose(parts[:, 2], T / 2, atol=1e-8)


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_pinch_margin_and_min_force_closed_form(backend):
    A, T, target = 300.0, 0.004, 0.5
    grasp = pinch([VerySoftContact(Coulomb(MU), A=A)] * 2, RADIUS, MASS, T)
    load = MASS * GRAVITY / 2 + A * T / 2
    sol = optimize_forces(grasp, "linear", "max_margin", backend)
    assert sol.objective_value == pytest.approx(MU * FMAX - load, abs=1e-6)
    assert np.min(sol.margin) == pytest.approx(MU * FMAX - load, abs=1e-6)
    sol = optimize_forces(grasp, "linear", "min_force", backend, alpha_target=target)
    assert sol.objective_value == pytest.approx(2 * load / (MU * target), rel=1e-7)
    assert sol.max_alpha == pytest.approx(target, abs=1e-6)
    sol = optimize_forces(grasp, "linear", "min_force", backend, norm="max")
    assert sol.objective_value == pytest.approx(load / MU, rel=1e-7)


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_pinch_soft_hertz_refined(backend):
    """Torsion about the pinch axis is carried by m_n alone, with A = A(f_n) (Hertz)."""
    T = 0.004
    soft = SoftContact(Coulomb(MU), fingertip_radius=0.012, modulus=2e6, poisson=0.5)
    grasp = pinch([soft, soft], RADIUS, MASS, T)
    sol = optimize_forces(grasp, "linear", "min_alpha", backend)
    want = (MASS * GRAVITY / 2 + hertz_A(FMAX) * T / 2) / (MU * FMAX)
    assert sol.max_alpha == pytest.approx(want, abs=1e-7)
    assert sol.A == pytest.approx([hertz_A(FMAX)] * 2, rel=1e-6)
    assert sol.soft_method in ("refine", "refine-fallback")
    # min_force: μ f = m g/2 + A(f) T/2 per contact, a scalar equation
    f_star = brentq(lambda f: MU * f - MASS * GRAVITY / 2 - hertz_A(f) * T / 2, 0.2, FMAX)
    sol = optimize_forces(grasp, "linear", "min_force", backend)
    assert sol.objective_value == pytest.approx(2 * f_star, rel=1e-6)
    assert np.all(slip.alpha(sol.forces, grasp.contacts) <= 1 + 1e-6)
    cons = optimize_forces(grasp, "linear", "min_force", backend, soft="conservative")
    # conservative: A at min_normal = 0.2 N, solved by hand too
    f_cons = (MASS * GRAVITY / 2 + hertz_A(0.2) * T / 2) / MU
    assert cons.objective_value == pytest.approx(2 * f_cons, rel=1e-6)
    assert cons.soft_method == "conservative" and cons.objective_value > sol.objective_value


def test_majorised_torsion_bounds_the_true_term_and_touches_at_the_anchor():
    """The refinement's surrogate ≥ A(f_n)|m_n| everywhere, equal with equal gradient at f̄.

    A(f_n) is the Hertz formula written here (hertz_A); the gradient is checked by central
    differences of the true term, which is smooth at anchors with m̄_n ≠ 0. With
    m̄_n = 0 only the values are compared (|m_n| has a kink there).
    """
    rng = np.random.default_rng(3)
    for spec, fbar, mbar, anchor in soft_pinch_anchors(3):
        params = spec.majorization(anchor)

        def surrogate(fn, mn, params=params, spec=spec):
            return spec.majorized_torsion(fn, mn, params, 0, 0)

        def true(fn, mn):
            return hertz_A(fn) * abs(mn)

        assert surrogate(fbar, mbar) == pytest.approx(true(fbar, mbar), rel=1e-9, abs=1e-14)
        fn = rng.uniform(0.2, 20.0, 200)
        mn = rng.normal(scale=0.01, size=200)
        lhs = np.array([surrogate(a, b) for a, b in zip(fn, mn, strict=True)])
        assert np.all(lhs >= true(fn, mn) * (1 - 1e-12))
        if mbar != 0.0:
            h = 1e-6
            for d in (np.array([h * fbar, 0.0]), np.array([0.0, h * abs(mbar)])):
                up, down = (fbar + d[0], mbar + d[1]), (fbar - d[0], mbar - d[1])
                num = (true(*up) - true(*down)) / 2
                got = (surrogate(*up) - surrogate(*down)) / 2
                assert got == pytest.approx(num, rel=1e-5)


def test_conservative_A_is_taken_at_f_min_even_below_a_millinewton():
    """soft="conservative" freezes A at the largest value it takes on the feasible set,
    A(f_min), however small f_min is; only f_min = 0 (A(0) = inf) falls back to 1 mN."""
    soft = SoftContact(Coulomb(MU), fingertip_radius=0.012, modulus=2e6, poisson=0.5)
    base = pinch([soft, soft], RADIUS, MASS, 0.004)
    for f_min, at in ((2e-4, 2e-4), (0.3, 0.3), (0.0, 1e-3)):
        grasp = Grasp.from_contacts([c.position for c in base.contacts],
                                    [c.normal for c in base.contacts], base.models, base.com,
                                    base.w_ext, limits=ForceLimits(f_min, FMAX))
        spec = build_force_problem(grasp, "linear", "max_margin").spec
        assert spec.conservative_A() == pytest.approx(np.full((1, 2), hertz_A(at)), rel=1e-12)


def test_the_model_below_the_A_floor_is_the_floor_s_frozen_A():
    """With f_min = 0 an anchor below 1 mN gets A frozen at the floor and no first-order
    term (ȳ = 0, 1/f̄ = 1), so the model's value there is the one ``model_tau`` uses."""
    soft = SoftContact(Coulomb(MU), fingertip_radius=0.012, modulus=2e6, poisson=0.5)
    base = pinch([soft, soft], RADIUS, MASS, 0.004)
    grasp = Grasp.from_contacts([c.position for c in base.contacts],
                                [c.normal for c in base.contacts], base.models, base.com,
                                base.w_ext, limits=ForceLimits(0.0, FMAX))
    spec = build_force_problem(grasp, "linear", "max_margin").spec.linearized_copy()
    anchor = np.zeros(spec.m)
    anchor[2], anchor[3] = 2e-4, 1e-7  # contact 0: below the floor, twisted
    anchor[6], anchor[7] = 3.0, 2e-3  # contact 1: above it
    p = spec.linearization(anchor)
    assert p.ybar[0, 0] == 0.0 and p.finv[0, 0] == 1.0
    assert p.A[0, 0] == pytest.approx(hertz_A(1e-3), rel=1e-12)
    assert p.ybar[0, 1] == pytest.approx(hertz_A(3.0) * 2e-3, rel=1e-12)
    N = spec.numerator(anchor, p)
    assert N[0] == pytest.approx(hertz_A(1e-3) * 1e-7, rel=1e-12)
    kappa = spec.kappa
    expected = max(N[0] - kappa[0] * 2e-4, N[1] - kappa[1] * 3.0)
    assert spec.model_tau(anchor, p) == pytest.approx(expected, rel=1e-12)


def test_first_order_model_matches_the_true_term_to_first_order():
    """The refinement's model step: value and directional derivatives of the torsion term
    equal A(f_n)|m_n|'s at the anchor (central differences of the Hertz formula written
    here; at m̄_n = 0 the one-sided derivatives in ±m_n, the |m_n| kink), in every scenario
    of the program it is solved in."""
    def true(fn, mn):
        return hertz_A(fn) * abs(mn)

    for plain, fbar, mbar, anchor in soft_pinch_anchors(4):
        spec = plain.linearized_copy()
        params = spec.linearization(anchor)

        def model(fn, mn, params=params, spec=spec):
            f = np.zeros(spec.m)
            f[2], f[3] = fn, mn  # f_t = 0: the linear gauge is then the torsion term alone
            return spec.numerator(f, params)[0]

        assert model(fbar, mbar) == pytest.approx(true(fbar, mbar), rel=1e-12, abs=1e-15)
        h = 1e-6
        for d in (np.array([h * fbar, 0.0]), np.array([0.0, h * max(abs(mbar), 1e-3)]),
                  np.array([0.0, -h * max(abs(mbar), 1e-3)]), np.array([h, h * 1e-3])):
            step = (fbar + d[0], mbar + d[1])
            expected = true(*step) - true(fbar, mbar)
            if mbar != 0.0:  # smooth: central differences
                expected = (true(*step) - true(fbar - d[0], mbar - d[1])) / 2
                got = (model(*step) - model(fbar - d[0], mbar - d[1])) / 2
            else:  # the kink: one-sided, both exact to first order
                got = model(*step) - model(fbar, mbar)
            assert got == pytest.approx(expected, rel=1e-4, abs=1e-14)
        # and it is a model, not a bound: far from the anchor it can fall below the term
        assert model(4 * fbar, mbar) <= true(4 * fbar, mbar) + 1e-15


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_pinch_power_law(backend):
    """f_max = κ f_n^γ (γ = 2/3, a power cone): α = (m g/2 + A T/2) / (κ f_max^γ)."""
    A, T = 300.0, 0.004
    contact = VerySoftContact(PowerLaw(40.0, 2.0 / 3.0), radius=0.005, A=A)
    kappa, gamma = contact.capacity_law()
    assert gamma == pytest.approx(2.0 / 3.0)
    grasp = pinch([contact] * 2, RADIUS, MASS, T)
    load = MASS * GRAVITY / 2 + A * T / 2
    sol = optimize_forces(grasp, "linear", "min_alpha", backend)
    assert sol.max_alpha == pytest.approx(load / (kappa * FMAX**gamma), rel=1e-7)
    sol = optimize_forces(grasp, "linear", "min_force", backend)
    assert sol.objective_value == pytest.approx(2 * (load / kappa) ** (1 / gamma), rel=1e-6)


def test_pinch_exact_model_forces():
    """Under ``exact`` the forces are fixed by symmetry; α is the exact gauge, ≤ the facets'."""
    A, T = 300.0, 0.004
    contact = VerySoftContact(Coulomb(MU), A=A)
    grasp = pinch([contact] * 2, RADIUS, MASS, T)
    sol = optimize_forces(grasp, "exact", "min_alpha")
    parts = pinch_parts(sol, grasp)
    assert np.allclose(parts, [[MASS * GRAVITY / 2, FMAX, T / 2]] * 2, atol=1e-6)
    x, y = MASS * GRAVITY / 2 / (MU * FMAX), A * T / 2 / (MU * FMAX)
    surface = get_surface("exact", contact.pressure, contact.friction, 16)
    assert sol.max_alpha == pytest.approx(float(surface.gauge(x, y)), abs=1e-7)
    facets = surface.facets()
    assert sol.max_alpha <= np.max(facets @ [x, y]) + 1e-9 <= gauge("linear", x, y) + 1e-9


# ---------------------------------------------------------------- infeasible
def one_sided_grasp():
    """Three contacts on the +x face of a box: nothing pushes back along +x."""
    points = np.array([[0.03, 0.01, 0.0], [0.03, -0.01, 0.01], [0.03, 0.0, -0.01]])
    normals = np.tile([-1.0, 0.0, 0.0], (3, 1))
    return Grasp.from_contacts(points, normals, [PointContact(Coulomb(1.0))] * 3, np.zeros(3),
                               [0, 0, -1.0, 0, 0, 0])


@pytest.mark.parametrize("objective", ["min_alpha", "max_margin", "min_force"])
@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_infeasible_reasons(objective, backend):
    cases = {
        "friction": one_sided_grasp(),
        "normal force limits": pinch([PointContact(Coulomb(0.02))] * 2),  # μ too small
        "normal force limits ": pinch([PointContact(Coulomb(MU))] * 2,
                                      limits=ForceLimits(0.2, 0.5)),  # max f_n too small
        "friction ": pinch([PointContact(Coulomb(MU))] * 2, torque=0.01),  # no torsion
    }
    for expect, grasp in cases.items():
        sol = optimize_forces(grasp, "linear", objective, backend)
        assert not sol.feasible and expect.strip() in sol.reason, expect
        json.dumps(sol.to_dict())
        if expect.startswith("normal") and objective != "min_force":
            # a balance within the bounds exists, friction cannot be met: slips, with the
            # best forces found (they balance the load, some α > 1)
            assert sol.status == "slips", expect
            assert np.allclose(grasp.G @ sol.forces + grasp.w_ext, 0.0, atol=1e-7)
            assert sol.max_alpha > 1.0 and sol.worst_contact is not None
            continue
        # no force balance within the bounds (min_force: none inside α <= 1 either)
        assert sol.status == "infeasible", expect
        assert sol.forces is None
        assert np.all(np.isnan(sol.alpha)) and sol.worst_contact is None
    sol = optimize_forces(cases["normal force limits"], "linear", objective, backend)
    if objective == "min_alpha":  # the best the limits allow: (m g/2) / (μ f_max) > 1
        assert sol.max_alpha == pytest.approx(MASS * GRAVITY / 2 / (0.02 * FMAX), rel=1e-7)


def test_infeasible_joint_torque():
    grasp = pinch([PointContact(Coulomb(MU))] * 2)
    J = np.zeros((6, 2))
    J[2, 0] = J[5, 1] = 0.05  # τ_j = 0.05 m · f_n,j
    limited = Grasp.from_contacts([c.position for c in grasp.contacts],
                                  [c.normal for c in grasp.contacts], grasp.models, np.zeros(3),
                                  grasp.w_ext, J=J, limits=ForceLimits(0.2, 10.0, [0.05, 0.05]))
    sol = optimize_forces(limited, "linear", "max_margin")
    # |τ| ≤ 0.05 N·m caps f_n at 1 N: μ f_n = 0.8 N < m g/2 = 0.98 N; the load can be
    # balanced within the limits, friction cannot hold it: slips, at the torque limit
    assert sol.status == "slips" and "joint torque limits" in sol.reason
    assert np.all(np.abs(sol.joint_torques) <= 0.05 + 1e-9)
    best = optimize_forces(limited, "linear", "min_alpha")
    assert best.status == "slips"
    assert best.max_alpha == pytest.approx(MASS * GRAVITY / 2 / (MU * 1.0), rel=1e-6)
    assert best.best_max_alpha == pytest.approx(best.max_alpha)
    loose = Grasp.from_contacts([c.position for c in grasp.contacts],
                                [c.normal for c in grasp.contacts], grasp.models, np.zeros(3),
                                grasp.w_ext, J=J, limits=ForceLimits(0.2, 10.0, [0.1, 0.1]))
    sol = optimize_forces(loose, "linear", "max_margin")
    assert sol.feasible and np.all(np.abs(sol.joint_torques) <= 0.1 + 1e-9)
    assert sol.objective_value == pytest.approx(MU * 2.0 - MASS * GRAVITY / 2, abs=1e-6)
    # the torque limit binds: f_n = 2 N on both fingers, so τ = 0.1 N·m exactly, residual 0
    assert np.allclose(np.abs(sol.joint_torques), 0.1, atol=1e-7)
    assert np.all(sol.torque_residual() <= 1e-9)
    sol.grasp.limits = ForceLimits(0.2, 10.0, [0.05, 0.2])  # the same forces, tighter joint 0
    assert np.allclose(sol.torque_residual(), [0.05, 0.0], atol=1e-7)


# ---------------------------------------------------------------- the standard form
def aux_point(problem, forces, tau):
    """x built from the forces alone: u = ‖f_t‖, v = A|m_n|, w = κ f_n^γ, τ."""
    lay, spec = problem.layout, problem.spec
    x = np.zeros(lay.n)
    x[lay.forces] = forces
    if lay.tau is not None:
        x[lay.tau] = tau
    for (j, i), k in lay.u.items():
        f = forces[spec.blocks[i].sl] + spec.deltas[j, spec.blocks[i].sl]
        x[k] = math.hypot(f[0], f[1])
        x[lay.v[j, i]] = problem.params.A[j, i] * abs(f[3])
    for (j, i), k in lay.w.items():
        blk = spec.blocks[i]
        x[k] = blk.kappa * (forces[blk.fn] + spec.deltas[j, blk.fn]) ** blk.gamma
    return x


def in_cones(s, cones, tol):
    """Cone membership of s, checked cone by cone with numpy."""
    k = 0
    for kind, size, *extra in cones:
        part = s[k:k + size]
        k += size
        if kind == "zero" and np.max(np.abs(part)) > tol:
            return False
        if kind == "nonneg" and np.min(part) < -tol:
            return False
        if kind == "soc" and part[0] < np.linalg.norm(part[1:]) - tol:
            return False
        if kind == "pow" and (min(part[:2]) < -tol or abs(part[2]) > part[0] ** extra[0]
                              * part[1] ** (1 - extra[0]) + tol):
            return False
    return k == len(s)


@pytest.mark.parametrize("model", ["linear", "ellipse", "box", "exact"])
def test_standard_form_matches_the_constraints(model):
    rng = np.random.default_rng(4)
    models = [SoftContact(Coulomb(0.9)), PointContact(Coulomb(0.7)),
              VerySoftContact(PowerLaw(40.0, 2 / 3), radius=0.005), VerySoftContact(Coulomb(1.0))]
    grasp = sphere_grasp(4, models=models)
    problem = build_force_problem(grasp, model, "max_margin")
    assert problem.A.shape == (len(problem.b), problem.layout.n) and problem.A.format == "csc"
    assert sum(c[1] for c in problem.cones) == len(problem.b)
    assert problem.P.nnz == 0 and problem.q[problem.layout.tau] == 1.0
    assert len(set(problem.layout.names())) == problem.layout.n
    sol = solve_force_problem(problem, soft="conservative")
    assert sol.feasible
    x = aux_point(problem, sol.forces, -np.min(sol.margin) * 0.999)
    assert in_cones(problem.b - problem.A @ x, problem.cones, 1e-7)
    # a load the forces do not balance leaves the zero cone; too much shear leaves a cone
    bad = sol.forces + 1e-3 * rng.normal(size=grasp.m)
    assert not in_cones(problem.b - problem.A @ aux_point(problem, bad, 0.0), problem.cones,
                        1e-7)


def test_parameters_update_in_place():
    grasp = sphere_grasp(3, models=[VerySoftContact(Coulomb(0.8), A=250.0)] * 3)
    problem = build_force_problem(grasp, "linear", "min_alpha")
    pattern = (problem.A.indices.copy(), problem.A.indptr.copy())
    params = problem.params.copy()
    params.capacity_scale[:] = 0.0
    params.tau_coef[:] = 2.0
    problem.set_parameters(params)
    assert np.array_equal(problem.A.indices, pattern[0])
    assert np.array_equal(problem.A.indptr, pattern[1])
    assert problem.A.nnz == len(problem.A.data)  # zeros stay stored
    tau_col = problem.A[:, problem.layout.tau].toarray().ravel()
    assert set(np.round(tau_col[tau_col != 0], 12)) == {-2.0}


# ---------------------------------------------------------------- reuse and API
@pytest.mark.parametrize("kind", ["very_soft", "soft"])
def test_optimizer_reuses_the_solver_for_new_loads(kind):
    """Re-solving for new loads (data updates, warm starts) matches fresh solves.

    With Hertz contacts the refinement is a local method: a warm start may end at another
    stationary point, so only feasibility and closeness are required there.
    """
    model = VerySoftContact(Coulomb(0.8), A=250.0) if kind == "very_soft" else SoftContact(
        Coulomb(0.8))
    grasp = sphere_grasp(4, models=[model] * 4)
    rng = np.random.default_rng(2)
    for objective in ("min_alpha", "max_margin"):
        opt = ForceOptimizer(grasp, "linear", objective)
        opt.solve()
        solver = opt.step._solver
        for _ in range(4):
            w = np.concatenate([rng.normal(scale=1.0, size=3), rng.normal(scale=0.01, size=3)])
            warm = opt.solve(w)
            fresh = optimize_forces(Grasp.from_contacts(
                [c.position for c in grasp.contacts], [c.normal for c in grasp.contacts],
                grasp.models, np.zeros(3), w, limits=grasp.limits), "linear", objective)
            assert opt.step._solver is solver
            assert warm.status == fresh.status
            if not fresh.feasible:
                continue
            assert np.max(np.abs(warm.equilibrium_residual())) < 1e-7
            assert np.all(warm.cone_residuals() <= 1e-7)
            rel = 1e-6 if kind == "very_soft" else 2e-2
            assert warm.objective_value == pytest.approx(fresh.objective_value, rel=rel, abs=1e-8)


def test_solution_self_checks():
    grasp = sphere_grasp(3, models=[VerySoftContact(Coulomb(0.8), A=250.0)] * 3, mass=0.2)
    sol = optimize_forces(grasp, "linear", "max_margin")
    assert sol.is_optimal() and np.max(np.abs(sol.equilibrium_residual())) < 1e-7
    assert np.allclose(sol.cone_residuals(), 0.0)
    assert np.allclose(grasp.G @ sol.internal, 0.0, atol=1e-9)
    assert np.allclose(sol.particular + sol.internal, sol.forces)
    assert sol.solve_time > 0 and sol.iterations > 0 and sol.joint_torques is None
    i = 1
    fmax = MU * sol.forces[grasp.normal_index[i]]
    sol.forces[grasp.slices[i].start] += 2.0 * fmax  # push contact i out of its surface
    sol.reset()
    expect = (sol.alpha[i] - 1.0) * fmax
    assert sol.cone_residuals()[i] == pytest.approx(expect) and expect > 0
    d = json.loads(json.dumps(sol.to_dict()))
    assert d["status"] == "optimal" and len(d["forces"]) == grasp.m


def test_solver_failure_is_reported_not_returned(monkeypatch):
    grasp = sphere_grasp(3, models=[PointContact(Coulomb(0.8))] * 3)

    def broken(self):
        return StepResult("failed", None, float("nan"), 7, 0.0, "NumericalError")

    monkeypatch.setattr(ClarabelStep, "solve", broken)
    sol = optimize_forces(grasp, "linear", "max_margin")
    assert sol.status == "failed" and sol.forces is None and "NumericalError" in sol.reason

    def wrong(self):  # "solved", but the forces do not balance the load
        return StepResult("solved", np.ones(grasp.m), -1.0, 7, 0.0, "Solved")

    monkeypatch.setattr(ClarabelStep, "solve", wrong)
    sol = optimize_forces(grasp, "linear", "max_margin")
    assert sol.status == "failed" and sol.forces is None


def test_bad_input():
    grasp = sphere_grasp(3)
    with pytest.raises(UnknownNameError, match="did you mean 'ellipse'"):
        optimize_forces(grasp, "elipse")
    with pytest.raises(UnknownNameError):
        optimize_forces(grasp, objective="min_alpa")
    with pytest.raises(UnknownNameError):
        optimize_forces(grasp, backend="mosek")
    with pytest.raises(InputError, match="disturbances"):
        optimize_forces(grasp, objective="robust")
    with pytest.raises(InputError, match="sensitivity"):
        optimize_forces(grasp, objective="robust", disturbances=np.zeros((2, 6)),
                        sensitivity=np.zeros((3, 6)))
    slack = sphere_grasp(3, limits=ForceLimits(0.0, 10.0))
    with pytest.raises(InputError, match="min_normal"):
        optimize_forces(slack, objective="min_alpha")
    # max_margin needs no f_min > 0: with f_min = 0 it still finds forces that hold
    loose = optimize_forces(slack, objective="max_margin")
    assert loose.status == "optimal" and loose.margin.min() > 0
    np.testing.assert_allclose(slack.equilibrium_residual(loose.forces), 0.0, atol=1e-7)
    with pytest.raises(InputError, match=r"w_ext"):
        ForceOptimizer(grasp).solve(np.zeros(3))


def test_default_path_does_not_import_cvxpy():
    code = ("import sys; from grasp_planner.optimize import optimize_forces; "
            "from grasp_planner.io.reference_grasps import sphere_grasp; "
            "s = optimize_forces(sphere_grasp(4)); assert s.feasible, s.reason; "
            "assert 'cvxpy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)
