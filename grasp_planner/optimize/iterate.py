"""What the solve loop passes around: an iterate (forces and the parameters that gave them)
and the failure of one convex solve."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp_planner.optimize import checks
from grasp_planner.optimize.spec import Parameters
from grasp_planner.optimize.step import StepResult


@dataclass
class Iterate:
    """Forces from one convex solve (or Dinkelbach run) and the parameters it used."""

    forces: np.ndarray
    params: Parameters
    checked: checks.Evaluation | None = None  # the independent evaluation, once computed

    def check(self, verifier: checks.Verifier, w) -> checks.Evaluation:
        """The independent evaluation of the forces under load w (computed once)."""
        if self.checked is None:
            self.checked = verifier.evaluate(self.forces, w)
        return self.checked


class Failure(Exception):
    """A convex solve that did not end "solved" (its :class:`StepResult` says how)."""

    def __init__(self, result: StepResult):
        super().__init__(result.status)
        self.result = result
