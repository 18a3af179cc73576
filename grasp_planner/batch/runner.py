"""The batch driver: units to Dask tasks, results to the store as each task finishes.

:func:`run_batch` expands the manifest, drops the units the results folder already
has, cuts the rest into tasks of ``chunk`` grasps (a synthesis job is a task of its
own), and keeps about two tasks per worker thread submitted (a sliding window, so a
million grasps never become a million futures at once). Each finished task's rows are
written as one atomic part file before the next result is taken, so stopping the
driver at any instant (Ctrl-C, ``kill -9``) loses at most the tasks still in flight,
and running it again plans exactly those.

Cluster: an existing ``dask.distributed.Client``, a scheduler address, or (the
default) a ``LocalCluster`` of worker *processes* with one thread each: planning is
CPU-bound Python and Pinocchio/Clarabel code, and processes sidestep the GIL.

Dying workers: Dask moves the tasks of a worker that dies to the others (a task whose
workers die more than ``distributed.scheduler.allowed-failures`` times, 3 by default,
is given up and its grasps get error rows). The scheduler's ``remove-worker`` events
count the workers lost and the tasks they were running. A task that raises (which
:func:`~grasp_planner.batch.worker.run_task` never does for a bad grasp) stops the run
with :class:`~grasp_planner.errors.GraspPlannerError`: the workers are unusable.
"""

from __future__ import annotations

import contextlib
import logging
import os
import secrets
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..errors import GraspPlannerError, InputError
from .manifest import GraspUnit, Manifest, SearchUnit, Unit, expand
from .rows import base_row, one_line_error
from .store import ResultStore
from .worker import __name__ as worker_module
from .worker import run_task


@dataclass
class RunStats:
    """What one run did. ``units`` = ``skipped`` + units planned (or left when interrupted)."""

    units: int = 0
    skipped: int = 0
    units_done: int = 0
    rows_written: int = 0
    tasks: int = 0
    tasks_done: int = 0
    workers: int = 0
    workers_lost: int = 0
    tasks_rescheduled: int = 0
    tasks_given_up: int = 0
    elapsed_s: float = 0.0
    interrupted: bool = False
    lost_workers: list[str] = field(default_factory=list)

    @property
    def rate(self) -> float:
        """Rows (grasps) written per second of this run."""
        return self.rows_written / self.elapsed_s if self.elapsed_s > 0 else 0.0


def default_chunk(n_units: int, n_threads: int) -> int:
    """Grasps per task: about 8 tasks per worker thread, between 1 and 32.

    One plan takes 5-200 ms, a Dask task costs about 1 ms of scheduler time, so 32 keeps
    the overhead under a few per cent while 8 tasks per thread keeps the load balanced.
    """
    return max(1, min(32, n_units // max(8 * n_threads, 1)))


def chunks(units: Sequence[Unit], size: int) -> Iterator[list[Unit]]:
    """Consecutive runs of ``size`` object-file units; each synthesis unit alone."""
    batch: list[Unit] = []
    for unit in units:
        if isinstance(unit, SearchUnit):
            yield [unit]
            continue
        batch.append(unit)
        if len(batch) == size:
            yield batch
            batch = []
    if batch:
        yield batch


def pending_units(manifest: Manifest, store: ResultStore) -> tuple[list[Unit], int]:
    """(units still to plan, units already written); InputError if the folder is another's."""
    units = expand(manifest)
    ids, digests = store.done()
    jobs = {j.id: j for j in manifest.jobs}
    for job_id, digest in digests.items():
        if job_id not in jobs:
            raise InputError(f"--out: {store.path} holds results of job {job_id!r}, which "
                             f"{manifest.source} does not list; use another --out")
        if jobs[job_id].digest != digest:
            raise InputError(f"--out: {store.path} holds results of job {job_id!r} planned "
                             "with other settings; use another --out to plan it again")
    todo = [u for u in units
            if not (u.job.id in digests if isinstance(u, SearchUnit) else u.grasp_id in ids)]
    return todo, len(units) - len(todo)


def run_batch(manifest: Manifest, out, *, client=None, scheduler: str | None = None,
              workers: int | None = None, chunk: int | None = None,
              progress: Callable[[RunStats], None] | None = None) -> RunStats:
    """Plan every unit of ``manifest`` not yet in the results folder ``out``.

    Args:
        manifest: from :func:`~grasp_planner.batch.manifest.load_manifest`.
        out: the results folder (created if missing; resumed if it has parts).
        client: a ``dask.distributed.Client`` to use (left open).
        scheduler: otherwise, the address of a running scheduler (``tcp://host:8786``).
        workers: otherwise, the number of local worker processes (default: the core count).
        chunk: grasps per task (default :func:`default_chunk`).
        progress: called with the running :class:`RunStats` after every part written.

    Returns the run's :class:`RunStats`; Ctrl-C stops it cleanly (``interrupted``).
    """
    stats = RunStats()
    with ResultStore(out) as store:
        todo, stats.skipped = pending_units(manifest, store)
        stats.units = len(todo) + stats.skipped
        if not todo:
            return stats
        owned = False
        try:
            owned, client = _client(client, scheduler, workers)
            _drive(client, todo, chunk, store, stats, progress)
        except KeyboardInterrupt:
            stats.interrupted = True
        finally:
            if owned:
                _close(client)
    return stats


def _client(client, scheduler, workers):
    """(whether we own it, the client)."""
    from dask.distributed import Client, LocalCluster

    if client is not None:
        return False, client
    if scheduler is not None:
        try:
            return True, Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler: cannot connect to {scheduler} "
                             f"({one_line_error(exc)})") from None
    n = workers if workers is not None else (os.cpu_count() or 1)
    import dask

    try:
        # A random dashboard port: several clusters on one machine do not clash. No
        # statistical profiler in the workers: sampling the stack every 10 ms cost about
        # 2-4 ms of CPU per grasp (benchmarks/batch.py, 20 % of a plan).
        with dask.config.set({"distributed.worker.profile.enabled": False}):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=":0",
                                   silence_logs=logging.ERROR, preload=[worker_module])
    except Exception as exc:  # noqa: BLE001 (Dask raises RuntimeError, OSError, ...)
        raise GraspPlannerError(f"cannot start a local Dask cluster of {n} workers "
                                f"({one_line_error(exc)})") from None
    return True, Client(cluster)


def _close(client) -> None:
    cluster = getattr(client, "cluster", None)
    try:
        client.close(timeout=10)
        if cluster is not None:
            cluster.close(timeout=10)
    except Exception:  # noqa: BLE001, S110 (closing after the results are safe on disk)
        pass


def _drive(client, todo, chunk, store, stats: RunStats, progress) -> None:
    from dask.distributed import as_completed

    stats.workers = len(client.nthreads())
    threads = max(sum(client.nthreads().values()), 1)
    size = chunk or default_chunk(len(todo), threads)
    all_tasks = list(chunks(todo, size))
    stats.tasks = len(all_tasks)
    tasks = iter(all_tasks)
    run = secrets.token_hex(4)
    ours: dict[str, list[Unit]] = {}
    events: list[dict[str, Any]] = []

    def on_event(event) -> None:
        msg = event[1] if isinstance(event, tuple) else event
        if isinstance(msg, dict) and msg.get("action") == "remove-worker" \
                and not msg.get("expected"):
            events.append(msg)

    client.subscribe_topic("all", on_event)
    start = time.perf_counter()
    pending = as_completed()
    n_submitted = 0

    def submit(n: int) -> None:
        nonlocal n_submitted
        for units in tasks:
            key = f"plan-grasp-{run}-{n_submitted}"
            ours[key] = units
            pending.add(client.submit(run_task, units, key=key, pure=False))
            n_submitted += 1
            n -= 1
            if n == 0:
                return

    try:
        submit(2 * threads + 1)
        if progress is not None:
            progress(stats)  # the bar shows from the start, not from the first result
        for future in pending:
            units = ours.pop(future.key)
            rows = _rows(future, units, stats)
            store.write(rows)
            future.release()
            stats.rows_written += len(rows)
            stats.units_done += len(units)
            stats.tasks_done += 1
            stats.elapsed_s = time.perf_counter() - start
            _count_losses(events, run, stats)
            if progress is not None:
                progress(stats)
            submit(1)
    except KeyboardInterrupt:
        for future in list(pending.futures):
            future.cancel()
        raise
    finally:
        stats.elapsed_s = time.perf_counter() - start
        _count_losses(events, run, stats)
        with contextlib.suppress(Exception):
            client.unsubscribe_topic("all")


def _rows(future, units: list[Unit], stats: RunStats) -> list[dict[str, Any]]:
    """The task's rows, or an error row per unit when the task itself failed."""
    from dask.distributed import KilledWorker

    try:
        return future.result()
    except KilledWorker as exc:
        stats.tasks_given_up += 1
        error = (f"task given up: the workers running it died ({one_line_error(exc)}); "
                 "re-run to retry these grasps in a new results folder")
    except Exception as exc:
        # run_task turns every grasp's failure into its row, so a task failing as a whole
        # means the workers cannot run it (e.g. grasp_planner not importable there): stop,
        # rather than fill the results with rows that a re-run would then skip.
        raise GraspPlannerError(f"the workers cannot run the tasks ({one_line_error(exc)}); "
                                "what was written is kept, fix the workers and run again"
                                ) from None
    rows = []
    for unit in units:
        source = unit.path if isinstance(unit, GraspUnit) else unit.job.object
        row = base_row(unit.job, unit.grasp_id, source=source)
        row.update(status="error", error=error, worker=None)
        rows.append(row)
    return rows


def _count_losses(events: list[dict[str, Any]], run: str, stats: RunStats) -> None:
    prefix = f"plan-grasp-{run}-"
    for msg in events[len(stats.lost_workers):]:
        stats.lost_workers.append(str(msg.get("worker")))
        keys = msg.get("processing-tasks") or ()
        stats.tasks_rescheduled += sum(str(k).startswith(prefix) for k in keys)
    stats.workers_lost = len(stats.lost_workers)


__all__ = ["RunStats", "chunks", "default_chunk", "pending_units", "run_batch"]
