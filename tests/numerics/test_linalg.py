"""numpy-only SPD linear algebra (grasp_planner.numerics.linalg) against scipy.linalg and
identities."""

import numpy as np
import pytest
import scipy.linalg

from grasp_planner.errors import InputError, SingularGraspError
from grasp_planner.mechanics.stiffness import stiffness_change
from grasp_planner.numerics.linalg import cho_solve, cholesky, generalized_eigh


def spd(n, seed, cond=1e3):
    """A random symmetric positive-definite matrix with condition number ``cond``."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return (Q * np.geomspace(1.0, cond, n)) @ Q.T


@pytest.mark.parametrize("seed", range(3))
def test_cholesky_and_solve(seed):
    M = spd(16, seed)
    L = cholesky(M, "M")
    np.testing.assert_array_equal(L, np.tril(L))
    np.testing.assert_allclose(L @ L.T, M, rtol=0, atol=1e-12 * np.abs(M).max())
    B = np.random.default_rng(seed + 10).normal(size=(16, 5))
    X = cho_solve(L, B)
    np.testing.assert_allclose(M @ X, B, rtol=0, atol=1e-9)
    np.testing.assert_allclose(X, scipy.linalg.cho_solve(scipy.linalg.cho_factor(M), B),
                               rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_generalized_eigh_matches_scipy_and_is_b_normalised(seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(6, 6))
    A = A + A.T  # symmetric, indefinite
    B = spd(6, seed + 5, cond=1e4)
    lam, V = generalized_eigh(A, B)
    lam_ref = scipy.linalg.eigh(A, B, eigvals_only=True)
    np.testing.assert_allclose(lam, lam_ref, rtol=1e-9, atol=1e-12)
    assert np.all(np.diff(lam) >= 0)
    np.testing.assert_allclose(A @ V, B @ V * lam, rtol=0, atol=1e-9)
    np.testing.assert_allclose(V.T @ B @ V, np.eye(6), rtol=0, atol=1e-10)


def test_not_positive_definite_is_a_named_error_not_a_linalg_error():
    bad = np.diag([1.0, 2.0, -3.0])
    with pytest.raises(InputError, match=r"compliance: not positive definite \(smallest "
                                         r"eigenvalue -3"):
        cholesky(bad, "compliance")
    with pytest.raises(SingularGraspError, match="K_g: not positive definite"):
        generalized_eigh(np.eye(3), bad, "K_g", SingularGraspError)
    with pytest.raises(InputError, match="inf or NaN"):
        cholesky(np.array([[1.0, np.nan], [np.nan, 1.0]]), "M")
    # scipy raised a bare LinAlgError here
    with pytest.raises(InputError, match=r"grasp stiffness K_g \(before\)"):
        stiffness_change(-np.eye(6), np.eye(6))
