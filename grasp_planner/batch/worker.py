"""What a Dask worker runs: plan a chunk of units, one result row (a dict) per grasp.

Each worker process parses each hand once (:mod:`.hands`). Every failure of one grasp
(a missing or invalid object file, an unknown robot, a solver error, a bug) becomes that
grasp's row with ``status = "error"`` and a one-line ``error``; the other grasps of the
task go on.

A row's ``object_file`` is the YAML of the grasp as planned: the object file with the
robot made absolute (or the job's ``hand``) and the job's ``samples``/``seed`` written
into ``disturbances``, so :func:`replan_row` re-plans any row alone, without the
manifest or the folder it was run from.
"""

from __future__ import annotations

import glob
import os
import signal
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import GraspPlannerError, InputError, printable
from .hands import hand_for, robot_ref
from .manifest import GraspUnit, Job, SearchUnit, Unit
from .rows import base_row, dump_yaml, one_line_error, report_fields


def dask_setup(worker=None) -> None:
    """Worker preload (``LocalCluster(preload=[__name__])``): ignore SIGINT.

    Ctrl-C in a terminal reaches the whole process group; the driver stops the cluster
    itself, so the workers need not print a traceback each.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_task(units: list[Unit]) -> list[dict[str, Any]]:
    """The rows of a chunk of units, in order (a search unit gives one row per candidate)."""
    rows: list[dict[str, Any]] = []
    for unit in units:
        if isinstance(unit, SearchUnit):
            from .search import search_rows

            rows.extend(search_rows(unit))
        else:
            rows.append(plan_unit(unit))
    return rows


def plan_unit(unit: GraspUnit) -> dict[str, Any]:
    """Plan one object file as its job says; the row, with status ``error`` on failure."""
    from ..planner import plan
    from ..scene import Scene

    job = unit.job
    start = time.perf_counter()
    path = Path(job.base_dir, os.path.expanduser(unit.path))
    row = base_row(job, unit.grasp_id, source=unit.path)
    try:
        if glob.has_magic(unit.path) and not path.exists():
            raise InputError(f"{unit.path}: no file matches this pattern")
        data = _read_yaml(path)
        scene = Scene.from_dict(data, source=printable(str(path)), base_dir=path.resolve().parent,
                                path=path.resolve())
        robot = (robot_ref(job) if job.hand is not None else scene.robot)
        if robot is None:
            raise InputError(f"{unit.path}: robot: not given in the object file "
                             "nor by the job's hand")
        hand = hand_for(robot)
        samples = job.samples if job.samples is not None else int(scene.disturbances.samples)
        report = plan(hand, scene, model=job.model, objective=job.objective,
                      disturbances=samples > 0, redistribute=False, samples=samples,
                      seed=job.seed)
        row.update(report_fields(report.to_dict()))
        row["samples"] = samples
        row["object_file"] = _planned_yaml(data, path, robot, job)
    except Exception as exc:  # noqa: BLE001 (one bad grasp must not stop the batch)
        row.update(status="error", error=one_line_error(exc))
        row["object_file"] = _text_or_none(path)
    row["plan_time_s"] = time.perf_counter() - start
    return row


def _read_yaml(path: Path) -> Any:
    """An object file's YAML, read and parsed once (as :func:`~grasp_planner.load_scene`)."""
    from ..files import MAX_OBJECT_FILE, read_input
    from ..scene import parse_yaml

    name = printable(str(path))
    data = parse_yaml(read_input(path, "object file", MAX_OBJECT_FILE), name)
    if data is None:
        raise InputError(f"{name}: the object file is empty")
    return data


def _planned_yaml(data: Any, path: Path, robot: str | Path, job: Job) -> str:
    """The object file as planned: robot (and a mesh path) absolute, overrides written in."""
    data = dict(data)  # the top level is replaced below, the rest copied where edited
    data["robot"] = os.fspath(robot)
    shape = (data.get("object") or {}).get("shape")
    if isinstance(shape, dict) and isinstance(shape.get("mesh"), dict) \
            and "path" in shape["mesh"]:
        mesh = dict(shape["mesh"], path=str((path.resolve().parent
                                             / shape["mesh"]["path"]).resolve()))
        data["object"] = dict(data["object"], shape=dict(shape, mesh=mesh))
    overrides = {k: v for k, v in (("samples", job.samples), ("seed", job.seed))
                 if v is not None and not (k == "samples" and v == 0)}
    if overrides:
        data["disturbances"] = {**(data.get("disturbances") or {}), **overrides}
    return dump_yaml(data)


def _text_or_none(path: Path) -> str | None:
    """The file's text, kept in an error row to show what failed; None if unreadable."""
    from ..files import MAX_OBJECT_FILE, read_input

    try:
        return read_input(path, "object file", MAX_OBJECT_FILE)
    except GraspPlannerError:
        return None


def replan_row(row: Mapping[str, Any]):
    """Plan a result row's ``object_file`` again, alone, with the row's model and objective.

    Returns the :class:`~grasp_planner.report.Report`; its status, max α, worst contact,
    min margin and slip fraction equal the row's.
    """
    from ..planner import plan
    from ..scene import Scene

    if not row.get("object_file"):
        raise InputError(f"{row.get('grasp_id')}: the row has no object file to re-plan")
    from ..scene import parse_yaml

    name = str(row["grasp_id"])
    scene = Scene.from_dict(parse_yaml(row["object_file"], name), source=name)
    samples = row.get("samples")
    return plan(None, scene, model=row["model"], objective=row["objective"],
                disturbances=samples != 0, redistribute=False)


__all__ = ["dask_setup", "plan_unit", "replan_row", "run_task"]
