"""``plan-grasp ROBOT OBJECT``: the command-line front end (parsing and printing only).

Exit codes: 0 the grasp holds, 1 it cannot hold the object (infeasible, or slips
under the nominal load), 2 bad input (one line on standard error, no traceback).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

EXIT_HOLDS, EXIT_FAILS, EXIT_BAD_INPUT = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``plan-grasp``."""
    from .limit_surface import MODELS
    from .planner import BACKENDS, OBJECTIVES

    parser = argparse.ArgumentParser(
        prog="plan-grasp",
        description="Contact forces with the largest margin against slip for a multi-finger "
                    "grasp with soft fingertips (Howe-Kao-Cutkosky criterion).",
    )
    parser.add_argument("robot", nargs="?", help="URDF path or example-robot-data name "
                        "(e.g. allegro_right_hand); may be omitted if the object file names one")
    parser.add_argument("object", help="object file (YAML)")
    parser.add_argument("--model", choices=MODELS, default="linear",
                        help="limit-surface model (default: linear)")
    parser.add_argument("--objective", choices=OBJECTIVES, default="min_alpha",
                        help="what to optimise (default: min_alpha)")
    parser.add_argument("--backend", choices=BACKENDS, default="clarabel",
                        help="cone-program backend (default: clarabel)")
    parser.add_argument("--alpha-target", type=float, default=1.0, metavar="A",
                        help="min_force: the largest alpha allowed per contact (default 1.0; "
                             "1/s keeps a safety factor s)")
    parser.add_argument("--robust-set", choices=("box", "cross"), default="box",
                        help="robust: disturbance vertices, the box around the force and torque "
                             "balls (64, safe for every sample) or the cross-polytope (12)")
    parser.add_argument("--json", metavar="PATH",
                        help="write the JSON report to PATH ('-' for standard output)")
    parser.add_argument("--plot", metavar="PATH",
                        help="write a figure of the contacts on their limit surfaces (PNG/PDF/SVG)")
    parser.add_argument("--no-redistribute", action="store_true",
                        help="skip the stiffness redistribution")
    parser.add_argument("--no-disturbances", action="store_true",
                        help="skip the random-disturbance analysis (and the redistribution)")
    parser.add_argument("--simulate", action="store_true",
                        help="verify the grasp in MuJoCo (hold, then disturbances); needs "
                             "pip install 'grasp-planner[sim]'")
    parser.add_argument("--export-mujoco", metavar="PATH",
                        help="write the planned grasp as a MuJoCo MJCF scene to PATH")
    parser.add_argument("--samples", type=int, help="override the number of disturbance samples")
    parser.add_argument("--seed", type=int, help="override the disturbance seed")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``plan-grasp``; returns the exit code."""
    args = build_parser().parse_args(argv)
    from rich.console import Console

    from .errors import GraspPlannerError, InputError

    to_stdout = args.json == "-"
    # Piped output keeps whole frame names instead of rich's 80-column default.
    out = Console(stderr=to_stdout, highlight=False)
    if not out.is_terminal:
        out = Console(stderr=to_stdout, highlight=False, width=120)
    err = Console(stderr=True, highlight=False, width=None if out.is_terminal else 200)
    try:
        report = _run(args, err)
    except InputError as exc:
        err.print(f"plan-grasp: error: {exc}", markup=False, soft_wrap=True)
        return EXIT_BAD_INPUT
    except GraspPlannerError as exc:
        err.print(f"plan-grasp: {exc}", markup=False, soft_wrap=True)
        return EXIT_FAILS
    from .tables import print_report

    print_report(report, out)
    if args.json:
        if to_stdout:
            sys.stdout.write(report.to_json() + "\n")
        else:
            try:
                report.write_json(args.json)
            except OSError as exc:
                err.print(f"plan-grasp: error: --json: cannot write {args.json}: {exc.strerror}",
                          markup=False)
                return EXIT_BAD_INPUT
    return report.exit_code


def _run(args, err):
    from .planner import plan

    # Output paths are checked before the analysis, so a typo does not cost a whole run.
    for flag, value in (("--plot", args.plot), ("--json", args.json),
                        ("--export-mujoco", args.export_mujoco)):
        if value and value != "-":
            _check_output(flag, Path(value))
    if args.plot:
        from .plotting import plot_format

        plot_format(args.plot)
    if args.simulate or args.export_mujoco:
        from .sim import require_mujoco

        require_mujoco()
    with _progress(err) as progress:
        report = plan(args.robot, args.object, model=args.model, objective=args.objective,
                      backend=args.backend, disturbances=not args.no_disturbances,
                      redistribute=not args.no_redistribute, samples=args.samples,
                      seed=args.seed, progress=progress, robust_set=args.robust_set,
                      **({"alpha_target": args.alpha_target} if args.objective == "min_force"
                         else {}))
    if args.plot:
        from .plotting import plot_report

        plot_report(report, args.plot)
    if args.simulate or args.export_mujoco:
        from .sim.handoff import hand_off

        hand_off(report, args.robot, args.object, simulate=args.simulate,
                 export=args.export_mujoco, seed=args.seed)
    return report


def _check_output(flag: str, path: Path) -> None:
    from .errors import InputError

    if path.is_dir():
        raise InputError(f"{flag}: {path} is a folder; give a file name")
    if not path.resolve().parent.is_dir():
        raise InputError(f"{flag}: folder {path.resolve().parent} does not exist")


class _progress:
    """A rich progress bar on standard error for long disturbance runs; silent when not a TTY."""

    def __init__(self, console):
        self.console = console
        self.bar = None
        self.task = None

    def __enter__(self):
        return self.update

    def update(self, done: int, total: int) -> None:
        if total < 100_000 or not self.console.is_terminal:
            return
        if self.bar is None:
            from rich.progress import Progress

            self.bar = Progress(console=self.console, transient=True)
            self.bar.start()
            self.task = self.bar.add_task("disturbances", total=total)
        self.bar.update(self.task, completed=done)

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.stop()
        return False


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
