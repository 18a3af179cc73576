"""A lower bound on a first-order model program's optimum without solving it: dual repair.

The refinement (:mod:`~grasp_planner.optimize.refine`) proves an anchor f̄ stationary by
showing that the model program P(f̄) — the first-order model of the torsion term at f̄, see
:mod:`~grasp_planner.optimize.spec` — cannot improve on f̄'s own value by more than the
solver's noise. Solving P(f̄) proves it; so does any point of P(f̄)'s dual with an objective
that high, by weak duality. For P in Clarabel's form (min qᵀx s.t. Ax + s = b, s ∈ K), every
z ∈ K* with Aᵀz + q = 0 gives

    qᵀx = −bᵀz + zᵀs ≥ −bᵀz   for every feasible x.

The anchor f̄ is the answer of the previous model program P(f̄₀), which differs from P(f̄)
only in the parameters of the linearised contacts (Ā, 1/f̄_n, ȳ), so the previous solve's
dual z₀ almost satisfies Aᵀz + q = 0: its residual r = Aᵀz₀ + q sits in those contacts'
m_n, ℓ and f_n columns. :class:`DualRepair` removes it by changing the duals of rows that
only those columns touch, per linearised contact:

- ℓ column: the two rows of ℓ = (f_n/f̄_n − 1)/3 (coefficients ±1 on ℓ);
- m_n column: the rows v ≥ ±Ā m_n (coefficients ±Ā on m_n, −1 on v), changed in opposite
  directions so that v's column keeps its balance;
- f_n column (what the ℓ rows' change adds, and the 1/f̄_n change): the bound rows
  f_n ≥ f_min, f_n ≤ f_max.

The repaired z must still lie in K* (the changed nonnegative duals ≥ 0; the second-order
cone duals are untouched, and checked), and its residual r = Aᵀz + q is recomputed from
the matrix. It is not exactly 0 (floating point, and the last solve's own dual residual),
so what holds is qᵀx ≥ −bᵀz + rᵀx: the bound is proven up to rᵀx, with ‖r‖∞ required to
be at most tol · max(1, ‖q‖∞, max_j Σ_i |A_ij z_i|) — a dual residual of the size a
Clarabel solve declared solved leaves in its own optimum (the tests compare the bounds
with the optimum cvxpy finds). Anything else (a program with power cones or disturbance
scenarios, a residual elsewhere) gives no bound, and the caller solves P(f̄).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from grasp_planner.optimize.entries import KINDS
from grasp_planner.optimize.problem import ForceProblem


class DualRepair:
    """Lower bounds on the optimum of ``problem`` as its arrays now stand, from a dual point
    of the same program with other parameters (see the module docstring)."""

    def __init__(self, problem: ForceProblem):
        self.problem = problem

    @cached_property
    def _plan(self) -> tuple | None:
        """Index arrays of the repair (the layout's: fixed for every grasp), or None if this
        program is not one the repair covers."""
        p, spec = self.problem, self.problem.spec
        kinds = [c[0] for c in p.cones]
        if (spec.n_scenarios != 1 or not spec.linearize or "pow" in kinds
                or kinds[:2] != ["zero", "nonneg"] or set(kinds[2:]) - {"soc"}):
            return None
        csc, n_zero, n_nonneg = p.csc, p.cones[0][1], p.cones[1][1]
        rows, cols = csc.indices, np.repeat(np.arange(csc.shape[1]), np.diff(csc.indptr))
        s = p.slots
        ell_cols = np.asarray(p.layout._cols.ell)[0]
        lin = np.flatnonzero(ell_cols >= 0)  # the linearised contacts
        if len(lin) == 0:
            return None

        def entries(kind: str, sign: float) -> np.ndarray:
            """Per linearised contact, the position in A.data of its entry of ``kind`` with
            a coefficient of this sign."""
            pos = np.full(len(lin), -1)
            for k, i in enumerate(lin):
                hit = s.entry_pos[(s.entry_kind == KINDS[kind]) & (s.entry_i == i)
                                  & (np.sign(s.entry_coef) == sign)]
                if len(hit) != 1:
                    return np.zeros(0, dtype=int)
                pos[k] = hit[0]
            return pos

        v_up, v_dn = entries("A", 1.0), entries("A", -1.0)  # v ≥ ±Ā m_n: the m_n entries
        l_up, l_dn = entries("finv", -1.0), entries("finv", 1.0)  # ℓ ≷ (t − 1)/3: f_n entries
        if min(len(v_up), len(v_dn), len(l_up), len(l_dn)) == 0:
            return None
        fn_cols = spec.normal_index[lin]
        # the bound rows: nonnegative rows whose one entry is ∓1 in f_n's column
        count = np.bincount(rows, minlength=csc.shape[0])
        single = (count[rows] == 1) & (rows >= n_zero) & (rows < n_zero + n_nonneg)
        low, high = np.full(len(lin), -1), np.full(len(lin), -1)
        for k, c in enumerate(fn_cols):
            for where, value in ((low, -1.0), (high, 1.0)):
                hit = rows[single & (cols == c) & (csc.data == value)]
                if len(hit) > 1:
                    return None
                if len(hit):
                    where[k] = hit[0]
        if (low < 0).any():  # (every contact has f_n ≥ f_min)
            return None
        changed = np.concatenate([rows[v_up], rows[v_dn], rows[l_up], rows[l_dn], low,
                                  high[high >= 0]])
        if not ((changed >= n_zero) & (changed < n_zero + n_nonneg)).all():
            return None
        soc = [c[1] for c in p.cones[2:]]
        heads = n_zero + n_nonneg + np.concatenate([[0], np.cumsum(soc)[:-1]]).astype(int)
        tails = np.concatenate([np.arange(h + 1, h + k) for h, k in zip(heads, soc,
                                                                        strict=True)])
        owner = np.repeat(np.arange(len(soc)), np.array(soc) - 1)
        all_high = bool((high >= 0).all())
        return (cols, rows, v_up, rows[v_up], rows[v_dn], l_up, l_dn, rows[l_up], rows[l_dn],
                ell_cols[lin], spec.state_columns[3][lin], fn_cols, low,
                high if all_high else high[high >= 0], None if all_high else high >= 0,
                slice(n_zero, n_zero + n_nonneg), heads, tails, owner,
                max(1.0, float(np.abs(p.q).max())))

    def bound(self, z, tol: float) -> float | None:
        """A lower bound on the optimum of the program now in the arrays, or None.

        ``z`` (rows,): the dual of a solve of the same program with other parameters of its
        linearised contacts; ``tol``: the solver's feasibility tolerance (the repaired dual's
        residual must meet it relative to max(1, ‖q‖∞, max_j Σ_i |A_ij z_i|)).
        """
        plan = self._plan
        if plan is None:
            return None
        (cols, rows, v_up, r_vup, r_vdn, l_up, l_dn, r_lup, r_ldn, ell, mn, fn, low, high,
         has_high, nonneg, heads, tails, owner, q_scale) = plan
        p = self.problem
        data, q = p.csc.data, p.q
        z = np.array(z, dtype=float)
        r = q + np.bincount(cols, data * z[rows], minlength=len(q))
        # ℓ: z_up − z_dn must take up ℓ's residual; the f_n entries of these rows then move
        d_ell = -r[ell]
        up, dn = np.maximum(d_ell, 0.0), np.maximum(-d_ell, 0.0)
        z[r_lup] += up
        z[r_ldn] += dn
        r_fn = r[fn] + data[l_up] * up + data[l_dn] * dn
        # m_n: opposite changes on v ≥ ±Ā m_n leave v's column as it was
        A = data[v_up]
        if not A.min() > 0.0:
            return None
        d_m = r[mn] / (-2.0 * A)
        z[r_vup] += d_m
        z[r_vdn] -= d_m
        # f_n: z_high − z_low must grow by −r_fn; the new difference goes on one of the rows
        if has_high is None:
            diff = z[high] - z[low] - r_fn
            z[high] = np.maximum(diff, 0.0)
        else:  # (contacts without f_n ≤ f_max: only z_low can take it)
            diff = -z[low] - r_fn
            diff[has_high] += z[high]
            if not (has_high | (diff <= 0.0)).all():
                return None
            z[high] = np.maximum(diff[has_high], 0.0)
        z[low] = np.maximum(-diff, 0.0)
        if z[nonneg].min() < 0.0:
            return None
        if len(heads) and not (z[heads] >= np.sqrt(np.bincount(owner, z[tails] ** 2,
                                                                 minlength=len(heads)))).all():
            return None
        terms = data * z[rows]
        residual = q + np.bincount(cols, terms, minlength=len(q))
        scale = max(q_scale, float(np.bincount(cols, np.abs(terms), minlength=len(q)).max()))
        if np.abs(residual).max() > tol * scale:
            return None
        return float(-(p.b @ z))
