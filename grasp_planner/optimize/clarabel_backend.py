"""Clarabel backend: solve a :class:`~grasp_planner.optimize.problem.ForceProblem` directly.

One ``clarabel.DefaultSolver`` is built per problem and kept: a new load (b rows of
the equilibrium) or new parameters (the a, b, A entries of the matrix) go in
through ``DefaultSolver.update`` with partial (indices, values) updates, which
keeps the factorisation's symbolic analysis. Presolve is off because Clarabel
refuses data updates after presolve has removed rows; structural zeros are kept
(``input_sparse_dropzeros`` off, the default) so that a parameter that is 0 now
keeps its slot in the pattern.

The kept solvers get their data as Python lists: Clarabel's bindings read a numpy array
element by element (updating the 276 entries of the Allegro example's A took 16 µs from
an array, 4 µs from a list plus 3 µs for ``tolist``); the doubles are the same. (The
rare rescaled retry, :meth:`ClarabelStep._scaled`, hands over scipy matrices.)
"""

from __future__ import annotations

import time

import clarabel
import numpy as np

from grasp_planner.errors import SolverError
from grasp_planner.numerics.conic import CscMatrix, clarabel_settings, classify
from grasp_planner.optimize.certificate import DualRepair
from grasp_planner.optimize.problem import ForceProblem
from grasp_planner.optimize.spec import Parameters
from grasp_planner.optimize.step import StepResult

#: statuses that need no second attempt
_DEFINITE = {"Solved", "PrimalInfeasible", "DualInfeasible"}
#: the fixed-cone programs are solved without Clarabel's equilibration: their rows are in
#: newtons (torsion as A m_n, κ clamped), so for grasps on the newton scale they take ~10 %
#: fewer iterations without it, and a solver without it can be updated to a new grasp's data
#: (see ClarabelStep.set_grasp). A solve short of Solved is retried with equilibration
#: (``clarabel_settings`` defaults); on 1440 random grasps it changed no status.
FIXED_UNEQUILIBRATED = True


def clarabel_cones(cones: list[tuple]) -> list:
    """The Clarabel cone objects of a :class:`ForceProblem` cone list."""
    make = {"zero": clarabel.ZeroConeT, "nonneg": clarabel.NonnegativeConeT,
            "soc": clarabel.SecondOrderConeT}
    out = []
    for kind, size, *extra in cones:
        out.append(clarabel.PowerConeT(float(extra[0])) if kind == "pow" else make[kind](size))
    return out


__all__ = ["ClarabelStep", "StepResult", "classify", "clarabel_cones", "clarabel_settings"]


class ClarabelStep:
    """Solves one :class:`ForceProblem` repeatedly, updating the data in place (a
    :class:`~grasp_planner.optimize.step.Step`).

    Clarabel sees the program in the spec's force unit S
    (:attr:`~grasp_planner.optimize.spec.ProblemSpec.force_unit`, 1 N unless f_max is
    below it): b/S, so that x/S solves it (A and the cones unchanged; the dual z is the
    same). The problem's arrays and every result stay in newtons.
    """

    name = "clarabel"

    def __init__(self, problem: ForceProblem, tol: float = 1e-9):
        self.problem = problem
        fixed = not problem.spec.majorize
        self.settings = clarabel_settings(tol, iterative_refinement=not fixed,
                                          equilibrate=not (fixed and FIXED_UNEQUILIBRATED))
        self._solver: clarabel.DefaultSolver | None = None
        self._unit = problem.spec.force_unit  # (f_max is in the layout key: fixed here)
        self._load_rows = list(range(6))
        self.extra_iterations = 0  # iterations of the last solve's retry, if any
        self._fixed: tuple | None = None
        self._stale = False  # the solver lacks the arrays' numbers (one full update pending)
        self._solved = None  # the last solve's Clarabel solution, if it solved
        self._repair: DualRepair | None = None

    @property
    def spec(self):
        return self.problem.spec

    def set_parameters(self, params: Parameters) -> None:
        """New parameters (rewrites only their entries of A and b; nothing if unchanged).

        The problem compares them with the current ones once and writes only what changed
        (:meth:`ForceProblem.set_parameters`); the solver is handed just those entries.
        """
        if params is self.problem.params:  # already in the arrays (and in the solver, if any)
            return
        pos, rows = self.problem.set_parameters(params)
        if self._solver is not None and not self._stale:
            update = {}
            if len(pos):
                update["A"] = (pos.tolist(), self.problem.csc.data[pos].tolist())
            if len(rows):
                update["b"] = (rows.tolist(), self._b(self.problem.b[rows]))
            if update:
                self._solver.update(**update)

    def dual_bound(self, params: Parameters) -> float | None:
        """A lower bound on the optimum of the program with ``params``, from the last solve's
        dual repaired for them (:class:`~grasp_planner.optimize.certificate.DualRepair`),
        or None. ``params`` go into the arrays; the solver gets them (as one update of all
        the data) only if it solves again."""
        if self._solved is None:
            return None
        if params is not self.problem.params:
            pos, rows = self.problem.set_parameters(params)
            if len(pos) or len(rows):
                self._stale = self._solver is not None
        if self._repair is None:
            self._repair = DualRepair(self.problem)
        return self._repair.bound(self._solved.z, self.settings.tol_feas)

    def set_load(self, w_ext) -> None:
        """New external wrench (6,) [N, N·m]: only the equilibrium rows of b change."""
        self.problem.set_load(w_ext)
        if self._solver is not None and not self._stale:
            self._solver.update(b=(self._load_rows, self._b(self.problem.b[:6])))

    def set_grasp(self, spec) -> None:
        """Another grasp of the same layout: its G and Jᵀ numbers go into the arrays.

        Without equilibration (the fixed-cone programs, :data:`FIXED_UNEQUILIBRATED`) the
        kept solver gets all of A and b as one data update at the next solve (the parameter
        and load writes in between go only into the arrays): it then takes bit for bit the
        steps of a solver set up afresh on the same data (tested), for a quarter of the set-up
        cost. With equilibration an update keeps the scaling computed for the first
        grasp's data, so Clarabel takes other interior-point steps than a fresh solver (8
        against 17 iterations on the tri-hand example) and answers would depend on which
        grasp came first; those solvers are set up afresh at the next solve.
        """
        self.problem.set_grasp(spec)
        if self._solver is not None and not self.settings.equilibrate_enable:
            self._stale = True  # one update of all of A and b at the next solve
        else:
            self._solver = None

    def _new_solver(self, settings) -> clarabel.DefaultSolver:
        p = self.problem
        if self._fixed is None:  # P (zero), q, A's pattern and the cones: the same per layout
            n, A = p.layout.n, p.csc
            self._fixed = (CscMatrix([], [], [0] * (n + 1), (n, n)), p.q.tolist(),
                           A.indices.tolist(), A.indptr.tolist(), clarabel_cones(p.cones))
        P, q, indices, indptr, cones = self._fixed
        A = CscMatrix(p.csc.data.tolist(), indices, indptr, p.csc.shape)
        return clarabel.DefaultSolver(P, q, A, self._b(p.b), cones, settings)

    def _b(self, b: np.ndarray) -> list:
        """Right-hand-side values [N] in the solver's force unit, as a list."""
        return (b if self._unit == 1.0 else b / self._unit).tolist()

    def _scaled(self, sol):
        """Re-solve a failed program with its columns rescaled, x = D x'.

        Clarabel equilibrates rows and columns itself, but a program with coefficients
        many orders of magnitude apart can still stall or be declared unbounded with every
        variable bounded (a huge μ no longer reaches the program: its κ is clamped, see
        :data:`~grasp_planner.optimize.blocks.KAPPA_PROGRAM_MAX`). Column scalings
        D = diag(1/√c_j) and diag(1/c_j), c_j the largest |A_ij| of column j, leave the
        cones unchanged (they act on s = b − A x); the first that solves wins. Returns
        (solution, D or None).
        """
        from scipy import sparse  # only on this rare path: the solve path stays scipy-free

        p = self.problem
        colmax = np.maximum(abs(p.A).max(axis=0).toarray().ravel(), 1e-300)
        for power in (0.5, 1.0):
            d = colmax ** -power
            D = sparse.diags(d)
            retry = clarabel_settings(self.settings.tol_feas, 400, iterative_refinement=True)
            scaled = clarabel.DefaultSolver(sparse.csc_matrix(D @ p.P @ D), d * p.q,
                                            sparse.csc_matrix(p.A @ D), p.b / self._unit,
                                            clarabel_cones(p.cones), retry).solve()
            if classify(str(scaled.status)) == "solved":
                return scaled, d
        return sol, None

    def solve(self) -> StepResult:
        p = self.problem
        start = time.perf_counter()
        self.extra_iterations = 0
        try:
            if self._solver is None:
                self._solver = self._new_solver(self.settings)
            elif self._stale:
                self._solver.update(A=p.csc.data.tolist(), b=self._b(p.b))
            self._stale = False
            sol = self._solver.solve()
            first = int(sol.iterations)
            status = str(sol.status)
            if status not in _DEFINITE and (classify(status) == "failed"
                                             or not self.settings.iterative_refinement_enable):
                # short of Solved: again with iterative refinement and, after a stall
                # (InsufficientProgress, NumericalError, MaxIterations), shorter steps; a
                # one-off solver keeps the main one updatable. An AlmostSolved answer of a
                # solve that had refinement already is kept: the same settings would
                # return the same answer
                retry = clarabel_settings(self.settings.tol_feas, 400, iterative_refinement=True)
                if classify(status) == "failed":
                    retry.max_step_fraction = 0.9
                again = self._new_solver(retry).solve()
                self.extra_iterations = int(again.iterations)
                if str(again.status) in _DEFINITE or classify(status) == "failed":
                    sol = again
            scale = None
            status = str(sol.status)
            if classify(status) in ("failed", "unbounded"):
                sol, scale = self._scaled(sol)
                status = str(sol.status)
        except BaseException as exc:  # the Rust extension raises PanicException (BaseException)
            if isinstance(exc, KeyboardInterrupt | SystemExit):
                raise
            raise SolverError(f"clarabel: {exc}") from exc
        elapsed = time.perf_counter() - start
        kind = classify(status)
        forces, tau = None, float("nan")
        if kind == "solved":
            x = np.asarray(sol.x) if scale is None else scale * np.asarray(sol.x)
            if self._unit != 1.0:
                x = self._unit * x
            forces, tau = p.forces_of(x), p.tau_of(x)
        # its dual z is read (a new list on every access) only if a bound is asked for; a
        # rescaled solve has the same rows, so the same dual, but is not kept
        self._solved = sol if kind == "solved" and scale is None else None
        # every interior-point iteration spent, the retry's too
        return StepResult(kind, forces, tau, first + self.extra_iterations, elapsed, status)
