"""Stiffness redistribution (Kao & Cutkosky): retune finger servo stiffness so no finger slips.

Joint stiffness k_θ ⊙ s with s = exp(M x): ``per="finger"`` one variable per contact, each
joint taking the geometric mean of its fingers' factors (M = Bᵀ / count, B the
contact–joint incidence, :func:`~grasp_planner.mechanics.stiffness.finger_scale_to_joint_scale`), or
``per="joint"`` one variable per joint that moves a contact. A disturbance δw changes the
contact forces by δf = S(s) δw (:mod:`grasp_planner.mechanics.stiffness`). Over a fixed subsample W
of the disturbance wrenches (default 2000) we solve

    min_x  Φ(α_ik(x)),   α_ik = α_i(f + S(s) δw_k),  δw_k ∈ W
    s.t.   (1 − tol) K_g(1) ⪯ K_g(s) ⪯ (1 + tol) K_g(1)    (``constraint="band"``)
           log lo ≤ x ≤ log hi

i.e. every generalized eigenvalue λ of (K_g(s), K_g(1)) — the stiffness ratio along a
principal direction, unit-free — lies in [1 − tol, 1 + tol]: the stiffness is moved
between fingers, the grasp as a whole stays as stiff. ``constraint="floor"`` keeps only
λ_min ≥ 1 − tol (the grasp may stiffen, up to the bounds).

Φ is a smooth surrogate: ``max_alpha``: τ log mean exp(α_ik / τ) over all contacts and
samples (τ = ``temperature`` × nominal max α); ``slip_fraction``: mean_k σ((m_k − 1)/τ),
m_k = τ log Σ_i exp(α_ik / τ), plus 10⁻³ × the max_alpha surrogate so the search still
moves when no sample is near slipping. Inside the optimiser f_n is floored at 10⁻³ of the
mean nominal normal force so that Φ stays finite where a contact would separate.

Gradients are analytic. With K_θj = k_j s_j, u_j = K J_j (the j-th column of K J):
∂K/∂log s_j = u_j u_jᵀ / K_θj, ∂K_g/∂log s_j = (G u_j)(G u_j)ᵀ / K_θj and
∂S/∂log s_j = −(I + S G) u_j (K_g⁻¹ G u_j)ᵀ / K_θj (rank one); ∂λ/∂log s_j = (vᵀ G u_j)² / K_θj
for the generalized eigenvector v (vᵀ K_g(1) v = 1); ∂α/∂f from
:func:`grasp_planner.mechanics.slip.potential_gradient`: ∇α = (∇V + (1 − α) f_max' e_n) / f_max.

The search starts from the paper's heuristic — relax the worst-case finger by 1/c and
stiffen the others by c, a 17-point grid over log c (either sign) and a golden-section
search around its best point — and refines over x by SQP (:mod:`grasp_planner.numerics.sqp`:
damped-BFGS Hessian, QP steps solved by Clarabel, ℓ1-merit line search; ``method="slsqp"``
uses scipy's SLSQP instead, as a cross-check). The best feasible candidate (nominal,
heuristic, best feasible iterate, the refinement's end point pulled back to feasibility)
on the subsample is re-evaluated on the full disturbance set, and so is every other
feasible one: the answer is the best of them on the objective (max α, or the slip
fraction) among those that do not raise the slip fraction over the nominal stiffness's on
the same samples (never worse: a stiffness that lowers max α but makes more samples slip is
refused). When none is better, the nominal stiffness is kept and
:attr:`Redistribution.note` says so, with the best candidate's figures and why; it also
says when the refinement stopped short of convergence (an iteration limit: status ≠ 0).
No scipy on this path: the linear algebra is numpy's (:mod:`grasp_planner.numerics.linalg`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grasp_planner.analysis.disturbances import DisturbanceStats, evaluate_disturbances
from grasp_planner.errors import (
    InputError,
    SingularGraspError,
    check_array,
    check_choice,
    check_int,
    check_real,
    make_rng,
    quote,
)
from grasp_planner.mechanics import slip
from grasp_planner.mechanics.grasp import check_grasp
from grasp_planner.mechanics.limit_surface import MAX_FACETS, MODELS
from grasp_planner.mechanics.stiffness import (
    contact_stiffness,
    finger_incidence,
    finger_scale_to_joint_scale,
    force_sensitivity,
    grasp_stiffness,
    stiffness_change,
)
from grasp_planner.numerics.linalg import cho_solve, cholesky, generalized_eigh
from grasp_planner.numerics.sqp import minimize_sqp
from grasp_planner.report.sections import GraspStiffnessChange, StiffnessSection, StiffnessSide

OBJECTIVES = ("max_alpha", "slip_fraction")
PER = ("finger", "joint")
CONSTRAINTS = ("band", "floor")
METHODS = ("sqp", "slsqp")


@dataclass
class Redistribution:
    """Result of :func:`redistribute`: scale factors and slip statistics before and after.

    ``names``/``scale``: the fingers (contact frames) or joints and their factors;
    ``joint_scale`` (nv,): the factors applied to ``grasp.joint_stiffness``;
    ``logdet_ratio`` = log det K_g(s) − log det K_g(1); ``min_ratio``/``max_ratio``: the
    smallest/largest stiffness ratio over the principal directions (generalized eigenvalues
    of (K_g(s), K_g(1))); ``before``/``after``: full-set :class:`DisturbanceStats`.
    """

    per: str
    objective: str
    model: str
    names: tuple[str, ...]
    scale: np.ndarray
    joint_scale: np.ndarray
    heuristic_scale: np.ndarray
    worst_finger: str
    before: DisturbanceStats
    after: DisturbanceStats
    logdet_ratio: float
    min_ratio: float
    max_ratio: float
    stiffness_tolerance: float
    improved: bool
    constraint: str = "band"
    note: str = ""
    optimizer: dict = field(default_factory=dict)

    def _side(self, scale, stats: DisturbanceStats) -> StiffnessSide:
        return StiffnessSide(dict(zip(self.names, np.asarray(scale, float).tolist(), strict=True)),
                             stats.slip_fraction, stats.alpha_max, stats.alpha_p95)

    def section(self) -> StiffnessSection:
        """The report's ``stiffness`` section: ``before``/``after`` and how they were found."""
        return StiffnessSection(
            before=self._side(np.ones_like(self.scale), self.before),
            after=self._side(self.scale, self.after),
            per=self.per, objective=self.objective, model=self.model,
            worst_finger=self.worst_finger,
            grasp_stiffness=GraspStiffnessChange(self.logdet_ratio, self.min_ratio,
                                                 self.max_ratio, self.constraint,
                                                 self.stiffness_tolerance),
            improved=self.improved, note=self.note)

    def to_dict(self) -> dict:
        """JSON data of :meth:`section` (non-finite numbers → None)."""
        return self.section().to_dict()


class _Problem:
    """Surrogate objective, stiffness constraints and their gradients at x on the subsample."""

    def __init__(self, grasp, forces, wrenches, model, per, objective, tol, band, temperature,
                 n_facets):
        self.grasp, self.forces, self.W = grasp, forces, wrenches
        self._Wt = np.ascontiguousarray(np.asarray(wrenches, dtype=float).T)  # (6, k)
        self.model, self.per, self.objective, self.n_facets = model, per, objective, n_facets
        self.tol, self.band = tol, band
        self.floor = 1e-3 * max(float(np.mean(np.abs(forces[grasp.normal_index]))), 1e-9)
        B = finger_incidence(grasp)
        self.active = np.flatnonzero(B.any(axis=0))  # joints that move some contact
        nv = grasp.J.shape[1]
        if per == "finger":  # log s_joint = M x: the geometric mean of the fingers' factors
            count = B.sum(axis=0)
            self.M = B.T / np.where(count > 0, count, 1)[:, None]
        else:
            self.M = np.eye(nv)[:, self.active]
        self.k = np.asarray(grasp.joint_stiffness, dtype=float)
        self.Kg0 = grasp_stiffness(grasp, contact_stiffness(grasp))
        self.evaluations = 0
        self._cache: dict = {}
        self._alphas: dict = {}
        self.tau = 1.0
        self.tau = temperature * max(float(self.alpha(np.zeros(self.size)).max()), 1e-6)

    @property
    def size(self) -> int:
        return self.M.shape[1]

    def joint_scale(self, x) -> np.ndarray:
        return np.exp(self.M @ np.asarray(x, dtype=float))

    def state(self, x) -> dict:
        """K, K_g, S and the gradient pieces at x (cached for the last few x).

        ``dS_a``, ``dS_b`` (m × nv, 6 × nv): columns a_j = (I + S G) u_j and
        b_j = K_g⁻¹ G u_j of the rank-one ∂S/∂log s_j = −a_j b_jᵀ / K_θj (module docstring).
        """
        key = np.asarray(x, dtype=float).tobytes()
        if key in self._cache:
            return self._cache[key]
        g = self.grasp
        k_theta = self.k * self.joint_scale(x)
        K = contact_stiffness(g, self.joint_scale(x))
        Kg = grasp_stiffness(g, K)
        S = force_sensitivity(g, K)
        U = K @ g.J  # columns u_j
        GU = g.G @ U
        st = {"K": K, "Kg": Kg, "S": S, "inv_k": 1.0 / k_theta, "GU": GU,
              "dS_a": U + S @ GU,
              "dS_b": cho_solve(cholesky(Kg, "grasp stiffness K_g", SingularGraspError), GU)}
        if len(self._cache) > 8:
            self._cache.clear()
        self._cache[key] = st
        return st

    def _contact_alpha(self, S, i, need_grad: bool):
        c, sl = self.grasp.contacts[i], self.grasp.slices[i]
        if not need_grad:  # contact-major rows (d_i, k): the components are contiguous
            F = S[sl] @ self._Wt
            F += self.forces[sl, None]
            fn = np.maximum(F[2], self.floor)
            mn = F[3] if c.model.has_torsion else None
            return slip.alpha_of_parts(c.model, F[0], F[1], fn, mn, self.model,
                                       self.n_facets), None
        fi = self.W @ S[sl].T + self.forces[sl]
        raw_fn = fi[:, 2].copy()
        fi[:, 2] = np.maximum(raw_fn, self.floor)
        a = slip.alpha(fi, [c.model], self.model, self.n_facets)[:, 0]
        if not need_grad:
            return a, None
        dV = slip.potential_gradient(fi, [c.model], self.model, self.n_facets)
        fmax = c.model.max_shear(fi[:, 2])
        dV[:, 2] += (1.0 - a) * c.model.max_shear_derivative(fi[:, 2])
        da = dV / fmax[:, None]
        da[:, 2] *= raw_fn > self.floor  # α does not depend on a floored f_n
        return a, da

    def alpha(self, x, need_grad: bool = False):
        """α (n_contacts, n_sub), and ∂α_ik/∂f_i stacked per contact if requested.

        Without the gradient, the last few results are kept: the search asks for the
        surrogate and the true metric at the same points (accepted iterates, candidates).
        """
        key = np.asarray(x, dtype=float).tobytes()
        if not need_grad and key in self._alphas:
            return self._alphas[key]
        self.evaluations += 1
        S = self.state(x)["S"]
        parts = [self._contact_alpha(S, i, need_grad) for i in range(len(self.grasp.contacts))]
        a = np.array([p[0] for p in parts])
        if need_grad:
            return a, [p[1] for p in parts]
        if len(self._alphas) > 8:
            self._alphas.clear()
        self._alphas[key] = a
        return a

    def _weights(self, a) -> tuple[float, np.ndarray]:
        """Φ and ∂Φ/∂α_ik (same shape as a)."""
        tau = self.tau
        top = float(a.max())
        e = np.exp((a - top) / tau)
        lse = top + tau * float(np.log(e.mean()))
        p = e / e.sum()
        if self.objective == "max_alpha":
            return lse, p
        tops = a.max(axis=0)
        ec = np.exp((a - tops) / tau)
        m_k = tops + tau * np.log(ec.sum(axis=0))
        sig = _expit((m_k - 1.0) / tau)
        w = (sig * (1.0 - sig) / tau / a.shape[1]) * (ec / ec.sum(axis=0))
        return float(sig.mean()) + 1e-3 * lse, w + 1e-3 * p

    def surrogate(self, x) -> float:
        return self._weights(self.alpha(x))[0]

    def surrogate_grad(self, x) -> np.ndarray:
        """∂Φ/∂x = Mᵀ ∂Φ/∂log s, ∂Φ/∂log s_j = −a_jᵀ Σ_k g_k δw_kᵀ b_j / K_θj (module docstring)."""
        a, da = self.alpha(x, need_grad=True)
        _, w = self._weights(a)
        st = self.state(x)
        Mg = np.zeros((self.grasp.m, 6))  # Σ_k g_k δw_kᵀ, g_k = stacked w_ik ∇α_ik
        for i, sl in enumerate(self.grasp.slices):
            Mg[sl] = (w[i][:, None] * da[i]).T @ self.W
        d_log_s = -np.einsum("mj,mj->j", st["dS_a"], Mg @ st["dS_b"]) * st["inv_k"]
        return self.M.T @ d_log_s

    def metric(self, x) -> tuple[float, float]:
        """The true objective on the subsample (sorting key): (slip fraction or max α, max α)."""
        worst = self.alpha(x).max(axis=0)
        top = float(worst.max())
        return (float(np.mean(worst >= 1.0)), top) if self.objective == "slip_fraction" \
            else (top, top)

    def _eig(self, x):
        st = self.state(x)
        if "eig" not in st:  # constraints and their Jacobian at the same x share it
            st["eig"] = generalized_eigh(st["Kg"], self.Kg0, "nominal grasp stiffness K_g(1)",
                                         SingularGraspError)
        return st["eig"]

    def constraints(self, x) -> np.ndarray:
        """λ_k − (1 − tol) ≥ 0 for all six generalized eigenvalues, and (band) (1 + tol) − λ_k ≥ 0.

        Every eigenvalue gets its own row, not only the extreme ones: where two of them
        cross, λ_max alone has a kink that stalls an SQP method.
        """
        lam, _ = self._eig(x)
        c = lam - (1.0 - self.tol)
        return np.concatenate([c, 1.0 + self.tol - lam]) if self.band else c

    def constraints_jac(self, x) -> np.ndarray:
        _, V = self._eig(x)
        st = self.state(x)
        P = V.T @ st["GU"]  # (6, nv): vᵀ G u_j
        dlam = (P * P * st["inv_k"]) @ self.M  # ∂λ_k/∂x, (6, n_x)
        return np.vstack([dlam, -dlam]) if self.band else dlam

    def feasible(self, x, slack: float = 1e-9) -> bool:
        return bool(np.all(self.constraints(x) >= -slack))


def _expit(z) -> np.ndarray:
    """σ(z) = 1 / (1 + e^(−z)) without overflow: with e = e^(−|z|), 1 / (1 + e) for z ≥ 0 and
    e / (1 + e) for z < 0."""
    e = np.exp(-np.abs(z))
    return np.where(z >= 0, 1.0, e) / (1.0 + e)


#: 1/φ, φ the golden ratio: the golden-section search keeps this fraction of the bracket
_INV_PHI = (np.sqrt(5.0) - 1.0) / 2.0


def golden_section(fun, a: float, b: float, xatol: float = 1e-3) -> tuple[float, float]:
    """(t, fun(t)) of the smallest value seen by a golden-section search of fun on [a, b].

    Each step keeps the part of the bracket that holds the smaller of two interior values
    at a + (1 − 1/φ)(b − a) and a + (b − a)/φ, so the bracket shrinks by 1/φ ≈ 0.618 per
    evaluation, until it is at most 2 ``xatol`` wide; the answer is within ``xatol`` of the
    minimiser of a unimodal fun.
    """
    c, d = b - _INV_PHI * (b - a), a + _INV_PHI * (b - a)
    fc, fd = fun(c), fun(d)
    while b - a > 2.0 * xatol:
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - _INV_PHI * (b - a)
            fc = fun(c)
        else:
            a, c, fc = c, d, fd
            d = a + _INV_PHI * (b - a)
            fd = fun(d)
    return (c, fc) if fc <= fd else (d, fd)


def _heuristic(prob: _Problem, worst: int, c_max: float):
    """Paper heuristic: worst finger × 1/c, the others × c; 1-D search over log c ∈ ±log c_max.

    A 17-point grid on [−log c_max, log c_max], then a golden-section search (xatol 10⁻³)
    between the best grid point's neighbours.
    """
    n = len(prob.grasp.contacts)

    def x_of(t: float) -> np.ndarray:
        finger = np.full(n, t)
        finger[worst] = -t
        if prob.per == "finger":
            return finger
        return np.log(finger_scale_to_joint_scale(prob.grasp, np.exp(finger))[prob.active])

    def cost(t: float) -> float:
        x = x_of(t)
        if prob.feasible(x):
            return prob.surrogate(x)
        # a finite penalty growing with the violation steers the search back to feasibility
        return 1e6 * (1.0 + float(np.max(-prob.constraints(x))))

    grid = np.linspace(-np.log(c_max), np.log(c_max), 17)
    costs = np.array([cost(t) for t in grid])
    k = int(np.argmin(costs))
    t_best = float(grid[k])
    if costs[k] < 1e6:
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
        t, val = golden_section(cost, float(lo), float(hi), xatol=1e-3)
        if val < costs[k]:
            t_best = float(t)
    return x_of(t_best), float(np.exp(t_best))


def _pull_back(prob: _Problem, start, x, steps: int = 30):
    """The point nearest x on the segment start → x that is feasible (start is feasible)."""
    if prob.feasible(x):
        return x
    lo, hi = 0.0, 1.0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if prob.feasible(start + mid * (x - start)) else (lo, mid)
    return start + lo * (x - start)


def _refine_slsqp(prob: _Problem, start, box, maxiter: int, callback):
    """scipy's SLSQP from ``start`` (the cross-check of :func:`_refine_sqp`; imports scipy)."""
    from scipy.optimize import minimize

    res = minimize(prob.surrogate, start, jac=prob.surrogate_grad, method="SLSQP",
                   bounds=[box] * prob.size,
                   constraints=[{"type": "ineq", "fun": prob.constraints,
                                 "jac": prob.constraints_jac}],
                   options={"maxiter": maxiter, "ftol": 1e-10}, callback=callback)
    return res.x, int(res.get("status", 0)), str(res.message), int(res.get("nit", 0))


def _refine_sqp(prob: _Problem, start, box, maxiter: int, callback):
    """:func:`~grasp_planner.numerics.sqp.minimize_sqp` (QP steps by Clarabel) from ``start``."""
    res = minimize_sqp(prob.surrogate, prob.surrogate_grad, prob.constraints,
                       prob.constraints_jac, start, *box, maxiter=maxiter, ftol=1e-10,
                       callback=callback)
    return res.x, res.status, res.message, res.nit


_REFINE = {"sqp": _refine_sqp, "slsqp": _refine_slsqp}


def _search(prob: _Problem, lo: float, hi: float, maxiter: int, starts=(), method: str = "sqp"):
    """Heuristic, then the refinement ``method`` from the best start.

    Returns (x_best, x_heuristic, info).
    """
    x0 = np.zeros(prob.size)
    worst = int(np.argmax(prob.alpha(x0).max(axis=1)))
    x_h, c_h = _heuristic(prob, worst, min(1.0 / lo, hi))
    box = (np.log(lo), np.log(hi))
    starts = [np.clip(x, *box) for x in (x_h, *starts)]
    start = min((x for x in starts if prob.feasible(x)), key=prob.surrogate, default=x0)
    best_iterate = [start, prob.surrogate(start)]

    def keep_best(x):  # iterates may be slightly infeasible; remember the best feasible one
        if prob.feasible(x):
            val = prob.surrogate(x)
            if val < best_iterate[1]:
                best_iterate[:] = [np.array(x), val]

    x_end, status, message, nit = _REFINE[method](prob, start, box, maxiter, keep_best)
    x_opt = _pull_back(prob, start, np.clip(x_end, *box))
    candidates = {"nominal": x0, "heuristic": x_h, "start": start,
                  "best_iterate": best_iterate[0], method: x_opt}
    scored = {k: (*prob.metric(x), prob.surrogate(x)) for k, x in candidates.items()
              if prob.feasible(x)}
    best = min(scored, key=scored.__getitem__)
    info = {"worst": worst, "heuristic_factor": c_h, "chosen": best, "method": method,
            "status": status, "message": message, "iterations": nit,
            "subsample_metric": {k: v[0] for k, v in scored.items()},
            "surrogate": {k: v[2] for k, v in scored.items()},
            "candidates": {k: candidates[k] for k in scored}}
    return candidates[best], x_h, info


def _kept_note(before: DisturbanceStats, best, objective: str, lo: float, hi: float,
               constraint: str, tolerance: float) -> str:
    """Why the nominal stiffness is kept: the best candidate's figures against the nominal's
    on the same samples (``best``: (x, DisturbanceStats) or None)."""
    limits = f"bounds {lo:g}..{hi:g}, {constraint} tolerance {tolerance:g}"
    if best is None:
        return f"cannot improve: no feasible stiffness other than the nominal one ({limits})"
    x, after = best
    figures = (f"slip fraction {before.slip_fraction:.4g} -> {after.slip_fraction:.4g}, "
               f"max alpha {before.alpha_max:.4g} -> {after.alpha_max:.4g}")
    if after.slip_fraction > before.slip_fraction and after.alpha_max < before.alpha_max:
        why = "it would lower max alpha but raise the slip fraction"
    else:
        why = f"it is not better on the {objective} objective"
    return (f"cannot improve, keeping the nominal stiffness: the best scale "
            f"{np.round(np.exp(x), 3).tolist()} "
            f"gives {figures} on the same {before.samples} samples: {why} ({limits})")


def redistribute(grasp, forces, wrenches, model: str = "linear", bounds=(0.25, 4.0),
                 stiffness_tolerance: float = 0.2, per: str = "finger",
                 objective: str = "max_alpha", constraint: str = "band", n_opt: int = 2000,
                 seed=0, temperature: float = 0.02, n_facets: int = 16,
                 maxiter: int = 200, method: str = "sqp") -> Redistribution:
    """Stiffness scale factors minimising slip over ``wrenches`` (N × 6) [N, N·m].

    ``forces`` (m,): nominal contact forces (unchanged by the stiffness); ``bounds``:
    (lo, hi) with 0 < lo ≤ 1 ≤ hi on every factor; ``stiffness_tolerance``: tol of the
    grasp-stiffness constraint, ``constraint="band"``: (1 − tol) K_g(1) ⪯ K_g(s) ⪯
    (1 + tol) K_g(1) (every principal stiffness within ±tol: a redistribution, not a
    stiffening), ``"floor"``: only K_g(s) ⪰ (1 − tol) K_g(1); ``per``: ``finger`` (one
    factor per contact) or ``joint`` (one per joint that moves a contact; the finger
    solution is one of its starting points); ``objective``: ``max_alpha`` or
    ``slip_fraction``; ``n_opt``: size of the fixed random subsample (``seed``) the
    optimiser sees; ``method``: the refinement, ``sqp`` (:mod:`grasp_planner.numerics.sqp`) or
    ``slsqp`` (scipy's, a cross-check: it imports scipy.optimize). See the module
    docstring for the method.
    """
    check_grasp(grasp)
    if grasp.J is None:
        raise InputError("redistribute: the grasp has no hand Jacobian, so no joint stiffness "
                         "to redistribute")
    forces = check_array("forces", forces, (grasp.m,))
    wrenches = check_array("wrenches", wrenches, (None, 6))
    if len(wrenches) == 0:
        raise InputError("wrenches: need at least one disturbance wrench (got shape (0, 6))")
    lo, hi = (float(b) for b in check_array("bounds", bounds, (2,), finite=False))
    if not (0 < lo <= 1 <= hi < np.inf):
        raise InputError(f"bounds: need 0 < lo <= 1 <= hi < inf (got {quote(bounds)})")
    stiffness_tolerance = check_real("stiffness_tolerance", stiffness_tolerance, 0.0, 1.0,
                                     hi_open=True)
    check_choice("limit-surface model", model, MODELS)
    check_choice("per", per, PER)
    check_choice("constraint", constraint, CONSTRAINTS)
    check_choice("objective", objective, OBJECTIVES)
    check_choice("method", method, METHODS)
    n_opt = check_int("n_opt", n_opt, 1)
    temperature = check_real("temperature", temperature, 0.0, lo_open=True)
    n_facets = check_int("n_facets", n_facets, 1, MAX_FACETS)
    maxiter = check_int("maxiter", maxiter, 0)

    rng = make_rng("seed", seed)
    sub = wrenches if len(wrenches) <= n_opt else \
        wrenches[np.sort(rng.choice(len(wrenches), n_opt, replace=False))]

    def problem(p: str) -> _Problem:
        return _Problem(grasp, forces, sub, model, p, objective, stiffness_tolerance,
                        constraint == "band", temperature, n_facets)

    prob = problem(per)
    starts = []
    if per == "joint":
        finger_prob = problem("finger")
        x_f, _, _ = _search(finger_prob, lo, hi, maxiter, method=method)
        starts.append(np.log(finger_prob.joint_scale(x_f)[prob.active]))
    x_best, x_h, info = _search(prob, lo, hi, maxiter, starts, method)
    frames = tuple(c.frame for c in grasp.contacts)
    if per == "finger":
        names = frames
    else:
        jn = grasp.joint_names or [f"joint_{j}" for j in range(grasp.J.shape[1])]
        names = tuple(jn[j] for j in prob.active)

    before = evaluate_disturbances(grasp, forces, force_sensitivity(grasp), wrenches, model,
                                   n_facets=n_facets)

    def key(st: DisturbanceStats):
        return (st.slip_fraction, st.alpha_max) if objective == "slip_fraction" \
            else (st.alpha_max, st.slip_fraction)

    # Never worse: every feasible candidate is judged on the full disturbance set, the same
    # samples as the nominal stiffness; one that raises the slip fraction is refused even
    # when it lowers max α, and the nominal stiffness is kept when none is better.
    judged = {}
    for name, x in info.pop("candidates").items():
        if name != "nominal":
            judged[name] = (x, evaluate_disturbances(grasp, forces, prob.state(x)["S"], wrenches,
                                                     model, n_facets=n_facets))
    best_name = min(judged, key=lambda k: key(judged[k][1]), default=None)
    good = {k: v for k, v in judged.items()
            if v[1].slip_fraction <= before.slip_fraction and key(v[1]) < key(before)}
    improved = bool(good)
    note = ""
    if improved:
        info["chosen"] = min(good, key=lambda k: key(good[k][1]))
        x_best, after = good[info["chosen"]]
    else:
        note = _kept_note(before, judged.get(best_name), objective, lo, hi, constraint,
                          stiffness_tolerance)
        info["chosen"] = "nominal"
        x_best, after = np.zeros(prob.size), before
    if info["status"] != 0:  # the answer is then the best candidate seen, not a local optimum
        stopped = (f"the {method} refinement stopped before converging after "
                   f"{info['iterations']} iterations (status {info['status']}: "
                   f"{info['message']}; maxiter {maxiter}), so the answer is the best feasible "
                   f"candidate found ({info['chosen']}), not a converged optimum")
        note = f"{note}; {stopped}" if note else stopped
    log_det, min_ratio, max_ratio = stiffness_change(prob.Kg0, prob.state(x_best)["Kg"])
    info.update(evaluations=prob.evaluations, subsample=len(sub))
    return Redistribution(
        per=per, objective=objective, model=model, names=names, scale=np.exp(x_best),
        joint_scale=prob.joint_scale(x_best), heuristic_scale=np.exp(x_h),
        worst_finger=frames[info.pop("worst")], before=before, after=after,
        logdet_ratio=log_det, min_ratio=min_ratio, max_ratio=max_ratio,
        stiffness_tolerance=stiffness_tolerance, improved=improved, constraint=constraint,
        note=note, optimizer=info)


__all__ = ["CONSTRAINTS", "METHODS", "OBJECTIVES", "PER", "Redistribution", "golden_section",
           "redistribute"]
