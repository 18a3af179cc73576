"""``plan-grasp batch MANIFEST --out RESULTS.parquet``: plan many grasps on Dask.

Exit codes: 0 every grasp of the manifest has its row in the results (failed grasps
included: they are rows with status ``error``, planned again by the next run), 2 bad
input (one line on standard error; nothing planned: every output is checked first, and
``--json`` may not be any file the run reads nor in the results folder), 3 the batch
could not run (the local cluster did not start, the scheduler has no workers, or the
workers cannot run its tasks), 130 interrupted (Ctrl-C or SIGTERM; what was written
stays, and the same command resumes).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import NoReturn

from grasp_planner.errors import ExitCode, OneLineParser, UsageError, install_hint, require_modules
from grasp_planner.viz.progress import ProgressBar

EXIT_DONE, EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED = (
    ExitCode.OK, ExitCode.BAD_INPUT, ExitCode.FAILED, ExitCode.INTERRUPTED)
_STOPS = (signal.SIGINT, signal.SIGTERM)
PROG = "plan-grasp batch"
INSTALL_HINT = install_hint("batch")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``plan-grasp batch``."""
    parser = OneLineParser(
        prog=PROG,
        description="Plan every grasp of a manifest on a Dask cluster (local by default), "
                    "streaming one row per grasp to a Parquet dataset; re-running the same "
                    "command resumes where it stopped.",
        epilog="manifest (YAML): jobs: a list of {object: FILE or glob pattern, and optionally "
               "id, hand, model, objective, samples, seed, search: N (a grasp search of N "
               "candidates)}; defaults: {hand, model, objective, samples, seed} for every job. "
               "Paths are relative to the manifest's folder. exit codes: 0 every grasp has its "
               "row, 2 bad input, 3 the batch could not run, 130 interrupted "
               "(docs/search-and-batch.md).")
    parser.add_argument("manifest", help="manifest file (YAML): the jobs")
    parser.add_argument("--out", required=True, metavar="RESULTS.parquet",
                        help="results folder (a Parquet dataset; resumed if it exists)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="local worker processes (default: the number of cores)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="use the Dask scheduler at ADDRESS (e.g. tcp://host:8786)")
    parser.add_argument("--chunk", type=int, metavar="N",
                        help="grasps per task (default: about 8 tasks per worker, at most 32)")
    parser.add_argument("--json", metavar="PATH",
                        help="write the summary as JSON to PATH ('-' for standard output)")
    from grasp_planner.logs import add_arguments

    add_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``plan-grasp batch``; returns the exit code."""
    from grasp_planner.logs import reset

    try:
        return _main(argv)
    finally:
        reset()  # the run's -q/-v logging ends with it


def _main(argv: Sequence[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except UsageError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return EXIT_BAD_INPUT
    from rich.console import Console

    from grasp_planner.errors import GraspPlannerError, InputError
    from grasp_planner.logs import configure

    configure(args.quiet, args.verbose, PROG)
    to_stdout = args.json == "-"
    out = Console(stderr=to_stdout, highlight=False, quiet=args.quiet)
    err = Console(stderr=True, highlight=False)  # its errors print with --quiet too
    notes = Console(stderr=True, highlight=False, quiet=args.quiet)
    try:
        summary = _run(args, notes)  # the progress bar and notes: none with --quiet
    except InputError as exc:
        err.print(f"{PROG}: error: {exc}", markup=False, soft_wrap=True)
        return EXIT_BAD_INPUT
    except GraspPlannerError as exc:
        err.print(f"{PROG}: {exc}", markup=False, soft_wrap=True)
        return EXIT_FAILED
    from grasp_planner.batch.summary import print_summary

    print_summary(summary, out)
    if args.json:
        import json

        from grasp_planner.files import write_output

        try:
            write_output(args.json, json.dumps(summary, indent=2, allow_nan=False) + "\n",
                         "--json")
        except InputError as exc:
            err.print(f"{PROG}: error: {exc}", markup=False, soft_wrap=True)
            return EXIT_BAD_INPUT
    return EXIT_INTERRUPTED if summary["run"]["interrupted"] else EXIT_DONE


def _run(args, err) -> dict:
    from grasp_planner.errors import InputError

    for flag, value in (("--workers", args.workers), ("--chunk", args.chunk)):
        if value is not None and value < 1:
            raise InputError(f"{flag}: must be >= 1 (got {value})")
    from grasp_planner.files import check_outputs

    _check_json_beside_out(args.json, args.out)
    check_outputs([("--json", args.json)], inputs=[args.manifest])
    if Path(args.out).resolve() == Path(args.manifest).resolve():
        raise InputError(f"--out: {args.out} is the manifest; give a new folder name")
    require_modules("batch planning", "batch", ("dask.distributed", "pyarrow"))
    from grasp_planner.batch.manifest import load_manifest
    from grasp_planner.batch.runner import run_batch
    from grasp_planner.batch.store import ResultStore
    from grasp_planner.batch.summary import COLUMNS, summarize

    manifest = load_manifest(args.manifest)
    json_file = args.json if args.json not in (None, "-") else None
    # A summary that an earlier run wrote there is this run's output, not a grasp to plan,
    # and none of the files a run reads (YAML, URDF, mesh, Parquet) can be one.
    ours = [json_file] if json_file is not None and _is_summary(json_file) else []
    if json_file is not None and not ours and Path(json_file).is_file():
        # Another existing file would be overwritten: refused if the run reads it.
        check_outputs([("--json", json_file)], inputs=_inputs(manifest, args.out))
    previous = {stop: signal.signal(stop, _interrupt) for stop in _STOPS}
    try:
        with ProgressBar(err, "batch", fields=("{task.fields[rate]:.1f} grasps/s",
                                               "{task.fields[lost]}")) as bar:
            stats = run_batch(manifest, args.out, scheduler=args.scheduler,
                              workers=args.workers, chunk=args.chunk,
                              exclude=ours,
                              notify=lambda line: err.print(f"{PROG}: {line}", markup=False,
                                                            soft_wrap=True),
                              # grasps, not units: a synthesis job is its N candidates
                              progress=lambda st: bar(
                                  st.grasps_done, st.grasps, rate=st.rate,
                                  lost=f"{st.workers_lost} workers lost" if st.workers_lost
                                  else ""))
    finally:
        if signal.getsignal(signal.SIGINT) is _interrupt:  # not stopped: as it was
            for stop, handler in previous.items():
                signal.signal(stop, handler)
    with ResultStore(args.out) as store:
        return summarize(store.read(COLUMNS), stats, str(args.out))


def _check_json_beside_out(json_path: str | None, out: str) -> None:
    """InputError if ``--json`` is the results folder or inside it (a part, or a file that
    would make the folder not only parts)."""
    from grasp_planner.errors import InputError, printable

    if json_path in (None, "-", ""):
        return
    target, folder = Path(json_path).resolve(), Path(out).resolve()
    if target == folder or folder in target.parents:
        where = "is the --out results folder" if target == folder \
            else "is inside the --out results folder"
        raise InputError(f"--json: {printable(json_path)} {where} {printable(out)}; "
                         "write the summary elsewhere")


def _inputs(manifest, out: str) -> Iterator[str | os.PathLike]:
    """Every file the run reads: the manifest, each job's object files with the URDFs and
    meshes they name (each object file parsed: about 1 ms), and the results folder's files."""
    from grasp_planner.batch.manifest import GraspUnit, expand
    from grasp_planner.batch.worker import referenced_files

    yield manifest.source
    for unit in expand(manifest, exclude=(out,)):
        yield from referenced_files(unit if isinstance(unit, GraspUnit)
                                    else GraspUnit(unit.job, unit.job.object))
    folder = Path(out)
    if folder.is_dir():
        yield from folder.iterdir()


def _is_summary(path: str) -> bool:
    """Whether ``path`` is a summary that ``--json`` wrote (a JSON object with its keys)."""
    import json

    from grasp_planner.errors import GraspPlannerError
    from grasp_planner.files import read_input

    try:
        data = json.loads(read_input(path, "summary", 2**20))
    except (GraspPlannerError, ValueError):
        return False
    return isinstance(data, dict) and {"results", "grasps", "statuses", "run"} <= data.keys()


def _interrupt(signum, frame) -> NoReturn:
    """The first Ctrl-C or SIGTERM stops the run; the ones after it are ignored while the
    cluster closes and the summary of what was written is printed."""
    for stop in _STOPS:
        signal.signal(stop, signal.SIG_IGN)
    raise KeyboardInterrupt


__all__ = ["build_parser", "main"]
