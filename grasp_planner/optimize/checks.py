"""Independent checks of candidate forces, and the reason a force problem is infeasible.

The optimiser freezes each soft contact's A and, for the ``exact`` model, replaces
the curve by inscribed facets; these functions judge forces with
:mod:`grasp_planner.mechanics.slip` (each contact's own A(f_n), the model's own gauge) and the
grasp itself (G f + w_ext, bounds, Jᵀ f), never with the solver's numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from grasp_planner.mechanics import slip
from grasp_planner.optimize.spec import Parameters, ProblemSpec

#: slack allowed on α (relative) and on force bounds (relative to the bound) in the checks
ALPHA_TOL = 1e-6
#: the stricter slack on α (min_force) when choosing among soft-contact refinement
#: iterates: above the solvers' noise (~1e-8), below what counts as holding
SELECT_TOL = 1e-7
BOUND_TOL = 1e-7


class Verifier:
    """Judges forces for one spec in a single vectorised pass (built once per optimiser).

    One product y = K f with K = [G; Jᵀ rows with finite limits; the rows that pick f_l,
    f_m, f_n, m_n of every contact] (6 + r + 4n, m) gives the equilibrium residual
    G f + w_ext, the joint torques and the contact states; the disturbed states add δf_j.
    From them: α_ji with each contact's own A(f_n) (``exact``: :func:`slip.alpha`), the
    normal-force and torque bounds, and the true objective.
    """

    def __init__(self, spec: ProblemSpec):
        self.spec, g = spec, spec.grasp
        n, m = spec.n_contacts, spec.m
        self._n = n
        gather = np.concatenate(spec.state_columns)  # (4n,): f_l, f_m, f_n, m_n of every contact
        T = spec.torque_rows if spec.use_torque else np.zeros((0, m))
        self._r = T.shape[0]
        self._K = np.vstack([g.G, T, np.eye(m)[gather]])
        self._tlim = spec.torque_limits * (1.0 + BOUND_TOL) + 1e-9 if self._r else None
        self._dstate = (spec.deltas[:, gather].reshape(-1, 4, n)
                        if spec.n_scenarios > 1 else None)
        self._fmin = spec.min_normal - BOUND_TOL * max(1.0, spec.min_normal)
        self._fmax = spec.max_normal * (1.0 + BOUND_TOL) if spec.has_max_normal else None
        self._unit_gamma = bool(np.all(spec.gamma == 1.0))
        self._variable = spec.is_variable_A if np.any(spec.is_variable_A) else None
        self._all_variable = bool(np.all(spec.is_variable_A))
        self._all_points = spec.kinds == {"point"}
        F = spec._facets
        self._facet = ((F[:, 0, 0].copy(), F[:, 0, 1].copy())
                       if spec.kinds == {"polyhedral"} and F.shape[1] == 1 else None)
        # c = d = 1 (the linear surface): g = u + v, the same numbers as c u + d v (1·x = x)
        self._unit_facet = self._facet is not None and bool(
            np.all(self._facet[0] == 1.0) and np.all(self._facet[1] == 1.0))
        # the gauge and capacity computed below are the program's own (see
        # Evaluation.program_terms): its surfaces (not the exact curve) and κ (not clamped)
        self._program_terms = spec.model != "exact" and bool(np.all(spec.kappa
                                                                    == spec.true_kappa))

    def set_grasp(self, spec: ProblemSpec) -> None:
        """Judge ``spec``'s grasp from now on: same layout, new G and Jᵀ rows."""
        self.spec = spec
        self._K[:6] = spec.grasp.G
        if self._r:
            self._K[6:6 + self._r] = spec.torque_rows

    def evaluate(self, forces, w_ext) -> Evaluation:
        """The :class:`Evaluation` of forces (m,) [N, N·m] under load w_ext (6,)."""
        spec, n = self.spec, self._n
        f = np.asarray(forces, dtype=float)
        y = self._K @ f
        eq = y[:6] + w_ext
        s = y[6 + self._r:].reshape(1, 4, n)
        if self._dstate is not None:
            s = s + self._dstate
        fl, fm, fn, mn = s.swapaxes(0, 1)  # each (n_scenarios, n)
        low = float(fn.min())
        # every contact pressed (the common case): the masks below would select everything
        pressed = low > 0.0
        positive = True if pressed else fn > 0
        safe = fn if pressed else np.where(positive, fn, 1.0)
        D = spec.true_kappa * (safe if self._unit_gamma else safe**spec.gamma)
        terms = None
        if spec.model == "exact":
            states = f + spec.deltas
            alpha = slip.alpha(states, spec.grasp.contacts, spec.model, spec.n_facets)
            N = alpha * D if pressed else np.where(positive, alpha * D, np.inf)
        else:
            N, A = self._numerator(fl, fm, safe, mn)
            alpha = N / D if pressed else np.where(positive, N / D, np.inf)
            if pressed and self._program_terms:
                terms = (N, D, A)
        problems = self._problems(f, w_ext, eq, y[6:6 + self._r], fn, low)
        if spec.objective == "min_force":
            value = float(fn[0].max() if spec.norm == "max" else fn[0].sum())
        elif spec.objective == "min_alpha":
            value = float(alpha[0].max())
        elif pressed:
            value = -float((D - N).min())
        else:  # −(worst margin D − g) [N]; −inf margin where a contact has separated
            value = -float(np.where(positive, D - N, -np.inf).min())
        return Evaluation(alpha, value, problems, terms)

    def _numerator(self, fl, fm, fn, mn) -> tuple[np.ndarray, np.ndarray]:
        """(g_i, A) with each contact's own A(f_n) [1/m] at f_n > 0 (``fn`` already made
        positive); A is (n_scenarios, n) or, with no A depending on f_n, (n,)."""
        spec = self.spec
        u = np.hypot(fl, fm)
        if self._all_points:
            return u, spec.A_unit
        if self._variable is None:
            A = spec.A_unit
        elif self._all_variable:
            A = spec.A_unit * np.cbrt(1.0 / fn)
        else:
            A = np.where(self._variable, spec.A_unit * np.cbrt(1.0 / fn), spec.A_unit)
        v = A * np.abs(mn)  # v = 0 for point contacts (A_unit = 0)
        if self._unit_facet:
            return u + v, A
        if self._facet is not None:  # one facet per contact: spec.gauge's first case
            return self._facet[0] * u + self._facet[1] * v, A
        return spec.gauge(u, v), A

    def _problems(self, f, w_ext, eq, tq, fn, low: float) -> tuple[str, ...]:
        # ndarray methods: for arrays this small numpy's function wrappers cost more
        out = []
        res = float(np.abs(eq).max())
        # the tolerance is 1e-7 max(1, |w_ext|, |f|): its scale only matters above 1e-7
        if not res <= 1e-7 and not res <= 1e-7 * max(1.0, float(np.abs(w_ext).max()),
                                                       float(np.abs(f).max())):
            out.append(f"equilibrium residual {res:.3g}")
        if not low >= self._fmin:
            out.append(f"normal force {low:.6g} N < min_normal_force")
        if self._fmax is not None:
            high = float(fn[0].max())
            if not high <= self._fmax:
                out.append(f"normal force {high:.6g} N > max_normal_force")
        if self._tlim is not None and not (np.abs(tq) <= self._tlim).all():
            out.append("joint torque limit exceeded")
        return tuple(out)


@dataclass(frozen=True)
class Evaluation:
    """Forces judged independently of the solver.

    ``alpha`` (n_scenarios, n): slip ratios at f + δf_j with each contact's own A(f_n);
    ``value``: the true objective (lower is better: max α, −(worst margin) [N], Σ f_n or
    max f_n [N]); ``problems``: what the forces violate besides friction (equilibrium,
    normal-force bounds, joint torques), empty if nothing.

    ``program_terms``: (N, D, A), each (n_scenarios, n) (A may be (n,)): the gauge
    g_i(‖f_t‖, A |m_n|) [N], the capacity κ_i f_n^γ_i [N] and the own A(f_n) [1/m] behind
    ``alpha``, when they are also what the program's criterion computes with that A
    (:meth:`~grasp_planner.optimize.spec.ProblemSpec.model_tau`, ``model_alpha``): the
    program's surfaces (not ``exact``'s curve) and κ (none clamped), every contact pressed
    (f_n > 0, no mask); else None.
    """

    alpha: np.ndarray
    value: float
    problems: tuple[str, ...]
    program_terms: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def holds(self, alpha_limit: float, rtol: float = ALPHA_TOL) -> bool:
        """Whether every α ≤ α_limit (1 + rtol)."""
        return bool((self.alpha <= alpha_limit * (1.0 + rtol)).all())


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
