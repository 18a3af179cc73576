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
CPU-bound Python and Pinocchio/Clarabel code, and processes sidestep the GIL. The local
workers are at most the cores, the tasks to run and what the free memory holds at
:data:`WORKER_MEMORY` each (:func:`local_workers`). A scheduler address must be
``tcp://HOST:PORT`` (:data:`PROTOCOLS`); it is refused unless it answers Dask's handshake
within :data:`CONNECT_TIMEOUT_S` and has a worker within :data:`WORKERS_TIMEOUT_S`.

Stopping: the first Ctrl-C (SIGINT) stops the run; the workers' and the driver's Dask
logs are silenced and further Ctrl-C ignored while the cluster closes (each close bounded
by :data:`CLOSE_TIMEOUT_S`), so a stop prints no traceback. Errors of the local workers
reach the driver as error rows or lost workers, not as log lines: their log is silenced
too (at shutdown it would be the heartbeats to a scheduler already gone).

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
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from grasp_planner.batch.manifest import GraspUnit, Manifest, SearchUnit, Unit, expand
from grasp_planner.batch.rows import base_row, one_line_error
from grasp_planner.batch.store import ResultStore
from grasp_planner.batch.worker import __name__ as worker_module
from grasp_planner.batch.worker import run_task
from grasp_planner.errors import GraspPlannerError, InputError, printable, quote

log = logging.getLogger(__name__)

#: Seconds for a ``--scheduler`` to accept the connection and answer Dask's handshake (a
#: scheduler answers in milliseconds; a wrong address fails within this time).
CONNECT_TIMEOUT_S = 5.0
#: Seconds for a ``--scheduler`` to have at least one worker.
WORKERS_TIMEOUT_S = 60.0
#: Seconds for closing the client, and then the local cluster.
CLOSE_TIMEOUT_S = 10.0
#: Free memory per local worker process [bytes]: one holding a few hands and a
#: 10000-sample analysis uses 200-400 MB.
WORKER_MEMORY = 512 * 2**20
#: The ``--scheduler`` protocols: Dask's plain TCP (``tls://`` would need certificates,
#: ``ucx://`` the ucx-py package).
PROTOCOLS = ("tcp",)


@dataclass
class RunStats:
    """What one run did. ``units`` = ``skipped`` + units planned (or left when interrupted).

    ``grasps``: the grasps of every unit (:func:`unit_grasps`: a synthesis job's are its
    ``search`` candidates); ``grasps_done``: those of the units skipped or planned so far,
    what the progress bar counts.
    """

    units: int = 0
    skipped: int = 0
    units_done: int = 0
    grasps: int = 0
    grasps_done: int = 0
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


def unit_grasps(unit: Unit) -> int:
    """The grasps (result rows) a unit plans: 1 for an object file, a synthesis job's
    ``search`` candidates (one error row if the search fails, counted as done all the same)."""
    return int(unit.job.search or 1) if isinstance(unit, SearchUnit) else 1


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


def pending_units(manifest: Manifest, store: ResultStore,
                  exclude: Iterable[str | os.PathLike] = ()) -> tuple[list[Unit], int]:
    """(units still to plan, units already written); InputError if the folder is another's.

    A unit is written when its grasp has a row other than an error (for a synthesis job:
    when the job has one); error rows are planned again. ``exclude``: paths the manifest's
    globs must not list (:func:`~grasp_planner.batch.manifest.expand`); the results
    folder always is one.
    """
    todo, done = _pending(manifest, store, exclude)
    return todo, len(done)


def _pending(manifest: Manifest, store: ResultStore,
             exclude: Iterable[str | os.PathLike]) -> tuple[list[Unit], list[Unit]]:
    """(units still to plan, units already written): :func:`pending_units`."""
    units = expand(manifest, exclude=(store.path, *exclude))
    written = store.done()
    jobs = {j.id: j for j in manifest.jobs}
    for job_id in sorted(written.jobs):
        if job_id not in jobs:
            raise InputError(f"--out: {store.shown} holds results of job {job_id!r}, which "
                             f"{manifest.source} does not list; use another --out")
    for job_id, digest in written.digests.items():
        if jobs[job_id].digest != digest:
            raise InputError(f"--out: {store.shown} holds results of job {job_id!r} planned "
                             "with other settings; use another --out to plan it again")
    todo: list[Unit] = []
    done: list[Unit] = []
    for u in units:
        (done if (u.job.id in written.digests if isinstance(u, SearchUnit)
                  else u.grasp_id in written.ids) else todo).append(u)
    return todo, done


def run_batch(manifest: Manifest, out: str | os.PathLike[str], *, client: Any = None,
              scheduler: str | None = None,
              workers: int | None = None, chunk: int | None = None,
              progress: Callable[[RunStats], None] | None = None,
              exclude: Iterable[str | os.PathLike] = (),
              notify: Callable[[str], None] | None = None) -> RunStats:
    """Plan every unit of ``manifest`` not yet in the results folder ``out``.

    Args:
        manifest: from :func:`~grasp_planner.batch.manifest.load_manifest`.
        out: the results folder (created if missing; resumed if it has parts; its error
            rows are planned again, and the new rows supersede them).
        client: a ``dask.distributed.Client`` to use (left open).
        scheduler: otherwise, the address of a running scheduler (``tcp://host:8786``).
        workers: otherwise, the number of local worker processes (default: the core
            count; at most :func:`local_workers` allows).
        chunk: grasps per task (default :func:`default_chunk`).
        progress: called with the running :class:`RunStats` after every part written.
        exclude: files and folders that the manifest's globs must not list (the run's
            other outputs, e.g. the summary's JSON file).
        notify: called with a one-line message when the run does otherwise than asked
            (fewer workers than ``workers``).

    Returns the run's :class:`RunStats`; Ctrl-C stops it cleanly (``interrupted``).
    """
    stats = RunStats()
    with ResultStore(out) as store, _first_interrupt_stops():
        store.supersede()  # error rows that a run killed mid-way left behind their new rows
        todo, done = _pending(manifest, store, exclude)
        stats.skipped, stats.units = len(done), len(todo) + len(done)
        stats.grasps_done = sum(map(unit_grasps, done))
        stats.grasps = stats.grasps_done + sum(map(unit_grasps, todo))
        if not todo:
            return stats
        log.info("%d units (%d grasps) to plan, %d already in %s", len(todo),
                 stats.grasps - stats.grasps_done, stats.skipped, store.shown)
        owned = False
        try:
            owned, client = _client(client, scheduler, workers,
                                    sum(1 for _ in chunks(todo, chunk or 1)), notify)
            _drive(client, todo, chunk, store, stats, progress)
        except KeyboardInterrupt:
            stats.interrupted = True
        finally:
            if owned:
                _close(client)
            store.supersede()
    return stats


@contextlib.contextmanager
def _first_interrupt_stops() -> Iterator[None]:
    """The first SIGINT raises KeyboardInterrupt; the ones after it (while the run stops and
    the cluster closes) are ignored. Only where Python's own handler is in place, in the
    main thread."""
    if threading.current_thread() is not threading.main_thread() \
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield  # signals are not handled here, or the caller handles them its own way
        return

    def stop(signum, frame):
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def local_workers(requested: int | None, tasks: int) -> tuple[int, list[str]]:
    """(local worker processes to start, the limits that made them fewer than requested).

    At most ``requested`` (default: the cores), the cores this process may use, ``tasks``
    (a worker more than there are tasks would idle) and the free memory over
    :data:`WORKER_MEMORY`; at least 1.
    """
    from grasp_planner.resources import cores as usable_cores
    from grasp_planner.resources import memory_available

    cores = usable_cores()
    free = memory_available()
    memory = tasks if free is None else int(free // WORKER_MEMORY)
    limits = {f"{cores} core{'s' * (cores != 1)}": cores,
              f"{tasks} task{'s' * (tasks != 1)} to run": tasks,
              f"free memory for {memory} at {WORKER_MEMORY // 2**20} MiB each": memory}
    n = max(1, min(requested or cores, *limits.values()))
    why = [text for text, limit in limits.items() if limit <= n] \
        if requested is not None and n < requested else []
    return n, why


def _client(client, scheduler, workers, tasks: int, notify):
    """(whether we own it, the client)."""
    if client is not None:
        return False, client
    if scheduler is not None:
        return True, _connect(scheduler)
    from dask.distributed import Client, LocalCluster

    n, why = local_workers(workers, tasks)
    if why and notify is not None:
        notify(f"--workers {workers}: starting {n} worker process{'es' * (n != 1)} "
               f"({'; '.join(why)})")
    import dask

    try:
        # A random dashboard port: several clusters on one machine do not clash. No
        # statistical profiler in the workers: sampling the stack every 10 ms cost about
        # 2-4 ms of CPU per grasp (benchmarks/batch.py, 20 % of a plan).
        with dask.config.set({"distributed.worker.profile.enabled": False}):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=":0",
                                   silence_logs=logging.CRITICAL, preload=[worker_module])
    except Exception as exc:  # noqa: BLE001 (Dask raises RuntimeError, OSError, ...)
        raise GraspPlannerError(f"cannot start a local Dask cluster of {n} workers "
                                f"({one_line_error(exc)})") from None
    return True, Client(cluster)


def _connect(address: str):
    """A client of the scheduler at ``address``, which has a worker; InputError if it is no
    reachable Dask scheduler, GraspPlannerError if it has no worker."""
    from dask.distributed import Client

    shown = printable(address)
    host, port = _host_port(address)
    try:  # a plain connection first: a refused or unreachable port fails at once, plainly
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        reason = exc.strerror or str(exc) or type(exc).__name__
        raise InputError(f"--scheduler: cannot connect to {shown} ({printable(reason)})"
                         ) from None
    _handshake(address)
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S)
    except Exception as exc:  # noqa: BLE001 (OSError, TimeoutError, a bad reply ...)
        raise InputError(f"--scheduler: cannot connect to {shown} "
                         f"({one_line_error(exc)})") from None
    try:
        client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
    except Exception:  # noqa: BLE001 (dask's TimeoutError; a scheduler gone meanwhile)
        _close(client)
        raise GraspPlannerError(f"--scheduler: {shown} has no workers after "
                                f"{WORKERS_TIMEOUT_S:g} s; start some (dask worker "
                                f"{shown}) and run again") from None
    return client


def _host_port(address: str) -> tuple[str, int]:
    """(host, port) of a ``tcp://HOST:PORT`` (or ``HOST:PORT``) address; InputError if it is
    none, or of another protocol."""
    from distributed.comm.addressing import parse_address, parse_host_port

    shown = printable(address)
    hint = "give tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786"
    try:
        protocol, location = parse_address(address)
    except (TypeError, ValueError) as exc:
        raise InputError(f"--scheduler: {shown}: not an address ({one_line_error(exc)}); "
                         f"{hint}") from None
    if protocol not in PROTOCOLS:
        raise InputError(f"--scheduler: {shown}: protocol {printable(protocol)}:// is not "
                         f"supported (only {', '.join(p + '://' for p in PROTOCOLS)}); {hint}")
    try:
        host, port = parse_host_port(location)
    except ValueError as exc:
        raise InputError(f"--scheduler: {shown}: not an address ({one_line_error(exc)}); "
                         f"{hint}") from None
    if not host or not 0 < port < 65536:
        raise InputError(f"--scheduler: {shown}: not an address (host {quote(host)}, port "
                         f"{port}); {hint}")
    return host, port


def _handshake(address: str) -> None:
    """Ask ``address`` who it is in Dask's protocol, all within :data:`CONNECT_TIMEOUT_S`;
    InputError unless a Dask scheduler answers.

    Dask's ``Client(timeout=...)`` bounds the TCP connection but not the handshake that
    follows, so a listener that never answers would hold it forever; here the whole
    exchange is bounded, in a thread of its own (whatever event loop the caller runs).
    """
    import asyncio

    from distributed.comm import connect

    async def ask() -> dict:
        comm = await connect(address, timeout=CONNECT_TIMEOUT_S)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    outcome: list = []

    def run() -> None:
        try:
            outcome.append(asyncio.run(asyncio.wait_for(ask(), CONNECT_TIMEOUT_S)))
        except BaseException as exc:  # noqa: BLE001 (reported below, in the caller's thread)
            outcome.append(exc)

    thread = threading.Thread(target=run, name="plan-grasp-handshake", daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT_S + 5)  # the thread's own timeout ends it first
    shown = printable(address)
    reply = outcome[0] if outcome else TimeoutError()
    if isinstance(reply, TimeoutError):  # asyncio's is the builtin one (3.11)
        raise InputError(f"--scheduler: {shown} accepts connections but did not answer "
                         f"Dask's handshake within {CONNECT_TIMEOUT_S:g} s; give the "
                         "address of a Dask scheduler")
    if isinstance(reply, BaseException):
        # Another protocol's bytes read as Dask's frame header announce an absurd size:
        # the MemoryError is no lack of memory here.
        detail = "" if isinstance(reply, MemoryError) else f": {one_line_error(reply)}"
        raise InputError(f"--scheduler: {shown} does not speak Dask's protocol (its reply "
                         f"is not a Dask message{detail}); give the address of a Dask "
                         "scheduler")
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        raise InputError(f"--scheduler: {shown} is a Dask {printable(str(kind))}, not a "
                         "scheduler; give the scheduler's address")


def _close(client) -> None:
    """Close the client, then the cluster it owns: each within :data:`CLOSE_TIMEOUT_S`, Dask's
    log lines silenced, SIGINT and SIGTERM ignored (the results are safe on disk by now)."""
    from distributed.utils import silence_logging_cmgr

    cluster = getattr(client, "cluster", None)
    stops = (signal.SIGINT, signal.SIGTERM)
    in_main = threading.current_thread() is threading.main_thread()
    previous = [signal.signal(s, signal.SIG_IGN) for s in stops] if in_main else []
    try:
        with silence_logging_cmgr(logging.CRITICAL):
            for closing in (client, cluster):
                if closing is not None:
                    with contextlib.suppress(Exception):
                        closing.close(timeout=CLOSE_TIMEOUT_S)
    finally:
        for s, handler in zip(stops, previous, strict=False):  # none outside the main thread
            signal.signal(s, handler)


def _drive(client, todo, chunk, store, stats: RunStats, progress) -> None:
    from dask.distributed import as_completed

    stats.workers = len(client.nthreads())
    threads = max(sum(client.nthreads().values()), 1)
    size = chunk or default_chunk(len(todo), threads)
    all_tasks = list(chunks(todo, size))
    stats.tasks = len(all_tasks)
    log.info("cluster %s: %d workers, %d threads; %d tasks of up to %d grasps",
             getattr(client.scheduler, "address", "?"), stats.workers, threads,
             stats.tasks, size)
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
            stats.grasps_done += sum(map(unit_grasps, units))
            stats.tasks_done += 1
            stats.elapsed_s = time.perf_counter() - start
            _count_losses(events, run, stats)
            log.debug("task %s: %d rows written (%d of %d grasps)", future.key, len(rows),
                      stats.grasps_done, stats.grasps)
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
                 "run the same command again to retry these grasps")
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


__all__ = ["RunStats", "chunks", "default_chunk", "local_workers", "pending_units",
           "run_batch", "unit_grasps"]
