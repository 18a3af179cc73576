"""Synthesis jobs on a worker: one grasp search, one row per candidate.

A job with ``search: N`` calls :func:`grasp_planner.search.synthesis.search_grasps` (``hand``,
the object file, N candidates, ``seed``, the job's ``model`` and ``samples``) in the
worker, serially (``workers=1``: Dask already spreads the jobs). Every candidate becomes
a row, the holding ones first in rank order, then the rejected ones in index order, so
nothing is dropped: ``grasp_id`` is ``job#i`` with i the candidate's index (fixed by the
seed), ``status`` its fate (``holds``, ``slips``, ``infeasible``, ``unstable`` — the
search's default gate is ``stable`` —, or why it was rejected before the forces:
``unreachable``, ``collision``, ``off_pad``, ``no_force_closure``), ``level`` the
strongest level of its verdict, and ``error`` the rejection's reason. A placed
candidate's ``object_file`` is its object file with the samples its analysis used, so
:func:`~grasp_planner.batch.replan_row` re-plans it.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any

from grasp_planner.batch.hands import hand_for, robot_ref
from grasp_planner.batch.manifest import SearchUnit
from grasp_planner.batch.rows import base_row, error_row, report_fields
from grasp_planner.errors import InputError
from grasp_planner.search.grasp_file import dump_document


def search_rows(unit: SearchUnit) -> list[dict[str, Any]]:
    """The rows of a synthesis job's candidates, or one error row."""
    job = unit.job
    start = time.perf_counter()
    try:
        from grasp_planner.io.object_file import load_scene
        from grasp_planner.search.synthesis import search_grasps

        scene = load_scene(Path(job.base_dir, os.path.expanduser(job.object)))
        robot = robot_ref(job) if job.hand is not None else scene.robot
        if robot is None:
            raise InputError(f"{job.object}: robot: not given by the job's hand "
                             "nor in the object file")
        options: dict[str, Any] = {"workers": 1, "model": job.model}
        if job.samples is not None:
            options["samples"] = job.samples
        result = search_grasps(hand_for(robot), scene, int(job.search or 0), seed=job.seed or 0,
                               **options)
    except Exception as exc:  # noqa: BLE001 (one bad job must not stop the batch)
        return [error_row(unit, exc, plan_time_s=time.perf_counter() - start)]
    ranked = list(result)
    first = {id(c): k for k, c in enumerate(ranked)}
    every = list(getattr(result, "candidates", ranked))
    every.sort(key=lambda c: (first.get(id(c), math.inf), c.index))
    elapsed = (time.perf_counter() - start) / max(len(every), 1)
    return [_row(unit, cand, elapsed) for cand in every]


def _row(unit: SearchUnit, cand, elapsed: float) -> dict[str, Any]:
    job = unit.job
    row = base_row(job, f"{job.id}#{cand.index}", source=job.object)
    row["plan_time_s"] = elapsed
    if cand.report is not None:
        report = cand.report.to_dict()
        row.update(report_fields(report), objective=report.get("objective"),
                   samples=(report.get("disturbances") or {}).get("samples", 0),
                   level=cand.report.level)
    else:
        row["status"] = cand.fate
    if cand.fate != row["status"]:
        row["status"] = cand.fate  # the search's verdict (e.g. rejected before the forces)
    if cand.fate != "holds" and getattr(cand, "detail", ""):
        row["error"] = f"{cand.fate}: {cand.detail}"
    document = getattr(cand, "document", None)
    if document is not None:
        doc = dict(document)
        if row["samples"]:
            doc["disturbances"] = {**(doc.get("disturbances") or {}),
                                   "samples": int(row["samples"])}
        row["object_file"] = dump_document(doc)
    return row


__all__ = ["search_rows"]
