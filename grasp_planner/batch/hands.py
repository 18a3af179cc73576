"""The hands of a worker process: each parsed once, however many tasks and jobs use it.

A module-level dict keyed by robot name or absolute URDF path lives as long as the
worker process, so a Dask worker parses a hand on its first task that needs it and
reuses it afterwards (a :class:`~grasp_planner.robot.hand.Hand` is read-only and thread-safe:
each thread gets its own Pinocchio data). :data:`HAND_LOADS` counts the parses.
"""

from __future__ import annotations

import os
import threading
from collections import Counter
from pathlib import Path
from typing import Any

from grasp_planner.batch.manifest import Job
from grasp_planner.errors import GraspPlannerError, InputError

_HANDS: dict[str, Any] = {}
_HANDS_LOCK = threading.Lock()
#: How many times this process parsed each hand (1 each, however many tasks).
HAND_LOADS: Counter[str] = Counter()


def hand_for(robot: str | Path):
    """This process's :class:`~grasp_planner.robot.hand.Hand` for a robot name or URDF path."""
    from grasp_planner.robot.hand import load_hand

    key = os.fspath(robot)
    with _HANDS_LOCK:
        hand = _HANDS.get(key)
        if hand is None:
            hand = _HANDS[key] = load_hand(robot, cache=False)
            HAND_LOADS[key] += 1
    return hand


def hand_loads() -> dict[str, int]:
    """:data:`HAND_LOADS` as a plain dict (for ``client.run``)."""
    return dict(HAND_LOADS)


def urdf_path(robot: str, base_dir: str | os.PathLike) -> Path:
    """The URDF file of a robot name or of a URDF path (relative to ``base_dir``)."""
    from grasp_planner.robot.hand import resolve_robot

    return resolve_robot(robot, base_dir)[1]


def robot_ref(job: Job) -> str | Path:
    """The job's hand: a known robot name as it is, anything else an absolute URDF path."""
    from grasp_planner.robot.hand import known_robots, resolve_robot

    assert job.hand is not None
    try:
        _, path = resolve_robot(job.hand, job.base_dir)
    except GraspPlannerError as exc:
        raise InputError(f"{job.where}.hand: {exc}") from None
    if job.hand in known_robots():
        return job.hand
    if not path.is_file():
        raise InputError(f"{job.where}.hand: URDF file not found: {path}")
    return path


__all__ = ["HAND_LOADS", "hand_for", "hand_loads", "robot_ref", "urdf_path"]
