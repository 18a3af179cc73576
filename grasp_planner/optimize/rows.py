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

from grasp_planner.optimize.entries import Built, Entries, finish
from grasp_planner.optimize.spec import ProblemSpec, torque_pattern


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
    # per contact, how many columns of each kind (u, v, ℓ, x…s, w): (n, 5), pair-major
    has = np.column_stack([poly, poly | maj | lin, lin, 5 * maj, spec.gamma < 1.0]).astype(int)
    if S > 1:
        has = np.tile(has, (S, 1))
    flat = has.ravel()
    base = spec.m + (1 if spec.has_tau else 0)
    first = np.cumsum(flat)
    col = np.where(flat > 0, base + first - flat, -1).reshape(S, n, 5)
    return Columns(spec.m, spec.m if spec.has_tau else None, col[..., 0], col[..., 1],
                   col[..., 2], col[..., 3], col[..., 4], int(base + first[-1]))


def _soft_kinds(spec: ProblemSpec) -> tuple[np.ndarray, np.ndarray]:
    """Per contact (n,): majorised, linearised (ProblemSpec.majorized / linearized)."""
    var = spec.is_variable_A
    return var & spec.majorize, var & (spec.linearize and not spec.majorize)


class _Pairs:
    """Per pair p = j n + i: the contact's columns in f and the scenario's δf there."""

    def __init__(self, spec: ProblemSpec, cols: Columns):
        S, n = spec.n_scenarios, spec.n_contacts
        maj, lin = _soft_kinds(spec)
        start, mn = spec.state_columns[0], spec.state_columns[3]  # (mn: f_n's for a point)
        poly = ~(spec.is_point | spec.is_ellipse)
        per = [start, mn, maj, lin, poly, spec.is_ellipse, spec.gamma < 1.0, spec.kappa]
        self.P = np.arange(S * n)
        if S == 1:  # (the pairs are the contacts)
            self.J, self.I = np.zeros(n, dtype=int), self.P
        else:
            self.J, self.I = np.divmod(self.P, n)
            per = [np.tile(a, S) for a in per]
        self.start, self.mn, self.maj, self.lin, self.poly, self.ellipse, self.power, \
            self.kappa = per
        self.fn = self.start + 2
        self.dn, self.dm = spec.deltas[self.J, self.fn], spec.deltas[self.J, self.mn]
        self.u, self.v, self.ell = cols.u.ravel(), cols.v.ravel(), cols.ell.ravel()
        self.x, self.w, self.tau = cols.x.ravel(), cols.w.ravel(), cols.tau
        # which kinds occur at all (most programs have few of them)
        kinds = spec.kinds
        self.any_maj, self.any_lin = bool(maj.any()), bool(lin.any())
        self.any_poly, self.any_ellipse = "polyhedral" in kinds, "ellipse" in kinds
        self.all_poly = kinds == {"polyhedral"}
        self.any_power = bool(per[6].any())
        self.any_g0 = bool((spec.gamma == 0.0).any())


def _laid_out(out: Entries, counts: list) -> list:
    """Per kind, each pair's first row of that kind: the rows (reserved here) in order,
    pair-major, the kinds in list order (None: a kind no pair has)."""
    present = [c for c in counts if c is not None]
    if not present:
        return [None] * len(counts)
    total = present[0]
    for c in present[1:]:
        total = total + c
    row = out.rows(int(total.sum())) + np.cumsum(total) - total
    firsts = []
    for c in counts:
        firsts.append(None if c is None else row)
        if c is not None:
            row = row + c
    return firsts


def _select(mask: np.ndarray, *arrays):
    """The arrays at ``mask`` (themselves when the mask is all true)."""
    if mask.all():
        return arrays
    return tuple(a[mask] for a in arrays)


def _capacity(out: Entries, rows, p, q: _Pairs) -> None:
    """−a D(f + δf) at place 0 of the rows, and its rhs part a κ δf_n (γ = 1)."""
    if q.any_power:
        pw = q.power[p]
        out.param(rows[pw], q.w[p[pw]], 0, "a", p[pw], -1.0)
        rows, p = rows[~pw], p[~pw]
    out.param(rows, q.fn[p], 0, "a", p, -q.kappa[p])
    out.b_param(rows, 0, "a", p, q.kappa[p] * q.dn[p])


def _torsion(out: Entries, rows, p, scale, q: _Pairs, place: int, rhs_place: int) -> None:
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
    any_v = q.any_poly or q.any_maj or q.any_lin
    counts = [(J > 0).astype(int) if spec.n_scenarios > 1 else None,
              2 * has_v if any_v else None, K[I] if q.any_poly else None,
              g0.astype(int) if q.any_g0 else None, 4 * q.maj if q.any_maj else None,
              2 * q.lin if q.any_lin else None]
    r_dist, r_v, r_fac, r_g0, r_maj, r_lin = _laid_out(out, counts)

    d = J > 0  # disturbed f_n + δf_n ≥ f_min
    if spec.n_scenarios > 1:
        out.term(r_dist[d], q.fn[d], 0, -1.0)
        out.b(r_dist[d], -spec.min_normal + q.dn[d])
    if any_v:
        # v ≥ A |m_n + δm_n| in newtons: A (up to ~10⁴ 1/m) multiplies m_n here rather
        # than v in the facets, so the rows' residuals are not amplified by A
        p, v, dm, mn, rv = _select(has_v, P, q.v, q.dm, q.mn, r_v)
        for k, sign in enumerate((1.0, -1.0)):
            rows = rv + k
            out.param(rows, mn, 0, "A", p, sign)
            out.term(rows, v, 1, -1.0)
            out.b_param(rows, 0, "A", p, -sign * dm)
    if q.any_poly:  # the facets c_k u + d_k v ≤ a D + b τ: K_i rows per pair
        table = np.concatenate([b.facets for b in spec.blocks if b.kind == "polyhedral"])
        if K.max() == 1:  # (one facet per polyhedral contact: no expansion)
            pf, rows, If = _select(q.poly, P, r_fac, I)
            k = np.cumsum(K)[If] - 1
        else:
            Kp = K[I]
            pf = np.repeat(P, Kp)
            local = np.arange(len(pf)) - np.repeat(np.cumsum(Kp) - Kp, Kp)
            k = np.cumsum(K)[I[pf]] - K[I[pf]] + local
            rows = r_fac[pf] + local
        c, dd = table[k, 0], table[k, 1]
        _capacity(out, rows, pf, q)
        r, p, cc = _select(c != 0.0, rows, pf, c)
        out.term(r, q.u[p], 1, cc)
        r, p, d = _select(dd != 0.0, rows, pf, dd)
        _torsion(out, r, p, d, q, 2, 1)
        if spec.tau_in_friction:
            out.param(rows, np.full(len(rows), q.tau), 5, "b", pf, -1.0)
    if q.any_g0:  # w ≤ κ
        out.term(r_g0[g0], q.w[g0], 0, 1.0)
        out.b(r_g0[g0], q.kappa[g0])
    if q.any_maj:  # e₁ ≥ (x − 1)₊, e₂ ≥ ((t − 1)/3)₊, t = (f_n + δf_n)/f̄
        p, r, x = P[q.maj], r_maj[q.maj], q.x[q.maj]
        out.term(r, x + 1, 0, -1.0)
        out.term(r, x, 1, 1.0)
        out.b(r, 1.0)
        out.term(r + 1, x + 1, 0, -1.0)
        out.term(r + 2, x + 2, 0, -1.0)
        out.param(r + 2, q.fn[p], 1, "finv", p, 1.0 / 3.0)
        out.b(r + 2, 1.0 / 3.0)
        out.b_param(r + 2, 1, "finv", p, -q.dn[p] / 3.0)
        out.term(r + 3, x + 2, 0, -1.0)
    if q.any_lin:  # ℓ = (t − 1)/3 as two rows
        p, r, ell = P[q.lin], r_lin[q.lin], q.ell[q.lin]
        for k, sign in enumerate((1.0, -1.0)):
            out.term(r + k, ell, 0, sign)
            out.param(r + k, q.fn[p], 1, "finv", p, -sign / 3.0)
            out.b(r + k, -sign / 3.0)
            out.b_param(r + k, 1, "finv", p, sign * q.dn[p] / 3.0)


def cone_rows(out: Entries, spec: ProblemSpec, q: _Pairs) -> None:
    """Second-order cones of every pair (and the majorisation's), then the power cones."""
    P, J, start = q.P, q.J, q.start
    counts = [np.full(len(P), 3), q.ellipse.astype(int) if q.any_ellipse else None,
              11 * q.maj if q.any_maj else None]
    r0, r_ell, r_maj = _laid_out(out, counts)
    # (u, f_t + δf_t) or (a D + b τ, f_t + δf_t[, A (m_n + δm_n)])
    if q.any_poly:
        r, u = _select(q.poly, r0, q.u)
        out.term(r, u, 0, -1.0)
    if not q.all_poly:
        other = ~q.poly
        _capacity(out, r0[other], P[other], q)
        if spec.tau_in_friction:
            out.param(r0[other], np.full(int(other.sum()), q.tau), 1, "b", P[other],
                      -1.0)
    for k in (0, 1):
        out.term(r0 + 1 + k, start + k, 0, -1.0)
        out.b(r0 + 1 + k, spec.deltas[J, start + k])
    if q.any_ellipse:
        soft = q.ellipse & (q.maj | q.lin)
        _torsion(out, r_ell[soft], P[soft], -1.0, q, 0, 0)
        plain = q.ellipse & ~(q.maj | q.lin)
        out.param(r_ell[plain], q.mn[plain], 0, "A", P[plain], -1.0)
        out.b_param(r_ell[plain], 0, "A", P[plain], q.dm[plain])
    if q.any_maj:  # q ≥ e₁² + e₂² + z²: (q + 1, q − 1, 2e₁, 2e₂, 2z) ∈ SOC(5)
        p, r, x = P[q.maj], r_maj[q.maj], q.x[q.maj]
        for k, value in enumerate((1.0, -1.0)):
            out.term(r + k, x + 3, 0, -1.0)
            out.b(r + k, value)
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
        out.b(r, c1[pw] * q.dn[pw])
        out.b(r + 1, c2[pw])
        out.term(r + 2, q.w[pw], 0, -1.0)
        out.cones += [("pow", 3, b.gamma) for b in powered] * spec.n_scenarios


def bound_rows(out: Entries, spec: ProblemSpec, q: _Pairs) -> None:
    """The grasp matrix (ZeroCone(6)), then per contact f_n ≥ f_min, f_n ≤ f_max, f_n ≤ τ
    (norm "max"), and the joint-torque rows ±r·f ≤ limit."""
    m, n = spec.m, spec.n_contacts
    # every entry of G is stored (zeros too): its pattern is then the layout's, not the grasp's
    src = np.arange(6 * m)
    rows, cc = np.divmod(src, m)
    out.matrix(1, out.rows(6) + rows, cc, spec.grasp.G.astype(float, copy=False).ravel(), src)
    out.cones.append(("zero", 6))
    per = 1 + int(spec.has_max_normal) + int(spec.norm == "max")
    r = out.rows(per * n) + per * np.arange(n)
    fn = spec.normal_index
    out.term(r, fn, 0, -1.0)
    out.b(r, -spec.min_normal)
    if spec.has_max_normal:
        r = r + 1
        out.term(r, fn, 0, 1.0)
        out.b(r, spec.max_normal)
    if spec.norm == "max":
        r = r + 1
        out.term(r, fn, 0, 1.0)
        out.term(r, np.full(n, q.tau), 1, -1.0)
    if spec.use_torque and len(spec.torque_limits):
        T = np.vstack([spec.torque_rows, -spec.torque_rows])
        tr, tc = np.nonzero(torque_pattern(spec))
        first = out.rows(T.shape[0])
        out.matrix(2, first + tr, tc, T[tr, tc], tr * m + tc)
        out.b(first + np.arange(T.shape[0]),
              np.concatenate([spec.torque_limits, spec.torque_limits]))


def build(spec: ProblemSpec, cols: Columns) -> Built:
    """Every row of ``spec``'s program in standard form (see the module docstring)."""
    out, q, n = Entries(), _Pairs(spec, cols), spec.n_contacts
    bound_rows(out, spec, q)
    friction_rows(out, spec, q)
    out.cones.insert(1, ("nonneg", out.n_rows - 6))
    cone_rows(out, spec, q)

    return finish(out, cols.n, n)
