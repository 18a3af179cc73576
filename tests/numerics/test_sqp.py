"""The SQP (grasp_planner.numerics.sqp) on problems with closed-form answers, and against SLSQP."""

import numpy as np
import pytest
from scipy.optimize import minimize

from grasp_planner.analysis.redistribute import _expit, golden_section
from grasp_planner.numerics.conic import dense_csc
from grasp_planner.numerics.sqp import minimize_sqp


def disk_problem(radius2=2.0):
    """min x0 + x1 s.t. r² − ‖x‖² ≥ 0: x* = −(r/√2)(1, 1), f* = −r√2."""
    return (lambda x: x[0] + x[1], lambda x: np.ones(2),
            lambda x: np.array([radius2 - x @ x]), lambda x: -2.0 * x[None, :])


@pytest.mark.parametrize("x0", [[0.5, 1.0], [2.5, 2.5], [0.0, 0.0]])
def test_linear_objective_on_a_disk(x0):
    """From inside, and from outside the disk (infeasible start: restoration and merit)."""
    fun, grad, cons, jac = disk_problem()
    r = minimize_sqp(fun, grad, cons, jac, x0, -3.0, 3.0)
    assert r.success, r.message
    np.testing.assert_allclose(r.x, [-1.0, -1.0], atol=1e-7)
    assert r.fun == pytest.approx(-2.0, abs=1e-7)
    assert r.violation <= 1e-9


def test_box_bounds_and_a_fixed_variable():
    """min (x0 − 2)² + (x1 + 1)² + (x2 − 5)² in [0, 1] × [0, 1] × [0.3, 0.3]: x* = (1, 0, 0.3)."""
    c = np.array([2.0, -1.0, 5.0])
    r = minimize_sqp(lambda x: float((x - c) @ (x - c)), lambda x: 2.0 * (x - c),
                     lambda x: np.array([x[0] + x[1] + 1.0]), lambda x: np.array([[1.0, 1.0, 0.0]]),
                     [0.5, 0.5, 0.3], [0.0, 0.0, 0.3], [1.0, 1.0, 0.3])
    assert r.success, r.message
    np.testing.assert_allclose(r.x, [1.0, 0.0, 0.3], atol=1e-8)
    assert r.x[2] == 0.3  # fixed: never moved


def test_rosenbrock_in_a_disk_matches_slsqp():
    """A curved active constraint on a nonconvex objective (scipy's SLSQP as the reference)."""
    def fun(x):
        return 100.0 * (x[1] - x[0] ** 2) ** 2 + (1.0 - x[0]) ** 2

    def grad(x):
        return np.array([-400.0 * x[0] * (x[1] - x[0] ** 2) - 2.0 * (1.0 - x[0]),
                         200.0 * (x[1] - x[0] ** 2)])

    def cons(x):
        return np.array([1.0 - x @ x])

    def jac(x):
        return -2.0 * x[None, :]

    r = minimize_sqp(fun, grad, cons, jac, [0.0, 0.0], -2.0, 2.0)
    ref = minimize(fun, [0.0, 0.0], jac=grad, method="SLSQP", bounds=[(-2, 2)] * 2,
                   constraints=[{"type": "ineq", "fun": cons, "jac": jac}],
                   options={"ftol": 1e-12, "maxiter": 500})
    assert r.success and ref.success
    np.testing.assert_allclose(r.x, ref.x, atol=1e-5)
    assert r.fun <= ref.fun + 1e-9
    assert r.x @ r.x == pytest.approx(1.0, abs=1e-9)  # on the circle
    # first-order optimality: ∇f = λ ∇(‖x‖²) with λ ≤ 0 for a constraint ‖x‖² ≤ 1 (∇f ∥ −x)
    g = grad(r.x)
    assert abs(g[0] * r.x[1] - g[1] * r.x[0]) <= 1e-4 * np.linalg.norm(g)
    assert g @ r.x < 0


def test_iteration_limit_is_reported():
    fun, grad, cons, jac = disk_problem()
    r = minimize_sqp(fun, grad, cons, jac, [0.5, 1.0], -3.0, 3.0, maxiter=1)
    assert (r.status, r.nit, r.success) == (1, 1, False)
    assert "iteration limit" in r.message


def test_dense_csc_round_trip():
    M = np.arange(12.0).reshape(3, 4) - 5.0
    for upper in (False, True):
        A = dense_csc(M, upper=upper)
        back = np.zeros_like(M)
        for j in range(4):
            rows = A.indices[A.indptr[j]:A.indptr[j + 1]]
            back[rows, j] = A.data[A.indptr[j]:A.indptr[j + 1]]
        np.testing.assert_array_equal(back, np.triu(M) if upper else M)


@pytest.mark.parametrize(("fun", "expected"), [
    (lambda t: (t - 0.3) ** 2, 0.3),  # smooth
    (lambda t: abs(t - 0.71), 0.71),  # a kink at the minimiser
    (lambda t: t, 0.0),  # monotone: the bracket's end
])
def test_golden_section(fun, expected):
    t, val = golden_section(fun, 0.0, 1.0, xatol=1e-3)
    assert abs(t - expected) <= 1e-3
    assert val == fun(t)


def test_expit_is_stable():
    from scipy.special import expit

    z = np.concatenate([np.linspace(-50, 50, 1001), [-1e4, -800.0, 800.0, 1e4]])
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        got = _expit(z)
    np.testing.assert_allclose(got, expit(z), rtol=1e-14, atol=0)


def circle_problem():
    """min −x0 on the unit circle, ‖x‖² = 1 as the two rows 1 − ‖x‖² ≥ 0, ‖x‖² − 1 ≥ 0:
    x* = (1, 0), f* = −1. A full SQP step along the tangent leaves the circle by O(‖d‖²),
    which an ℓ1 merit can reject near x* (the Maratos effect)."""
    return (lambda x: -x[0], lambda x: np.array([-1.0, 0.0]),
            lambda x: np.array([1.0 - x @ x, x @ x - 1.0]),
            lambda x: np.vstack([-2.0 * x, 2.0 * x]))


@pytest.mark.parametrize("theta", [0.1, 0.5, 2.0])
def test_iterates_stay_on_a_curved_equality(theta):
    """The second-order correction projects every accepted iterate back onto the circle:
    without it (RESTORE_STEPS = 0) the accepted iterates are 10⁻³–10⁻¹ off it."""
    fun, grad, cons, jac = circle_problem()
    off = []
    r = minimize_sqp(fun, grad, cons, jac, [np.cos(theta), np.sin(theta)], -2.0, 2.0,
                     radius=0.3, callback=lambda x: off.append(abs(x @ x - 1.0)))
    assert r.success, r.message
    np.testing.assert_allclose(r.x, [1.0, 0.0], atol=1e-6)
    assert off and max(off) <= 1e-8


def test_trust_radius_follows_the_accepted_steps(monkeypatch):
    """Δ doubles (up to ``radius``) after a full step that reached it and shrinks to aΔ after a
    shortened one (a: the accepted fraction of the QP step d): read off the QP boxes on a
    smoothed cone √(ε + ‖x − c‖²), whose overshooting QP steps get shortened."""
    from grasp_planner.numerics import sqp

    c0, eps, radius = np.array([5.0, -3.0]), 1e-6, 10.0
    qps, steps = [], []  # (Δ of the QP's box, its d); (index of the QP, accepted x)
    solve = sqp._QP.solve

    def recording(self, H, g, c, J, lower, upper, rho=None):
        out = solve(self, H, g, c, J, lower, upper, rho)
        qps.append((float(upper.max()), None if out is None else out[0]))
        return out

    monkeypatch.setattr(sqp._QP, "solve", recording)
    x0 = np.array([-20.0, 20.0])
    r = minimize_sqp(lambda x: float(np.sqrt(eps + (x - c0) @ (x - c0))),
                     lambda x: (x - c0) / np.sqrt(eps + (x - c0) @ (x - c0)),
                     lambda x: np.array([100.0 - x[0]]), lambda x: np.array([[-1.0, 0.0]]),
                     x0, -50.0, 50.0, radius=radius,
                     callback=lambda x: steps.append((len(qps) - 1, np.array(x))))
    assert r.success, r.message
    np.testing.assert_allclose(r.x, c0, atol=1e-6)
    seen = set()
    xs = [x0] + [x for _, x in steps]
    for k, (i, _) in enumerate(steps[:-1]):
        if steps[k + 1][0] != i + 1:  # a reset between the two steps: no rule to check
            continue
        delta, d = qps[i]
        length = float(np.abs(d).max())
        a = float(np.abs(xs[k + 1] - xs[k]).max()) / length
        if length < 0.99 * delta:
            expected, kind = delta, "inside"
        elif a > 1.0 - 1e-12:
            expected, kind = min(2.0 * delta, radius), "full"
        else:
            expected, kind = max(a * delta, 1e-6), "shortened"
        assert qps[i + 1][0] == pytest.approx(expected, rel=1e-9), (k, kind)
        seen.add(kind)
    assert {"shortened", "full"} <= seen  # both rules were exercised
