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

import contextlib
import glob
import os
import signal
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from grasp_planner.batch.hands import hand_for, robot_ref, urdf_path
from grasp_planner.batch.manifest import GraspUnit, Job, SearchUnit, Unit
from grasp_planner.batch.rows import base_row, error_row, report_fields
from grasp_planner.errors import InputError, printable
from grasp_planner.search.grasp_file import dump_document


def dask_setup(worker=None) -> None:
    """Worker preload (``LocalCluster(preload=[__name__])``): ignore SIGINT.

    Ctrl-C in a terminal reaches the whole process group; the driver stops the cluster
    itself, so the workers need not print a traceback each.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_task(units: list[Unit]) -> list[dict[str, Any]]:
    """The rows of a chunk of units, in order (a search unit gives one row per candidate).

    Never raises for a unit: whatever goes wrong in one (even a bug here) is that unit's
    error row, and the next unit is planned.
    """
    rows: list[dict[str, Any]] = []
    for unit in units:
        try:
            if isinstance(unit, SearchUnit):
                from grasp_planner.batch.search import search_rows

                rows.extend(search_rows(unit))
            else:
                rows.append(plan_unit(unit))
        except Exception as exc:  # noqa: BLE001 (one bad unit must not stop the task)
            rows.append(error_row(unit, exc))
    return rows


def plan_unit(unit: GraspUnit) -> dict[str, Any]:
    """Plan one object file as its job says; the row, with status ``error`` on failure."""
    from grasp_planner.analysis.planner import plan
    from grasp_planner.io.object_file import Scene, read_object_file

    job = unit.job
    start = time.perf_counter()
    path = Path(job.base_dir, os.path.expanduser(unit.path))
    row = base_row(job, unit.grasp_id, source=unit.path)
    try:
        if glob.has_magic(unit.path) and not path.exists():
            raise InputError(f"{printable(unit.path)}: no file matches this pattern")
        data = read_object_file(path)
        scene = Scene.from_dict(data, source=printable(str(path)), base_dir=path.resolve().parent,
                                path=path.resolve())
        robot = (robot_ref(job) if job.hand is not None else scene.robot)
        if robot is None:
            raise InputError(f"{printable(unit.path)}: robot: not given in the object file "
                             "nor by the job's hand")
        hand = hand_for(robot)
        samples = job.samples if job.samples is not None else int(scene.disturbances.samples)
        report = plan(hand, scene, job.force_options, disturbances=samples > 0,
                      redistribute=False, samples=samples, seed=job.seed)
        row.update(report_fields(report.to_dict()), level=report.level)
        row["samples"] = samples
        row["object_file"] = _planned_yaml(data, path, robot, job)
    except Exception as exc:  # noqa: BLE001 (one bad grasp must not stop the batch)
        return error_row(unit, exc, object_file=_text_or_none(path),
                         plan_time_s=time.perf_counter() - start)
    row["plan_time_s"] = time.perf_counter() - start
    return row


def referenced_files(unit: GraspUnit) -> list[Path]:
    """The files that planning ``unit`` reads: the object file, the URDF (the job's hand or
    the file's robot) and the mesh it names; those that cannot be told (an unreadable
    file, an unknown robot) are left out: the plan would fail before reading them.
    """
    from grasp_planner.io.object_file import read_object_file

    path = Path(unit.job.base_dir, os.path.expanduser(unit.path))
    files = [path]
    data = None
    with contextlib.suppress(Exception):
        data = read_object_file(path)
    if not isinstance(data, Mapping):
        data = {}
    robot = unit.job.hand if unit.job.hand is not None else data.get("robot")
    if isinstance(robot, str):
        with contextlib.suppress(Exception):
            # a job's hand is relative to the manifest's folder, a file's robot to its own
            base = unit.job.base_dir if unit.job.hand is not None else path.resolve().parent
            files.append(urdf_path(robot, base))
    with contextlib.suppress(Exception):
        mesh = _mesh_path(data, path)
        if mesh is not None:
            files.append(mesh)
    return files


def _mesh_path(data: Mapping, path: Path) -> Path | None:
    """The object's mesh file, absolute, if the object file ``path`` gives one
    (``object.shape.mesh.path``, relative to the object file's folder)."""
    obj = data.get("object")
    shape = obj.get("shape") if isinstance(obj, Mapping) else None
    mesh = shape.get("mesh") if isinstance(shape, Mapping) else None
    if not isinstance(mesh, Mapping) or not isinstance(mesh.get("path"), str):
        return None
    return (path.resolve().parent / Path(mesh["path"]).expanduser()).resolve()


def _planned_yaml(data: Any, path: Path, robot: str | Path, job: Job) -> str:
    """The object file as planned: robot (and a mesh path) absolute, overrides written in."""
    data = dict(data)  # the top level is replaced below, the rest copied where edited
    data["robot"] = os.fspath(robot)
    mesh = _mesh_path(data, path)
    if mesh is not None:
        shape = data["object"]["shape"]
        data["object"] = dict(data["object"], shape=dict(shape, mesh=dict(shape["mesh"],
                                                                          path=str(mesh))))
    overrides = {k: v for k, v in (("samples", job.samples), ("seed", job.seed))
                 if v is not None and not (k == "samples" and v == 0)}
    if overrides:
        data["disturbances"] = {**(data.get("disturbances") or {}), **overrides}
    return dump_document(data)


def _text_or_none(path: Path) -> str | None:
    """The file's text, kept in an error row to show what failed; None if unreadable."""
    from grasp_planner.files import MAX_OBJECT_FILE, read_input

    try:
        return read_input(path, "object file", MAX_OBJECT_FILE)
    except Exception:  # noqa: BLE001 (InputError, or ValueError for a NUL byte in the path)
        return None


def replan_row(row: Mapping[str, Any]):
    """Plan a result row's ``object_file`` again, alone, with the row's model and objective.

    Returns the :class:`~grasp_planner.report.document.Report`; its status, max α, worst contact,
    min margin and slip fraction equal the row's.
    """
    from grasp_planner.analysis.planner import plan
    from grasp_planner.io.object_file import Scene
    from grasp_planner.optimize.options import ForceOptions

    if not row.get("object_file"):
        raise InputError(f"{row.get('grasp_id')}: the row has no object file to re-plan")
    from grasp_planner.io.object_file import parse_yaml

    name = str(row["grasp_id"])
    scene = Scene.from_dict(parse_yaml(row["object_file"], name), source=name)
    samples = row.get("samples")
    options = ForceOptions(model=row["model"], objective=row["objective"])
    return plan(None, scene, options, disturbances=samples != 0, redistribute=False)


__all__ = ["dask_setup", "plan_unit", "referenced_files", "replan_row", "run_task"]
