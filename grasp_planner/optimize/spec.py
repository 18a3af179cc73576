"""What a force problem is made of, independent of how it is written for a solver.

A :class:`ProblemSpec` fixes the structure of one convex program (the contacts, the
limit-surface model, the objective, the disturbance scenarios and which bounds are
active); its numbers that change between solves are the :class:`Parameters`
(capacity_scale a, tau_coef b, A) and the load w_ext. Both backends build their
program from a spec, so the same spec solved by Clarabel directly and by cvxpy is a
cross-check of the matrix assembly.

Per scenario j (j = 0 nominal, j ≥ 1 disturbed: f_j = f + δf_j, δf_j = S δw_j) and
contact i, with u = ‖f_t‖, v = |m_n| and capacity D_i(f) = κ_i f_n^γ_i, the
friction constraint is

    N_i(f_j) ≤ a_ji D_i(f_j) + b_ji τ,

    N_i = u                          point contact (Coulomb cone),
    N_i = max_k (c_k u + d_k A_ji v)  polyhedral surface (box, linear, exact facets),
    N_i = ‖(f_l, f_m, A_ji m_n)‖      ellipse,

where A_ji [1/m] is the torsion–shear ratio frozen for this solve and τ the scalar
the objective minimises. N_i / D_i is the slip ratio α of the model (with the
contact's own A(f_n) it is :func:`grasp_planner.mechanics.slip.alpha`).

With ``majorize`` (soft-contact refinement), a Hertz contact's torsion term
A(f_n)|m_n| = x y, x = (f_n / f̄)^(−1/3), y = Ā |m_n|, Ā = A(f̄), is replaced by a convex
upper bound that is exact, with the exact gradient, at the anchor (f̄, m̄) (ȳ = Ā |m̄|):

    x y = y + ȳ (x − 1) + (x − 1)(y − ȳ)
        ≤ y + ȳ (x − 1) + ½ θ (φ(t) + z²),   t = f_n / f̄,  z = Ā (m_n − m̄) / θ,

because |x − 1| ≤ √φ(t) with φ(t) = ((t^(−1/3) − 1)₊)² + ((t − 1)₊ / 3)² (convex; the second
term is the tangent at t = 1 of the concave 1 − t^(−1/3)), ||m| − |m̄|| ≤ |m − m̄| and
AM–GM. In cone form: v ≥ Ā |m_n|, x ≥ t^(−1/3) (x³ t ≥ 1: two rotated SOC(3)),
e₁ ≥ (x − 1)₊, e₂ ≥ ((t − 1)/3)₊, q ≥ e₁² + e₂² + z² (a rotated second-order cone), torsion
term v + ȳ (x − 1) + ½ θ q. Any θ > 0 keeps the bound valid and exact at the anchor, so θ
only sets the curvature and is kept on the scale of the capacity (θ = max(ȳ, θ_min D̄)):
unlike the AM–GM bound ½ (θ x² + y²/θ), tight only for θ = ȳ, it does not degenerate
when the anchor's torsion ȳ tends to 0 (the |m_n| kink, where the optimum often lies).
Every solution of the majorised program satisfies the true criterion.

With ``linearize`` the torsion term is replaced by its first-order model at the anchor,

    A(f_n)|m_n| ≈ Ā |m_n| − ȳ ℓ,   ℓ = (t − 1)/3,

(v ≥ Ā |m_n| as above; ℓ a variable fixed by two linear rows), whose value and directional
derivatives equal the true term's at the anchor, |m_n| kink included. It is neither an upper
nor a lower bound, so its answers are only candidates; but the program is convex with the
cones of a fixed-A program, and its optimum certifies the anchor: if the model cannot
improve on the anchor by more than the solver's noise, no feasible direction improves the
true objective to first order (the anchor is stationary).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from grasp_planner.errors import (
    InputError,
    check_array,
    check_choice,
    check_int,
    check_real,
    check_shape,
)
from grasp_planner.mechanics.grasp import Grasp, check_grasp
from grasp_planner.mechanics.limit_surface import MAX_FACETS, MODELS
from grasp_planner.optimize.blocks import ContactBlock, Parameters, contact_block

OBJECTIVES = ("min_alpha", "max_margin", "min_force", "robust")
SOFT_METHODS = ("refine", "conservative")
NORMS = ("sum", "max")
#: with f_min = 0 the soft contacts' A is evaluated at no less than this normal force [N]
#: (A(0) = inf); with f_min > 0 at no less than f_min, the largest A on the feasible set
A_FLOOR_FORCE = 1e-3


@dataclass
class ProblemSpec:
    """The structure of one force program; see the module docstring.

    ``deltas`` (n_scenarios, m): force offsets δf_j, row 0 zero (the nominal state);
    ``torque_rows`` (r, m) and ``torque_limits`` (r,): the finite rows of |Jᵀ f| ≤ τ_max;
    ``use_max_normal`` / ``use_torque`` / scenario rows can be switched off to diagnose
    infeasibility.
    """

    grasp: Grasp
    model: str
    objective: str
    blocks: list[ContactBlock]
    deltas: np.ndarray
    torque_rows: np.ndarray
    torque_limits: np.ndarray
    min_normal: float
    max_normal: float
    alpha_target: float = 1.0
    norm: str = "sum"
    n_facets: int = 16
    use_max_normal: bool = True
    use_torque: bool = True
    majorize: bool = False
    linearize: bool = False
    disturbances: np.ndarray | None = None
    sensitivity: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.normal_index = np.array([b.fn for b in self.blocks])
        self.kappa = np.array([b.kappa for b in self.blocks])  # the program's (clamped)
        #: each model's own κ (n,), what the verifier judges forces with
        self.true_kappa = np.array([b.true_kappa for b in self.blocks])
        self.gamma = np.array([b.gamma for b in self.blocks])
        start = np.array([b.sl.start for b in self.blocks])
        #: per-contact boolean masks (n,): Coulomb cone, ellipse, A depends on f_n
        self.is_point = np.array([b.kind == "point" for b in self.blocks])
        self.is_ellipse = np.array([b.kind == "ellipse" for b in self.blocks])
        self.is_variable_A = np.array([b.variable_A for b in self.blocks])
        #: every contact's A depends on f_n (the masks by is_variable_A select everything)
        self._all_variable = bool(self.is_variable_A.all())
        #: the set of block kinds present
        self.kinds = frozenset(b.kind for b in self.blocks)
        #: (f_l, f_m, f_n, m_n) column of every contact in f, each (n,) (m_n: f_n's column for
        #: a point contact, whose A_unit is 0)
        self.state_columns = (start, start + 1, start + 2,
                              np.where(self.is_point, start + 2, start + 3))
        self._fn_mn = np.concatenate(self.state_columns[2:])  # (2n,): f_n, then m_n
        #: A at f_n = 1 N (Hertz: A = A_unit f_n^(−1/3)) or the constant A, (n,) [1/m]
        self.A_unit = np.array([b.A_unit for b in self.blocks])
        k = max([len(b.facets) for b in self.blocks] + [1])
        self._facets = np.zeros((self.n_contacts, k, 2))  # padded with (0, 0): u, v ≥ 0
        for b in self.blocks:
            self._facets[b.index, : len(b.facets)] = b.facets
        self._starts = start
        # the blocks' part of layout_key, with the list it was computed from: a spec that
        # shares this list (with_grasp, respec, majorized_copy) shares the key part too
        self._blocks_key = (self.blocks, tuple(
            (b.sl.start, b.sl.stop, b.kind, b.kappa, b.true_kappa, b.gamma, b.variable_A,
             b.A_unit, b.facets.tobytes()) for b in self.blocks))

    def with_grasp(self, grasp: Grasp) -> ProblemSpec:
        """This spec for another grasp with the same contact models (check :func:`layout_key`).

        Everything the grasp gives is taken from it — G, the torque rows and limits, the
        normal-force bounds — so that :func:`layout_key` sees a change of limits.
        """
        rows, lims = _torque_rows(grasp)
        return self._for_grasp(grasp, rows, lims, self.deltas, self.disturbances,
                               self.sensitivity)

    def _for_grasp(self, grasp: Grasp, rows, lims, deltas, W, S) -> ProblemSpec:
        # a shallow copy: the blocks and the per-contact arrays __post_init__ derives from
        # them are shared (the caller guarantees the same contact models)
        out = self._copy()
        out.grasp, out.torque_rows, out.torque_limits = grasp, rows, lims
        out.min_normal = float(grasp.limits.min_normal)
        out.max_normal = float(grasp.limits.max_normal)
        out.deltas, out.disturbances, out.sensitivity = deltas, W, S
        return out

    def same_contacts(self, grasp) -> bool:
        """Whether ``grasp`` has this spec's contact models in order (the blocks carry over).

        Each model is the block's own object or equal to it, so :func:`make_spec` would
        derive the same blocks from it (:func:`contact_block` depends on nothing else).
        """
        blocks = self.blocks
        if len(grasp.contacts) != len(blocks):
            return False
        try:
            return all(c.model is b.model or bool(c.model == b.model)
                       for c, b in zip(grasp.contacts, blocks, strict=True))
        except (TypeError, ValueError):  # a model whose == is not a truth value: not "same"
            return False

    def _copy(self) -> ProblemSpec:
        """A shallow copy (copy.copy, without its generic protocol: once per new grasp)."""
        out = object.__new__(ProblemSpec)
        out.__dict__.update(self.__dict__)
        return out

    def majorized_copy(self) -> ProblemSpec:
        """The same spec with ``majorize`` on (its per-contact arrays shared, not rebuilt)."""
        out = self._copy()
        out.majorize = True
        return out

    def linearized_copy(self) -> ProblemSpec:
        """The same spec with ``linearize`` on (its per-contact arrays shared, not rebuilt)."""
        out = self._copy()
        out.linearize = True
        return out

    @property
    def m(self) -> int:
        return int(self.deltas.shape[1])

    @property
    def n_contacts(self) -> int:
        return len(self.blocks)

    @property
    def n_scenarios(self) -> int:
        return int(self.deltas.shape[0])

    @property
    def tau_in_friction(self) -> bool:
        """Whether τ appears in the friction rows (every objective but min_force)."""
        return self.objective != "min_force"

    @property
    def has_tau(self) -> bool:
        return self.tau_in_friction or self.norm == "max"

    @property
    def A_floor(self) -> float:
        """The least normal force [N] a soft contact's A is evaluated at: f_min, or
        :data:`A_FLOOR_FORCE` when f_min = 0 (A(0) = inf)."""
        return self.min_normal if self.min_normal > 0 else A_FLOOR_FORCE

    @property
    def has_max_normal(self) -> bool:
        return self.use_max_normal and math.isfinite(self.max_normal)

    @property
    def force_unit(self) -> float:
        """S = min(1 N, f_max) [N]: the unit the solver sees forces in (1 N without a limit).

        Clarabel's tolerances are relative above 1 and absolute below, so a program whose
        forces are all far below 1 N is solved as the same program in units of S (all of x
        and b divided by S: A and the cones unchanged). It depends only on f_max, which the
        layout key holds, so a kept solver and a fresh one use the same S.
        """
        return min(1.0, self.max_normal)

    @property
    def variable_A(self) -> bool:
        """Whether any contact's A depends on its normal force."""
        return any(b.variable_A for b in self.blocks)

    def majorized(self, blk: ContactBlock) -> bool:
        """Whether this block's torsion term is majorised (see the module docstring)."""
        return self.majorize and blk.variable_A

    def linearized(self, blk: ContactBlock) -> bool:
        """Whether this block's torsion term is its first-order model (module docstring)."""
        return self.linearize and blk.variable_A and not self.majorize

    def linearization(self, anchor) -> Parameters:
        """The first-order model's parameters at anchor forces (m,) (module docstring).

        Per scenario j and variable-A contact i, at f̄ = f + δf_j: Ā = A(f̄_n), finv = 1 / f̄_n
        and ȳ = Ā |m̄_n|; a = b = 1. Other contacts keep their A, finv = 1, ȳ = 0, and so
        does a pair whose f̄_n is below :attr:`A_floor` (A is frozen at the floor there, and
        the model with it).
        """
        raw, mn, fn, inv, A = self._at(anchor)
        y = A * np.abs(mn)
        var = raw >= self.A_floor
        if self._all_variable and var.all():  # (the common case: the masks select everything)
            finv, ybar = inv, y
        else:
            var &= self.is_variable_A
            finv, ybar = np.where(var, inv, 1.0), np.where(var, y, 0.0)
        # a = b = θ = 1 and m̄ = 0: shared read-only arrays (nothing writes parameters in place)
        one, zero = _filled(A.shape, 1.0), _filled(A.shape, 0.0)
        return Parameters(one, one, A, one, finv, ybar, zero)

    def majorization(self, anchor, theta_min: float = 0.1) -> Parameters:
        """The majorisation's parameters at anchor forces (m,) (see the module docstring).

        Per scenario j and variable-A contact i, at f̄ = f + δf_j (f̄_n at least
        :attr:`A_floor`): Ā = A(f̄_n), finv = 1 / f̄_n, m̄ = m̄_n, ȳ = Ā |m̄_n| and
        θ = max(ȳ, θ_min κ f̄_n^γ) [N] (a and b are left at 1; the caller sets them). Other
        contacts keep A, θ = finv = 1, ȳ = m̄ = 0.
        """
        _, mn, fn, inv, A = self._at(anchor)
        var = self.is_variable_A  # (whether or not this spec majorises: the same parameters)
        y = A * np.abs(mn)
        theta = np.where(var, np.maximum(y, theta_min * self.kappa * fn**self.gamma), 1.0)
        finv = np.where(var, inv, 1.0)
        ybar = np.where(var, y, 0.0)
        mbar = np.where(var, mn, 0.0)
        return Parameters(np.ones_like(A), np.ones_like(A), A, theta, finv, ybar, mbar)

    @staticmethod
    def majorized_torsion(fn, mn, params: Parameters, j: int, i: int) -> float:
        """The majorised torsion term [N] at f_n, m_n (see the module docstring)."""
        A, theta = params.A[j, i], params.theta[j, i]
        t = max(fn, 1e-300) * params.finv[j, i]
        x = t ** (-1.0 / 3.0)
        phi = max(x - 1.0, 0.0) ** 2 + (max(t - 1.0, 0.0) / 3.0) ** 2
        z = A * (mn - params.mbar[j, i]) / theta
        return A * abs(mn) + params.ybar[j, i] * (x - 1.0) + 0.5 * theta * (phi + z * z)

    @property
    def alpha_limit(self) -> float:
        """The α a solution must not exceed to count as holding."""
        return self.alpha_target if self.objective == "min_force" else 1.0

    def capacity(self, forces) -> np.ndarray:
        """D_i = κ_i f_n,i^γ_i [N] at nominal forces (m,), shape (n,); 0 where f_n ≤ 0."""
        fn = np.maximum(np.asarray(forces, dtype=float)[self.normal_index], 0.0)
        return self.kappa * fn**self.gamma

    def numerator(self, forces, params: Parameters) -> np.ndarray:
        """N_i [N] at nominal forces (m,) under ``params`` (row 0), shape (n,).

        The value the solver's constraints bound: with the frozen A, with the majorised
        torsion term (:meth:`majorized_torsion`, here for all contacts at once) or with its
        first-order model (``linearize``).
        """
        f = np.asarray(forces, dtype=float)
        il, im, i_n, imn = self.state_columns
        fn, mn = f[i_n], f[imn]
        u = np.hypot(f[il], f[im])
        A = params.A[0]
        v = A * np.abs(mn)
        if self.majorize and np.any(self.is_variable_A):
            t = np.maximum(fn, 1e-300) * params.finv[0]
            x = t ** (-1.0 / 3.0)
            phi = np.maximum(x - 1.0, 0.0) ** 2 + (np.maximum(t - 1.0, 0.0) / 3.0) ** 2
            theta = params.theta[0]
            z = A * (mn - params.mbar[0]) / theta
            v = np.where(self.is_variable_A,
                         v + params.ybar[0] * (x - 1.0) + 0.5 * theta * (phi + z * z), v)
        elif self.linearize and np.any(self.is_variable_A):
            ell = (np.maximum(fn, 0.0) * params.finv[0] - 1.0) / 3.0
            lin = v - params.ybar[0] * ell
            # the ellipse's third entry is bounded by a free v ≥ Ā|m_n|: its model is (·)₊
            v = np.where(self.is_variable_A,
                         np.where(self.is_ellipse, np.maximum(lin, 0.0), lin), v)
        return self.gauge(u, v)

    def model_tau(self, forces, params: Parameters) -> float:
        """τ of max_margin/robust's program at forces (m,): max_ji (N_ji − D_ji) [N].

        N with ``params.A`` frozen (the first-order model's value at its own anchor), D with
        the program's κ, over every scenario j; what the certificate compares the program's
        optimum with.
        """
        f = np.asarray(forces, dtype=float) + self.deltas
        il, im, i_n, imn = self.state_columns
        u = np.hypot(f[:, il], f[:, im])
        D = self.kappa * np.maximum(f[:, i_n], 0.0) ** self.gamma
        return float(np.max(self.gauge(u, params.A * np.abs(f[:, imn])) - D))

    def gauge(self, u, v) -> np.ndarray:
        """g_i(u, v) [N] per contact (last axis n): u = ‖f_t‖, v = A|m_n| (or its bound).

        Point contacts u; ellipse ‖(u, v)‖; polyhedral models max_k (c_k u + d_k v).
        """
        if self.kinds == {"point"}:
            return u
        if self.kinds == {"ellipse"}:
            return np.hypot(u, v)
        F = self._facets  # the padding (0, 0) is harmless: u, v ≥ 0
        if F.shape[1] == 1:
            poly = F[:, 0, 0] * u + F[:, 0, 1] * v
        else:
            poly = np.max(F[:, :, 0] * u[..., None] + F[:, :, 1] * v[..., None], axis=-1)
        if self.kinds == {"polyhedral"}:
            return poly
        return np.where(self.is_point, u, np.where(self.is_ellipse, np.hypot(u, v), poly))

    def model_alpha(self, forces, params: Parameters) -> np.ndarray:
        """α_i = N_i / D_i under ``params`` (the ratio the solver constrains), shape (n,)."""
        D = self.capacity(forces)
        N = self.numerator(forces, params)
        positive = D > 0
        return np.where(positive, N / np.where(positive, D, 1.0), np.inf)

    def own_A(self, forces) -> np.ndarray:
        """Each contact's A at f_n,i + δf_n,ji, shape (n_scenarios, n) [1/m]; 0 for point contacts.

        Evaluated at no less than :attr:`A_floor` (A → ∞ as f_n → 0).
        """
        return self._at(forces)[4]

    def _at(self, forces):
        """(f_n and m_n of f + δf_j, f_n floored at :attr:`A_floor`, 1 / floored f_n, own A),
        each (n_scenarios, n)."""
        n = self.n_contacts
        both = (np.asarray(forces, dtype=float) + self.deltas)[:, self._fn_mn]  # one gather
        raw, mn = both[:, :n], both[:, n:]
        fn = np.maximum(raw, self.A_floor)
        inv = 1.0 / fn
        # Hertz A = A_unit f_n^(−1/3) (ContactBlock.A_of), else the constant A_unit
        A = self.A_unit * np.cbrt(inv)
        if not self._all_variable:
            A = np.where(self.is_variable_A, A, self.A_unit)
        return raw, mn, fn, inv, A

    def conservative_A(self) -> np.ndarray:
        """A at the smallest allowed normal force, shape (n_scenarios, n): A(f_n) only decreases."""
        return self.own_A(np.full(self.m, -np.inf))


@lru_cache(maxsize=64)
def _filled(shape: tuple[int, ...], value: float) -> np.ndarray:
    """A read-only array of ``value``, shared by every caller asking for the same one."""
    out = np.full(shape, value)
    out.flags.writeable = False
    return out


def _torque_rows(grasp) -> tuple[np.ndarray, np.ndarray]:
    """The linear rows |r·f| ≤ limit: finite joint torques |Jᵀ f| ≤ τ_max, then the shared
    normal-force limits Σ f_n ≤ f_max of distinct patches on one fingertip (f_n ≥ 0)."""
    limits = grasp.limits.joint_torque
    if limits is None or grasp.J is None:
        return _shared_normal_rows(grasp)
    limits = np.asarray(limits, dtype=float)
    check_shape("limits.joint_torque", limits, (grasp.J.shape[1],))
    if (limits < 0).any():
        raise InputError("limits.joint_torque: must be >= 0 N·m")
    keep = np.isfinite(limits)
    joints = grasp.J.T[keep].astype(float, copy=False)
    if not _has_shared_normal(grasp):  # (the common case, without stacking an empty block)
        return joints, limits[keep]
    rows, lims = _shared_normal_rows(grasp)
    return np.vstack([joints, rows]), np.concatenate([limits[keep], lims])


def _has_shared_normal(grasp) -> bool:
    return bool(grasp.limits.shared_normal) and math.isfinite(grasp.limits.max_normal)


def _shared_normal_rows(grasp) -> tuple[np.ndarray, np.ndarray]:
    groups = grasp.limits.shared_normal
    if not _has_shared_normal(grasp):
        return np.zeros((0, grasp.m)), np.zeros(0)
    rows = np.zeros((len(groups), grasp.m))
    normal = grasp.normal_index
    for r, group in enumerate(groups):
        rows[r, normal[list(group)]] = 1.0
    return rows, np.full(len(groups), float(grasp.limits.max_normal))


def _scenarios(grasp, disturbances, sensitivity) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if disturbances is None or sensitivity is None:
        raise InputError("objective 'robust': needs disturbances (k, 6) and sensitivity (m, 6)")
    W = np.atleast_2d(check_array("disturbances", disturbances))
    check_shape("disturbances", W, (None, 6))
    S = check_array("sensitivity", sensitivity, (grasp.m, 6))
    return np.vstack([np.zeros(grasp.m), W @ S.T]), W, S


@lru_cache(maxsize=1024)
def _cached_block(model, surface_name: str, n_facets: int, index: int, start: int,
                  stop: int) -> ContactBlock:
    return contact_block(index, slice(start, stop), model, surface_name, n_facets)


def _block(index: int, sl: slice, model, surface_name: str, n_facets: int) -> ContactBlock:
    """:func:`contact_block`, computed once per (contact model, surface, facets, place)."""
    try:
        return _cached_block(model, surface_name, n_facets, index, sl.start, sl.stop)
    except TypeError:  # an unhashable contact model: not cached
        return contact_block(index, sl, model, surface_name, n_facets)


def _contact_pattern(spec: ProblemSpec) -> np.ndarray:
    """(r, n) bool: whether torque row k has a nonzero entry in contact i's components."""
    T = spec.torque_rows
    if T.shape[0] == 0:
        return np.zeros((0, spec.n_contacts), dtype=bool)
    return np.logical_or.reduceat(T != 0.0, _block_starts(spec), axis=1)


def _block_starts(spec: ProblemSpec) -> np.ndarray:
    """Each block's first column in f (n,) (kept from __post_init__ while the blocks are)."""
    if spec._blocks_key[0] is spec.blocks:
        return spec._starts
    return np.array([b.sl.start for b in spec.blocks])


def torque_pattern(spec: ProblemSpec) -> np.ndarray:
    """Which entries of [Jᵀ rows; −Jᵀ rows] (2r, m) the program stores.

    Per joint row and contact, all of the contact's components if any is nonzero: the
    pattern of the kinematic chain (which joints move which contact), not accidental zeros
    of one configuration.
    """
    if spec.torque_rows.shape[0] == 0:
        return np.zeros((0, spec.m), dtype=bool)
    starts = _block_starts(spec)
    dims = np.diff(np.append(starts, spec.m))
    mask = np.repeat(_contact_pattern(spec), dims, axis=1)
    return np.vstack([mask, mask])


def layout_key(spec: ProblemSpec) -> tuple:
    """What fixes the sparsity and the constants of a spec's program (hashable).

    Two specs with equal keys give programs that differ only in the grasp matrix, the
    joint-torque rows' values (:meth:`ForceProblem.set_grasp`), the load and the parameters.
    Every block's place, kind, capacity law, facets and A (all the program takes from the
    contact models), the objective
    and its options, the force and torque limits, the torque rows' pattern and the
    disturbance scenarios all enter.
    """
    # a block's numbers are all the program takes from its contact model (hashing the
    # model dataclasses themselves would cost more than the rest of the key); computed in
    # __post_init__ and reused while spec.blocks is the list it was computed from
    source, blocks = spec._blocks_key
    if source is not spec.blocks:
        blocks = tuple((b.sl.start, b.sl.stop, b.kind, b.kappa, b.true_kappa, b.gamma,
                        b.variable_A, b.A_unit, b.facets.tobytes()) for b in spec.blocks)
    # the torque rows' pattern per (row, contact) is torque_pattern's (it repeats it over
    # each contact's components, whose places the blocks fix)
    return (spec.model, spec.objective, spec.norm, spec.alpha_target, spec.n_facets,
            spec.min_normal, spec.max_normal, spec.use_max_normal, spec.use_torque,
            spec.majorize, spec.linearize, blocks, spec.torque_limits.tobytes(),
            _contact_pattern(spec).tobytes(), spec.torque_rows.shape,
            spec.deltas.shape, spec.deltas.tobytes())


def make_spec(grasp, model: str = "linear", objective: str = "min_alpha", *,
              alpha_target: float = 1.0, norm: str = "sum", disturbances=None,
              sensitivity=None, n_facets: int = 16) -> ProblemSpec:
    """Validate the options and build the :class:`ProblemSpec` of ``grasp``."""
    check_grasp(grasp)
    check_choice("limit-surface model", model, MODELS)
    check_choice("objective", objective, OBJECTIVES)
    check_choice("norm", norm, NORMS)
    alpha_target = check_real("alpha_target", alpha_target, 0, lo_open=True)
    n_facets = check_int("n_facets", n_facets, 1, MAX_FACETS)
    _check_min_normal(grasp, objective)
    blocks = [_block(i, sl, c.model, model, n_facets)
              for i, (c, sl) in enumerate(zip(grasp.contacts, grasp.slices, strict=True))]
    deltas, W, S = _grasp_scenarios(grasp, objective, disturbances, sensitivity)
    rows, lims = _torque_rows(grasp)
    return ProblemSpec(grasp=grasp, model=model, objective=objective, blocks=blocks,
                       deltas=deltas, torque_rows=rows, torque_limits=lims,
                       min_normal=float(grasp.limits.min_normal),
                       max_normal=float(grasp.limits.max_normal), alpha_target=float(alpha_target),
                       norm=norm if objective == "min_force" else "sum", n_facets=n_facets,
                       disturbances=W, sensitivity=S)


def _check_min_normal(grasp, objective: str) -> None:
    if objective == "min_alpha" and not grasp.limits.min_normal > 0:
        raise InputError("objective 'min_alpha': needs limits.min_normal > 0 (a slack contact "
                         "has α = inf); use 'max_margin' or 'min_force'")


def _grasp_scenarios(grasp, objective: str, disturbances, sensitivity):
    """(deltas, W, S) of make_spec: the robust scenarios, else one zero row and no W, S."""
    if objective == "robust":
        return _scenarios(grasp, disturbances, sensitivity)
    return _filled((1, grasp.m), 0.0), None, None  # (read-only: nothing writes deltas)


def respec(template: ProblemSpec, grasp, model: str = "linear", objective: str = "min_alpha",
           *, alpha_target: float = 1.0, norm: str = "sum", disturbances=None,
           sensitivity=None, n_facets: int = 16) -> ProblemSpec | None:
    """:func:`make_spec` of ``grasp`` made from ``template``'s blocks, or None.

    When the options are the template's and ``grasp`` has its contact models in order
    (:meth:`ProblemSpec.same_contacts`), the result is what :func:`make_spec` gives for the
    same arguments, with the blocks and the per-contact arrays shared instead of derived
    again; otherwise None (call :func:`make_spec`). The grasp's own numbers (torque rows and
    limits, normal-force bounds, scenarios) are validated as make_spec does.
    """
    try:
        same = (model == template.model and objective == template.objective
                and norm in NORMS and template.norm == (norm if objective == "min_force"
                                                        else "sum")
                and not isinstance(alpha_target, bool)
                and float(alpha_target) == template.alpha_target
                and type(n_facets) is type(template.n_facets)
                and n_facets == template.n_facets)
    except (TypeError, ValueError):  # options make_spec will reject with its own message
        return None
    if not (same and template.same_contacts(grasp)):
        return None
    _check_min_normal(grasp, objective)
    deltas, W, S = _grasp_scenarios(grasp, objective, disturbances, sensitivity)
    rows, lims = _torque_rows(grasp)
    out = template._for_grasp(grasp, rows, lims, deltas, W, S)
    out.use_max_normal = out.use_torque = True  # make_spec's (a diagnosis relaxes them)
    out.majorize = out.linearize = False
    return out


def initial_parameters(spec: ProblemSpec, A=None) -> Parameters:
    """(capacity_scale, tau_coef) of the objective's first solve, A conservative unless given.

    min_alpha starts with the max-margin step (a = 1, b = 1: N ≤ D + τ); max_margin
    and robust are that step; min_force is N ≤ α_target D (b = 0).
    """
    shape = (spec.n_scenarios, spec.n_contacts)
    A = spec.conservative_A() if A is None else np.asarray(A, dtype=float)
    if spec.objective == "min_force":
        return Parameters(np.full(shape, spec.alpha_target), np.zeros(shape), A)
    return Parameters(np.ones(shape), np.ones(shape), A)


__all__ = ["A_FLOOR_FORCE", "NORMS", "OBJECTIVES", "SOFT_METHODS", "ContactBlock", "Parameters",
           "ProblemSpec", "contact_block", "initial_parameters", "layout_key", "make_spec",
           "respec", "torque_pattern"]
