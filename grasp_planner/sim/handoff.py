"""From a planner report to MuJoCo: the ``--simulate`` and ``--export-mujoco`` options."""

from __future__ import annotations

import numpy as np

#: Monte Carlo disturbances simulated by ``plan-grasp --simulate`` (plus the twelve axis pushes)
CLI_SAMPLES = 20



def planned_forces(report) -> np.ndarray:
    """The stacked planned contact forces (m,) of a report, in its contact order."""
    return np.concatenate([np.asarray(c.force, dtype=float) for c in report.contacts])


def hand_off(report, robot, scene, *, simulate: bool = True, export=None,
             samples: int | None = None, seed: int | None = None, options=None,
             engine: str = "mujoco") -> None:
    """Export and/or simulate the grasp of ``report``; adds the report's ``simulation`` section.

    ``robot`` and ``scene`` are what the report was planned from (``robot`` None: the
    object file's). ``samples``: Monte Carlo disturbances to simulate (default
    :data:`CLI_SAMPLES`). An infeasible plan has no forces to hand off: a note says so.
    ``engine``: the simulator, ``mujoco`` or ``drake`` (:mod:`grasp_planner.sim.drake`;
    the export is MuJoCo's either way).
    """
    from grasp_planner.analysis.kinematics import build_grasp
    from grasp_planner.sim.drake import simulate as drake_simulation
    from grasp_planner.sim.scene import export_mjcf
    from grasp_planner.sim.verify import simulate as mujoco_simulation

    run_simulation = drake_simulation if engine == "drake" else mujoco_simulation

    if report.status in ("infeasible", "failed"):
        report.notes.append(f"no MuJoCo hand-off: the plan has no contact forces "
                            f"({report.status})")
        return
    grasp = build_grasp(robot, scene)
    forces = planned_forces(report)
    if export:
        export_mjcf(grasp, forces, export, options)
        report.notes.append(f"MuJoCo scene written to {export}")
    if simulate:
        result = run_simulation(grasp, forces, options=options, seed=seed,
                                samples=CLI_SAMPLES if samples is None else samples)
        report.simulation = result.section()
