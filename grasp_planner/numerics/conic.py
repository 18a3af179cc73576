"""Clarabel plumbing shared by the force optimiser and the SQP: CSC without scipy, settings,
status classes.

- :class:`CscMatrix`: a compressed-sparse-column matrix as Clarabel reads it, kept free of
  scipy so that the solve path does not import it; :func:`dense_csc` packs a dense array.
- :func:`clarabel_settings`: quiet settings for repeated solves with data updates.
- :func:`classify`: a Clarabel status name → ``solved``, ``infeasible``, ``unbounded`` or
  ``failed``.

It sits at the bottom of the package (beside :mod:`~grasp_planner.numerics.linalg`) so that a
generic solver such as :mod:`~grasp_planner.numerics.sqp` needs nothing of the force optimiser.
"""

from __future__ import annotations

from typing import Any

import clarabel
import numpy as np

_SOLVED = {"Solved", "AlmostSolved"}
_INFEASIBLE = {"PrimalInfeasible", "AlmostPrimalInfeasible"}
_UNBOUNDED = {"DualInfeasible", "AlmostDualInfeasible"}


class CscMatrix:
    """A compressed-sparse-column matrix as Clarabel reads it (``data``, ``indices``, ``indptr``).

    Kept free of scipy so that the solve path does not import it; :meth:`to_scipy` gives a
    ``scipy.sparse.csc_matrix`` sharing the arrays. The three are numpy arrays or, in a
    matrix made only to be handed to Clarabel, Python lists (its bindings read a list
    faster than an array).
    """

    format = "csc"
    has_canonical_format = True

    def __init__(self, data: Any, indices: Any, indptr: Any, shape: tuple[int, int]):
        self.data, self.indices, self.indptr, self.shape = data, indices, indptr, shape

    @property
    def nnz(self) -> int:
        return len(self.data)

    def to_scipy(self):
        from scipy import sparse

        return sparse.csc_matrix((self.data, self.indices, self.indptr), shape=self.shape,
                                 copy=False)


def dense_csc(M: np.ndarray, upper: bool = False) -> CscMatrix:
    """M (r × n) as a :class:`CscMatrix` of all its entries (``upper``: only i ≤ j)."""
    r, n = M.shape
    rows, cols = np.indices((r, n))
    keep = rows <= cols if upper else np.ones((r, n), dtype=bool)
    # column-major order: transpose before masking
    ri, ci, vals = rows.T[keep.T], cols.T[keep.T], M.T[keep.T]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(ci, minlength=n))])
    return CscMatrix(np.ascontiguousarray(vals, dtype=float), ri.astype(np.int64),
                     indptr.astype(np.int64), (r, n))


def classify(solver_status: str) -> str:
    """Map a Clarabel status name to ``solved``, ``infeasible``, ``unbounded`` or ``failed``."""
    if solver_status in _SOLVED:
        return "solved"
    if solver_status in _INFEASIBLE:
        return "infeasible"
    if solver_status in _UNBOUNDED:
        return "unbounded"
    return "failed"


def clarabel_settings(tol: float = 1e-9, max_iter: int = 200,
                      iterative_refinement: bool = True,
                      equilibrate: bool = True) -> clarabel.DefaultSettings:
    """Settings for repeated solves with data updates: quiet, no presolve, tolerance ``tol``.

    ``iterative_refinement`` of the KKT solves costs a third of the solve time. The fixed-A
    force programs (linear, SOC and power-law capacity cones) reach the tolerance without it
    (the same answers to ~1e-12 on the shipped examples); the majorised soft-contact programs
    need it (without it a third of their solves stall).
    :class:`~grasp_planner.optimize.clarabel_backend.ClarabelStep` turns it off for the
    former, and repeats with it any solve that ends short of ``Solved``.
    """
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.presolve_enable = False
    settings.chordal_decomposition_enable = False
    settings.iterative_refinement_enable = iterative_refinement
    settings.equilibrate_enable = equilibrate
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = tol
    settings.tol_infeas_abs = settings.tol_infeas_rel = tol
    settings.max_iter = max_iter
    return settings


__all__ = ["CscMatrix", "clarabel_settings", "classify", "dense_csc"]
