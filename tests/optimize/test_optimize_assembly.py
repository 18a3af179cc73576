"""The vectorised assembly against the row-by-row builder it replaced, entry for entry.

:func:`rowwise` below is the previous ``assemble``: every row added one at a time through
``_Rows.add`` in the order the module docstring of ``grasp_planner.optimize.problem`` lists
them. The vectorised ``assemble`` (``grasp_planner.optimize.rows``) must give exactly the
same program — the same CSC arrays (data, indices, indptr), b, cones, variable layout and
parameter slots in the same order — on every shipped example, every model and objective,
majorised, linearised and robust specs, and mixed point / soft / power-law grasps. The
solved answers are then compared with the cvxpy formulation elsewhere
(tests/optimize/test_optimize_crosscheck.py), which never sees these matrices.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from grasp_planner.analysis.kinematics import build_grasp
from grasp_planner.io.reference_grasps import random_grasp
from grasp_planner.mechanics.contact import PointContact, VerySoftContact
from grasp_planner.mechanics.friction import Coulomb, PowerLaw
from grasp_planner.mechanics.grasp import ForceLimits, Grasp
from grasp_planner.optimize.problem import (
    _KINDS,
    CscMatrix,
    ForceProblem,
    ParameterSlots,
    VariableLayout,
    assemble,
)
from grasp_planner.optimize.spec import (
    ContactBlock,
    ProblemSpec,
    initial_parameters,
    make_spec,
    torque_pattern,
)

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "robots").glob("*.yaml"))


# ---- the row-by-row builder (the reference) ------------------------------------------
@dataclass
class OldLayout:
    forces: slice
    tau: int | None
    u: dict = field(default_factory=dict)
    v: dict = field(default_factory=dict)
    w: dict = field(default_factory=dict)
    x: dict = field(default_factory=dict)
    e1: dict = field(default_factory=dict)
    e2: dict = field(default_factory=dict)
    q: dict = field(default_factory=dict)
    s: dict = field(default_factory=dict)
    ell: dict = field(default_factory=dict)
    n: int = 0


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


def _layout(spec: ProblemSpec) -> OldLayout:
    lay = OldLayout(forces=slice(0, spec.m), tau=None)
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


def rowwise(spec: ProblemSpec):
    """The row-by-row assembly as it was: (A, q, b_const, cones, layout, slots)."""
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
    return A, q, slots.b_const, rows.cones, lay, slots


# ---- the comparison --------------------------------------------------------------------
def same_array(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, what
    assert a.dtype.kind == b.dtype.kind, what
    # bit for bit (and -0.0 == 0.0 is not enough: compare the bytes of equal-dtype arrays)
    assert np.array_equal(a, b), what
    if a.dtype.kind == "f":
        assert a.astype(float).tobytes() == b.astype(float).tobytes(), what


def assert_same_program(spec: ProblemSpec, label: str) -> None:
    params = initial_parameters(spec)
    new = assemble(spec, params, spec.grasp.w_ext)
    A, q, b_const, cones, lay, slots = rowwise(spec)
    for name in ("indices", "indptr"):
        same_array(getattr(new.csc, name), getattr(A, name), f"{label}: A.{name}")
    assert new.csc.shape == A.shape, label
    unset = np.ones(len(A.data), dtype=bool)  # the entries that hold no parameter
    unset[slots.entry_pos] = False
    same_array(new.csc.data[unset], A.data[unset], f"{label}: A.data")
    same_array(new.q, q, f"{label}: q")
    assert new.cones == cones, label
    for name in ("forces", "tau", "n", *VariableLayout.AUX):
        got, want = getattr(new.layout, name), getattr(lay, name)
        assert got == want and (not isinstance(got, dict) or list(got) == list(want)), \
            f"{label}: layout.{name}"
    for name in ParameterSlots.__dataclass_fields__:
        got, want = getattr(new.slots, name), getattr(slots, name)
        if isinstance(want, tuple):
            for k, (x, y) in enumerate(zip(got, want, strict=True)):
                same_array(x, y, f"{label}: slots.{name}[{k}]")
        else:
            same_array(got, want, f"{label}: slots.{name}")
    same_array(new.slots.b_const, b_const, f"{label}: b_const")
    # and the numbers written from them: the parameters and the load in A and b
    old = ForceProblem(spec, params, q, A, cones, lay, slots)
    old.set_parameters(params, changed_only=False)
    old.set_load(spec.grasp.w_ext)
    same_array(new.csc.data, old.csc.data, f"{label}: A.data with the parameters")
    same_array(new.b, old.b, f"{label}: b with the parameters and the load")


def variants(spec: ProblemSpec):
    yield "plain", spec
    if spec.variable_A:
        yield "majorised", spec.majorized_copy()
        yield "linearised", spec.linearized_copy()


def specs_of(grasp: Grasp, rng):
    disturbances = rng.normal(scale=0.2, size=(3, 6))
    sensitivity = rng.normal(scale=0.05, size=(grasp.m, 6))
    for model in ("linear", "ellipse", "exact", "box"):
        for objective, extra in (("min_alpha", {}), ("max_margin", {}),
                                 ("min_force", {}), ("min_force", {"norm": "max"}),
                                 ("robust", {"disturbances": disturbances,
                                             "sensitivity": sensitivity})):
            if objective == "min_alpha" and not grasp.limits.min_normal > 0:
                continue
            spec = make_spec(grasp, model, objective, n_facets=6, **extra)
            for kind, s in variants(spec):
                yield f"{model}/{objective}{extra.get('norm', '')}/{kind}", s


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_assembly_matches_the_row_by_row_builder_on_the_examples(path):
    grasp = build_grasp(None, path)
    rng = np.random.default_rng(31)
    for label, spec in specs_of(grasp, rng):
        assert_same_program(spec, f"{path.stem} {label}")


def mixed_grasp(seed: int) -> Grasp:
    """Point, Hertz, constant-A and power-law pads (γ = 0, 2/3 < γ < 1), torque limits,
    shared normal limits and an unbounded max normal force on some seeds."""
    rng = np.random.default_rng(seed)
    base = random_grasp(rng, kinds=["point", "soft", "very_soft", "soft", "very_soft"],
                        power_law=seed % 2 == 0, torque_limits=True)
    models = list(base.models)
    models[4] = VerySoftContact(PowerLaw(0.8, 0.0), radius=0.004)  # γ = 0: w ≤ κ
    models[0] = PointContact(Coulomb(0.7))
    L = base.limits
    limits = ForceLimits(L.min_normal, L.max_normal if seed % 3 else float("inf"),
                         L.joint_torque, shared_normal=((1, 3),) if seed % 3 else ())
    return Grasp.from_contacts([c.position for c in base.contacts],
                               [c.normal for c in base.contacts], models, base.com,
                               base.w_ext, J=base.J, limits=limits)


@pytest.mark.parametrize("seed", range(3))
def test_assembly_matches_on_mixed_grasps(seed):
    grasp = mixed_grasp(seed)
    gammas = {b.gamma for b in make_spec(grasp, "linear", "max_margin").blocks}
    assert 0.0 in gammas and 1.0 in gammas
    rng = np.random.default_rng(seed)
    for label, spec in specs_of(grasp, rng):
        assert_same_program(spec, f"seed {seed} {label}")
    # the diagnosis's relaxed specs (no torque rows, no max normal bound)
    spec = make_spec(grasp, "ellipse", "max_margin")
    spec.use_torque = spec.use_max_normal = False
    assert_same_program(spec, f"seed {seed} relaxed")


def test_assembly_matches_on_point_and_ellipse_only_grasps():
    """Programs without some row kinds at all: Coulomb point contacts only (no v, no facets),
    and the ellipse model on soft contacts (no facets)."""
    rng = np.random.default_rng(40)
    points = random_grasp(rng, kinds=["point"] * 3, torque_limits=True)
    for label, spec in specs_of(points, rng):
        assert_same_program(spec, f"points {label}")
    soft = random_grasp(rng, kinds=["soft", "very_soft", "soft"])
    for objective in ("max_margin", "min_force"):
        spec = make_spec(soft, "ellipse", objective)
        for kind, s in variants(spec):
            assert_same_program(s, f"ellipse {objective} {kind}")
