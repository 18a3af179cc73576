"""The interface between the solve loop and a backend: one convex solve, repeated.

A backend step holds one convex program of a :class:`~grasp_planner.optimize.spec.ProblemSpec`
and re-solves it after new numbers are written into it: new
:class:`~grasp_planner.optimize.spec.Parameters` (capacity_scale, tau_coef, A and the
majorisation's anchor) or a new load w_ext (6,) [N, N·m].
:class:`~grasp_planner.optimize.clarabel_backend.ClarabelStep` and
:class:`~grasp_planner.optimize.cvxpy_backend.CvxpyStep` implement it; the solve
loop (:mod:`~grasp_planner.optimize.optimizer`) and the infeasibility diagnosis
(:func:`~grasp_planner.optimize.checks.diagnose`) use nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from grasp_planner.optimize.spec import Parameters, ProblemSpec


@dataclass
class StepResult:
    """One convex solve.

    ``status``: ``solved`` | ``infeasible`` | ``unbounded`` | ``failed``; ``forces`` (m,)
    [N, N·m] and ``tau`` (the objective variable; nan without one) when solved;
    ``iterations``: interior-point iterations; ``solve_time`` [s]; ``solver_status``: the
    backend's own status name.
    """

    status: str
    forces: np.ndarray | None
    tau: float
    iterations: int
    solve_time: float
    solver_status: str


class Step(Protocol):
    """What a backend provides for one convex program (see the module docstring)."""

    name: str

    @property
    def spec(self) -> ProblemSpec: ...

    def set_parameters(self, params: Parameters) -> None:
        """Write new parameters (shape (n_scenarios, n_contacts) each) into the program."""

    def set_load(self, w_ext) -> None:
        """Write a new external wrench (6,) [N, N·m] into the equilibrium rows."""

    def solve(self) -> StepResult:
        """Solve the program as it now stands."""
