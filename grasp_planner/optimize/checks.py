"""Independent checks of candidate forces, and the reason a force problem is infeasible.

The optimiser freezes each soft contact's A and, for the ``exact`` model, replaces
the curve by inscribed facets; these functions judge forces with
:mod:`grasp_planner.slip` (each contact's own A(f_n), the model's own gauge) and the
grasp itself (G f + w_ext, bounds, Jᵀ f), never with the solver's numbers.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import slip
from .spec import Parameters, ProblemSpec

#: slack allowed on α (relative) and on force bounds (relative to the bound) in the checks
ALPHA_TOL = 1e-6
#: the stricter slack on α (min_force) when choosing among soft-contact refinement
#: iterates: above the solvers' noise (~1e-8), below what counts as holding
SELECT_TOL = 1e-7
BOUND_TOL = 1e-7


def true_alpha(spec: ProblemSpec, forces) -> np.ndarray:
    """slip.alpha at f + δf_j for every scenario, shape (n_scenarios, n) (own A(f_n))."""
    states = np.asarray(forces, dtype=float) + spec.deltas
    if spec.model == "exact":
        return slip.alpha(states, spec.grasp.contacts, spec.model, spec.n_facets)
    return spec.slip_ratios(states)  # the same formulas, vectorised (tests compare them)


def true_objective(spec: ProblemSpec, forces, alpha=None) -> float:
    """The objective value of ``forces`` judged by slip (lower is better for every objective).

    min_alpha: max α; max_margin / robust: −(worst margin) [N]; min_force: Σ f_n or max f_n.
    ``alpha``: :func:`true_alpha` of the forces, if already known.
    """
    f = np.asarray(forces, dtype=float)
    if spec.objective == "min_force":
        fn = f[spec.normal_index]
        return float(np.max(fn) if spec.norm == "max" else np.sum(fn))
    alpha = true_alpha(spec, f) if alpha is None else alpha
    if spec.objective == "min_alpha":
        return float(np.max(alpha[0]))
    fn = np.clip(f[spec.normal_index] + spec.deltas[:, spec.normal_index], 0.0, None)
    D = spec.kappa * fn**spec.gamma  # margin = D (1 − α); −inf where a contact has separated
    with np.errstate(invalid="ignore"):
        margin = np.where(fn > 0, D * (1.0 - alpha), -np.inf)
    return -float(np.min(margin))


def holds(spec: ProblemSpec, forces, rtol: float = ALPHA_TOL, alpha=None) -> bool:
    """Whether every contact keeps α ≤ α_limit (1 + rtol) in every scenario (slip, own A)."""
    alpha = true_alpha(spec, forces) if alpha is None else alpha
    return bool(np.all(alpha <= spec.alpha_limit * (1.0 + rtol)))


def violations(spec: ProblemSpec, forces, w_ext) -> list[str]:
    """What ``forces`` (m,) violate besides friction: equilibrium, normal bounds, joint torques."""
    g, f = spec.grasp, np.asarray(forces, dtype=float)
    out = []
    scale = max(1.0, float(np.max(np.abs(w_ext))), float(np.max(np.abs(f))))
    res = float(np.max(np.abs(g.G @ f + w_ext)))
    if not res <= 1e-7 * scale:
        out.append(f"equilibrium residual {res:.3g}")
    fn = f[spec.normal_index] + spec.deltas[:, spec.normal_index]
    if np.any(fn < spec.min_normal - BOUND_TOL * max(1.0, spec.min_normal)):
        out.append(f"normal force {float(np.min(fn)):.6g} N < min_normal_force")
    if spec.has_max_normal and np.any(fn[0] > spec.max_normal * (1.0 + BOUND_TOL)):
        out.append(f"normal force {float(np.max(fn[0])):.6g} N > max_normal_force")
    if spec.use_torque and len(spec.torque_limits):
        tau = np.abs(spec.torque_rows @ f)
        if np.any(tau > spec.torque_limits * (1.0 + BOUND_TOL) + 1e-9):
            out.append("joint torque limit exceeded")
    return out


_STAGES = (
    ("friction", "no contact forces balance the load within the friction limits"),
    ("max_normal", "the normal force limits: balancing the load within the friction limits "
                   "needs more than max_normal_force = {max_normal:g} N at some contact"),
    ("torque", "the joint torque limits: the forces that balance the load within the friction "
               "and normal force limits need more joint torque than allowed"),
    ("disturbances", "the disturbances: no contact forces keep every contact inside its limit "
                     "surface under every disturbance"),
)


def _relaxed(spec: ProblemSpec, stage: int) -> ProblemSpec:
    full = stage >= 3
    return replace(spec, objective="robust" if (full and spec.n_scenarios > 1) else "max_margin",
                   norm="sum", use_max_normal=stage >= 1, use_torque=stage >= 2,
                   deltas=spec.deltas if full else spec.deltas[:1])


def diagnose(spec: ProblemSpec, A, w_ext, make_step) -> str:
    """Why no forces satisfy ``spec``: the first constraint group that makes it infeasible.

    Solves max-margin programs N ≤ α_limit D + τ (min τ) with the constraints added one
    group at a time — friction and f_n ≥ f_min, then f_n ≤ f_max, then joint torques,
    then the disturbances — and names the first group with no solution of τ ≤ 0.
    ``make_step(spec, params, w_ext)`` builds a backend solver for a spec.
    """
    A = np.asarray(A, dtype=float)
    scale = spec.max_normal if np.isfinite(spec.max_normal) else 1.0
    for stage, (_, message) in enumerate(_STAGES):
        if stage == 3 and spec.n_scenarios == 1:
            break
        relaxed = _relaxed(spec, stage)
        shape = (relaxed.n_scenarios, relaxed.n_contacts)
        params = Parameters(np.full(shape, spec.alpha_limit), np.ones(shape), A[: shape[0]])
        result = make_step(relaxed, params, w_ext).solve()
        feasible = result.status == "unbounded" or (
            result.status == "solved" and result.tau <= 1e-7 * scale)
        if not feasible:
            return message.format(max_normal=spec.max_normal)
    return "no solution found, although every relaxation of the problem has one"
