"""The planner's report: typed sections whose ``to_dict()`` is the JSON report (docs/report.md).

``status`` is the verdict about the grasp under its nominal load:

- ``holds``: forces exist within every limit with max α ≤ 1;
- ``slips``: the load can be balanced within the normal-force and joint-torque limits,
  but not inside the friction limits — the report gives the best forces found and
  ``best_max_alpha`` (> 1), the smallest max α the limits allow;
- ``infeasible``: no forces balance the load within the limits at all;
- ``failed``: the solver failed numerically; not a verdict about the grasp (exit code 3).

``holds`` alone does not mean that the object stays in the hand. The **levels** of the
verdict (:data:`LEVELS`, each true, false, or None when it was not evaluated, with a
one-line reason) say how far the plan has been checked:

- ``nominal``: status ``holds`` (α ≤ 1 at the planned forces);
- ``stable``: the equilibrium is stable (:mod:`grasp_planner.analysis.stability`: the hand–object
  stiffness with the geometric terms of the contact forces is positive definite);
- ``robust``: the fraction of the disturbance samples under which some contact slips or
  separates (``disturbances.slip_fraction``, at the file's stiffness) is at most
  :data:`ROBUST_SLIP_FRACTION`;
- ``simulated``: MuJoCo (``--simulate``) held the object through the hold phase and lost
  it under at most :data:`SIMULATED_LOST_FRACTION` of the simulated disturbances.

A *gate* names a level; it passes when that level and every one before it is true
(:meth:`Report.judge`). The exit code (:attr:`Report.exit_code`): 0 passes, 1 fails, 3 the
solver failed (2, bad input, is the CLI's); the default gate is :data:`DEFAULT_REQUIRE`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

from grasp_planner.errors import ExitCode
from grasp_planner.report.sections import (
    DisturbanceSection,
    GripperSection,
    LevelSection,
    PadSection,
    SimulationSection,
    SolverSection,
    StabilitySection,
    StiffnessSection,
    VerdictSection,
    to_jsonable,
)

#: The exit codes by status under the ``nominal`` gate (2 is bad input); other gates can
#: turn a ``holds`` into 1 (:meth:`Report.judge`).
EXIT_CODES = {"holds": int(ExitCode.OK), "slips": int(ExitCode.FAILS),
              "infeasible": int(ExitCode.FAILS), "failed": int(ExitCode.FAILED)}
#: The levels of the verdict, weakest first; a gate requires its level and all before it.
LEVELS = ("nominal", "stable", "robust", "simulated")
#: The gate of the exit code unless one is chosen (``plan-grasp --require``).
DEFAULT_REQUIRE = "stable"
#: ``robust``: the largest disturbance slip fraction that passes. Over 34 shipped and
#: searched grasps simulated in MuJoCo, every stable grasp with a slip fraction <= 0.471
#: lost the object under at most 6 % of the simulated disturbances and every one with
#: >= 0.574 under at least 19 %: the gate sits in that gap (docs/report.md, "Levels of
#: the verdict", has the table).
ROBUST_SLIP_FRACTION = 0.5
#: ``simulated``: the largest fraction of the simulated disturbances under which MuJoCo may
#: lose the object (after holding it under the nominal load).
SIMULATED_LOST_FRACTION = 0.1


def _package_version() -> str:
    from grasp_planner.version import __version__

    return __version__


@dataclass
class ContactReport:
    """One contact: its frame in the hand frame, its force and how close it is to slipping.

    ``force`` is [f_l, f_m, f_n, m_n] ([f_l, f_m, f_n] for a point contact) [N, N·m];
    ``mu`` the effective friction coefficient f_max / f_n (μ itself for Coulomb friction);
    ``A`` [1/m]; ``patch_radius`` [m]; ``alpha`` eq. 3; ``margin`` = −V [N];
    ``pad_stiffness`` the pad used by the stiffness model, at the planned force:
    ``{normal [N/m], tangential [N/m], torsional [N·m/rad], source}`` with source
    ``hertz``, ``flat_punch``, ``layer``, ``file``, ``file+<model>`` or ``default``
    (:mod:`grasp_planner.mechanics.pad`); None when the pad depends on forces the plan does not
    have.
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
    or ``unchecked`` (see :func:`grasp_planner.robot.fingertip.contact_check`).
    ``configuration``: the hand's joints by name [rad or m] (:meth:`Hand.named_configuration
    <grasp_planner.robot.hand.Hand.named_configuration>`: what an object file's ``configuration``
    sets to give the same q); empty for a grasp without a hand. ``version``: the
    grasp_planner version that wrote the report.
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
    stability: StabilitySection | None = None
    gripper: GripperSection | None = None  # a two-pad pinch (grasp_planner.analysis.gripper)
    levels: dict[str, LevelSection] = field(default_factory=dict)
    verdict: VerdictSection | None = None
    reason: str | None = None
    notes: list[str] = field(default_factory=list)
    configuration: dict[str, float] = field(default_factory=dict)
    version: str = field(default_factory=_package_version)

    @property
    def holds(self) -> bool:
        """True when the grasp holds the object under the nominal load (level ``nominal``)."""
        return self.status == "holds"

    def level_values(self, robust_gate: float = ROBUST_SLIP_FRACTION,
                     simulated_gate: float = SIMULATED_LOST_FRACTION) -> dict[str, LevelSection]:
        """Every level (:data:`LEVELS`): true, false or None (not evaluated), and why."""
        return {"nominal": self._nominal(), "stable": self._stable(),
                "robust": self._robust(robust_gate),
                "simulated": self._simulated(simulated_gate)}

    def judge(self, require: str | None = None, robust_gate: float | None = None,
              simulated_gate: float | None = None) -> VerdictSection:
        """The verdict under the gate ``require`` (a level of :data:`LEVELS`; default the last
        gate judged, else :data:`DEFAULT_REQUIRE`); stores it and the levels in the report.

        The gate passes when its level and every level before it are true; ``failed`` is
        the first that is not (false, or None: not evaluated). ``robust_gate``: the largest
        slip fraction of ``robust`` (default :data:`ROBUST_SLIP_FRACTION`);
        ``simulated_gate``: the largest fraction of simulated disturbances that may lose the
        object (default :data:`SIMULATED_LOST_FRACTION`). Each default is the last judged.
        """
        from grasp_planner.errors import InputError, check_choice

        last = self.verdict
        require = require or (last.require if last else DEFAULT_REQUIRE)
        check_choice("verdict level", require, LEVELS)
        gates = {"robust gate": (robust_gate, last.robust_gate if last else ROBUST_SLIP_FRACTION),
                 "simulated gate": (simulated_gate, last.simulated_gate if last
                                    else SIMULATED_LOST_FRACTION)}
        values = {}
        for what, (given, default) in gates.items():
            value = default if given is None else float(given)
            if not 0.0 <= value <= 1.0:
                raise InputError(f"{what}: must be a fraction in [0, 1] (got {value:g})")
            values[what] = value
        robust, simulated = values["robust gate"], values["simulated gate"]
        self.levels = self.level_values(robust, simulated)
        failed = next((name for name in LEVELS[:LEVELS.index(require) + 1]
                       if self.levels[name].value is not True), None)
        if self.status == "failed":
            code = EXIT_CODES["failed"]
        else:
            code = 0 if failed is None else 1
        if failed is None:
            reason = f"passes {require}: {self.levels[require].reason}"
        else:
            lv = self.levels[failed]
            state = "not evaluated" if lv.value is None else "false"
            reason = f"fails {require}: {failed} is {state}: {lv.reason}"
        self.verdict = VerdictSection(require=require, passed=failed is None, failed=failed,
                                      reason=reason, exit_code=code, robust_gate=robust,
                                      simulated_gate=simulated)
        return self.verdict

    def passes(self, require: str | None = None) -> bool:
        """Whether the gate ``require`` passes (see :meth:`judge`)."""
        return self.judge(require).passed

    @property
    def level(self) -> str | None:
        """The strongest level that holds with every one before it (None: not even nominal)."""
        v = self.verdict
        values = self.level_values(v.robust_gate, v.simulated_gate) if v else \
            self.level_values()
        best = None
        for name in LEVELS:
            if values[name].value is not True:
                break
            best = name
        return best

    @property
    def exit_code(self) -> int:
        """The CLI's exit code under the gate (:meth:`judge`): 0 passes, 1 fails, 3 failed."""
        return self.judge().exit_code

    def _nominal(self) -> LevelSection:
        if self.status == "holds":
            return LevelSection(True, f"max alpha {self.max_alpha:.3g} <= 1 at the planned "
                                      "forces (nominal load)")
        if self.status == "failed":
            return LevelSection(None, "the solver failed: no verdict about the grasp")
        if self.status == "slips":
            best = f" (best achievable {self.best_max_alpha:.3g})" \
                if self.best_max_alpha is not None else ""
            return LevelSection(False, f"slips under the nominal load: max alpha "
                                       f"{self.max_alpha:.3g} > 1{best}")
        return LevelSection(False, "infeasible: no forces balance the load within the limits"
                            + (f" ({self.reason})" if self.reason else ""))

    def _stable(self) -> LevelSection:
        if self.stability is None:
            why = next((n for n in self.notes if n.startswith("stability not evaluated")),
                       "not evaluated: there are no planned forces")
            return LevelSection(None, why)
        return LevelSection(bool(self.stability.stable), self.stability.reason)

    def _robust(self, gate: float) -> LevelSection:
        d = self.disturbances
        if d is None:
            why = ("the nominal level fails" if self.status != "holds" else
                   "no disturbance analysis (--no-disturbances, 0 samples, or a grasp "
                   "stiffness that is singular: see the notes)")
            return LevelSection(None, f"not evaluated: {why}")
        sep = f" (a contact separates under {100 * d.separated_fraction:.3g} %)" \
            if d.separated_fraction > 0 else ""
        line = (f"slip fraction {d.slip_fraction:.4g} {'<=' if d.slip_fraction <= gate else '>'} "
                f"gate {gate:g}: some contact slips or separates under "
                f"{100 * d.slip_fraction:.3g} % of {d.samples} disturbance samples{sep}")
        s = self.stiffness
        if s is not None and s.improved and s.after.slip_fraction < d.slip_fraction:
            line += f"; {s.after.slip_fraction:.4g} with the redistributed stiffness"
        return LevelSection(bool(d.slip_fraction <= gate), line)

    def _simulated(self, gate: float) -> LevelSection:
        sim = self.simulation
        if sim is None:
            return LevelSection(None, "not evaluated: not simulated (--simulate)")
        if not sim.hold.holds:
            return LevelSection(False, f"MuJoCo drops the object under the nominal load "
                                       f"(hold {sim.hold.time:g} s, drift "
                                       f"{sim.hold.drift * 1e3:.3g} mm)")
        runs = sim.disturbances
        if not runs:
            return LevelSection(True, f"MuJoCo holds the object for {sim.hold.time:g} s "
                                      "(no disturbances simulated)")
        n_lost = sum(not d["observed"]["held"] for d in runs)
        lost = n_lost / len(runs)
        return LevelSection(bool(lost <= gate),
                            f"MuJoCo holds the object for {sim.hold.time:g} s under the nominal "
                            f"load and loses it under {n_lost} of {len(runs)} disturbances "
                            f"({lost:.3g} {'<=' if lost <= gate else '>'} gate {gate:g})")

    def to_dict(self) -> dict[str, Any]:
        """The JSON report; non-finite numbers become null; empty optional sections go.

        The levels and the verdict are judged afresh (:meth:`judge`, the last gate).
        """
        self.judge()
        data = to_jsonable(self)
        for key in ("reason", "notes", "simulation", "gripper"):
            if not data[key]:
                del data[key]
        return data

    def to_json(self, indent: int | None = 2) -> str:
        """The report as JSON text (strict: no NaN/Infinity)."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    def write_json(self, path: str | os.PathLike) -> None:
        """Write the JSON report: atomically to a regular file, in place to a device or FIFO."""
        from grasp_planner.files import write_output

        write_output(path, self.to_json() + "\n", flag="--json")


__all__ = ["DEFAULT_REQUIRE", "EXIT_CODES", "LEVELS", "ROBUST_SLIP_FRACTION",
           "SIMULATED_LOST_FRACTION", "ContactReport", "Report"]
