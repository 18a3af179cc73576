"""The solve loop: Dinkelbach steps for min_alpha, soft-contact refinement, checks.

:class:`ForceOptimizer` keeps its backend solvers (the program, and for soft-contact
refinement the first-order model program and, if needed, the majorised one) and re-solves
them for new loads (only b changes) and new parameters (only their entries change);
:func:`optimize_forces` is the one-shot wrapper. The methods are described in the
:mod:`grasp_planner.optimize` docstring.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError, check_array, check_bool, quote
from ..grasp import Grasp, check_grasp
from . import checks
from .clarabel_backend import ClarabelStep
from .options import UNSET, ForceOptions, Unset, merge
from .problem import ForceProblem, assemble
from .solution import ForceSolution
from .spec import (
    Parameters,
    ProblemSpec,
    initial_parameters,
    layout_key,
    make_spec,
    respec,
)
from .step import Step, StepResult

MAX_DINKELBACH = 50
MAX_REFINE = 30
REFINE_TOL = 1e-9
#: a model step that realises less than this fraction of the gain it promised is followed by
#: a majorisation round (the ratio test of trust-region methods)
RHO = 0.25
#: θ's lower bound relative to the capacity in the majorisation (it sets curvature only)
THETA_MIN = 0.1


@dataclass
class _Iterate:
    """Forces from one convex solve (or Dinkelbach run) and the parameters it used."""

    forces: np.ndarray
    params: Parameters
    checked: checks.Evaluation | None = None  # the independent evaluation, once computed

    def check(self, verifier: checks.Verifier, w) -> checks.Evaluation:
        """The independent evaluation of the forces under load w (computed once)."""
        if self.checked is None:
            self.checked = verifier.evaluate(self.forces, w)
        return self.checked


class _Failure(Exception):
    def __init__(self, result: StepResult):
        super().__init__(result.status)
        self.result = result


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
    own conservative answer; a new grasp starts cold. Options as :func:`optimize_forces`
    (``options``, a :class:`~grasp_planner.optimize.options.ForceOptions`, and keywords
    that replace its fields); ``problem`` (a :class:`ForceProblem`) or ``spec`` (a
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
        from .cvxpy_backend import CvxpyStep

        return CvxpyStep(spec, params, w_ext, self.tol, self.parametrize)

    def _majorized_step(self, params: Parameters, w_ext) -> Step:
        """The solver of the majorised program (built on first use, then updated)."""
        if self._mm_step is None:  # built with this load; solve() sets later ones
            self._mm_step = self._make_step(self.spec.majorized_copy(), params, w_ext)
        return self._mm_step

    # one convex solve and the Dinkelbach loop ------------------------------------------
    def _run(self, step, params: Parameters) -> tuple[np.ndarray, float]:
        """(forces, τ) of one solve; raises _Failure unless it solved."""
        step.set_parameters(params)
        result = step.solve()
        self._solves += 1
        self._iterations += result.iterations
        self._solver_status = result.solver_status
        if result.status != "solved" or result.forces is None:
            raise _Failure(result)
        return result.forces, result.tau

    def _solve_fixed(self, step, base: Parameters, start) -> _Iterate:
        """Solve with A (θ, f̄) of ``base`` fixed: one program, or a Dinkelbach run."""
        spec = self.spec
        if spec.objective == "min_alpha":
            return self._dinkelbach(step, base, start)
        first = self._first
        forces, _ = self._run(step, first if base is self._base else base.with_scales(
            first.capacity_scale, first.tau_coef))
        return _Iterate(forces, base)

    def _dinkelbach(self, step, base: Parameters, start) -> _Iterate:
        """min_f max_i N_i/D_i for fixed ``base``; see the package docstring."""
        spec, n = self.spec, self.spec.n_contacts
        lam, F = (1.0, np.ones(n)) if start is None else start
        f, _ = self._run(step, base.with_scales(lam, _tau_column(F, spec.force_unit)[0]))
        lam = float(np.max(spec.model_alpha(f, base)))
        eps = 10.0 * self.tol
        for _ in range(MAX_DINKELBACH):
            # F(λ) = min_f max_i (N_i(f) − λ D_i(f)) / D_i(f_k) ≤ 0, = 0 only at the optimum
            scaled, unit = self._dinkelbach_scales(f, base, lam)
            f_new, t = self._run(step, scaled)
            t /= unit
            lam_new = float(np.max(spec.model_alpha(f_new, base)))
            progress = lam - lam_new
            if lam_new < lam:
                f, lam = f_new, lam_new
            if -t <= eps * max(1.0, lam) or progress <= eps * max(1.0, lam):
                break
        return _Iterate(f, base)

    def _start(self, forces, params: Parameters):
        if self.spec.objective != "min_alpha" or forces is None:
            return None
        D = self.spec.capacity(forces)
        lam = float(np.max(self.spec.model_alpha(forces, params)))
        if not (np.isfinite(lam) and np.all(D > 0)):
            return None
        return lam, D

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
        _check_warm(warm)
        if warm is None and self.warm_start and self.last is not None:
            warm = self.last
        warm_f = warm.forces if warm is not None else None
        started = time.perf_counter()
        self._solves = self._iterations = self._rounds = 0
        self._proven: _Iterate | None = None  # the iterate the refinement proved stationary
        self._solver_status = ""
        self._load = w
        for step in (self._step, self._lin_step, self._mm_step):
            if step is not None:
                step.set_load(w)
        base = self._base  # A at f_min: conservative for soft contacts
        iterates: list[_Iterate] = []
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
                iterates.append(_Iterate(f, self._first))
            elif not iterates:
                iterates.append(self._solve_fixed(first, base, self._start(warm_f, base)))
            if self.refine and self._proven is None:
                iterates += self._refine(iterates[0], w)
        except _Failure as failure:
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

    def _optimistic_solve(self, step: Step, w) -> _Iterate | None:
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
        except _Failure:
            return None
        it = _Iterate(f, params)
        checked = it.check(self.verifier, w)
        if checked.problems or not checked.value <= t + self._noise * max(1.0, abs(t)):
            return None
        return it

    def _linear_step(self, params: Parameters, w_ext) -> Step:
        """The solver of the first-order model program (built on first use, then updated)."""
        if self._lin_step is None:  # built with this load; solve() sets later ones
            self._lin_step = self._make_step(self.spec.linearized_copy(), params, w_ext)
        return self._lin_step

    def _refine(self, start: _Iterate, w) -> list[_Iterate]:
        """Soft-contact refinement from the conservative answer ``start``; the candidates.

        The start itself is first offered to the dual certificate (:meth:`_dual_certified`):
        stationary already, it is the answer after one round. Each round solves the
        first-order model at the anchor (A(f_n)|m_n| replaced by its tangent model, see
        :mod:`~grasp_planner.optimize.spec`; for min_alpha one Dinkelbach step with λ and D at
        the anchor). If the model cannot improve on the anchor by more
        than the solver's noise (10 tol, at least REFINE_TOL, relative), the anchor is
        stationary: stop, proven. If it can and its answer is valid and better, that answer
        is the next anchor (proven stationary at once if the step's repaired dual bounds the
        model there within the noise: :meth:`_dual_certified`); if it realised less than RHO
        of the promised gain, the next round is a majorisation round
        (:meth:`_majorized_round`, whose answer is never worse than the anchor), which keeps
        the model steps from crawling. A promise that does not hold up at all, or a negative
        promise (an inaccurate solve), also gets a majorisation round. A round that gains no
        more than the noise is a fixed point of the bound: with model steps, the next
        round's model step then proves it (or moves on); a gain promised there and not
        delivered ends the loop unproven. Values here are the program's
        own criterion with each contact's own A(f_n) (:meth:`_program_value`): the one the
        model and the bound are exact for. min_force (whose answers must keep α ≤ target,
        which a model step need not) uses majorisation rounds only.
        """
        spec = self.spec
        out: list[_Iterate] = []
        current, params = start, spec.linearization(start.forces)
        value = self._program_value(start, params, w)
        models = self.options.model_steps and spec.objective != "min_force"
        trust = True  # whether the last model step kept its promise (the ratio test)
        settled = False  # the last majorisation round gained nothing: a model step must prove it
        if np.isfinite(value) and self._dual_certified(params, w, value):
            self._rounds = 1  # the start is stationary: the certificate is this round's model
            self._proven = start
            return out
        try:
            while self._rounds < MAX_REFINE:
                self._rounds += 1
                scale = self._noise * max(1.0, abs(value)) if np.isfinite(value) else 0.0
                if models and trust and np.isfinite(value):
                    try:
                        gain, it = self._model_step(current.forces, params, w, value)
                    except _Failure:  # the model program failed: majorisation from here on
                        models = False
                    else:
                        # a gain below −noise is an inaccurate solve, not a proof
                        if abs(gain) <= scale:
                            self._proven = current  # proven: the anchor is stationary
                            break
                        if gain > scale:
                            out.append(it)
                            new_params = spec.linearization(it.forces)
                            new = self._program_value(it, new_params, w)
                            if new < value - scale:
                                trust = value - new >= RHO * gain
                                current, params, value = it, new_params, new
                                settled = False
                                if trust and self._dual_certified(params, w, value):
                                    self._proven = current
                                    break
                                continue
                        if settled:
                            # after a fixed point of the bound: an inaccurate model step
                            # leaves it the proof; a gain it promises but does not deliver
                            # leaves no proof
                            if gain < -scale:
                                self._proven = current
                            break
                trust = True
                out.append(self._majorized_round(current.forces, w))
                new_params = spec.linearization(out[-1].forces)
                new = self._program_value(out[-1], new_params, w)
                # (after an invalid start, value = inf, any valid answer is progress)
                if not new < value - scale:  # a fixed point of the bound, if both are valid
                    if models and np.isfinite(value):
                        # a bound with much curvature can stall short of a stationary
                        # point: the model step at the anchor decides
                        settled = True
                        continue
                    if np.isfinite(value) and new <= value + scale:
                        self._proven = current  # (no model step: the fixed point proves it)
                    break
                current, params, value = out[-1], new_params, new
                settled = False
        except _Failure:
            pass  # keep the iterates so far: each is a verified, feasible answer
        return out

    def _dual_certified(self, params: Parameters, w, value: float) -> bool:
        """Whether the model program at the anchor (``params``, its linearisation; ``value``,
        its value) is proven unable to gain more than the noise without solving it: a dual
        bound (:meth:`ClarabelStep.dual_bound`) within the noise of the value. max_margin
        only, whose model steps change only the linearisation (the bound covers one
        scenario); otherwise False."""
        opts = self.options
        if not (opts.dual_certificate and opts.model_steps and self.spec.objective == "max_margin"):
            return False
        step = self._linear_step(params, w)
        bound = getattr(step, "dual_bound", None)
        if bound is None:
            return False
        d = bound(params)
        return d is not None and abs(value - d) <= self._noise * max(1.0, abs(value))

    def _program_value(self, it: _Iterate, params: Parameters, w) -> float:
        """The refinement's criterion at an iterate: inf unless its forces pass the checks.

        max_margin/robust: τ = max_ji (N_ji − D_ji) [N] and min_alpha: max_i α_i, both with
        the program's surfaces and κ and each contact's own A (``params``, the
        linearisation at the iterate: the model is exact there); min_force: Σ f_n as the
        verifier computes it. For ``exact`` the program's surface is the inscribed polygon,
        so this differs from the verifier's value (the exact curve), which still decides
        which candidate is returned.

        When the verifier's gauge and capacity are the program's
        (:attr:`~grasp_planner.optimize.checks.Evaluation.program_terms`) and it judged
        with ``params.A`` itself (no A floor reached), the value is made from its numbers:
        the same operations on the same numbers as ``model_tau`` / ``model_alpha``, so the
        same bits (tested); otherwise it is computed again.
        """
        checked = it.check(self.verifier, w)
        if checked.problems:
            return float("inf")
        spec = self.spec
        if spec.objective == "min_force":
            return checked.value
        terms = checked.program_terms
        # (a majorising or linearising spec's model_alpha would use its own torsion term)
        if terms is not None and not (spec.majorize or spec.linearize) and bool(
                (params.A == terms[2]).all()):
            N, D, _ = terms
            # min_alpha: the verifier's value is max_i N_0i / D_0i; max_margin/robust:
            # model_tau's max_ji (N_ji − D_ji)
            return checked.value if spec.objective == "min_alpha" else float((N - D).max())
        if spec.objective == "min_alpha":
            return float(np.max(spec.model_alpha(it.forces, params)))
        return spec.model_tau(it.forces, params)

    def _model_step(self, anchor, params: Parameters, w, value: float | None = None
                    ) -> tuple[float, _Iterate]:
        """Solve the first-order model at ``anchor``; (what it gains on the anchor, answer).

        ``params``: :meth:`~grasp_planner.optimize.spec.ProblemSpec.linearization` at the
        anchor (a = b = 1: max_margin's and robust's scales); ``value``: the anchor's
        :meth:`_program_value`, if known (the model's own value there). max_margin/robust:
        the anchor's τ under the model minus the model's optimum τ [N]; min_alpha: −t of
        the Dinkelbach step (λ = the anchor's max α, D = its capacities), which is 0 at the
        anchor.
        """
        spec = self.spec
        if spec.objective == "min_alpha":
            step, unit = self._dinkelbach_scales(anchor, params, value)
            f, t = self._run(self._linear_step(step, w), step)
            return -t / unit, _Iterate(f, step)
        f, t = self._run(self._linear_step(params, w), params)
        tau = spec.model_tau(anchor, params) if value is None else value
        return tau - t, _Iterate(f, params)

    def _majorized_round(self, anchor, w) -> _Iterate:
        """One majorisation–minimisation round at ``anchor`` (its answer satisfies the true
        criterion and is no worse than the anchor: the bound and its gradient are exact
        there); min_alpha makes one Dinkelbach step (λ and D at the anchor)."""
        spec = self.spec
        base = spec.majorization(anchor, THETA_MIN)
        step = self._majorized_step(base, w)
        if spec.objective == "min_alpha":
            f, _ = self._run(step, self._dinkelbach_scales(anchor, base)[0])
            return _Iterate(f, base)
        return self._solve_fixed(step, base, self._start(anchor, base))

    def _dinkelbach_scales(self, anchor, params: Parameters, lam: float | None = None
                           ) -> tuple[Parameters, float]:
        """``params`` with the normalised Dinkelbach step's scales at ``anchor``, and the unit
        of its τ: a = λ, its max α under ``params`` (if not given), and b = D̄/s, its
        capacities in the unit s of :func:`_tau_column` (N ≤ λ D + D̄ t, τ = s t)."""
        if lam is None:
            lam = float(np.max(self.spec.model_alpha(anchor, params)))
        b, unit = _tau_column(np.maximum(self.spec.capacity(anchor), 1e-12),
                              self.spec.force_unit)
        return params.with_scales(lam, b), unit

    def _select(self, iterates: list[_Iterate], w) -> _Iterate | None:
        """The valid iterate with the best objective judged by slip (own A).

        The last one unless an earlier one is better by more than the solver's noise; the
        iterate the refinement proved stationary wherever it is within that noise of the
        best (a majorisation fixed point's last answer ties with its proven anchor).
        """
        spec, ver = self.spec, self.verifier
        valid: list[_Iterate] = []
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

    def _finish(self, w, best: _Iterate | None, kind: str, base: Parameters, started: float,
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


def _check_warm(warm) -> None:
    if warm is not None and not isinstance(warm, ForceSolution):
        raise InputError(f"warm: must be a ForceSolution of an earlier solve or None "
                         f"(got {quote(warm)})")


def _tau_column(D: np.ndarray, floor: float = 1.0) -> tuple[np.ndarray, float]:
    """A Dinkelbach step's τ coefficients b (1, n) for capacities D̄ (n,) [N], and τ's unit s.

    The step N ≤ λ D + D̄ t has a dimensionless t; it is solved as N ≤ λ D + (D̄/s) τ with
    τ = s t and s = max(floor, max D̄) [N] (``floor``: the spec's
    :attr:`~grasp_planner.optimize.spec.ProblemSpec.force_unit`, the unit the solver sees
    forces in), so that τ's column is at most 1 in that unit, as in the max-margin program
    (τ in newtons). With D̄ as the column, kN loads put coefficients of ~1e4 beside a t of
    ~1e-2, and Clarabel returned "Solved" with t > 0 (impossible: the anchor gives t = 0):
    on the grasps of ``benchmarks/force_scale.py`` at 10⁴ times their forces, α came out
    up to 104× too large.
    """
    unit = max(floor, float(D.max()))
    return D[None, :] / unit, unit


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


def optimize_forces(grasp: Grasp, model: str | Unset = UNSET, objective: str | Unset = UNSET,
                    backend: str | Unset = UNSET, *, options: ForceOptions | None = None,
                    soft: str | Unset = UNSET, alpha_target: float | Unset = UNSET,
                    norm: str | Unset = UNSET, n_facets: int | Unset = UNSET,
                    tol: float | Unset = UNSET, parametrize: bool | Unset = UNSET,
                    disturbances: ArrayLike | None = None, sensitivity: ArrayLike | None = None,
                    warm: ForceSolution | None = None, cache: bool = True) -> ForceSolution:
    """Contact forces for ``grasp`` that hold its load with the best slip objective.

    With the Clarabel backend the program's structure is kept per contact layout
    (:func:`cached_optimizer`): a grasp of a layout seen before only writes its numbers
    (grasp matrix, joint-torque rows, load) into the kept program; ``cache=False`` builds
    everything afresh. Either way the answer is the same.

    Args:
        grasp: a :class:`~grasp_planner.grasp.Grasp` (G, w_ext, contacts, limits, J).
        model: limit surface, ``linear`` | ``ellipse`` | ``exact`` | ``box``.
        objective: ``min_alpha`` | ``max_margin`` | ``min_force`` | ``robust``.
        backend: ``clarabel`` (direct, default) or ``cvxpy`` (readable reference).
        options: a :class:`~grasp_planner.optimize.options.ForceOptions` (None: its
            defaults); each keyword given here and below replaces its field of that name
            (:class:`ForceOptions` says what each means).
        soft: ``refine`` (default) or ``conservative``.
        alpha_target: the α bound of ``min_force``.
        norm: ``sum`` or ``max``: the norm of the normal forces ``min_force`` minimises.
        n_facets: facets of the ``exact`` surface's inner polygon.
        tol: Clarabel's tolerances (gap and feasibility).
        parametrize: cvxpy backend only: DPP parameters (True) or a rebuild per solve.
        disturbances: (k, 6) disturbance wrenches [N, N·m] (``robust``): the vertices of
            the disturbance polytope.
        sensitivity: S (m, 6), force change per disturbance δf = S δw (``robust``), e.g.
            :func:`grasp_planner.stiffness.force_sensitivity`.
        warm: a previous solution of the same problem to start from.
        cache: keep and reuse the solver structure per layout (Clarabel backend).

    Returns:
        a :class:`~grasp_planner.optimize.solution.ForceSolution`.
    """
    opts = merge(options, dict(model=model, objective=objective, backend=backend, soft=soft,
                               alpha_target=alpha_target, norm=norm, n_facets=n_facets, tol=tol,
                               parametrize=parametrize))
    # the arguments make_spec does not see when respec reuses a spec, checked before use
    check_grasp(grasp)
    _check_warm(warm)
    if not check_bool("cache", cache) or opts.backend != "clarabel":
        opt = ForceOptimizer(grasp, options=opts, disturbances=disturbances,
                             sensitivity=sensitivity)
        return opt.solve(warm=warm)
    # the spec from the blocks of the optimiser these options used last, when the grasp has
    # its contact models (respec checks that, and gives make_spec's spec); the layout is then
    # looked up by its full key as always
    recent = _recent()
    key = (opts.model, opts.objective, *opts.solver_key)
    last = recent.get(key)
    spec_options: dict[str, Any] = dict(
        alpha_target=opts.alpha_target, norm=opts.norm, disturbances=disturbances,
        sensitivity=sensitivity, n_facets=opts.n_facets)
    spec = None if last is None else respec(last.spec, grasp, opts.model, opts.objective,
                                            **spec_options)
    if spec is None:
        spec = make_spec(grasp, opts.model, opts.objective, **spec_options)
    opt = cached_optimizer(spec, options=opts)
    if len(recent) >= CACHE_SIZE:
        recent.clear()
    recent[key] = opt
    return opt.solve(warm=warm, grasp=grasp)


#: how many layouts :func:`optimize_forces` keeps a solver for, per thread
CACHE_SIZE = 16
_local = threading.local()


def cached_optimizer(spec: ProblemSpec, soft: str | Unset = UNSET, tol: float | Unset = UNSET,
                     *, options: ForceOptions | None = None) -> ForceOptimizer:
    """The Clarabel optimiser kept for ``spec``'s layout (built on first use), per thread.

    Keyed by :func:`~grasp_planner.optimize.spec.layout_key` with the options' solver
    fields (:attr:`ForceOptions.solver_key`: ``soft``, ``tol``, the refinement switches;
    ``soft`` and ``tol`` given here replace those of ``options``); the least recently used
    of more than :data:`CACHE_SIZE` layouts is dropped. It does not warm-start from
    earlier calls, so its answers are those of a fresh build.
    """
    opts = merge(options, dict(soft=soft, tol=tol))
    cache: OrderedDict | None = getattr(_local, "optimizers", None)
    if cache is None:
        cache = _local.optimizers = OrderedDict()
    layout = layout_key(spec)
    key = (layout, *opts.solver_key)
    opt = cache.get(key)
    if opt is None:
        opt = ForceOptimizer(spec.grasp, options=opts.replace(backend="clarabel"),
                             warm_start=False, spec=spec)
        cache[key] = opt
        while len(cache) > CACHE_SIZE:
            cache.popitem(last=False)
    else:
        cache.move_to_end(key)
        opt.adopt(spec, layout)
    return opt


def _recent() -> dict:
    """This thread's last optimiser per (model, objective, solver key) of optimize_forces."""
    recent = getattr(_local, "recent", None)
    if recent is None:
        recent = _local.recent = {}
    return recent


def clear_cache() -> None:
    """Forget this thread's kept optimisers (:func:`cached_optimizer`)."""
    _local.optimizers = OrderedDict()
    _local.recent = {}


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
