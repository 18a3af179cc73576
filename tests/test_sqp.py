"""The SQP (grasp_planner.sqp) on problems with closed-form answers, and against SLSQP."""

import numpy as np
import pytest
from scipy.optimize import minimize

from grasp_planner.conic import dense_csc
from grasp_planner.redistribute import _expit, golden_section
from grasp_planner.sqp import minimize_sqp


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
