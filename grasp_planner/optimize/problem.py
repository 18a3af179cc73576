"""A force problem in Clarabel's standard form: min ½xᵀPx + qᵀx  s.t.  Ax + s = b, s ∈ K.

Variables x = [f (m) | τ | per scenario j and contact i: u_ji ≥ ‖f_t‖, v_ji ≥ A|m_n|
[N] (polyhedral surfaces), w_ji (power-law capacity)]. Rows, in this order (the cones of K):

- ZeroCone(6): G f = −w_ext;
- NonnegativeCone: f_n ≥ f_min, f_n ≤ f_max, ±Jᵀf ≤ τ_max, f_n ≤ τ (min_force, norm
  "max"), disturbed f_n + δf_n ≥ f_min, v ≥ ±A (m_n + δm_n), the facets
  c_k u + d_k v ≤ a D + b τ and, for γ = 0, w ≤ κ;
- SecondOrderCone: (u, f_t + δf_t) for polyhedral surfaces, (a D + b τ, f_t + δf_t)
  for point contacts, (a D + b τ, f_t + δf_t, A (m_n + δm_n)) for the ellipse;
- PowerCone(γ): (c₁ (f_n + δf_n), c₂, w) with c₁^γ c₂^(1−γ) = κ, i.e. w ≤ κ (f_n + δf_n)^γ,
  for 0 < γ < 1.

Majorised soft contacts (``spec.majorize``, see :mod:`~grasp_planner.optimize.spec`) add
p, r per (j, i): the torsion term becomes ½ (θ p + r) with r ≥ v²/θ as the SOC
(r + θ, r − θ, 2v) and p ≥ ((f_n + δf_n)/f̄)^(−2/3) as (p, (f_n + δf_n)/f̄, 1) ∈ PowerCone(3/5).

D = κ f_n (γ = 1) or w (γ < 1). The entries that hold a, b or A are recorded so
that a new set of :class:`~grasp_planner.optimize.spec.Parameters` rewrites only
those entries of A's nonzeros and b (the sparsity pattern never changes, which
is what Clarabel's ``DefaultSolver.update`` requires).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import sparse

from .spec import ContactBlock, Parameters, ProblemSpec, initial_parameters, make_spec

_KINDS = {"a": 0, "b": 1, "A": 2, "theta": 3, "finv": 4}


@dataclass
class VariableLayout:
    """Where each quantity lives in x: ``forces`` slice, ``tau`` index (or None), aux indices."""

    forces: slice
    tau: int | None
    u: dict[tuple[int, int], int] = field(default_factory=dict)
    v: dict[tuple[int, int], int] = field(default_factory=dict)
    w: dict[tuple[int, int], int] = field(default_factory=dict)
    p: dict[tuple[int, int], int] = field(default_factory=dict)
    r: dict[tuple[int, int], int] = field(default_factory=dict)
    n: int = 0

    def names(self) -> list[str]:
        """A readable name per variable, e.g. ``f[3]``, ``tau``, ``u[j=0,i=2]``."""
        out = [f"f[{k}]" for k in range(self.forces.stop)] + [""] * (self.n - self.forces.stop)
        if self.tau is not None:
            out[self.tau] = "tau"
        for label, table in (("u", self.u), ("v", self.v), ("w", self.w), ("p", self.p),
                             ("r", self.r)):
            for (j, i), k in table.items():
                out[k] = f"{label}[j={j},i={i}]"
        return out


class _Rows:
    """Collects constraint rows; a coefficient is a number or a parameter (kind, j, i, coef)."""

    def __init__(self) -> None:
        self.r: list[int] = []
        self.c: list[int] = []
        self.v: list[float] = []
        self.param_entries: list[tuple[int, int, int, int, float]] = []  # entry, kind, j, i, coef
        self.b: list[float] = []
        self.param_rhs: list[tuple[int, int, int, int, float]] = []  # row, kind, j, i, coef
        self.cones: list[tuple] = []

    def add(self, terms, rhs=0.0) -> None:
        row = len(self.b)
        for col, coef in terms:
            if isinstance(coef, tuple):
                kind, j, i, scale = coef
                self.param_entries.append((len(self.v), _KINDS[kind], j, i, scale))
                coef = 0.0
            self.r.append(row)
            self.c.append(col)
            self.v.append(float(coef))
        if isinstance(rhs, tuple):
            kind, j, i, scale = rhs
            self.param_rhs.append((row, _KINDS[kind], j, i, scale))
            rhs = 0.0
        self.b.append(float(rhs))

    def cone(self, kind: str, size: int, *extra) -> None:
        if kind == "nonneg" and self.cones and self.cones[-1][0] == "nonneg":
            self.cones[-1] = ("nonneg", self.cones[-1][1] + size)
        elif size > 0:
            self.cones.append((kind, size, *extra))


@dataclass
class ForceProblem:
    """A built force program (see the module docstring); inspect it, then solve it.

    Attributes:
        spec: the :class:`~grasp_planner.optimize.spec.ProblemSpec` it was built from.
        params: the current :class:`~grasp_planner.optimize.spec.Parameters`.
        P (n × n, zero), q (n,), A (rows × n, CSC), b (rows,): standard-form data.
        cones: list of ``("zero", k)``, ``("nonneg", k)``, ``("soc", k)``, ``("pow", 3, γ)``.
        layout: the :class:`VariableLayout` of x.
        w_ext: the load (6,) the equilibrium rows hold.
    """

    spec: ProblemSpec
    params: Parameters
    P: sparse.csc_matrix
    q: np.ndarray
    A: sparse.csc_matrix
    b: np.ndarray
    cones: list[tuple]
    layout: VariableLayout
    w_ext: np.ndarray
    _p_pos: np.ndarray
    _p_kind: np.ndarray
    _p_j: np.ndarray
    _p_i: np.ndarray
    _p_coef: np.ndarray
    _b_row: np.ndarray
    _b_kind: np.ndarray
    _b_j: np.ndarray
    _b_i: np.ndarray
    _b_coef: np.ndarray

    def set_parameters(self, params: Parameters) -> tuple[np.ndarray, np.ndarray]:
        """Write ``params`` into A and b in place; return (positions in A.data, changed b rows)."""
        self.params = params
        stack = np.stack([params.a, params.b, params.A, params.theta, params.finv])
        self.A.data[self._p_pos] = self._p_coef * stack[self._p_kind, self._p_j, self._p_i]
        self.b[self._b_row] = self._b_coef * stack[self._b_kind, self._b_j, self._b_i]
        return self._p_pos, self._b_row

    def set_load(self, w_ext) -> None:
        """Equilibrium rows G f + s = −w_ext, s = 0."""
        self.w_ext = np.asarray(w_ext, dtype=float).copy()
        self.b[:6] = -self.w_ext

    def forces_of(self, x) -> np.ndarray:
        """The stacked forces f (m,) of a solution vector x."""
        return np.asarray(x, dtype=float)[self.layout.forces].copy()

    def tau_of(self, x) -> float:
        """τ of a solution vector x (nan if the problem has no τ)."""
        return float(x[self.layout.tau]) if self.layout.tau is not None else float("nan")


def _layout(spec: ProblemSpec) -> VariableLayout:
    lay = VariableLayout(forces=slice(0, spec.m), tau=None)
    k = spec.m
    if spec.has_tau:
        lay.tau, k = k, k + 1
    for j in range(spec.n_scenarios):
        for blk in spec.blocks:
            key = (j, blk.index)
            if blk.kind == "polyhedral":
                lay.u[key], k = k, k + 1
            if blk.kind == "polyhedral" or spec.majorized(blk):
                lay.v[key], k = k, k + 1
            if spec.majorized(blk):
                lay.p[key], lay.r[key], k = k, k + 1, k + 2
            if blk.gamma < 1.0:
                lay.w[key], k = k, k + 1
    lay.n = k
    return lay


def _minus_capacity(blk: ContactBlock, lay: VariableLayout, j: int, delta: np.ndarray):
    """Terms of −a D(f + δf) in a row, and the rhs part a κ δf_n that D at f + δf brings."""
    if blk.gamma < 1.0:
        return [(lay.w[j, blk.index], ("a", j, blk.index, -1.0))], 0.0
    return ([(blk.fn, ("a", j, blk.index, -blk.kappa))],
            ("a", j, blk.index, blk.kappa * float(delta[blk.fn])))


def _torsion_terms(spec: ProblemSpec, blk: ContactBlock, lay: VariableLayout, j: int,
                   scale: float):
    """``scale`` × the torsion term: v (= A|m_n|), or ½ (θ p + r) when majorised."""
    key = (j, blk.index)
    if spec.majorized(blk):
        return [(lay.p[key], ("theta", j, blk.index, 0.5 * scale)), (lay.r[key], 0.5 * scale)]
    return [(lay.v[key], scale)]


def _friction_rows(spec: ProblemSpec, lay: VariableLayout, rows: _Rows) -> None:
    """Nonnegative rows of every (j, i): disturbed f_n ≥ f_min, v ≥ ±A m_n, facets, w ≤ κ."""
    tau = lay.tau if spec.tau_in_friction else None
    for j, delta in enumerate(spec.deltas):
        for blk in spec.blocks:
            i = blk.index
            if j > 0:
                rows.add([(blk.fn, -1.0)], -spec.min_normal + delta[blk.fn])
            if (j, i) in lay.v:
                # v ≥ A |m_n + δm_n| in newtons: A (up to ~10⁴ 1/m) multiplies m_n here
                # rather than v in the facets, so the rows' residuals are not amplified by A
                mn, v = blk.sl.start + 3, lay.v[j, i]
                rows.add([(mn, ("A", j, i, 1.0)), (v, -1.0)], ("A", j, i, -float(delta[mn])))
                rows.add([(mn, ("A", j, i, -1.0)), (v, -1.0)], ("A", j, i, float(delta[mn])))
            if blk.kind == "polyhedral":
                cap, rhs = _minus_capacity(blk, lay, j, delta)
                for c, d in blk.facets:
                    terms = list(cap)
                    if c != 0.0:
                        terms.append((lay.u[j, i], c))
                    if d != 0.0:
                        terms += _torsion_terms(spec, blk, lay, j, d)
                    if tau is not None:
                        terms.append((tau, ("b", j, i, -1.0)))
                    rows.add(terms, rhs)
            if blk.gamma == 0.0:
                rows.add([(lay.w[j, i], 1.0)], blk.kappa)
    rows.cone("nonneg", len(rows.b) - sum(c[1] for c in rows.cones))


def _cone_rows(spec: ProblemSpec, lay: VariableLayout, rows: _Rows) -> None:
    """Second-order cones of every (j, i), then the power cones."""
    tau = lay.tau if spec.tau_in_friction else None
    for j, delta in enumerate(spec.deltas):
        for blk in spec.blocks:
            i, s = blk.index, blk.sl.start
            if blk.kind == "polyhedral":
                rows.add([(lay.u[j, i], -1.0)])
            else:
                cap, rhs = _minus_capacity(blk, lay, j, delta)
                rows.add(cap + ([(tau, ("b", j, i, -1.0))] if tau is not None else []), rhs)
            rows.add([(s, -1.0)], delta[s])
            rows.add([(s + 1, -1.0)], delta[s + 1])
            if blk.kind == "ellipse" and spec.majorized(blk):
                rows.add(_torsion_terms(spec, blk, lay, j, -1.0))
            elif blk.kind == "ellipse":
                rows.add([(s + 3, ("A", j, i, -1.0))], ("A", j, i, float(delta[s + 3])))
            rows.cone("soc", 4 if blk.kind == "ellipse" else 3)
            if spec.majorized(blk):  # r ≥ v² / θ: (r + θ, r − θ, 2 v) ∈ SOC(3)
                r, v = lay.r[j, i], lay.v[j, i]
                rows.add([(r, -1.0)], ("theta", j, i, 1.0))
                rows.add([(r, -1.0)], ("theta", j, i, -1.0))
                rows.add([(v, -2.0)])
                rows.cone("soc", 3)
    # w ≤ κ f_n^γ as (c₁ f_n, c₂, w) ∈ PowerCone(γ) with c₁^γ c₂^(1−γ) = κ; c₁ = κ / f₀^(1−γ),
    # c₂ = κ f₀^γ put all three entries on the scale of the capacity at f₀ (an unscaled
    # (f_n, 1, w/κ) stalls Clarabel on some grasps)
    f0 = spec.max_normal if np.isfinite(spec.max_normal) else max(1.0, spec.min_normal)
    for j, delta in enumerate(spec.deltas):
        for blk in spec.blocks:
            if 0.0 < blk.gamma < 1.0:
                c1, c2 = blk.kappa / f0 ** (1.0 - blk.gamma), blk.kappa * f0**blk.gamma
                rows.add([(blk.fn, -c1)], c1 * delta[blk.fn])
                rows.add([], c2)
                rows.add([(lay.w[j, blk.index], -1.0)])
                rows.cone("pow", 3, blk.gamma)
            if spec.majorized(blk):  # p ≥ (f_n / f̄)^(−2/3): (p, f_n / f̄, 1) ∈ PowerCone(3/5)
                rows.add([(lay.p[j, blk.index], -1.0)])
                rows.add([(blk.fn, ("finv", j, blk.index, -1.0))],
                         ("finv", j, blk.index, float(delta[blk.fn])))
                rows.add([], 1.0)
                rows.cone("pow", 3, 0.6)


def assemble(spec: ProblemSpec, params: Parameters, w_ext) -> ForceProblem:
    """Write ``spec`` in standard form with ``params`` and the load ``w_ext`` (6,)."""
    lay = _layout(spec)
    rows = _Rows()
    G = spec.grasp.G
    for r in range(6):
        rows.add([(c, G[r, c]) for c in np.flatnonzero(G[r])], 0.0)
    rows.cone("zero", 6)
    for blk in spec.blocks:
        rows.add([(blk.fn, -1.0)], -spec.min_normal)
        if spec.has_max_normal:
            rows.add([(blk.fn, 1.0)], spec.max_normal)
        if spec.norm == "max":
            rows.add([(blk.fn, 1.0), (lay.tau, -1.0)], 0.0)
    if spec.use_torque:
        for row, limit in zip(spec.torque_rows, spec.torque_limits, strict=True):
            nz = np.flatnonzero(row)
            rows.add([(c, row[c]) for c in nz], limit)
            rows.add([(c, -row[c]) for c in nz], limit)
    _friction_rows(spec, lay, rows)
    _cone_rows(spec, lay, rows)

    ri, ci, vals = np.array(rows.r), np.array(rows.c), np.array(rows.v)
    order = np.lexsort((ri, ci))  # CSC order: by column, then row
    pos = np.empty_like(order)
    pos[order] = np.arange(len(order))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(ci, minlength=lay.n))])
    # built from (data, indices, indptr) so that explicit zeros (parameters at 0) stay stored
    A = sparse.csc_matrix((vals[order], ri[order], indptr), shape=(len(rows.b), lay.n))
    pe = np.array(rows.param_entries, dtype=float).reshape(-1, 5)
    pr = np.array(rows.param_rhs, dtype=float).reshape(-1, 5)
    q = np.zeros(lay.n)
    if lay.tau is not None:
        q[lay.tau] = 1.0
    else:
        q[[blk.fn for blk in spec.blocks]] = 1.0
    problem = ForceProblem(
        spec=spec, params=params, P=sparse.csc_matrix((lay.n, lay.n)), q=q, A=A,
        b=np.array(rows.b), cones=rows.cones, layout=lay, w_ext=np.zeros(6),
        _p_pos=pos[pe[:, 0].astype(int)], _p_kind=pe[:, 1].astype(int),
        _p_j=pe[:, 2].astype(int), _p_i=pe[:, 3].astype(int), _p_coef=pe[:, 4],
        _b_row=pr[:, 0].astype(int), _b_kind=pr[:, 1].astype(int), _b_j=pr[:, 2].astype(int),
        _b_i=pr[:, 3].astype(int), _b_coef=pr[:, 4])
    problem.set_parameters(params)
    problem.set_load(w_ext)
    return problem


def build_force_problem(grasp, model: str = "linear", objective: str = "min_alpha", *,
                        alpha_target: float = 1.0, norm: str = "sum", disturbances=None,
                        sensitivity=None, n_facets: int = 16, w_ext=None) -> ForceProblem:
    """The force program of ``grasp`` at its first solve's parameters, in standard form.

    For ``min_alpha`` this is the Dinkelbach method's first (max-margin) step; the
    solver then rewrites a, b (and A for soft contacts) in place. Options as
    :func:`~grasp_planner.optimize.optimize_forces`.
    """
    spec = make_spec(grasp, model, objective, alpha_target=alpha_target, norm=norm,
                     disturbances=disturbances, sensitivity=sensitivity, n_facets=n_facets)
    return assemble(spec, initial_parameters(spec), grasp.w_ext if w_ext is None else w_ext)
