"""The generalised Dinkelbach method for min_alpha: min_f max_i N_i(f)/D_i(f), A fixed.

Each step solves the normalised program N_i ≤ λ_k D_i + (D_i(f_k)/s) τ (one cone program
whose λ and D_i(f_k) entries are all that change between steps); the method and its
stopping rule are described in the :mod:`grasp_planner.optimize` docstring.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from grasp_planner.optimize.iterate import Iterate
from grasp_planner.optimize.spec import Parameters, ProblemSpec
from grasp_planner.optimize.step import Step

MAX_DINKELBACH = 50

#: one convex solve of a step with parameters: (forces, τ); raises Failure unless solved
Run = Callable[[Step, Parameters], tuple[np.ndarray, float]]


def dinkelbach(run: Run, spec: ProblemSpec, step: Step, base: Parameters, start, tol: float
               ) -> Iterate:
    """min_f max_i N_i/D_i for fixed ``base`` (its A); ``start``: (λ, D) of a warm start
    (:func:`dinkelbach_start`) or None (phase 1: λ = 1, D = 1 N); ``tol``: the solver's."""
    n = spec.n_contacts
    lam, F = (1.0, np.ones(n)) if start is None else start
    f, _ = run(step, base.with_scales(lam, tau_column(F, spec.force_unit)[0]))
    lam = float(np.max(spec.model_alpha(f, base)))
    eps = 10.0 * tol
    for _ in range(MAX_DINKELBACH):
        # F(λ) = min_f max_i (N_i(f) − λ D_i(f)) / D_i(f_k) ≤ 0, = 0 only at the optimum
        scaled, unit = dinkelbach_scales(spec, f, base, lam)
        f_new, t = run(step, scaled)
        t /= unit
        lam_new = float(np.max(spec.model_alpha(f_new, base)))
        progress = lam - lam_new
        if lam_new < lam:
            f, lam = f_new, lam_new
        if -t <= eps * max(1.0, lam) or progress <= eps * max(1.0, lam):
            break
    return Iterate(f, base)


def dinkelbach_start(spec: ProblemSpec, forces, params: Parameters):
    """(λ, D) of a min_alpha run warm-started from ``forces``, or None (another objective,
    no forces, or forces whose λ or capacities cannot start it)."""
    if spec.objective != "min_alpha" or forces is None:
        return None
    D = spec.capacity(forces)
    lam = float(np.max(spec.model_alpha(forces, params)))
    if not (np.isfinite(lam) and np.all(D > 0)):
        return None
    return lam, D


def dinkelbach_scales(spec: ProblemSpec, anchor, params: Parameters, lam: float | None = None
                      ) -> tuple[Parameters, float]:
    """``params`` with the normalised Dinkelbach step's scales at ``anchor``, and the unit
    of its τ: a = λ, its max α under ``params`` (if not given), and b = D̄/s, its
    capacities in the unit s of :func:`tau_column` (N ≤ λ D + D̄ t, τ = s t)."""
    if lam is None:
        lam = float(np.max(spec.model_alpha(anchor, params)))
    b, unit = tau_column(np.maximum(spec.capacity(anchor), 1e-12), spec.force_unit)
    return params.with_scales(lam, b), unit


def tau_column(D: np.ndarray, floor: float = 1.0) -> tuple[np.ndarray, float]:
    """A Dinkelbach step's τ coefficients b (1, n) for capacities D̄ (n,) [N], and τ's unit s.

    The step N ≤ λ D + D̄ t has a dimensionless t; it is solved as N ≤ λ D + (D̄/s) τ with
    τ = s t and s = max(floor, max D̄) [N] (``floor``: the spec's
    :attr:`~grasp_planner.optimize.spec.ProblemSpec.force_unit`, the unit the solver sees
    forces in), so that τ's column is at most 1 in that unit, as in the max-margin program
    (τ in newtons). With D̄ as the column, kN loads put coefficients of ~1e4 beside a t of
    ~1e-2, and Clarabel returned "Solved" with t > 0 (impossible: the anchor gives t = 0):
    on the grasps of ``benchmarks/force_scale.py`` at 10⁴ times their forces, α came out
    up to 104× too large.
    """
    unit = max(floor, float(D.max()))
    return D[None, :] / unit, unit
