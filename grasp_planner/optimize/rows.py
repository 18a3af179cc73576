"""The rows of a force program, written per row kind with numpy for every (scenario, contact).

The rows, their order and their meaning are those of :mod:`~grasp_planner.optimize.problem`
(its docstring states the math). A row kind — say the facets c_k u + d_k v ≤ a D + b τ — is
written for all the (scenario j, contact i) pairs it applies to at once: per pair, the row
counts of the kinds give each kind's first row (cumulative sums), and every entry carries
its row and its place in the row's term list. Sorting by (row, place) lists the entries
in the rows' order, which fixes the order of the parameter slots; the matrix itself is
sorted by (column, row) for CSC. Pairs are numbered scenario-major, p = j n + i.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .spec import ProblemSpec, torque_pattern

#: parameter kinds a coefficient can hold; "Aot" = Ā/θ, "Amot" = Ā m̄/θ (the majorisation's z)
KINDS = {"a": 0, "b": 1, "A": 2, "theta": 3, "finv": 4, "ybar": 5, "Aot": 6, "Amot": 7}
_PLACES = 8  # more than the terms of any row


@dataclass
class Columns:
    """Where each variable lives in x. Per-pair columns are arrays (n_scenarios, n), −1 where
    the pair has no such variable (e₁, e₂, q, s follow x: x + 1 … x + 4); ``tau`` is None
    without τ; ``n`` the number of columns."""

    m: int
    tau: int | None
    u: np.ndarray
    v: np.ndarray
    ell: np.ndarray
    x: np.ndarray
    w: np.ndarray
    n: int


def columns(spec: ProblemSpec) -> Columns:
    """x = [f | τ | per pair (j, i): u, v, ℓ, (x, e₁, e₂, q, s), w as the pair needs them]."""
    S, n = spec.n_scenarios, spec.n_contacts
    poly = ~(spec.is_point | spec.is_ellipse)
    maj, lin = _soft_kinds(spec)
    has = np.stack([poly, poly | maj | lin, lin, maj, spec.gamma < 1.0]).astype(int)
    has[3] *= 5
    has = np.tile(has, S)  # (5, S n)
    base = spec.m + (1 if spec.has_tau else 0)
    per = has.sum(axis=0)
    start = base + np.cumsum(has, axis=0) - has + (np.cumsum(per) - per)  # (5, S n)
    col = np.where(has > 0, start, -1).reshape(5, S, n)
    return Columns(spec.m, spec.m if spec.has_tau else None, col[0], col[1], col[2], col[3],
                   col[4], int(base + per.sum()))


def _soft_kinds(spec: ProblemSpec) -> tuple[np.ndarray, np.ndarray]:
    """Per contact (n,): majorised, linearised (ProblemSpec.majorized / linearized)."""
    var = spec.is_variable_A
    return var & spec.majorize, var & (spec.linearize and not spec.majorize)


class Entries:
    """Rows s = rhs − Σ coef x_col collected part by part, expanded into arrays at the end.

    A part is a set of entries at one place of their rows: rows (k,), columns, and either a
    numeric value or a parameter (kind, pairs p (k,), coefficient: the entry is coefficient
    × parameter[j, i], 0 until written). Columns, values, coefficients are scalars or (k,).
    Grasp-matrix (tag 1) and joint-torque (tag 2) parts carry ``src``, the flat index of each
    entry into the dense matrix it comes from.
    """

    def __init__(self) -> None:
        self.parts: list[tuple] = []  # (rows, col, place, value, kind, pairs, coef, tag, src)
        self.rhs: list[tuple] = []  # (rows, place, kind, pairs, coef)
        self.const: list[tuple] = []  # (rows, values)
        self.n_rows = 0
        self.cones: list[tuple] = []

    def term(self, rows, col, place: int, value) -> None:
        self.parts.append((rows, col, place, value, -1, 0, 0.0, 0, None))

    def param(self, rows, col, place: int, kind: str, pairs, coef) -> None:
        self.parts.append((rows, col, place, 0.0, KINDS[kind], pairs, coef, 0, None))

    def matrix(self, tag: int, rows, cols, values, src) -> None:
        self.parts.append((rows, cols, cols, values, -1, 0, 0.0, tag, src))

    def b(self, rows, values) -> None:
        """Numeric rhs (each of these rows has no other number in its rhs)."""
        self.const.append((rows, values))

    def b_param(self, rows, place: int, kind: str, pairs, coef) -> None:
        self.rhs.append((rows, place, KINDS[kind], pairs, coef))

    def rows(self, k: int) -> int:
        """Reserve k rows; returns the first."""
        first, self.n_rows = self.n_rows, self.n_rows + k
        return first


def _spread(items: list, counts: list[int], dtype) -> np.ndarray:
    """The per-part scalars or (k,) arrays of ``items`` as one array (parts concatenated)."""
    arrays = [isinstance(x, np.ndarray) for x in items]
    out = np.repeat(np.array([0 if a else x for x, a in zip(items, arrays, strict=True)],
                             dtype=dtype), counts)
    if any(arrays):
        o = 0
        for x, k, a in zip(items, counts, arrays, strict=True):
            if a:
                out[o:o + k] = x
            o += k
    return out


class _Pairs:
    """Per pair p = j n + i: the contact's columns in f and the scenario's δf there."""

    def __init__(self, spec: ProblemSpec, cols: Columns):
        S, n = spec.n_scenarios, spec.n_contacts
        self.P = np.arange(S * n)
        self.J, self.I = np.divmod(self.P, n)
        self.start = spec.state_columns[0][self.I]
        self.fn = self.start + 2
        self.mn = spec.state_columns[3][self.I]  # f_n's column for a point contact (no m_n)
        self.dn, self.dm = spec.deltas[self.J, self.fn], spec.deltas[self.J, self.mn]
        maj, lin = _soft_kinds(spec)
        self.maj, self.lin = maj[self.I], lin[self.I]
        self.poly = ~(spec.is_point | spec.is_ellipse)[self.I]
        self.ellipse = spec.is_ellipse[self.I]
        self.power = spec.gamma[self.I] < 1.0
        self.kappa = spec.kappa[self.I]
        self.u, self.v, self.ell = cols.u.ravel(), cols.v.ravel(), cols.ell.ravel()
        self.x, self.w, self.tau = cols.x.ravel(), cols.w.ravel(), cols.tau
        # which kinds occur at all (most programs have few of them)
        kinds = spec.kinds
        self.any_maj, self.any_lin = bool(maj.any()), bool(lin.any())
        self.any_poly, self.any_ellipse = "polyhedral" in kinds, "ellipse" in kinds
        self.all_poly = kinds == {"polyhedral"}
        self.any_power = bool((spec.gamma < 1.0).any())
        self.any_g0 = bool((spec.gamma == 0.0).any())


def _laid_out(out: Entries, counts: list[np.ndarray]) -> list[np.ndarray]:
    """Per kind, each pair's first row of that kind: the rows (reserved here) in order,
    pair-major, the kinds in list order."""
    total = np.sum(counts, axis=0)
    row = out.rows(int(total.sum())) + np.cumsum(total) - total
    firsts = []
    for c in counts:
        firsts.append(row)
        row = row + c
    return firsts


def _capacity(out: Entries, rows, p, q: _Pairs) -> None:
    """−a D(f + δf) at place 0 of the rows, and its rhs part a κ δf_n (γ = 1)."""
    if q.any_power:
        pw = q.power[p]
        out.param(rows[pw], q.w[p[pw]], 0, "a", p[pw], -1.0)
        rows, p = rows[~pw], p[~pw]
    out.param(rows, q.fn[p], 0, "a", p, -q.kappa[p])
    out.b_param(rows, 0, "a", p, q.kappa[p] * q.dn[p])


def _torsion(out: Entries, rows, p, q: _Pairs, scale, place: int, rhs_place: int) -> None:
    """``scale`` × the torsion term at places ``place``…: v, v + ȳ (x − 1) + ½ θ q
    (majorised) or v − ȳ ℓ (linearised)."""
    out.term(rows, q.v[p], place, scale)
    scale = np.broadcast_to(scale, p.shape)
    if q.any_maj:
        mj = q.maj[p]
        pm, rm, sm = p[mj], rows[mj], scale[mj]
        out.param(rm, q.x[pm], place + 1, "ybar", pm, sm)
        out.param(rm, q.x[pm] + 3, place + 2, "theta", pm, 0.5 * sm)
        out.b_param(rm, rhs_place, "ybar", pm, sm)
    if q.any_lin:
        ln = q.lin[p]
        out.param(rows[ln], q.ell[p[ln]], place + 1, "ybar", p[ln], -scale[ln])


def friction_rows(out: Entries, spec: ProblemSpec, q: _Pairs) -> None:
    """Nonnegative rows of every pair: disturbed f_n ≥ f_min, v ≥ ±A m_n, facets, w ≤ κ,
    the majorisation's e₁, e₂ rows and the linearisation's ℓ rows."""
    P, J, I = q.P, q.J, q.I
    K = np.array([len(b.facets) if b.kind == "polyhedral" else 0 for b in spec.blocks])
    has_v = q.v >= 0
    g0 = spec.gamma[I] == 0.0
    counts = [(J > 0).astype(int), 2 * has_v, K[I], g0.astype(int), 4 * q.maj, 2 * q.lin]
    r_dist, r_v, r_fac, r_g0, r_maj, r_lin = _laid_out(out, counts)

    d = J > 0  # disturbed f_n + δf_n ≥ f_min
    if spec.n_scenarios > 1:
        out.term(r_dist[d], q.fn[d], 0, -1.0)
        out.b(r_dist[d], 0.0 + (-spec.min_normal + q.dn[d]))
    if q.any_poly or q.any_maj or q.any_lin:
        # v ≥ A |m_n + δm_n| in newtons: A (up to ~10⁴ 1/m) multiplies m_n here rather
        # than v in the facets, so the rows' residuals are not amplified by A
        p, v, dm = P[has_v], q.v[has_v], q.dm[has_v]
        for k, sign in enumerate((1.0, -1.0)):
            rows = r_v[has_v] + k
            out.param(rows, q.mn[p], 0, "A", p, sign)
            out.term(rows, v, 1, -1.0)
            out.b_param(rows, 0, "A", p, -sign * dm)
    pf = np.repeat(P, counts[2])  # the facets c_k u + d_k v ≤ a D + b τ: K_i rows per pair
    if len(pf):
        local = np.arange(len(pf)) - np.repeat(np.cumsum(counts[2]) - counts[2], counts[2])
        table = np.concatenate([b.facets for b in spec.blocks if b.kind == "polyhedral"])
        k = np.cumsum(K)[I[pf]] - K[I[pf]] + local
        c, dd = table[k, 0], table[k, 1]
        rows = r_fac[pf] + local
        _capacity(out, rows, pf, q)
        nz = c != 0.0
        out.term(rows[nz], q.u[pf[nz]], 1, c[nz])
        nz = dd != 0.0
        _torsion(out, rows[nz], pf[nz], q, dd[nz], 2, 1)
        if spec.tau_in_friction:
            out.param(rows, q.tau, 5, "b", pf, -1.0)
    if q.any_g0:  # w ≤ κ
        out.term(r_g0[g0], q.w[g0], 0, 1.0)
        out.b(r_g0[g0], 0.0 + q.kappa[g0])
    if q.any_maj:  # e₁ ≥ (x − 1)₊, e₂ ≥ ((t − 1)/3)₊, t = (f_n + δf_n)/f̄
        p, r, x = P[q.maj], r_maj[q.maj], q.x[q.maj]
        out.term(r, x + 1, 0, -1.0)
        out.term(r, x, 1, 1.0)
        out.b(r, 1.0)
        out.term(r + 1, x + 1, 0, -1.0)
        out.term(r + 2, x + 2, 0, -1.0)
        out.param(r + 2, q.fn[p], 1, "finv", p, 1.0 / 3.0)
        out.b(r + 2, 0.0 + 1.0 / 3.0)
        out.b_param(r + 2, 1, "finv", p, -q.dn[p] / 3.0)
        out.term(r + 3, x + 2, 0, -1.0)
    if q.any_lin:  # ℓ = (t − 1)/3 as two rows
        p, r, ell = P[q.lin], r_lin[q.lin], q.ell[q.lin]
        for k, sign in enumerate((1.0, -1.0)):
            out.term(r + k, ell, 0, sign)
            out.param(r + k, q.fn[p], 1, "finv", p, -sign / 3.0)
            out.b(r + k, 0.0 + -sign / 3.0)
            out.b_param(r + k, 1, "finv", p, sign * q.dn[p] / 3.0)


def cone_rows(out: Entries, spec: ProblemSpec, q: _Pairs) -> None:
    """Second-order cones of every pair (and the majorisation's), then the power cones."""
    P, J, start = q.P, q.J, q.start
    counts = [np.full(len(P), 3), q.ellipse.astype(int), 11 * q.maj]
    r0, r_ell, r_maj = _laid_out(out, counts)
    # (u, f_t + δf_t) or (a D + b τ, f_t + δf_t[, A (m_n + δm_n)])
    if q.any_poly:
        out.term(r0[q.poly], q.u[q.poly], 0, -1.0)
    if not q.all_poly:
        other = ~q.poly
        _capacity(out, r0[other], P[other], q)
        if spec.tau_in_friction:
            out.param(r0[other], q.tau, 1, "b", P[other], -1.0)
    for k in (0, 1):
        out.term(r0 + 1 + k, start + k, 0, -1.0)
        out.b(r0 + 1 + k, 0.0 + spec.deltas[J, start + k])
    if q.any_ellipse:
        soft = q.ellipse & (q.maj | q.lin)
        _torsion(out, r_ell[soft], P[soft], q, -1.0, 0, 0)
        plain = q.ellipse & ~(q.maj | q.lin)
        out.param(r_ell[plain], q.mn[plain], 0, "A", P[plain], -1.0)
        out.b_param(r_ell[plain], 0, "A", P[plain], q.dm[plain])
    if q.any_maj:  # q ≥ e₁² + e₂² + z²: (q + 1, q − 1, 2e₁, 2e₂, 2z) ∈ SOC(5)
        p, r, x = P[q.maj], r_maj[q.maj], q.x[q.maj]
        for k, value in enumerate((1.0, -1.0)):
            out.term(r + k, x + 3, 0, -1.0)
            out.b(r + k, 0.0 + value)
        out.term(r + 2, x + 1, 0, -2.0)
        out.term(r + 3, x + 2, 0, -2.0)
        # 2z = 2 Ā (m_n + δm_n − m̄_j) / θ, m̄_j the anchor's moment in this scenario
        out.param(r + 4, q.mn[p], 0, "Aot", p, -2.0)
        out.b_param(r + 4, 0, "Aot", p, 2.0 * q.dm[p])
        out.b_param(r + 4, 1, "Amot", p, -2.0)
        # x ≥ t^(−1/3) ⟺ x³ t ≥ 1 ⟺ s² ≤ x t and x s ≥ 1 (s ≥ 0): two rotated SOC(3),
        # (x + t, x − t, 2s) and (x + s, x − s, 2); symmetric cones, where a power cone
        # would send Clarabel down its slower non-symmetric path
        for k, sign in ((5, -1.0), (6, 1.0)):
            out.term(r + k, x, 0, -1.0)
            out.param(r + k, q.fn[p], 1, "finv", p, sign)
            out.b_param(r + k, 0, "finv", p, -sign * q.dn[p])
        out.term(r + 7, x + 4, 0, -2.0)
        for k, sign in ((8, -1.0), (9, 1.0)):
            out.term(r + k, x, 0, -1.0)
            out.term(r + k, x + 4, 1, sign)
        out.b(r + 10, 2.0)
    per_scenario: list[tuple] = []
    for blk in spec.blocks:
        per_scenario.append(("soc", 4 if blk.kind == "ellipse" else 3))
        if spec.majorized(blk):
            per_scenario += [("soc", 5), ("soc", 3), ("soc", 3)]
    out.cones += per_scenario * spec.n_scenarios

    # w ≤ κ f_n^γ as (c₁ f_n, c₂, w) ∈ PowerCone(γ) with c₁^γ c₂^(1−γ) = κ; c₁ = κ / f₀^(1−γ),
    # c₂ = κ f₀^γ put all three entries on the scale of the capacity at f₀ (an unscaled
    # (f_n, 1, w/κ) stalls Clarabel on some grasps)
    powered = [b for b in spec.blocks if 0.0 < b.gamma < 1.0]
    if powered:
        f0 = spec.max_normal if np.isfinite(spec.max_normal) else max(1.0, spec.min_normal)
        c1 = np.array([b.kappa / f0 ** (1.0 - b.gamma) for b in spec.blocks])[q.I]
        c2 = np.array([b.kappa * f0**b.gamma for b in spec.blocks])[q.I]
        pw = q.power & (spec.gamma[q.I] > 0.0)
        r = out.rows(3 * int(pw.sum())) + 3 * np.arange(int(pw.sum()))
        out.term(r, q.fn[pw], 0, -c1[pw])
        out.b(r, 0.0 + c1[pw] * q.dn[pw])
        out.b(r + 1, 0.0 + c2[pw])
        out.term(r + 2, q.w[pw], 0, -1.0)
        out.cones += [("pow", 3, b.gamma) for b in powered] * spec.n_scenarios


def bound_rows(out: Entries, spec: ProblemSpec, q: _Pairs) -> None:
    """The grasp matrix (ZeroCone(6)), then per contact f_n ≥ f_min, f_n ≤ f_max, f_n ≤ τ
    (norm "max"), and the joint-torque rows ±r·f ≤ limit."""
    m, n = spec.m, spec.n_contacts
    # every entry of G is stored (zeros too): its pattern is then the layout's, not the grasp's
    rows, cc = np.divmod(np.arange(6 * m), m)
    out.matrix(1, out.rows(6) + rows, cc, spec.grasp.G.ravel().astype(float), rows * m + cc)
    out.cones.append(("zero", 6))
    per = 1 + int(spec.has_max_normal) + int(spec.norm == "max")
    r = out.rows(per * n) + per * np.arange(n)
    fn = spec.normal_index
    out.term(r, fn, 0, -1.0)
    out.b(r, 0.0 + -spec.min_normal)
    if spec.has_max_normal:
        r = r + 1
        out.term(r, fn, 0, 1.0)
        out.b(r, 0.0 + spec.max_normal)
    if spec.norm == "max":
        r = r + 1
        out.term(r, fn, 0, 1.0)
        out.term(r, q.tau, 1, -1.0)
    if spec.use_torque and len(spec.torque_limits):
        T = np.vstack([spec.torque_rows, -spec.torque_rows])
        tr, tc = np.nonzero(torque_pattern(spec))
        first = out.rows(T.shape[0])
        out.matrix(2, first + tr, tc, T[tr, tc], tr * m + tc)
        out.b(first + np.arange(T.shape[0]),
              np.concatenate([spec.torque_limits, spec.torque_limits]))


@dataclass
class Built:
    """The rows as arrays: A in CSC (``data``, ``indices``, ``indptr``, ``shape``), ``b``,
    ``cones``; the parameter entries (positions in data, kind, j, i, coefficient) and rhs
    terms (row, kind, j, i, coefficient) in the rows' order; per tag (1: G, 2: joint
    torques) the grasp's entries (positions in data, src)."""

    data: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    shape: tuple[int, int]
    b: np.ndarray
    cones: list[tuple]
    entries: tuple[np.ndarray, ...]
    terms: tuple[np.ndarray, ...]
    grasp: dict[int, tuple[np.ndarray, np.ndarray]]


def build(spec: ProblemSpec, cols: Columns) -> Built:
    """Every row of ``spec``'s program in standard form (see the module docstring)."""
    out, q, n = Entries(), _Pairs(spec, cols), spec.n_contacts
    bound_rows(out, spec, q)
    friction_rows(out, spec, q)
    out.cones.insert(1, ("nonneg", out.n_rows - 6))
    cone_rows(out, spec, q)

    rows_, col_, place_, value_, kind_, pair_, coef_, tag_, _ = zip(*out.parts, strict=True)
    counts = [len(r) for r in rows_]
    row = np.concatenate(rows_)
    col = _spread(list(col_), counts, int)
    value = _spread(list(value_), counts, float)
    kind = np.repeat(np.array(kind_), counts)
    tag = np.repeat(np.array(tag_), counts)
    in_row = row * _PLACES + _spread(list(place_), counts, int)  # the rows' order of entries
    order = np.argsort(col * (out.n_rows * _PLACES) + in_row, kind="stable")  # CSC order
    pos = np.empty_like(order)
    pos[order] = np.arange(len(order))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(col, minlength=cols.n))])
    b = np.zeros(out.n_rows)
    for rows, values in out.const:
        b[rows] = values
    par = np.flatnonzero(kind >= 0)
    par = par[np.argsort(in_row[par], kind="stable")]
    pairs = _spread(list(pair_), counts, int)[par]
    entries = (pos[par], kind[par], pairs // n, pairs % n, _spread(list(coef_), counts, float)[par])
    t_rows, t_place, t_kind, t_pair, t_coef = zip(*out.rhs, strict=True) if out.rhs else \
        ((), (), (), (), ())
    t_counts = [len(r) for r in t_rows]
    t_row = np.concatenate(t_rows) if t_rows else np.zeros(0, dtype=int)
    o = np.argsort(t_row * _PLACES + _spread(list(t_place), t_counts, int), kind="stable")
    t_pair_ = _spread(list(t_pair), t_counts, int)[o]
    terms = (t_row[o], np.repeat(np.array(t_kind, dtype=int), t_counts)[o], t_pair_ // n,
             t_pair_ % n, _spread(list(t_coef), t_counts, float)[o])
    grasp = {}
    for t in (1, 2):
        sel = np.flatnonzero(tag == t)
        if len(sel):
            src = np.concatenate([p[8] for p in out.parts if p[7] == t])
            grasp[t] = (pos[sel], src)  # (added in row-major order: already the rows' order)
    return Built(value[order], row[order], indptr, (out.n_rows, cols.n), b, out.cones,
                 entries, terms, grasp)
