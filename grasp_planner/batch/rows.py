"""Result rows: the fields of one grasp's row, from what is known before and after planning.

A row is a plain dict with the columns of :data:`~grasp_planner.batch.store.COLUMNS`
(missing keys are null); the figures come from the report's JSON (``to_dict()``), where
non-finite numbers are already None.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping
from typing import Any

from grasp_planner.batch.manifest import GraspUnit, Job, Unit
from grasp_planner.errors import GraspPlannerError, printable


def base_row(job: Job, grasp_id: str, *, source: str) -> dict[str, Any]:
    """The fields of a row known before planning (the result fields are None)."""
    return {
        "job_id": job.id, "grasp_id": grasp_id, "kind": job.kind, "job_digest": job.digest,
        "source": source, "hand": job.hand, "object": None, "model": job.model,
        "objective": job.objective, "samples": job.samples, "seed": job.seed,
        "status": None, "level": None, "max_alpha": None, "best_max_alpha": None,
        "worst_contact": None,
        "min_margin": None,
        "slip_fraction": None, "solve_time_s": None, "plan_time_s": None,
        "object_file": None, "error": None, "worker": f"{socket.gethostname()}:{os.getpid()}",
    }


def report_fields(report: Mapping[str, Any]) -> dict[str, Any]:
    """The row fields of a report's JSON (non-finite numbers are already None)."""
    disturbances = report.get("disturbances") or {}
    solver = report.get("solver") or {}
    return {
        "hand": report.get("robot"), "object": report.get("object"),
        "status": report.get("status"), "max_alpha": report.get("max_alpha"),
        "worst_contact": report.get("worst_contact"), "min_margin": report.get("min_margin"),
        "slip_fraction": disturbances.get("slip_fraction"),
        "solve_time_s": solver.get("solve_time_s"),
        "best_max_alpha": report.get("best_max_alpha"),
    }


def one_line_error(exc: BaseException) -> str:
    """The error as one line; our own errors as they are, others with their type."""
    try:
        message = str(exc)
    except Exception:  # noqa: BLE001 (an exception whose __str__ fails still gets a line)
        message = "(no message)"
    text = message if isinstance(exc, GraspPlannerError) else f"{type(exc).__name__}: {message}"
    line = printable(" ".join(text.split()))
    return line if len(line) <= 500 else line[:497] + "..."


def error_row(unit: Unit, exc: BaseException, **fields: Any) -> dict[str, Any]:
    """The row of a unit that failed with ``exc``: status ``error``, the error in one line
    (control characters escaped; an error that is not ours names the unit's file)."""
    source = unit.path if isinstance(unit, GraspUnit) else unit.job.object
    error = one_line_error(exc)
    if not isinstance(exc, GraspPlannerError):
        error = f"{printable(source)}: {error}"
    try:
        row = base_row(unit.job, unit.grasp_id, source=source)
    except Exception:  # noqa: BLE001 (the row of an error must not fail in turn)
        row = {"job_id": unit.job.id, "grasp_id": unit.grasp_id, "source": source}
    row.update(fields, status="error", error=error)
    return row


__all__ = ["base_row", "error_row", "one_line_error", "report_fields"]
