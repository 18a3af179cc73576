"""``plan-grasp batch MANIFEST --out RESULTS.parquet``: plan many grasps on Dask.

Exit codes: 0 every grasp of the manifest has its row in the results (failed grasps
included: they are rows with status ``error``), 2 bad input (one line on standard
error; nothing planned), 3 the batch could not run (the local cluster did not start,
or the workers cannot run its tasks), 130 interrupted (Ctrl-C or SIGTERM; what was written stays,
and the same command resumes).
"""

from __future__ import annotations

import argparse
import signal
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from ..progress import ProgressBar

EXIT_DONE, EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED = 0, 2, 3, 130
PROG = "plan-grasp batch"
INSTALL_HINT = "pip install 'grasp-planner[batch]'"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not usage + error
        self.exit(EXIT_BAD_INPUT, f"{PROG}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``plan-grasp batch``."""
    parser = _Parser(
        prog=PROG,
        description="Plan every grasp of a manifest on a Dask cluster (local by default), "
                    "streaming one row per grasp to a Parquet dataset; re-running the same "
                    "command resumes where it stopped.")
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
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``plan-grasp batch``; returns the exit code."""
    args = build_parser().parse_args(argv)
    from rich.console import Console

    from ..errors import GraspPlannerError, InputError

    to_stdout = args.json == "-"
    out = Console(stderr=to_stdout, highlight=False)
    err = Console(stderr=True, highlight=False)
    try:
        summary = _run(args, err)
    except InputError as exc:
        err.print(f"{PROG}: error: {exc}", markup=False, soft_wrap=True)
        return EXIT_BAD_INPUT
    except GraspPlannerError as exc:
        err.print(f"{PROG}: {exc}", markup=False, soft_wrap=True)
        return EXIT_FAILED
    from .summary import print_summary

    print_summary(summary, out)
    if args.json:
        import json

        from ..files import write_output

        try:
            write_output(args.json, json.dumps(summary, indent=2, allow_nan=False) + "\n",
                         "--json")
        except InputError as exc:
            err.print(f"{PROG}: error: {exc}", markup=False, soft_wrap=True)
            return EXIT_BAD_INPUT
    return EXIT_INTERRUPTED if summary["run"]["interrupted"] else EXIT_DONE


def _run(args, err) -> dict:
    from ..errors import InputError

    for flag, value in (("--workers", args.workers), ("--chunk", args.chunk)):
        if value is not None and value < 1:
            raise InputError(f"{flag}: must be >= 1 (got {value})")
    from ..files import check_outputs

    check_outputs([("--json", args.json)], inputs=[args.manifest])
    if Path(args.out).resolve() == Path(args.manifest).resolve():
        raise InputError(f"--out: {args.out} is the manifest; give a new folder name")
    try:
        import dask.distributed  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as exc:
        raise InputError(f"batch planning needs dask[distributed] and pyarrow ({exc.name} "
                         f"is missing): {INSTALL_HINT}") from None
    from .manifest import load_manifest
    from .runner import run_batch
    from .store import ResultStore
    from .summary import summarize

    manifest = load_manifest(args.manifest)
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        with ProgressBar(err, "batch", fields=("{task.fields[rate]:.1f} grasps/s",
                                               "{task.fields[lost]}")) as bar:
            stats = run_batch(manifest, args.out, scheduler=args.scheduler,
                              workers=args.workers, chunk=args.chunk,
                              progress=lambda st: bar(
                                  st.skipped + st.units_done, st.units, rate=st.rate,
                                  lost=f"{st.workers_lost} workers lost" if st.workers_lost
                                  else ""))
    finally:
        signal.signal(signal.SIGTERM, previous)
    with ResultStore(args.out) as store:
        return summarize(store.read(), stats, str(args.out))


def _interrupt(signum, frame) -> NoReturn:
    raise KeyboardInterrupt


__all__ = ["build_parser", "main"]
