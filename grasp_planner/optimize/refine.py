"""Soft-contact refinement: from the conservative answer to a stationary point.

:class:`Refinement` holds one call's loop state (the anchor, its parameters and value, the
ratio test's verdict, the rounds, the iterate proven stationary) and runs the rounds of
first-order model steps, dual certificates and majorisation rounds described in the
:mod:`grasp_planner.optimize` docstring, on the solvers of the
:class:`~grasp_planner.optimize.optimizer.ForceOptimizer` it was made for.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from grasp_planner.optimize import checks
from grasp_planner.optimize.dinkelbach import dinkelbach_scales, dinkelbach_start
from grasp_planner.optimize.iterate import Failure, Iterate
from grasp_planner.optimize.options import ForceOptions
from grasp_planner.optimize.spec import Parameters, ProblemSpec
from grasp_planner.optimize.step import Step

MAX_REFINE = 30
REFINE_TOL = 1e-9
#: a model step that realises less than this fraction of the gain it promised is followed by
#: a majorisation round (the ratio test of trust-region methods)
RHO = 0.25
#: θ's lower bound relative to the capacity in the majorisation (it sets curvature only)
THETA_MIN = 0.1


class Solvers(Protocol):
    """What the refinement uses of its optimiser: the options, the verifier and the solves
    (each counted by the optimiser)."""

    spec: ProblemSpec
    options: ForceOptions
    verifier: checks.Verifier
    _noise: float

    def _run(self, step: Step, params: Parameters) -> tuple[np.ndarray, float]: ...
    def _linear_step(self, params: Parameters, w_ext: Any) -> Step: ...
    def _majorized_step(self, params: Parameters, w_ext: Any) -> Step: ...
    def _solve_fixed(self, step: Step, base: Parameters, start: Any) -> Iterate: ...


class Refinement:
    """One call's soft-contact refinement on the solvers of ``opt`` under load ``w`` (6,).

    :meth:`run` returns the candidates; afterwards :attr:`rounds` counts the rounds made and
    :attr:`proven` is the iterate proven stationary (None: no proof).
    """

    def __init__(self, opt: Solvers, w):
        self.opt, self.spec, self.w = opt, opt.spec, w
        # relative changes of an objective below this are the solver's noise (its tolerances)
        self.noise = opt._noise
        self.rounds = 0
        self.proven: Iterate | None = None
        self.current: Iterate | None = None  # the anchor
        self.params: Parameters | None = None  # the first-order model at the anchor
        self.value = float("inf")  # the anchor's program_value
        self.trust = True  # whether the last model step kept its promise (the ratio test)
        self.settled = False  # the last majorisation round gained nothing: a model step must
        # prove it
        self.models = False  # model steps are tried (off after a model program failed)

    def run(self, start: Iterate) -> list[Iterate]:
        """Soft-contact refinement from the conservative answer ``start``; the candidates.

        The start itself is first offered to the dual certificate (:meth:`dual_certified`):
        stationary already, it is the answer after one round. Each round solves the
        first-order model at the anchor (A(f_n)|m_n| replaced by its tangent model, see
        :mod:`~grasp_planner.optimize.spec`; for min_alpha one Dinkelbach step with λ and D at
        the anchor). If the model cannot improve on the anchor by more
        than the solver's noise (10 tol, at least REFINE_TOL, relative), the anchor is
        stationary: stop, proven. If it can and its answer is valid and better, that answer
        is the next anchor (proven stationary at once if the step's repaired dual bounds the
        model there within the noise: :meth:`dual_certified`); if it realised less than RHO
        of the promised gain, the next round is a majorisation round
        (:meth:`majorized_round`, whose answer is never worse than the anchor), which keeps
        the model steps from crawling. A promise that does not hold up at all, or a negative
        promise (an inaccurate solve), also gets a majorisation round. A round that gains no
        more than the noise is a fixed point of the bound: with model steps, the next
        round's model step then proves it (or moves on); a gain promised there and not
        delivered ends the loop unproven. Values here are the program's
        own criterion with each contact's own A(f_n) (:meth:`program_value`): the one the
        model and the bound are exact for. min_force (whose answers must keep α ≤ target,
        which a model step need not) uses majorisation rounds only.
        """
        spec = self.spec
        out: list[Iterate] = []
        self.current, self.params = start, spec.linearization(start.forces)
        self.value = self.program_value(start, self.params)
        self.models = self.opt.options.model_steps and spec.objective != "min_force"
        self.trust, self.settled = True, False
        if np.isfinite(self.value) and self.dual_certified(self.params, self.value):
            self.rounds = 1  # the start is stationary: the certificate is this round's model
            self.proven = start
            return out
        try:
            while self.rounds < MAX_REFINE:
                self.rounds += 1
                if self._round(out):
                    break
        except Failure:
            pass  # keep the iterates so far: each is a verified, feasible answer
        return out

    def _round(self, out: list[Iterate]) -> bool:
        """One round (its answers appended to ``out``); True: the loop ends."""
        spec, value = self.spec, self.value
        assert self.current is not None and self.params is not None
        scale = self.noise * max(1.0, abs(value)) if np.isfinite(value) else 0.0
        if self.models and self.trust and np.isfinite(value):
            try:
                gain, it = self.model_step(self.current.forces, self.params, value)
            except Failure:  # the model program failed: majorisation from here on
                self.models = False
            else:
                # a gain below −noise is an inaccurate solve, not a proof
                if abs(gain) <= scale:
                    self.proven = self.current  # proven: the anchor is stationary
                    return True
                if gain > scale:
                    out.append(it)
                    new_params = spec.linearization(it.forces)
                    new = self.program_value(it, new_params)
                    if new < value - scale:
                        self.trust = value - new >= RHO * gain
                        self.current, self.params, self.value = it, new_params, new
                        self.settled = False
                        if self.trust and self.dual_certified(new_params, new):
                            self.proven = it
                            return True
                        return False
                if self.settled:
                    # after a fixed point of the bound: an inaccurate model step leaves it
                    # the proof; a gain it promises but does not deliver leaves no proof
                    if gain < -scale:
                        self.proven = self.current
                    return True
        self.trust = True
        out.append(self.majorized_round(self.current.forces))
        new_params = spec.linearization(out[-1].forces)
        new = self.program_value(out[-1], new_params)
        # (after an invalid start, value = inf, any valid answer is progress)
        if not new < value - scale:  # a fixed point of the bound, if both are valid
            if self.models and np.isfinite(value):
                # a bound with much curvature can stall short of a stationary point: the
                # model step at the anchor decides
                self.settled = True
                return False
            if np.isfinite(value) and new <= value + scale:
                self.proven = self.current  # (no model step: the fixed point proves it)
            return True
        self.current, self.params, self.value = out[-1], new_params, new
        self.settled = False
        return False

    def dual_certified(self, params: Parameters, value: float) -> bool:
        """Whether the model program at the anchor (``params``, its linearisation; ``value``,
        its value) is proven unable to gain more than the noise without solving it: a dual
        bound (:meth:`ClarabelStep.dual_bound`) within the noise of the value. max_margin
        only, whose model steps change only the linearisation (the bound covers one
        scenario); otherwise False."""
        opts = self.opt.options
        if not (opts.dual_certificate and opts.model_steps and self.spec.objective == "max_margin"):
            return False
        step = self.opt._linear_step(params, self.w)
        bound = getattr(step, "dual_bound", None)
        if bound is None:
            return False
        d = bound(params)
        return d is not None and abs(value - d) <= self.noise * max(1.0, abs(value))

    def program_value(self, it: Iterate, params: Parameters) -> float:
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
        checked = it.check(self.opt.verifier, self.w)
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

    def model_step(self, anchor, params: Parameters, value: float | None = None
                   ) -> tuple[float, Iterate]:
        """Solve the first-order model at ``anchor``; (what it gains on the anchor, answer).

        ``params``: :meth:`~grasp_planner.optimize.spec.ProblemSpec.linearization` at the
        anchor (a = b = 1: max_margin's and robust's scales); ``value``: the anchor's
        :meth:`program_value`, if known (the model's own value there). max_margin/robust:
        the anchor's τ under the model minus the model's optimum τ [N]; min_alpha: −t of
        the Dinkelbach step (λ = the anchor's max α, D = its capacities), which is 0 at the
        anchor.
        """
        spec = self.spec
        if spec.objective == "min_alpha":
            step, unit = dinkelbach_scales(spec, anchor, params, value)
            f, t = self.opt._run(self.opt._linear_step(step, self.w), step)
            return -t / unit, Iterate(f, step)
        f, t = self.opt._run(self.opt._linear_step(params, self.w), params)
        tau = spec.model_tau(anchor, params) if value is None else value
        return tau - t, Iterate(f, params)

    def majorized_round(self, anchor) -> Iterate:
        """One majorisation–minimisation round at ``anchor`` (its answer satisfies the true
        criterion and is no worse than the anchor: the bound and its gradient are exact
        there); min_alpha makes one Dinkelbach step (λ and D at the anchor)."""
        spec = self.spec
        base = spec.majorization(anchor, THETA_MIN)
        step = self.opt._majorized_step(base, self.w)
        if spec.objective == "min_alpha":
            f, _ = self.opt._run(step, dinkelbach_scales(spec, anchor, base)[0])
            return Iterate(f, base)
        return self.opt._solve_fixed(step, base, dinkelbach_start(spec, anchor, base))
