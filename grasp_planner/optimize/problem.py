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
x, e₁, e₂, q per (j, i) (and use v): the torsion term becomes v + ȳ (x − 1) + ½ θ q with
t = (f_n + δf_n)/f̄, x ≥ t^(−1/3) as (x, t, 1) ∈ PowerCone(3/4), the nonnegative rows
e₁ ≥ x − 1, e₁ ≥ 0, e₂ ≥ (t − 1)/3, e₂ ≥ 0, and q ≥ e₁² + e₂² + z², z = Ā (m_n − m̄)/θ, as
the SOC (q + 1, q − 1, 2e₁, 2e₂, 2z). All of them are of order 1 at the anchor.

D = κ f_n (γ = 1) or w (γ < 1). The entries that hold a parameter are recorded so
that a new set of :class:`~grasp_planner.optimize.spec.Parameters` rewrites only
those entries of A's nonzeros and b (the sparsity pattern never changes, which
is what Clarabel's ``DefaultSolver.update`` requires).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import sparse

from .spec import ContactBlock, Parameters, ProblemSpec, initial_parameters, make_spec

#: parameter kinds a coefficient can hold; "Aot" = Ā/θ, "Amot" = Ā m̄/θ (the majorisation's z)
_KINDS = {"a": 0, "b": 1, "A": 2, "theta": 3, "finv": 4, "ybar": 5, "Aot": 6, "Amot": 7}


@dataclass
class VariableLayout:
    """Where each quantity lives in x: ``forces`` slice, ``tau`` index (or None), aux indices."""

    forces: slice
    tau: int | None
    u: dict[tuple[int, int], int] = field(default_factory=dict)
    v: dict[tuple[int, int], int] = field(default_factory=dict)
    w: dict[tuple[int, int], int] = field(default_factory=dict)
    x: dict[tuple[int, int], int] = field(default_factory=dict)
    e1: dict[tuple[int, int], int] = field(default_factory=dict)
    e2: dict[tuple[int, int], int] = field(default_factory=dict)
    q: dict[tuple[int, int], int] = field(default_factory=dict)
    n: int = 0

    def names(self) -> list[str]:
        """A readable name per variable, e.g. ``f[3]``, ``tau``, ``u[j=0,i=2]``."""
        out = [f"f[{k}]" for k in range(self.forces.stop)] + [""] * (self.n - self.forces.stop)
        if self.tau is not None:
            out[self.tau] = "tau"
        for label, table in (("u", self.u), ("v", self.v), ("w", self.w), ("x", self.x),
                             ("e1", self.e1), ("e2", self.e2), ("q", self.q)):
            for (j, i), k in table.items():
                out[k] = f"{label}[j={j},i={i}]"
        return out


class _Rows:
    """Collects constraint rows s = rhs − Σ coef x_col.

    A coefficient is a number or a parameter (kind, j, i, coef); the rhs is a number, a
    parameter, or a list of both (summed).
    """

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
        const = 0.0
        for term in (rhs if isinstance(rhs, list) else [rhs]):
            if isinstance(term, tuple):
                kind, j, i, scale = term
                self.param_rhs.append((row, _KINDS[kind], j, i, scale))
            else:
                const += float(term)
        self.b.append(const)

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
    _b_const: np.ndarray  # the constant part of b (the parameter terms are added to it)
    _b_rows: np.ndarray  # the distinct rows of b that hold parameters

    def __post_init__(self) -> None:
        # the entries and b rows that hold a or b only: a Dinkelbach step changes just
        # those, so it rewrites (and hands the solver) only them
        ab = self._p_kind <= _KINDS["b"]
        self._ab_entries = tuple(x[ab] for x in (self._p_pos, self._p_kind, self._p_j,
                                                 self._p_i, self._p_coef))
        rows = np.unique(self._b_row[self._b_kind <= _KINDS["b"]])
        terms = np.isin(self._b_row, rows)
        self._ab_rows = rows
        self._ab_terms = (np.searchsorted(rows, self._b_row[terms]), self._b_kind[terms],
                          self._b_j[terms], self._b_i[terms], self._b_coef[terms])
        self._all_terms = (np.searchsorted(self._b_rows, self._b_row), self._b_kind, self._b_j,
                           self._b_i, self._b_coef)

    def set_parameters(self, params: Parameters, changed_only: bool = True
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Write ``params`` into A and b in place; return (positions in A.data, changed b rows).

        With ``changed_only``, when A and the anchor are those of the current parameters
        (the same arrays or equal ones) only the a and b entries are rewritten.
        """
        old, self.params = self.params, params
        ab_only = changed_only and all(
            getattr(params, k) is getattr(old, k) or np.array_equal(getattr(params, k),
                                                                    getattr(old, k))
            for k in Parameters.KEYS[2:])
        if ab_only:
            pos, kind, j, i, coef = self._ab_entries
            rows, terms = self._ab_rows, self._ab_terms
            needs_all = len(terms[1]) and terms[1].max() > _KINDS["b"]
        else:
            pos, kind, j, i, coef = self._p_pos, self._p_kind, self._p_j, self._p_i, self._p_coef
            rows, terms, needs_all = self._b_rows, self._all_terms, True
        if needs_all:
            stack = np.stack([params.a, params.b, params.A, params.theta, params.finv,
                              params.ybar, params.A / params.theta,
                              params.A * params.mbar / params.theta])
        else:
            stack = np.stack([params.a, params.b])
        self.A.data[pos] = coef * stack[kind, j, i]
        local, bkind, bj, bi, bcoef = terms
        self.b[rows] = self._b_const[rows] + np.bincount(
            local, bcoef * stack[bkind, bj, bi], minlength=len(rows))
        return pos, rows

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
                lay.x[key], lay.e1[key], lay.e2[key], lay.q[key] = k, k + 1, k + 2, k + 3
                k += 4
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
    """(terms, rhs) of ``scale`` × the torsion term in a row s = rhs − Σ terms.

    The term is v (= A|m_n|), or v + ȳ (x − 1) + ½ θ q when majorised.
    """
    key, i = (j, blk.index), blk.index
    if spec.majorized(blk):
        return [(lay.v[key], scale), (lay.x[key], ("ybar", j, i, scale)),
                (lay.q[key], ("theta", j, i, 0.5 * scale))], [("ybar", j, i, scale)]
    return [(lay.v[key], scale)], []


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
                    extra = []
                    if d != 0.0:
                        torsion, extra = _torsion_terms(spec, blk, lay, j, d)
                        terms += torsion
                    if tau is not None:
                        terms.append((tau, ("b", j, i, -1.0)))
                    rows.add(terms, [rhs, *extra])
            if blk.gamma == 0.0:
                rows.add([(lay.w[j, i], 1.0)], blk.kappa)
            if spec.majorized(blk):  # e₁ ≥ (x − 1)₊, e₂ ≥ ((t − 1)/3)₊, t = (f_n + δf_n)/f̄
                e1, e2 = lay.e1[j, i], lay.e2[j, i]
                rows.add([(e1, -1.0), (lay.x[j, i], 1.0)], 1.0)
                rows.add([(e1, -1.0)])
                rows.add([(e2, -1.0), (blk.fn, ("finv", j, i, 1.0 / 3.0))],
                         [1.0 / 3.0, ("finv", j, i, -float(delta[blk.fn]) / 3.0)])
                rows.add([(e2, -1.0)])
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
                rows.add(*_torsion_terms(spec, blk, lay, j, -1.0))
            elif blk.kind == "ellipse":
                rows.add([(s + 3, ("A", j, i, -1.0))], ("A", j, i, float(delta[s + 3])))
            rows.cone("soc", 4 if blk.kind == "ellipse" else 3)
            if spec.majorized(blk):  # q ≥ e₁² + e₂² + z²: (q + 1, q − 1, 2e₁, 2e₂, 2z) ∈ SOC(5)
                q, mn = lay.q[j, i], s + 3
                rows.add([(q, -1.0)], 1.0)
                rows.add([(q, -1.0)], -1.0)
                rows.add([(lay.e1[j, i], -2.0)])
                rows.add([(lay.e2[j, i], -2.0)])
                # 2z = 2 Ā (m_n + δm_n − m̄_j) / θ, m̄_j the anchor's moment in this scenario
                rows.add([(mn, ("Aot", j, i, -2.0))],
                         [("Aot", j, i, 2.0 * float(delta[mn])), ("Amot", j, i, -2.0)])
                rows.cone("soc", 5)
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
            if spec.majorized(blk):  # x ≥ t^(−1/3): (x, t, 1) ∈ PowerCone(3/4)
                rows.add([(lay.x[j, blk.index], -1.0)])
                rows.add([(blk.fn, ("finv", j, blk.index, -1.0))],
                         ("finv", j, blk.index, float(delta[blk.fn])))
                rows.add([], 1.0)
                rows.cone("pow", 3, 0.75)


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
    b = np.array(rows.b)
    problem = ForceProblem(
        spec=spec, params=params, P=sparse.csc_matrix((lay.n, lay.n)), q=q, A=A,
        b=b.copy(), cones=rows.cones, layout=lay, w_ext=np.zeros(6),
        _p_pos=pos[pe[:, 0].astype(int)], _p_kind=pe[:, 1].astype(int),
        _p_j=pe[:, 2].astype(int), _p_i=pe[:, 3].astype(int), _p_coef=pe[:, 4],
        _b_row=pr[:, 0].astype(int), _b_kind=pr[:, 1].astype(int), _b_j=pr[:, 2].astype(int),
        _b_i=pr[:, 3].astype(int), _b_coef=pr[:, 4], _b_const=b,
        _b_rows=np.unique(pr[:, 0].astype(int)))
    problem.set_parameters(params, changed_only=False)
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
