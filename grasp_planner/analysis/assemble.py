"""Report assembly: the analysis results turned into a
:class:`~grasp_planner.report.document.Report`.

The planner (:mod:`grasp_planner.analysis.planner`) runs the analyses; this module writes what the
force optimisation found into the report's sections.
"""

from __future__ import annotations

import numpy as np

from grasp_planner.mechanics.grasp import Grasp
from grasp_planner.optimize.checks import ALPHA_TOL
from grasp_planner.optimize.solution import ForceSolution
from grasp_planner.report.document import ContactReport, Report
from grasp_planner.report.sections import PadSection, SolverSection


def report_status(solution: ForceSolution, threshold: float = 1.0) -> str:
    """holds / slips / infeasible / failed of the nominal forces (see
    :mod:`grasp_planner.report.document`): holds
    when max α ≤ ``threshold`` within :data:`~grasp_planner.optimize.checks.ALPHA_TOL`
    (relative; min_force with alpha_target = 1 puts the worst contact exactly at the onset
    of slip)."""
    if solution.forces is None:
        return "failed" if solution.status == "failed" else "infeasible"
    return "holds" if solution.max_alpha <= threshold * (1.0 + ALPHA_TOL) else "slips"


def force_report(grasp: Grasp, solution: ForceSolution, model: str, objective: str,
                 threshold: float = 1.0) -> Report:
    """The report of ``solution`` for ``grasp``: the verdict (:func:`report_status` against
    ``threshold``), one :class:`~grasp_planner.report.document.ContactReport` per contact (its
    force, μ, A, patch radius, α, margin and pads), the joint torques, the internal
    forces and the solver section; the later sections (stability, disturbances,
    stiffness, contact check) are the planner's to fill in."""
    frames = [c.frame for c in grasp.contacts]
    status = report_status(solution, threshold)
    has_forces = solution.forces is not None
    contacts = []
    forces = solution.forces if solution.forces is not None else np.full(grasp.m, np.nan)
    for i, (c, sl) in enumerate(zip(grasp.contacts, grasp.slices, strict=True)):
        f = forces[sl]
        fn = float(f[2])
        fmax = float(c.model.max_shear(fn)) if fn > 0 else 0.0
        contacts.append(ContactReport(
            frame=c.frame, model=c.model.name,
            position=c.position.tolist(), normal=c.normal.tolist(),
            tangents=c.tangents.tolist(), force=f.tolist(),
            mu=fmax / fn if fn > 0 else float(c.model.capacity_law()[0]),
            A=float(solution.A[i]) if c.model.has_torsion else None,
            patch_radius=float(solution.patch_radius[i]),
            alpha=float(solution.alpha[i]), margin=float(solution.margin[i]),
            pad_stiffness=PadSection(**c.pad.to_dict()) if c.pad.is_complete else None,
        ))
    torques = {}
    if solution.joint_torques is not None and grasp.joint_names is not None:
        torques = dict(zip(grasp.joint_names, map(float, solution.joint_torques), strict=True))
    internal = solution.internal.tolist() if solution.internal is not None else []
    worst = solution.worst_contact
    worst_frame = frames[worst] if worst is not None else None
    return Report(
        robot=grasp.robot, object=grasp.name, model=model, objective=objective, status=status,
        max_alpha=float(solution.max_alpha) if has_forces else float("nan"),
        worst_contact=worst_frame,
        min_margin=float(np.min(solution.margin)) if has_forces else float("nan"),
        contacts=contacts, joint_torques=torques, internal_forces=internal,
        solver=SolverSection(
            backend=solution.backend, status=str(solution.solver_status),
            iterations=int(solution.iterations), solve_time_s=float(solution.solve_time),
            soft_contacts=solution.soft_method, cone_solves=int(solution.cone_solves)),
        com=grasp.com.tolist(), w_ext=np.asarray(solution.w_ext).tolist(),
        reason=solution.reason or None,
        configuration=grasp.hand.named_configuration(grasp.q)
        if grasp.hand is not None and grasp.q is not None else {},
    )


__all__ = ["force_report", "report_status"]
