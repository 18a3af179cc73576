"""The force optimiser: its solvers' lifecycle, one solve's phases and the verdict.

:class:`ForceOptimizer` keeps its backend solvers (the program, and for soft-contact
refinement the first-order model program and, if needed, the majorised one) and re-solves
them for new loads (only b changes) and new parameters (only their entries change);
:func:`~grasp_planner.optimize.forces.optimize_forces` is the one-shot wrapper. The
Dinkelbach runs are :mod:`~grasp_planner.optimize.dinkelbach`'s, the soft-contact
refinement :mod:`~grasp_planner.optimize.refine`'s; the methods are described in the
:mod:`grasp_planner.optimize` docstring.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from grasp_planner.errors import InputError, check_array, check_bool, quote, require_modules
from grasp_planner.mechanics.grasp import Grasp, check_grasp
from grasp_planner.optimize import checks
from grasp_planner.optimize.clarabel_backend import ClarabelStep
from grasp_planner.optimize.dinkelbach import dinkelbach, dinkelbach_start
from grasp_planner.optimize.iterate import Failure, Iterate
from grasp_planner.optimize.options import UNSET, ForceOptions, Unset, merge
from grasp_planner.optimize.problem import ForceProblem, assemble
from grasp_planner.optimize.refine import REFINE_TOL, Refinement
from grasp_planner.optimize.solution import ForceSolution
from grasp_planner.optimize.spec import (
    Parameters,
    ProblemSpec,
    initial_parameters,
    layout_key,
    make_spec,
    respec,
)
from grasp_planner.optimize.step import Step


class ForceOptimizer:
    """A reusable force optimiser for one contact layout, model and objective.

    ``solve(w_ext)`` re-solves for a new load [N, N·m] (6,) keeping the solver objects:
    what a planner calls thousands of times. ``solve(w_ext, grasp=other)`` solves another
    grasp: if its layout (:func:`~grasp_planner.optimize.spec.layout_key`: the contact
    models, limits, the joint-torque rows' pattern, ...) is this one's, only its grasp
    matrix and joint-torque numbers are written into the kept programs (the fixed-cone
    Clarabel solvers get them as a data update, the majorised one is set up again: either
    way the answer is bit for bit a fresh build's); otherwise everything is rebuilt. By
    default a min_alpha call with a conservative Dinkelbach run (constant A, or
    ``soft="conservative"``) starts it from the previous solution's λ and capacities for
    the same grasp (``warm_start``); soft-contact refinement always starts from this load's
    own conservative answer; a new grasp starts cold. Options as
    :func:`~grasp_planner.optimize.optimize_forces` (``options``, a
    :class:`~grasp_planner.optimize.options.ForceOptions`, and keywords that replace its
    fields); ``problem`` (a :class:`ForceProblem`) or ``spec`` (a
    :class:`ProblemSpec` from ``make_spec``) built by the caller replace ``grasp`` and the
    program options (model, objective, alpha_target, norm, n_facets: :attr:`options` then
    has the spec's).
    """

    def __init__(self, grasp: Grasp | None, model: str | Unset = UNSET,
                 objective: str | Unset = UNSET, backend: str | Unset = UNSET, *,
                 options: ForceOptions | None = None, soft: str | Unset = UNSET,
                 alpha_target: float | Unset = UNSET, norm: str | Unset = UNSET,
                 n_facets: int | Unset = UNSET, tol: float | Unset = UNSET,
                 parametrize: bool | Unset = UNSET, disturbances: ArrayLike | None = None,
                 sensitivity: ArrayLike | None = None, warm_start: bool = True,
                 problem: ForceProblem | None = None, spec: ProblemSpec | None = None):
        opts = merge(options, dict(model=model, objective=objective, backend=backend, soft=soft,
                                   alpha_target=alpha_target, norm=norm, n_facets=n_facets,
                                   tol=tol, parametrize=parametrize))
        self.backend, self.soft, self.tol = opts.backend, opts.soft, opts.tol
        self.parametrize = opts.parametrize
        self.warm_start = check_bool("warm_start", warm_start)
        if self.backend == "cvxpy":  # an optional extra: exit 2 with the install command, not 3
            require_modules("backend 'cvxpy'", "cvxpy", ("cvxpy",))
        # relative changes of an objective below this are the solver's noise (its tolerances)
        self._noise = max(REFINE_TOL, 10.0 * self.tol)
        given = problem.spec if problem is not None else spec
        if given is not None:  # a spec the caller built (make_spec) carries its own options
            opts = opts.replace(model=given.model, objective=given.objective,
                                alpha_target=given.alpha_target, norm=given.norm,
                                n_facets=given.n_facets)
        #: the options this optimiser solves with
        self.options: ForceOptions = opts
        if problem is not None:
            self._setup(problem.spec, problem)
        else:
            self._setup(spec if spec is not None else make_spec(
                grasp, opts.model, opts.objective, alpha_target=opts.alpha_target,
                norm=opts.norm, disturbances=disturbances, sensitivity=sensitivity,
                n_facets=opts.n_facets))

    def _setup(self, spec: ProblemSpec, problem: ForceProblem | None = None) -> None:
        """Build everything for ``spec`` (a new layout)."""
        self.spec, self.grasp = spec, spec.grasp
        self.layout = layout_key(spec)
        self._variable_A = spec.variable_A
        self.refine = self._variable_A and self.soft == "refine"
        self.verifier = checks.Verifier(spec)
        # the conservative parameters (A at f_min) and the first solve's (a, b): the same for
        # every load and every grasp of the layout, so built once (and recognised by
        # identity: no solver update needed)
        self._base = initial_parameters(spec)
        self._first = initial_parameters(spec, self._base.A)
        # (only refinement solves it: a conservative optimiser needs no relaxation)
        self._optimistic = _optimistic_parameters(spec) if self.refine else None
        self._load = spec.grasp.w_ext
        # the fixed-A program, built on first use: soft-contact refinement (but for
        # min_force) solves everything on the model program instead
        self._step: Step | None = None
        if problem is not None:
            self._step = self._make_step(spec, problem.params, problem.w_ext, problem)
        self._mm_step: Step | None = None
        self._lin_step: Step | None = None
        self.last: ForceSolution | None = None
        self.builds = 1  # solver structures built for this optimiser (new layouts)

    @property
    def step(self) -> Step:
        """The solver of the spec's own (fixed-A) program."""
        if self._step is None:
            self._step = self._make_step(self.spec, self._first, self._load)
        return self._step

    @property
    def problem(self) -> ForceProblem | None:
        """The spec's own program in standard form (Clarabel backend; None for cvxpy)."""
        return getattr(self.step, "problem", None)

    def set_grasp(self, grasp: Grasp) -> bool:
        """Solve ``grasp`` from now on; True if its layout was this one's (numbers only).

        A grasp of another layout (contact models, limits, torque-row pattern, ...) is
        rebuilt from scratch, never written into the old structure.
        """
        if grasp is self.grasp:
            return True
        check_grasp(grasp)
        s = self.spec
        options: dict[str, Any] = dict(
            alpha_target=s.alpha_target, norm=s.norm, disturbances=s.disturbances,
            sensitivity=s.sensitivity, n_facets=s.n_facets)
        # make_spec's spec, made from this one's blocks when the contact models are the same
        spec = respec(s, grasp, s.model, s.objective, **options)
        builds = self.builds
        if spec is None or layout_key(spec) != self.layout or self.backend != "clarabel":
            if spec is None:
                spec = make_spec(grasp, s.model, s.objective, **options)
            self._setup(spec)
            self.builds = builds + 1
            return False
        self._write_grasp(spec)
        return True

    def adopt(self, spec: ProblemSpec, key: tuple | None = None) -> None:
        """Solve ``spec`` (built by the caller) from now on; its layout must be this one's.

        ``key``: its :func:`~grasp_planner.optimize.spec.layout_key`, if already computed.
        """
        if (layout_key(spec) if key is None else key) != self.layout:
            raise ValueError("adopt: the spec has another layout")
        self._write_grasp(spec)

    def _write_grasp(self, spec: ProblemSpec) -> None:
        self.spec, self.grasp = spec, spec.grasp
        self.verifier.set_grasp(spec)
        if self._step is not None:
            self._step.set_grasp(spec)  # type: ignore[attr-defined]  # clarabel only
        if self._mm_step is not None:
            self._mm_step.set_grasp(spec.majorized_copy())  # type: ignore[attr-defined]
        if self._lin_step is not None:
            self._lin_step.set_grasp(spec.linearized_copy())  # type: ignore[attr-defined]
        self.last = None

    def _make_step(self, spec: ProblemSpec, params: Parameters, w_ext, problem=None) -> Step:
        if self.backend == "clarabel":
            return ClarabelStep(problem if problem is not None else assemble(spec, params, w_ext),
                                self.tol)
        from grasp_planner.optimize.cvxpy_backend import CvxpyStep

        return CvxpyStep(spec, params, w_ext, self.tol, self.parametrize)

    def _majorized_step(self, params: Parameters, w_ext) -> Step:
        """The solver of the majorised program (built on first use, then updated)."""
        if self._mm_step is None:  # built with this load; solve() sets later ones
            self._mm_step = self._make_step(self.spec.majorized_copy(), params, w_ext)
        return self._mm_step

    # one convex solve and the Dinkelbach loop ------------------------------------------
    def _run(self, step, params: Parameters) -> tuple[np.ndarray, float]:
        """(forces, τ) of one solve; raises Failure unless it solved."""
        step.set_parameters(params)
        result = step.solve()
        self._solves += 1
        self._iterations += result.iterations
        self._solver_status = result.solver_status
        if result.status != "solved" or result.forces is None:
            raise Failure(result)
        return result.forces, result.tau

    def _solve_fixed(self, step, base: Parameters, start) -> Iterate:
        """Solve with A (θ, f̄) of ``base`` fixed: one program, or a Dinkelbach run."""
        spec = self.spec
        if spec.objective == "min_alpha":
            return dinkelbach(self._run, spec, step, base, start, self.tol)
        first = self._first
        forces, _ = self._run(step, first if base is self._base else base.with_scales(
            first.capacity_scale, first.tau_coef))
        return Iterate(forces, base)

    # the public solve -----------------------------------------------------------------
    def solve(self, w_ext: ArrayLike | None = None, warm: ForceSolution | None = None, *,
              grasp: Grasp | None = None) -> ForceSolution:
        """Optimise the contact forces for load ``w_ext`` (6,) (default: the grasp's).

        ``grasp``: solve this grasp instead (see :meth:`set_grasp`); the default load is then
        its own.
        """
        if grasp is not None:
            self.set_grasp(grasp)
        w = self.grasp.w_ext if w_ext is None else check_array("w_ext", w_ext, (6,))
        check_warm(warm)
        if warm is None and self.warm_start and self.last is not None:
            warm = self.last
        warm_f = warm.forces if warm is not None else None
        started = time.perf_counter()
        self._solves = self._iterations = self._rounds = 0
        self._proven: Iterate | None = None  # the iterate the refinement proved stationary
        self._solver_status = ""
        self._load = w
        for step in (self._step, self._lin_step, self._mm_step):
            if step is not None:
                step.set_load(w)
        base = self._base  # A at f_min: conservative for soft contacts
        iterates: list[Iterate] = []
        # with model steps ahead, the start is solved as the model program at its anchor (the
        # conservative one: A at f_min, ȳ = 0, the same program): one solver for the call
        opts = self.options
        first = self._linear_step(self._first, w) if (
            self.refine and opts.model_steps and self.spec.objective != "min_force") else self.step
        try:
            if opts.optimistic_start and self._optimistic is not None and self.refine \
                    and opts.model_steps:
                optimal = self._optimistic_solve(first, w)
                if optimal is not None:
                    iterates.append(optimal)
                    self._proven, self._rounds = optimal, 1
            if not iterates and self.refine and self.spec.objective == "min_alpha":
                # the max-margin phase 1 only: the refinement takes over the Dinkelbach steps
                f, _ = self._run(first, self._first)
                iterates.append(Iterate(f, self._first))
            elif not iterates:
                iterates.append(self._solve_fixed(
                    first, base, dinkelbach_start(self.spec, warm_f, base)))
            if self.refine and self._proven is None:
                refinement = Refinement(self, w)
                iterates += refinement.run(iterates[0])
                self._rounds, self._proven = refinement.rounds, refinement.proven
        except Failure as failure:
            if not iterates:
                return self._finish(w, None, failure.result.status, base, started)
        best = self._select(iterates, w)
        method = "conservative" if self._variable_A else "constant"
        if self.refine:
            # fallback: the start, returned without a proof that it is stationary; unproven:
            # another iterate than the one proven (the verifier rated it better, or the loop
            # ended at MAX_REFINE or on a solver failure before a proof)
            method = "refine"
            if best is None or (best is iterates[0] and best is not self._proven):
                method = "refine-fallback"
            elif best is not self._proven:
                method = "refine-unproven"
        return self._finish(w, best, "solved", base, started, method)

    def _optimistic_solve(self, step: Step, w) -> Iterate | None:
        """The optimistic program's answer (:func:`_optimistic_parameters`) if it is optimal.

        That program is a relaxation of max_margin's: on the feasible set A(f_n) ≥ A(f_max),
        so its τ = max_i (N_i − D_i) is at most the true one at every force and its optimum
        t bounds the true optimum from below. An answer that passes the checks with a true
        value (the verifier's, each contact's own A) within the noise of t is optimal, not
        merely stationary. Otherwise (or if the solve fails) None: the conservative start
        takes over, as without this solve.
        """
        params = self._optimistic
        assert params is not None
        try:
            f, t = self._run(step, params)
        except Failure:
            return None
        it = Iterate(f, params)
        checked = it.check(self.verifier, w)
        if checked.problems or not checked.value <= t + self._noise * max(1.0, abs(t)):
            return None
        return it

    def _linear_step(self, params: Parameters, w_ext) -> Step:
        """The solver of the first-order model program (built on first use, then updated)."""
        if self._lin_step is None:  # built with this load; solve() sets later ones
            self._lin_step = self._make_step(self.spec.linearized_copy(), params, w_ext)
        return self._lin_step

    def _select(self, iterates: list[Iterate], w) -> Iterate | None:
        """The valid iterate with the best objective judged by slip (own A).

        The last one unless an earlier one is better by more than the solver's noise; the
        iterate the refinement proved stationary wherever it is within that noise of the
        best (a majorisation fixed point's last answer ties with its proven anchor).
        """
        spec, ver = self.spec, self.verifier
        valid: list[Iterate] = []
        for rtol in (checks.SELECT_TOL, checks.ALPHA_TOL):
            valid = [it for it in iterates if not it.check(ver, w).problems
                     and (spec.objective != "min_force"
                          or it.check(ver, w).holds(spec.alpha_limit, rtol))]
            if valid:
                break
        if not valid:
            return None
        best = valid[-1]
        best_value = best.check(ver, w).value
        for it in valid[:-1]:
            value = it.check(ver, w).value
            # (a last iterate judged inf loses to any finite one: inf − noise·inf is nan)
            slack = self._noise * max(1.0, abs(best_value)) if math.isfinite(best_value) else 0.0
            if value < best_value - slack:
                best, best_value = it, value
        proven = self._proven
        if proven is not None and proven is not best and any(it is proven for it in valid) \
                and math.isfinite(best_value):
            if proven.check(ver, w).value <= best_value + self._noise * max(1.0, abs(best_value)):
                return proven
        return best

    def _finish(self, w, best: Iterate | None, kind: str, base: Parameters, started: float,
                method: str | None = None) -> ForceSolution:
        spec = self.spec
        status, reason, best_alpha, value = "optimal", "", None, float("nan")
        if kind == "solved" and best is None:
            status, reason = "failed", "no solve passed the independent checks (equilibrium, " \
                                       "bounds, soft-contact verification)"
        elif kind == "solved" and best is not None and not best.check(
                self.verifier, w).holds(spec.alpha_limit):
            # the forces balance the load within the bounds (they passed the checks) but not
            # inside the friction limits: the grasp slips; keep them as the best found
            status = "slips"
            # (with the answer's own A: the optimistic start's parameters are a relaxation)
            A = spec.own_A(best.forces) if best.params is self._optimistic else best.params.A
            reason = checks.diagnose(spec, A, w, self._make_step)
            if spec.objective == "min_alpha":
                best_alpha = float(np.max(best.check(self.verifier, w).alpha[0]))
                reason += f" (smallest achievable max α = {best_alpha:.4g})"
        elif kind == "infeasible":
            status, reason = "infeasible", checks.diagnose(spec, base.A, w, self._make_step)
        elif kind == "unbounded":
            if spec.has_max_normal:  # every force is bounded: a numerical failure
                reason = (f"the solver declared the program unbounded although "
                          f"max_normal_force = {spec.max_normal:g} N bounds every force "
                          f"(a numerical failure, {self._solver_status})")
            else:
                reason = ("unbounded: the objective improves without limit "
                          "(is max_normal_force infinite?)")
            status = "failed"
        elif kind != "solved":
            status, reason = "failed", f"solver failure ({self._solver_status})"
        forces = best.forces if (status in ("optimal", "slips") and best is not None) else None
        if forces is not None and best is not None:
            value = best.check(self.verifier, w).value
            value = -value if spec.objective in ("max_margin", "robust") else value
        solution = ForceSolution(
            self.grasp, forces, status, reason, spec.model, spec.objective, self.backend, w,
            alpha_limit=spec.alpha_limit, n_facets=spec.n_facets, objective_value=value,
            best_max_alpha=best_alpha, solver_status=self._solver_status,
            iterations=self._iterations, cone_solves=self._solves,
            refine_iterations=self._rounds,
            solve_time=time.perf_counter() - started,
            soft_method=method or ("conservative" if self._variable_A else "constant"))
        if solution.feasible:
            self.last = solution
        return solution


def check_warm(warm) -> None:
    if warm is not None and not isinstance(warm, ForceSolution):
        raise InputError(f"warm: must be a ForceSolution of an earlier solve or None "
                         f"(got {quote(warm)})")


def _optimistic_parameters(spec: ProblemSpec) -> Parameters | None:
    """The first-order model's parameters at f_n = f_max, m_n = 0 (every contact's smallest A
    on the feasible set, ȳ = 0), whose program max_margin refinement solves first
    (``ForceOptions.optimistic_start``, :meth:`ForceOptimizer._optimistic_solve`); or None: another
    objective, disturbance scenarios, no normal-force limit, no force-dependent A, a clamped
    κ (then that program is no relaxation) or another model than ``linear``. The linear
    surface's kink at m_n = 0 often leaves every contact but the torsion-loaded ones at
    m_n = 0 and those at f_max, where A(f_max) is exact: the relaxation is then tight (on
    the Allegro ball and cylinder examples for nearly every grasp). Under the ellipse and
    box models it seldom is, and the solve would only add to the conservative start's."""
    if not (spec.objective == "max_margin" and spec.model == "linear" and spec.has_max_normal
            and spec.n_scenarios == 1 and spec.variable_A
            and np.array_equal(spec.kappa, spec.true_kappa)):
        return None
    anchor = np.zeros(spec.m)
    anchor[spec.normal_index] = spec.max_normal
    return spec.linearization(anchor)


def solve_force_problem(problem: ForceProblem, backend: str | Unset = UNSET, *,
                        options: ForceOptions | None = None, soft: str | Unset = UNSET,
                        tol: float | Unset = UNSET, warm: ForceSolution | None = None,
                        parametrize: bool | Unset = UNSET) -> ForceSolution:
    """Solve a problem from :func:`~grasp_planner.optimize.problem.build_force_problem`
    (its model and objective are the problem's; the other options as
    :func:`optimize_forces`)."""
    if not isinstance(problem, ForceProblem):
        raise InputError(f"problem: must be a ForceProblem of build_force_problem "
                         f"(got {quote(problem)})")
    opt = ForceOptimizer(problem.spec.grasp, backend=backend, options=options, soft=soft,
                         tol=tol, parametrize=parametrize, problem=problem)
    return opt.solve(problem.w_ext, warm=warm)
