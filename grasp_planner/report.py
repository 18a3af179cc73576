"""The planner's report: typed sections whose ``to_dict()`` is the JSON report (docs/report.md).

``status`` is the verdict about the grasp under its nominal load:

- ``holds``: forces exist within every limit with max α ≤ 1 (exit code 0);
- ``slips``: the load can be balanced within the normal-force and joint-torque limits,
  but not inside the friction limits — the report gives the best forces found and
  ``best_max_alpha`` (> 1), the smallest max α the limits allow (exit code 1);
- ``infeasible``: no forces balance the load within the limits at all (exit code 1);
- ``failed``: the solver failed numerically; not a verdict about the grasp (exit code 3).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

from .sections import (
    DisturbanceSection,
    PadSection,
    SimulationSection,
    SolverSection,
    StiffnessSection,
    to_jsonable,
)

#: The CLI's exit codes, by status (2 is bad input).
EXIT_CODES = {"holds": 0, "slips": 1, "infeasible": 1, "failed": 3}


@dataclass
class ContactReport:
    """One contact: its frame in the hand frame, its force and how close it is to slipping.

    ``force`` is [f_l, f_m, f_n, m_n] ([f_l, f_m, f_n] for a point contact) [N, N·m];
    ``mu`` the effective friction coefficient f_max / f_n (μ itself for Coulomb friction);
    ``A`` [1/m]; ``patch_radius`` [m]; ``alpha`` eq. 3; ``margin`` = −V [N];
    ``pad_stiffness`` the pad used by the stiffness model, at the planned force:
    ``{normal [N/m], tangential [N/m], torsional [N·m/rad], source}`` with source
    ``hertz``, ``flat_punch``, ``layer``, ``file``, ``file+<model>`` or ``default``
    (:mod:`grasp_planner.pad`); None when the pad depends on forces the plan does not have.
    """

    frame: str
    model: str
    position: list[float]
    normal: list[float]
    tangents: list[list[float]]
    force: list[float]
    mu: float
    A: float | None
    patch_radius: float
    alpha: float
    margin: float
    pad_stiffness: PadSection | None = None


@dataclass
class Report:
    """Everything :func:`grasp_planner.plan` found about one grasp (see the module docstring).

    ``com`` (3,) [m]: the object's centre of mass in the hand frame; ``w_ext`` (6,)
    [N, N·m]: the load about it (gravity plus the external wrench), so that G and the
    equilibrium G f + w_ext = 0 can be rebuilt from the report alone. ``best_max_alpha``:
    the smallest max α the limits allow (set when that is known: min_alpha, or slips).
    ``contact_check``: how the contact points were checked: ``surface`` (on the object's
    shape and on every fingertip's collision geometry), ``object_only``, ``fingertip_only``
    or ``unchecked`` (see :func:`grasp_planner.fingertip.contact_check`).
    """

    robot: str
    object: str
    model: str
    objective: str
    status: str
    max_alpha: float
    worst_contact: str | None
    min_margin: float
    contacts: list[ContactReport]
    joint_torques: dict[str, float]
    internal_forces: list[float]
    solver: SolverSection
    com: list[float] = field(default_factory=list)
    w_ext: list[float] = field(default_factory=list)
    best_max_alpha: float | None = None
    contact_check: str = "surface"
    disturbances: DisturbanceSection | None = None
    stiffness: StiffnessSection | None = None
    simulation: SimulationSection | None = None  # MuJoCo verification (grasp_planner.sim)
    reason: str | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def holds(self) -> bool:
        """True when the grasp holds the object under the nominal load."""
        return self.status == "holds"

    @property
    def exit_code(self) -> int:
        """The CLI's exit code: 0 holds, 1 slips or infeasible, 3 solver failure."""
        return EXIT_CODES[self.status]

    def to_dict(self) -> dict[str, Any]:
        """The JSON report; non-finite numbers become null; empty optional sections go."""
        data = to_jsonable(self)
        for key in ("reason", "notes", "simulation"):
            if not data[key]:
                del data[key]
        return data

    def to_json(self, indent: int | None = 2) -> str:
        """The report as JSON text (strict: no NaN/Infinity)."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    def write_json(self, path: str | os.PathLike) -> None:
        """Write the JSON report: atomically to a regular file, in place to a device or FIFO."""
        from .files import write_output

        write_output(path, self.to_json() + "\n", flag="--json")


__all__ = ["EXIT_CODES", "ContactReport", "Report"]
