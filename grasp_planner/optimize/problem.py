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
x, e₁, e₂, q, s per (j, i) (and use v): the torsion term becomes v + ȳ (x − 1) + ½ θ q with
t = (f_n + δf_n)/f̄, x ≥ t^(−1/3) as x³ t ≥ 1: s² ≤ x t and x s ≥ 1, the rotated cones
(x + t, x − t, 2s), (x + s, x − s, 2) ∈ SOC(3), the nonnegative rows
e₁ ≥ x − 1, e₁ ≥ 0, e₂ ≥ (t − 1)/3, e₂ ≥ 0, and q ≥ e₁² + e₂² + z², z = Ā (m_n − m̄)/θ, as
the SOC (q + 1, q − 1, 2e₁, 2e₂, 2z). All of them are of order 1 at the anchor.

Linearised soft contacts (``spec.linearize``) add ℓ per (j, i) (and use v): the torsion
term becomes v − ȳ ℓ, with ℓ = (t − 1)/3 as the two nonnegative rows ℓ ≤ (t − 1)/3 and
ℓ ≥ (t − 1)/3.

D = κ f_n (γ = 1) or w (γ < 1). The entries that hold a parameter are recorded so
that a new set of :class:`~grasp_planner.optimize.spec.Parameters` rewrites only
those entries of A's nonzeros and b (the sparsity pattern never changes, which
is what Clarabel's ``DefaultSolver.update`` requires).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .spec import (
    ContactBlock,
    Parameters,
    ProblemSpec,
    initial_parameters,
    make_spec,
    torque_pattern,
)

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
    s: dict[tuple[int, int], int] = field(default_factory=dict)
    ell: dict[tuple[int, int], int] = field(default_factory=dict)
    n: int = 0

    def names(self) -> list[str]:
        """A readable name per variable, e.g. ``f[3]``, ``tau``, ``u[j=0,i=2]``."""
        out = [f"f[{k}]" for k in range(self.forces.stop)] + [""] * (self.n - self.forces.stop)
        if self.tau is not None:
            out[self.tau] = "tau"
        for label, table in (("u", self.u), ("v", self.v), ("w", self.w), ("x", self.x),
                             ("e1", self.e1), ("e2", self.e2), ("q", self.q), ("s", self.s),
                             ("ell", self.ell)):
            for (j, i), k in table.items():
                out[k] = f"{label}[j={j},i={i}]"
        return out


class _Rows:
    """Collects constraint rows s = rhs − Σ coef x_col.

    A coefficient is a number or a parameter (kind, j, i, coef); the rhs is a number, a
    parameter, or a list of both (summed). :meth:`add_matrix` adds a block of rows of a
    dense matrix at once (the grasp matrix and the joint-torque rows) and records where its
    entries go, so that a grasp with the same layout only rewrites those numbers.
    """

    def __init__(self) -> None:
        self.r: list = []  # chunks: ints or arrays (concatenated at the end)
        self.c: list = []
        self.v: list = []
        self.n_entries = 0
        self.param_entries: list[tuple[int, int, int, int, float]] = []  # entry, kind, j, i, coef
        self.b: list[float] = []
        self.param_rhs: list[tuple[int, int, int, int, float]] = []  # row, kind, j, i, coef
        self.cones: list[tuple] = []
        self.matrix_entries: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # name: (entry, src)

    def add(self, terms, rhs=0.0) -> None:
        row = len(self.b)
        for col, coef in terms:
            if isinstance(coef, tuple):
                kind, j, i, scale = coef
                self.param_entries.append((self.n_entries, _KINDS[kind], j, i, scale))
                coef = 0.0
            self.r.append(row)
            self.c.append(col)
            self.v.append(float(coef))
            self.n_entries += 1
        const = 0.0
        for term in (rhs if isinstance(rhs, list) else [rhs]):
            if isinstance(term, tuple):
                kind, j, i, scale = term
                self.param_rhs.append((row, _KINDS[kind], j, i, scale))
            else:
                const += float(term)
        self.b.append(const)

    def add_matrix(self, name: str, M: np.ndarray, mask: np.ndarray, rhs) -> None:
        """Rows s = rhs − M x over the first columns of x (M (k, c) dense, c ≤ len(x)).

        Stores the entries where ``mask`` (k, c) is true, explicit zeros included, and
        records them under ``name`` as (entry numbers, flat indices into M).
        """
        rows, cols = np.nonzero(mask)
        k = len(rows)
        entries = np.arange(self.n_entries, self.n_entries + k)
        self.matrix_entries[name] = (entries, rows * M.shape[1] + cols)
        self.r.append(rows + len(self.b))
        self.c.append(cols)
        self.v.append(M[rows, cols])
        self.n_entries += k
        self.b.extend(np.broadcast_to(np.asarray(rhs, dtype=float), (M.shape[0],)).tolist())

    def cone(self, kind: str, size: int, *extra) -> None:
        if kind == "nonneg" and self.cones and self.cones[-1][0] == "nonneg":
            self.cones[-1] = ("nonneg", self.cones[-1][1] + size)
        elif size > 0:
            self.cones.append((kind, size, *extra))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, columns, values) of every entry, in the order they were added."""
        def flat(chunks, dtype):
            return np.concatenate([np.atleast_1d(np.asarray(x, dtype=dtype)) for x in chunks]) \
                if chunks else np.zeros(0, dtype=dtype)
        return flat(self.r, int), flat(self.c, int), flat(self.v, float)


def _unique(a: np.ndarray) -> np.ndarray:
    """The sorted distinct values of an int array (np.unique imports numpy.ma: 60 ms)."""
    x = np.sort(a)
    return x[np.concatenate([[True], x[1:] != x[:-1]])] if len(x) else x


@dataclass(frozen=True)
class ParameterSlots:
    """Where the numbers that change between solves sit in a built program.

    Parameter entries of A (``entry_*``: position in ``A.data``, parameter kind, scenario j,
    contact i, coefficient: the entry is coefficient × parameter[j, i]) and parameter terms of
    b (``term_*``: row, kind, j, i, coefficient; summed per row onto ``b_const``); the grasp's
    own numbers: ``G`` and ``torque`` are (positions in ``A.data``, flat index into G (6, m)),
    resp. into the signed stack [Jᵀ rows; −Jᵀ rows] (2r, m).
    """

    entry_pos: np.ndarray
    entry_kind: np.ndarray
    entry_j: np.ndarray
    entry_i: np.ndarray
    entry_coef: np.ndarray
    term_row: np.ndarray
    term_kind: np.ndarray
    term_j: np.ndarray
    term_i: np.ndarray
    term_coef: np.ndarray
    b_const: np.ndarray
    G: tuple[np.ndarray, np.ndarray]
    torque: tuple[np.ndarray, np.ndarray]

    @property
    def parameter_rows(self) -> np.ndarray:
        """The distinct rows of b that hold a parameter term, sorted."""
        return _unique(self.term_row)


class CscMatrix:
    """A compressed-sparse-column matrix as Clarabel reads it (``data``, ``indices``, ``indptr``).

    Kept free of scipy so that the solve path does not import it; :meth:`to_scipy` gives a
    ``scipy.sparse.csc_matrix`` sharing the arrays.
    """

    format = "csc"
    has_canonical_format = True

    def __init__(self, data: np.ndarray, indices: np.ndarray, indptr: np.ndarray,
                 shape: tuple[int, int]):
        self.data, self.indices, self.indptr, self.shape = data, indices, indptr, shape

    @property
    def nnz(self) -> int:
        return len(self.data)

    def to_scipy(self):
        from scipy import sparse

        return sparse.csc_matrix((self.data, self.indices, self.indptr), shape=self.shape,
                                 copy=False)


class ForceProblem:
    """A built force program (see the module docstring); inspect it, then solve it.

    Attributes:
        spec: the :class:`~grasp_planner.optimize.spec.ProblemSpec` it was built from.
        params: the current :class:`~grasp_planner.optimize.spec.Parameters`.
        P (n × n, zero), A (rows × n): ``scipy.sparse.csc_matrix`` views of the standard-form
            matrices (``csc`` is A as Clarabel takes it, without scipy); q (n,), b (rows,).
        cones: list of ``("zero", k)``, ``("nonneg", k)``, ``("soc", k)``, ``("pow", 3, γ)``.
        layout: the :class:`VariableLayout` of x.
        slots: the :class:`ParameterSlots` (where the changing numbers are written).
        w_ext: the load (6,) the equilibrium rows hold.
    """

    def __init__(self, spec: ProblemSpec, params: Parameters, q: np.ndarray, csc: CscMatrix,
                 cones: list[tuple], layout: VariableLayout, slots: ParameterSlots):
        self.spec, self.params, self.q, self.csc = spec, params, q, csc
        self.cones, self.layout, self.slots = cones, layout, slots
        self.b = slots.b_const.copy()
        self.w_ext = np.zeros(6)
        s = slots
        # the entries and b rows that hold a or b only: a Dinkelbach step changes just
        # those, so it rewrites (and hands the solver) only them
        ab = s.entry_kind <= _KINDS["b"]
        self._ab_entries = tuple(x[ab] for x in (s.entry_pos, s.entry_kind, s.entry_j,
                                                 s.entry_i, s.entry_coef))
        self._param_rows = s.parameter_rows
        rows = _unique(s.term_row[s.term_kind <= _KINDS["b"]])
        holds = np.zeros(len(slots.b_const) + 1, dtype=bool)
        holds[rows] = True
        terms = holds[s.term_row]
        self._ab_rows = rows
        self._ab_terms = (np.searchsorted(rows, s.term_row[terms]), s.term_kind[terms],
                          s.term_j[terms], s.term_i[terms], s.term_coef[terms])
        self._ab_needs_all = bool(len(self._ab_terms[1])
                                  and self._ab_terms[1].max() > _KINDS["b"])
        self._all_terms = (np.searchsorted(self._param_rows, s.term_row), s.term_kind,
                           s.term_j, s.term_i, s.term_coef)
        self._stack = np.empty((len(_KINDS),) + params.A.shape)
        # the torque entries' sources as (index into Jᵀ rows (r, m), sign)
        size = spec.torque_rows.size
        self._t_src = s.torque[1] % size if size else s.torque[1]
        self._t_sign = np.where(s.torque[1] >= size, -1.0, 1.0)
        self._grasp_pos = np.concatenate([s.G[0], s.torque[0]])

    @property
    def A(self):
        """A as a ``scipy.sparse.csc_matrix`` sharing this problem's arrays."""
        return self.csc.to_scipy()

    @property
    def P(self):
        """P (n × n): zero (every objective is linear)."""
        from scipy import sparse

        return sparse.csc_matrix((self.layout.n, self.layout.n))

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
        s = self.slots
        if ab_only:
            pos, kind, j, i, coef = self._ab_entries
            rows, terms, needs_all = self._ab_rows, self._ab_terms, self._ab_needs_all
        else:
            pos, kind, j, i, coef = (s.entry_pos, s.entry_kind, s.entry_j, s.entry_i,
                                     s.entry_coef)
            rows, terms, needs_all = self._param_rows, self._all_terms, True
        stack = self._stack  # preallocated: (kind, j, i)
        stack[0], stack[1] = params.capacity_scale, params.tau_coef
        if needs_all:
            stack[2], stack[3], stack[4], stack[5] = params.A, params.theta, params.finv, \
                params.ybar
            np.divide(params.A, params.theta, out=stack[6])
            np.multiply(stack[6], params.mbar, out=stack[7])
        self.csc.data[pos] = coef * stack[kind, j, i]
        local, bkind, bj, bi, bcoef = terms
        self.b[rows] = s.b_const[rows] + np.bincount(
            local, bcoef * stack[bkind, bj, bi], minlength=len(rows))
        return pos, rows

    def set_load(self, w_ext) -> None:
        """Equilibrium rows G f + s = −w_ext, s = 0."""
        self.w_ext = np.array(w_ext, dtype=float)
        self.b[:6] = -self.w_ext

    def set_grasp(self, spec: ProblemSpec) -> np.ndarray:
        """Write the grasp matrix and joint-torque rows of ``spec`` (same layout) into A.

        ``spec`` must have this problem's layout (:func:`layout_key`); returns the positions
        in ``A.data`` that were written.
        """
        self.spec = spec
        gpos, gsrc = self.slots.G
        tpos = self.slots.torque[0]
        self.csc.data[gpos] = spec.grasp.G.ravel()[gsrc]
        if len(tpos):
            self.csc.data[tpos] = self._t_sign * spec.torque_rows.ravel()[self._t_src]
        return self._grasp_pos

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
            if blk.kind == "polyhedral" or spec.majorized(blk) or spec.linearized(blk):
                lay.v[key], k = k, k + 1
            if spec.linearized(blk):
                lay.ell[key], k = k, k + 1
            if spec.majorized(blk):
                lay.x[key], lay.e1[key], lay.e2[key], lay.q[key] = k, k + 1, k + 2, k + 3
                lay.s[key] = k + 4
                k += 5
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

    The term is v (= A|m_n|), v + ȳ (x − 1) + ½ θ q when majorised, v − ȳ ℓ when linearised.
    """
    key, i = (j, blk.index), blk.index
    if spec.majorized(blk):
        return [(lay.v[key], scale), (lay.x[key], ("ybar", j, i, scale)),
                (lay.q[key], ("theta", j, i, 0.5 * scale))], [("ybar", j, i, scale)]
    if spec.linearized(blk):
        return [(lay.v[key], scale), (lay.ell[key], ("ybar", j, i, -scale))], []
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
            if spec.linearized(blk):  # ℓ = (t − 1)/3, t = (f_n + δf_n)/f̄, as two rows
                ell, dn = lay.ell[j, i], float(delta[blk.fn])
                rows.add([(ell, 1.0), (blk.fn, ("finv", j, i, -1.0 / 3.0))],
                         [-1.0 / 3.0, ("finv", j, i, dn / 3.0)])
                rows.add([(ell, -1.0), (blk.fn, ("finv", j, i, 1.0 / 3.0))],
                         [1.0 / 3.0, ("finv", j, i, -dn / 3.0)])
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
            if blk.kind == "ellipse" and (spec.majorized(blk) or spec.linearized(blk)):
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
                # x ≥ t^(−1/3) ⟺ x³ t ≥ 1 ⟺ s² ≤ x t and x s ≥ 1 (s ≥ 0): two rotated
                # SOC(3), (x + t, x − t, 2s) and (x + s, x − s, 2); symmetric cones, where a
                # power cone would send Clarabel down its slower non-symmetric path
                x, sv, fn = lay.x[j, i], lay.s[j, i], blk.fn
                dn = float(delta[fn])
                rows.add([(x, -1.0), (fn, ("finv", j, i, -1.0))], ("finv", j, i, dn))
                rows.add([(x, -1.0), (fn, ("finv", j, i, 1.0))], ("finv", j, i, -dn))
                rows.add([(sv, -2.0)])
                rows.cone("soc", 3)
                rows.add([(x, -1.0), (sv, -1.0)])
                rows.add([(x, -1.0), (sv, 1.0)])
                rows.add([], 2.0)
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


def assemble(spec: ProblemSpec, params: Parameters, w_ext) -> ForceProblem:
    """Write ``spec`` in standard form with ``params`` and the load ``w_ext`` (6,)."""
    lay = _layout(spec)
    rows = _Rows()
    # every entry of G is stored (zeros too): its pattern is then the layout's, not the grasp's
    rows.add_matrix("G", spec.grasp.G, np.ones((6, spec.m), dtype=bool), 0.0)
    rows.cone("zero", 6)
    for blk in spec.blocks:
        rows.add([(blk.fn, -1.0)], -spec.min_normal)
        if spec.has_max_normal:
            rows.add([(blk.fn, 1.0)], spec.max_normal)
        if spec.norm == "max":
            rows.add([(blk.fn, 1.0), (lay.tau, -1.0)], 0.0)
    if spec.use_torque and len(spec.torque_limits):
        T = np.vstack([spec.torque_rows, -spec.torque_rows])
        rows.add_matrix("torque", T, torque_pattern(spec),
                        np.concatenate([spec.torque_limits, spec.torque_limits]))
    _friction_rows(spec, lay, rows)
    _cone_rows(spec, lay, rows)

    ri, ci, vals = rows.arrays()
    order = np.lexsort((ri, ci))  # CSC order: by column, then row
    pos = np.empty_like(order)
    pos[order] = np.arange(len(order))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(ci, minlength=lay.n))])
    # (data, indices, indptr) as built: explicit zeros (parameters at 0) stay stored
    A = CscMatrix(vals[order], ri[order], indptr, (len(rows.b), lay.n))
    pe = np.array(rows.param_entries, dtype=float).reshape(-1, 5)
    pr = np.array(rows.param_rhs, dtype=float).reshape(-1, 5)
    q = np.zeros(lay.n)
    if lay.tau is not None:
        q[lay.tau] = 1.0
    else:
        q[[blk.fn for blk in spec.blocks]] = 1.0
    empty = (np.zeros(0, dtype=int), np.zeros(0, dtype=int))
    geometry = {name: (pos[entries], src) for name, (entries, src) in rows.matrix_entries.items()}
    slots = ParameterSlots(
        entry_pos=pos[pe[:, 0].astype(int)], entry_kind=pe[:, 1].astype(int),
        entry_j=pe[:, 2].astype(int), entry_i=pe[:, 3].astype(int), entry_coef=pe[:, 4],
        term_row=pr[:, 0].astype(int), term_kind=pr[:, 1].astype(int),
        term_j=pr[:, 2].astype(int), term_i=pr[:, 3].astype(int), term_coef=pr[:, 4],
        b_const=np.array(rows.b), G=geometry["G"], torque=geometry.get("torque", empty))
    problem = ForceProblem(spec, params, q, A, rows.cones, lay, slots)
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
