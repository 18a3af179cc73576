"""cvxpy backend: the same force program written readably in cvxpy, solved by Clarabel.

It is built from the :class:`~grasp_planner.optimize.spec.ProblemSpec`, not from the
standard-form matrices, so that agreement with the Clarabel backend checks the
matrix assembly. ``parametrize=True`` declares the load w_ext and the parameters
a, b, A as ``cp.Parameter`` (DPP: the problem is canonicalised once and re-solved
with new values); ``parametrize=False`` rebuilds the problem on every solve.
cvxpy is imported here only, lazily, so the default path never loads it.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from grasp_planner.errors import SolverError
from grasp_planner.optimize.spec import Parameters, ProblemSpec
from grasp_planner.optimize.step import StepResult

_STATUS = {"optimal": "solved", "optimal_inaccurate": "solved", "infeasible": "infeasible",
           "infeasible_inaccurate": "infeasible", "unbounded": "unbounded",
           "unbounded_inaccurate": "unbounded"}


def _capacity(cp, blk, fn):
    """D = κ f_n^γ as a cvxpy expression (affine for γ = 1, concave for γ < 1)."""
    if blk.gamma == 1.0:
        return blk.kappa * fn
    if blk.gamma == 0.0:
        return blk.kappa
    return blk.kappa * cp.power(fn, blk.gamma)


def _majorized_torsion(cp, fi, A, ybar, finv, sq, sqf, sqa, sqam, cons):
    """v + ȳ (x − 1) + ½ θ (e₁² + e₂² + z²) ≥ A(f_n)|m_n| (see spec), z = Ā (m_n − m̄)/θ.

    The anchor enters as ȳ, finv = 1/f̄ and, so that every product of parameters is a
    parameter of its own (DPP), sq = √(θ/2), sqf = sq finv, sqa = sq Ā/θ, sqam = sq Ā m̄/θ.
    """
    v, x = cp.Variable(nonneg=True), cp.Variable()
    cons += [v >= A * fi[3], v >= -A * fi[3], x >= cp.power(finv * fi[2], -1.0 / 3.0)]
    # √(θ/2) e₁, √(θ/2) e₂ ≥ 0: their squares are convex in them (DCP needs them apart from z)
    e = cp.hstack([cp.pos(sq * x - sq), cp.pos((sqf * fi[2] - sq) / 3.0)])
    return v + ybar * (x - 1.0) + cp.sum_squares(e) + cp.square(sqa * fi[3] - sqam)


def formulate(spec: ProblemSpec, a, b, A, w_ext, anchor=None):
    """(problem, f, τ) of the spec.

    a, b, A (n_scenarios, n) and w_ext (6,): numbers, or ``cp.Parameter`` for DPP;
    ``anchor``: the anchor's numbers (see :func:`_anchor`), each (n_scenarios, n),
    numbers or parameters (only majorised or linearised soft contacts use them).
    """
    import cvxpy as cp

    f = cp.Variable(spec.m, name="f")
    tau = cp.Variable(name="tau") if spec.has_tau else None
    normal = np.array([blk.fn for blk in spec.blocks])
    cons = [spec.grasp.G @ f + w_ext == 0, f[normal] >= spec.min_normal]
    if spec.has_max_normal:
        cons.append(f[normal] <= spec.max_normal)
    if spec.use_torque and len(spec.torque_limits):
        cons.append(cp.abs(spec.torque_rows @ f) <= spec.torque_limits)
    for j, delta in enumerate(spec.deltas):
        fj = f + delta if j > 0 else f
        for blk in spec.blocks:
            i, fi = blk.index, fj[blk.sl]
            if j > 0:
                cons.append(fi[2] >= spec.min_normal)
            rhs = a[j, i] * _capacity(cp, blk, fi[2])
            if spec.tau_in_friction:
                rhs = rhs + b[j, i] * tau
            shear = cp.norm(fi[:2])
            if blk.kind == "point":
                cons.append(shear <= rhs)
                continue
            bounded = spec.majorized(blk) or spec.linearized(blk)
            if spec.majorized(blk):
                ybar, finv, sq, sqf, sqa, sqam, _ = (z[j, i] for z in anchor)
                torsion = _majorized_torsion(cp, fi, A[j, i], ybar, finv, sq, sqf, sqa, sqam,
                                             cons)
            elif spec.linearized(blk):  # Ā|m_n| − ȳ (t − 1)/3, t = f_n / f̄ (see spec)
                ybar, ylin = anchor[0][j, i], anchor[6][j, i]
                torsion = cp.abs(A[j, i] * fi[3]) - ylin * fi[2] + ybar / 3.0
            else:
                torsion = cp.abs(A[j, i] * fi[3])  # in newtons: better scaled than A·|m_n|
            if blk.kind == "ellipse":
                # the norm is not monotone in a convex argument: bound the torsion by a variable
                bound = cp.Variable() if bounded else A[j, i] * fi[3]
                if bounded:
                    cons.append(bound >= torsion)
                cons.append(cp.norm(cp.hstack([fi[0], fi[1], bound])) <= rhs)
            else:
                cons += [c * shear + d * torsion <= rhs for c, d in blk.facets]
    if spec.norm == "max":
        cons.append(f[normal] <= tau)
    objective = tau if tau is not None else cp.sum(f[normal])
    return cp.Problem(cp.Minimize(objective), cons), f, tau


ANCHOR_KEYS = ("ybar", "finv", "sq", "sqf", "sqa", "sqam", "ylin")


def _anchor(p: Parameters) -> tuple:
    """The anchor's numbers as :func:`formulate` takes them (see ANCHOR_KEYS); ylin = ȳ finv / 3
    is the first-order model's coefficient of f_n."""
    sq = np.sqrt(0.5 * p.theta)
    return (p.ybar, p.finv, sq, sq * p.finv, sq * p.A / p.theta, sq * p.A * p.mbar / p.theta,
            p.ybar * p.finv / 3.0)


class CvxpyStep:
    """Solves the spec's program with cvxpy + Clarabel.

    A :class:`~grasp_planner.optimize.step.Step`, like ``ClarabelStep``.
    """

    name = "cvxpy"

    def __init__(self, spec: ProblemSpec, params: Parameters, w_ext, tol: float = 1e-9,
                 parametrize: bool = True):
        self.spec = spec
        self.params = params.copy()
        self.w_ext = np.asarray(w_ext, dtype=float).copy()
        self.parametrize = parametrize
        self.options = {"tol_gap_abs": tol, "tol_gap_rel": tol, "tol_feas": tol,
                        "tol_infeas_abs": tol, "tol_infeas_rel": tol}
        self._built: tuple | None = None
        self._par: dict = {}

    def _build_parametrized(self):
        import cvxpy as cp

        shape = (self.spec.n_scenarios, self.spec.n_contacts)
        self._par = {"a": cp.Parameter(shape, nonneg=True, name="a"),
                     "b": cp.Parameter(shape, nonneg=True, name="b"),
                     "A": cp.Parameter(shape, nonneg=True, name="A"),
                     "w": cp.Parameter(6, name="w_ext")}
        for key in ANCHOR_KEYS:  # sqam has the sign of m̄; the others are ≥ 0
            self._par[key] = cp.Parameter(shape, nonneg=key != "sqam", name=key)
        par = self._par
        self._built = formulate(self.spec, par["a"], par["b"], par["A"], par["w"],
                                tuple(par[k] for k in ANCHOR_KEYS))

    def set_parameters(self, params: Parameters) -> None:
        self.params = params.copy()

    def set_load(self, w_ext) -> None:
        self.w_ext = np.asarray(w_ext, dtype=float).copy()

    def solve(self) -> StepResult:
        start = time.perf_counter()
        p = self.params
        if self.parametrize:
            if self._built is None:
                self._build_parametrized()
            values = {"a": p.capacity_scale, "b": p.tau_coef, "A": p.A, "w": self.w_ext}
            values.update(zip(ANCHOR_KEYS, _anchor(p), strict=True))
            for key, value in values.items():
                self._par[key].value = value
            problem, f, tau = self._built  # type: ignore[misc]  # built just above
        else:
            problem, f, tau = formulate(self.spec, p.capacity_scale, p.tau_coef, p.A,
                                        self.w_ext, _anchor(p))
        try:
            with warnings.catch_warnings():
                # "solution may be inaccurate": the status says so, and every answer is
                # re-checked independently by the optimiser
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver="CLARABEL", **self.options)
        except Exception as exc:  # cvxpy.error.SolverError and friends
            elapsed = time.perf_counter() - start
            return StepResult("failed", None, float("nan"), 0, elapsed, f"cvxpy: {exc}")
        elapsed = time.perf_counter() - start
        kind = _STATUS.get(problem.status, "failed")
        if kind == "solved" and f.value is None:
            raise SolverError(f"cvxpy: status {problem.status} without a solution")
        forces = np.asarray(f.value, dtype=float).copy() if kind == "solved" else None
        t = float(tau.value) if (kind == "solved" and tau is not None) else float("nan")
        stats = problem.solver_stats
        iters = int(stats.num_iters) if stats is not None and stats.num_iters is not None else 0
        return StepResult(kind, forces, t, iters, elapsed, str(problem.status))
