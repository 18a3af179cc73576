"""Dense symmetric positive-definite linear algebra on numpy alone (no scipy on the main path).

The stiffness model and the redistribution factor small symmetric positive-definite
matrices (the contact compliance C, m × m; the grasp stiffness K_g, 6 × 6) and solve the
generalized eigenproblem of two grasp stiffnesses. ``scipy.linalg`` does this too, but
importing it costs about 0.3 s CPU, as much as the whole default CLI run's analysis; the
matrices are tiny, so numpy's LAPACK calls are all that is needed.

- :func:`cholesky`: M = L Lᵀ, L lower triangular; a matrix that is not positive definite
  (or holds inf/NaN) raises the project's error with its name instead of a bare
  ``LinAlgError``.
- :func:`cho_solve`: X = M⁻¹ B from L, by two triangular solves L Y = B, Lᵀ X = Y.
- :func:`generalized_eigh`: A v = λ B v for symmetric A and symmetric positive-definite
  B by the Cholesky reduction (as LAPACK ``sygv`` does): B = L Lᵀ, C = L⁻¹ A L⁻ᵀ,
  C w = λ w, v = L⁻ᵀ w, so that the eigenvalues are ascending and Vᵀ B V = I.
"""

from __future__ import annotations

import numpy as np

from grasp_planner.errors import GraspPlannerError, InputError


def cholesky(M, what: str, error: type[GraspPlannerError] = InputError) -> np.ndarray:
    """Lower-triangular L with L Lᵀ = M (n × n, symmetric; only its lower triangle is read).

    Raises ``error`` (default :class:`~grasp_planner.errors.InputError`) naming ``what``
    when M holds inf/NaN or is not positive definite.
    """
    M = np.asarray(M, dtype=float)
    if not np.all(np.isfinite(M)):
        raise error(f"{what}: holds inf or NaN entries")
    try:
        return np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        lam = np.linalg.eigvalsh(0.5 * (M + M.T))
        raise error(f"{what}: not positive definite (smallest eigenvalue {lam[0]:.3g}, "
                    f"largest {lam[-1]:.3g})") from None


def cho_solve(L: np.ndarray, B) -> np.ndarray:
    """X = M⁻¹ B for M = L Lᵀ (L from :func:`cholesky`; B (n,) or (n × k))."""
    # numpy has no triangular solve; an LU solve of the triangular factors is as stable
    # (backward stable, pivoting or not) and, at these sizes, as fast
    return np.linalg.solve(L.T, np.linalg.solve(L, B))


def generalized_eigh(A, B, what: str = "B", error: type[GraspPlannerError] = InputError):
    """Eigenvalues λ (n,) ascending and eigenvectors V (n × n) of A v = λ B v.

    A symmetric, B symmetric positive definite (``what`` names it in the error, see
    :func:`cholesky`). With B = L Lᵀ: C = L⁻¹ A L⁻ᵀ is symmetric with the same
    eigenvalues, C W = W diag(λ) with Wᵀ W = I, and V = L⁻ᵀ W, so Vᵀ B V = I — the
    normalisation of ``scipy.linalg.eigh(A, B)``.
    """
    L = cholesky(B, what, error)
    X = np.linalg.solve(L, np.asarray(A, dtype=float))  # L⁻¹ A
    C = np.linalg.solve(L, X.T)  # L⁻¹ (L⁻¹ A)ᵀ = L⁻¹ A L⁻ᵀ (A symmetric)
    lam, W = np.linalg.eigh(0.5 * (C + C.T))
    return lam, np.linalg.solve(L.T, W)


__all__ = ["cho_solve", "cholesky", "generalized_eigh"]
