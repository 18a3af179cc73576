"""``plan-grasp ROBOT OBJECT --search N``: the grasp search's part of the command line.

Prints a progress bar (on a terminal), the count of candidates per fate and a table of
the best ``--top`` grasps; ``--json`` writes every candidate with its fate and
``--write-best`` the best grasp as an object file that plain ``plan-grasp`` re-plans.
Exit code 0 when some candidate holds, 1 when none does.
"""

from __future__ import annotations

import json
import math
import os

from .progress import ProgressBar


def add_arguments(parser) -> None:
    """The search options of ``plan-grasp``."""
    from .synthesis import DEFAULT_SAFETY, RANKS

    group = parser.add_argument_group("grasp search (object files with configuration: auto)")
    group.add_argument("--search", type=int, metavar="N",
                       help="search N candidate grasps and rank those that hold")
    group.add_argument("--top", type=int, default=5, metavar="K",
                       help="rows of the table of best grasps (default 5)")
    group.add_argument("--write-best", metavar="PATH",
                       help="write the best grasp as an object file to PATH")
    group.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="W",
                       help="processes (default: the number of cores)")
    group.add_argument("--rank", choices=RANKS, default="margin",
                       help="margin: largest worst-case slip margin at the force limits "
                            "(default); squeeze: least total normal force that holds with "
                            "safety factor --safety")
    group.add_argument("--safety", type=float, default=DEFAULT_SAFETY, metavar="S",
                       help=f"safety factor of --rank squeeze (default {DEFAULT_SAFETY:g})")


def run(args, out, err) -> int:
    """Run the search of ``args``; returns the exit code (raises GraspPlannerError on bad input)."""
    from .errors import InputError
    from .files import check_outputs
    from .kinematics import resolve
    from .synthesis import search_grasps, write_document

    check_outputs([("--json", args.json), ("--write-best", args.write_best)],
                  inputs=[args.object])
    if args.top < 0:
        raise InputError(f"--top: must be >= 0 (got {args.top})")
    if args.workers < 1:
        raise InputError(f"--workers: must be >= 1 (got {args.workers})")
    hand, scene = resolve(args.robot, args.object)
    with ProgressBar(err, "candidates") as progress:
        result = search_grasps(hand, scene, args.search,
                               seed=args.seed if args.seed is not None else 0,
                               rank=args.rank, safety=args.safety, workers=args.workers,
                               samples=args.samples if args.samples is not None else 1000,
                               model=args.model, progress=progress)
    _print(result, out, args.top)
    if args.json:
        text = json.dumps(result.to_dict(), indent=2, allow_nan=False)
        from .files import write_output

        write_output(args.json, text + "\n", "--json")
    best = result.best
    if args.write_best:
        if best is None or best.document is None:
            err.print("plan-grasp: --write-best: no candidate holds; nothing written",
                      markup=False)
        else:
            header = (f"# Best of {args.search} candidates (seed {result.seed}, rank "
                      f"{result.rank}): candidate {best.index}, max alpha "
                      f"{best.max_alpha:.6g}.\n# Written by plan-grasp --search; "
                      "re-plan it with plain plan-grasp.\n")
            write_document(best.document, args.write_best, header)
            out.print(f"best grasp written to {args.write_best}", markup=False)
    return 0 if best is not None else 1


def _print(result, out, top: int) -> None:
    from rich.table import Table

    counts = result.counts()
    n = len(result.candidates)
    rate = n / result.elapsed if result.elapsed > 0 else math.inf
    out.print(f"{n} candidates in {result.elapsed:.1f} s ({rate:.1f}/s): "
              + ", ".join(f"{fate} {k}" for fate, k in counts.items()), markup=False)
    ranked = result.ranked[:top]
    if not ranked:
        return
    score = "margin [N]" if result.rank == "margin" else f"squeeze [N] (s={result.safety:g})"
    table = Table(title=f"best {len(ranked)} by {result.rank}")
    for name in ("#", "candidate", score, "max α", "min margin [N]", "slip fraction",
                 "peak f_n [N]", "peak |τ| [N·m]", "IK residual [mm]", "penetration [mm]"):
        table.add_column(name, justify="right")
    for k, c in enumerate(ranked, 1):
        table.add_row(str(k), str(c.index), _fmt(c.score), _fmt(c.max_alpha, 4),
                      _fmt(c.report.min_margin), _fmt(c.slip_fraction),
                      _fmt(c.peak_normal_force), _fmt(c.peak_joint_torque, 3),
                      _fmt((c.ik_distance or 0.0) * 1e3, 2), _fmt((c.penetration or 0.0) * 1e3, 2))
    out.print(table)


def _fmt(x, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


