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

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from grasp_planner.errors import check_array
from grasp_planner.mechanics.grasp import Grasp
from grasp_planner.numerics.conic import CscMatrix
from grasp_planner.optimize.entries import KINDS as _KINDS
from grasp_planner.optimize.rows import Columns, build, columns
from grasp_planner.optimize.spec import Parameters, ProblemSpec, initial_parameters, make_spec


class VariableLayout:
    """Where each quantity lives in x: ``forces`` slice, ``tau`` index (or None), ``n``
    columns, and per auxiliary variable a dict (j, i) → column: ``u``, ``v``, ``w``, ``x``,
    ``e1``, ``e2``, ``q``, ``s``, ``ell`` (made from the column arrays on first use)."""

    AUX = ("u", "v", "w", "x", "e1", "e2", "q", "s", "ell")

    def __init__(self, cols: Columns):
        self.forces, self.tau, self.n = slice(0, cols.m), cols.tau, cols.n
        self._cols = cols

    def _table(self, arr: np.ndarray, offset: int = 0) -> dict[tuple[int, int], int]:
        js, i_s = np.nonzero(arr >= 0)
        return dict(zip(zip(js.tolist(), i_s.tolist(), strict=True),
                        (arr[js, i_s] + offset).tolist(), strict=True))

    @cached_property
    def u(self) -> dict[tuple[int, int], int]:
        return self._table(self._cols.u)

    @cached_property
    def v(self) -> dict[tuple[int, int], int]:
        return self._table(self._cols.v)

    @cached_property
    def w(self) -> dict[tuple[int, int], int]:
        return self._table(self._cols.w)

    @cached_property
    def ell(self) -> dict[tuple[int, int], int]:
        return self._table(self._cols.ell)

    @cached_property
    def x(self) -> dict[tuple[int, int], int]:
        return self._table(self._cols.x)

    @cached_property
    def e1(self) -> dict[tuple[int, int], int]:
        return self._table(self._cols.x, 1)

    @cached_property
    def e2(self) -> dict[tuple[int, int], int]:
        return self._table(self._cols.x, 2)

    @cached_property
    def q(self) -> dict[tuple[int, int], int]:
        return self._table(self._cols.x, 3)

    @cached_property
    def s(self) -> dict[tuple[int, int], int]:
        return self._table(self._cols.x, 4)

    def names(self) -> list[str]:
        """A readable name per variable, e.g. ``f[3]``, ``tau``, ``u[j=0,i=2]``."""
        out = [f"f[{k}]" for k in range(self.forces.stop)] + [""] * (self.n - self.forces.stop)
        if self.tau is not None:
            out[self.tau] = "tau"
        for label in self.AUX:
            for (j, i), k in getattr(self, label).items():
                out[k] = f"{label}[j={j},i={i}]"
        return out


def _same(x: np.ndarray, y: np.ndarray) -> bool:
    """Whether two parameter arrays hold the same numbers: the same object, or the same
    shape and equal values (np.array_equal's test, without its input conversion)."""
    return x is y or (x.shape == y.shape and bool((x == y).all()))


#: what :meth:`ForceProblem.set_parameters` returns when nothing changed (no positions, no rows)
_NOTHING = (np.zeros(0, dtype=int), np.zeros(0, dtype=int))
_NOTHING[0].flags.writeable = _NOTHING[1].flags.writeable = False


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
        # every parameter value by kind, scenario and contact (kind, j, i), and the same
        # array flat: each entry and b term reads its parameter by one flat index
        self._stack = np.empty((len(_KINDS),) + params.A.shape)
        self._flat = self._stack.reshape(-1)  # a view (the stack is contiguous)
        # the kinds beyond a and b this program reads (the others are never written: a
        # fixed-A program reads only A, the model program no θ, m̄): the plain ones as
        # (kind, Parameters field), and whether A/θ and A m̄/θ are read
        read = np.zeros(len(_KINDS), dtype=bool)
        read[s.entry_kind] = read[s.term_kind] = True
        self._plain = tuple((k, key) for key, k in _KINDS.items()
                            if key in ("A", "theta", "finv", "ybar") and read[k])
        self._derived = bool(read[_KINDS["Aot"]] or read[_KINDS["Amot"]])
        self._all = self._writes(np.ones(len(s.entry_pos), dtype=bool),
                                 s.parameter_rows)

    def _writes(self, entries: np.ndarray, rows: np.ndarray) -> tuple:
        """What one kind of rewrite touches: the selected ``entries`` (bool mask) of A and
        all the terms of the b ``rows``, as (positions in A.data, how many entries, b rows,
        their constant part, each term's place in ``rows``, the coefficients and flat
        sources of the entries followed by the terms, whether a kind beyond a and b is
        read)."""
        s, shape = self.slots, self._stack.shape
        holds = np.zeros(len(s.b_const) + 1, dtype=bool)
        holds[rows] = True
        terms = holds[s.term_row]
        kinds = np.concatenate([s.entry_kind[entries], s.term_kind[terms]])
        src = np.concatenate([
            np.ravel_multi_index((s.entry_kind, s.entry_j, s.entry_i), shape)[entries],
            np.ravel_multi_index((s.term_kind, s.term_j, s.term_i), shape)[terms]])
        pos = s.entry_pos[entries]
        return (pos, len(pos), rows, s.b_const[rows], np.searchsorted(rows, s.term_row[terms]),
                np.concatenate([s.entry_coef[entries], s.term_coef[terms]]), src,
                bool(len(kinds) and kinds.max() > _KINDS["b"]))

    # what only some programs need is derived on first use (a new layout solved once
    # never rewrites a and b alone, nor another grasp's numbers)
    @cached_property
    def _ab(self) -> tuple:
        """The entries and b rows that hold a or b only: a Dinkelbach step changes just
        those, so it rewrites (and hands the solver) only them (:meth:`_writes`)."""
        s = self.slots
        return self._writes(s.entry_kind <= _KINDS["b"],
                            _unique(s.term_row[s.term_kind <= _KINDS["b"]]))

    @cached_property
    def _grasp_slots(self) -> tuple:
        """(positions of G and Jᵀ entries in A.data, torque sources as index into the Jᵀ
        rows (r, m), their signs)."""
        s, size = self.slots, self.spec.torque_rows.size
        t_src = s.torque[1] % size if size else s.torque[1]
        t_sign = np.where(s.torque[1] >= size, -1.0, 1.0)
        return np.concatenate([s.G[0], s.torque[0]]), t_src, t_sign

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

        With ``changed_only``, parameters equal to the current ones (array by array: the
        same object or equal values) write nothing and return two empty arrays; when only
        a and b differ (A and the anchor equal) only the a and b entries are rewritten.
        """
        old, self.params = self.params, params
        # A and the anchor first: after a new anchor (the common case) A already differs,
        # which settles it with one comparison
        if changed_only and all(_same(getattr(params, k), getattr(old, k))
                                for k in Parameters.KEYS[2:]):
            if _same(params.capacity_scale, old.capacity_scale) and _same(params.tau_coef,
                                                                          old.tau_coef):
                return _NOTHING
            pos, n_entries, rows, const, local, coef, src, needs_all = self._ab
        else:
            pos, n_entries, rows, const, local, coef, src, _ = self._all
            needs_all = True
        stack = self._stack  # preallocated: (kind, j, i)
        stack[0], stack[1] = params.capacity_scale, params.tau_coef
        if needs_all:
            for k, key in self._plain:
                stack[k] = getattr(params, key)
            if self._derived:
                np.divide(params.A, params.theta, out=stack[6])
                np.multiply(stack[6], params.mbar, out=stack[7])
        # every entry's and term's value, coefficient × parameter, in one gather
        value = coef * self._flat[src]
        self.csc.data[pos] = value[:n_entries]
        self.b[rows] = const + np.bincount(local, value[n_entries:], minlength=len(rows))
        return pos, rows

    def set_load(self, w_ext: ArrayLike) -> None:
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
        written, t_src, t_sign = self._grasp_slots
        self.csc.data[gpos] = spec.grasp.G.ravel()[gsrc]
        if len(tpos):
            self.csc.data[tpos] = t_sign * spec.torque_rows.ravel()[t_src]
        return written

    def forces_of(self, x: np.ndarray) -> np.ndarray:
        """The stacked forces f (m,) of a solution vector x."""
        return np.asarray(x, dtype=float)[self.layout.forces].copy()

    def tau_of(self, x: np.ndarray) -> float:
        """τ of a solution vector x (nan if the problem has no τ)."""
        return float(x[self.layout.tau]) if self.layout.tau is not None else float("nan")


def assemble(spec: ProblemSpec, params: Parameters, w_ext) -> ForceProblem:
    """Write ``spec`` in standard form with ``params`` and the load ``w_ext`` (6,).

    The rows are written per row kind for all scenarios and contacts at once
    (:mod:`~grasp_planner.optimize.rows`).
    """
    cols = columns(spec)
    built = build(spec, cols)
    # (data, indices, indptr) as built: explicit zeros (parameters at 0) stay stored
    A = CscMatrix(built.data, built.indices, built.indptr, built.shape)
    q = np.zeros(cols.n)
    if cols.tau is not None:
        q[cols.tau] = 1.0
    else:
        q[spec.normal_index] = 1.0
    empty = (np.zeros(0, dtype=int), np.zeros(0, dtype=int))
    e, t = built.entries, built.terms
    slots = ParameterSlots(
        entry_pos=e[0], entry_kind=e[1], entry_j=e[2], entry_i=e[3], entry_coef=e[4],
        term_row=t[0], term_kind=t[1], term_j=t[2], term_i=t[3], term_coef=t[4],
        b_const=built.b, G=built.grasp[1], torque=built.grasp.get(2, empty))
    problem = ForceProblem(spec, params, q, A, built.cones, VariableLayout(cols), slots)
    problem.set_parameters(params, changed_only=False)
    problem.set_load(w_ext)
    return problem


def build_force_problem(grasp: Grasp, model: str = "linear", objective: str = "min_alpha", *,
                        alpha_target: float = 1.0, norm: str = "sum",
                        disturbances: ArrayLike | None = None,
                        sensitivity: ArrayLike | None = None, n_facets: int = 16,
                        w_ext: ArrayLike | None = None) -> ForceProblem:
    """The force program of ``grasp`` at its first solve's parameters, in standard form.

    For ``min_alpha`` this is the Dinkelbach method's first (max-margin) step; the
    solver then rewrites a, b (and A for soft contacts) in place. Options as
    :func:`~grasp_planner.optimize.optimize_forces`.
    """
    spec = make_spec(grasp, model, objective, alpha_target=alpha_target, norm=norm,
                     disturbances=disturbances, sensitivity=sensitivity, n_facets=n_facets)
    return assemble(spec, initial_parameters(spec),
                    grasp.w_ext if w_ext is None else check_array("w_ext", w_ext, (6,)))
