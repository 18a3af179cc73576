"""``plan-grasp ROBOT OBJECT --search N``: the grasp search's part of the command line.

Prints a progress bar (on a terminal), the count of candidates per fate and a table of
the best ``--top`` grasps; ``--json`` writes every candidate with its fate and
``--write-best`` the best grasp as an object file that plain ``plan-grasp`` re-plans.
The options of one analysis (:data:`grasp_planner.cli.command.ANALYSIS_OPTIONS`: ``--objective``,
``--plot``, ``--simulate``, ...) apply to the best grasp: it is re-planned as plain
``plan-grasp`` plans the file ``--write-best`` writes, and its report is printed (and is
``best_replan`` of the JSON). Exit code 0 when some candidate holds, 1 when none does.
"""

from __future__ import annotations

import json
import logging
import math

from grasp_planner.errors import ExitCode
from grasp_planner.viz.progress import ProgressBar

log = logging.getLogger(__name__)

#: The search options (only with --search) and their defaults; --workers: the cores
SEARCH_OPTIONS = ("--top", "--write-best", "--workers", "--rank", "--safety", "--start",
                  "--pad-cap")
TOP = 5


def add_arguments(parser) -> None:
    """The search options of ``plan-grasp``."""
    from grasp_planner.search.sampling import STRATEGIES
    from grasp_planner.search.synthesis import (
        DEFAULT_PAD_CAP,
        DEFAULT_SAFETY,
        DEFAULT_STRATEGY,
        RANKS,
    )

    group = parser.add_argument_group("grasp search (object files with configuration: auto)")
    group.add_argument("--search", type=int, metavar="N",
                       help="search N candidate grasps and rank those that hold")
    # defaults None: without --search these options are refused, not ignored
    group.add_argument("--top", type=int, metavar="K",
                       help=f"rows of the table of best grasps (default {TOP})")
    group.add_argument("--write-best", metavar="PATH",
                       help="write the best grasp as an object file to PATH ('-' for standard "
                            "output)")
    group.add_argument("--workers", type=int, metavar="W",
                       help="processes (default: the number of cores; at most the cores and "
                            "what the memory holds)")
    group.add_argument("--rank", choices=RANKS,
                       help="survival: stable first, then the least slip fraction under "
                            "the file's disturbances, then the margin (default); margin: "
                            "largest worst-case slip margin at the force limits; squeeze: "
                            "least total normal force that holds with safety factor --safety")
    group.add_argument("--safety", type=float, metavar="S",
                       help=f"safety factor of --rank squeeze (default {DEFAULT_SAFETY:g})")
    group.add_argument("--start", choices=STRATEGIES,
                       help="object: the object where the posed pads meet; hand: the palm "
                            "approaches the object, pre-shaped, fingers closed onto it "
                            f"(default {DEFAULT_STRATEGY})")
    group.add_argument("--pad-cap", type=float, metavar="DEG",
                       help="half-angle of the cap of a fingertip sphere the contact may "
                            "roll over, about the pad direction (the offset) (default "
                            f"{DEFAULT_PAD_CAP:g})")


def check_arguments(args) -> None:
    """Check the search options before any work and fill in their defaults.

    Without ``--search`` they are refused (InputError), not ignored. ``args.workers``
    becomes the processes to start (:func:`grasp_planner.resources.cap_workers`) and
    ``args.workers_note`` the line that says it was capped, or None.
    """
    from grasp_planner.errors import InputError, ResourceError
    from grasp_planner.resources import SEARCH_WORKER_BYTES, cap_workers, cores
    from grasp_planner.search.synthesis import DEFAULT_SAFETY, MAX_CANDIDATES, digits

    if args.search is None:
        for flag in given(args, SEARCH_OPTIONS):
            raise InputError(f"{flag}: only with --search N")
        return
    if args.search < 1:
        raise InputError(f"--search: the number of candidates must be >= 1 (got {args.search})")
    if args.search > MAX_CANDIDATES:
        raise ResourceError(f"--search: at most {MAX_CANDIDATES} candidates (got "
                            f"{digits(args.search)})")
    if args.require == "simulated":
        raise InputError("--require simulated: not with --search (no candidate is simulated); "
                         "use nominal, stable or robust")
    if args.top is None:
        args.top = TOP
    if args.top < 0:
        raise InputError(f"--top: must be >= 0 (got {args.top})")
    if args.safety is None:
        args.safety = DEFAULT_SAFETY
    if not (math.isfinite(args.safety) and args.safety >= 1):
        raise InputError(f"--safety: must be a finite number >= 1 (got {args.safety:g})")
    if args.rank is None:
        args.rank = "survival"
    if args.pad_cap is not None and not (math.isfinite(args.pad_cap)
                                         and 0.0 < args.pad_cap <= 180.0):
        raise InputError(f"--pad-cap: must be an angle in degrees, > 0 and <= 180 (got "
                         f"{args.pad_cap:g})")
    requested = cores() if args.workers is None else args.workers
    if requested < 1:
        raise InputError(f"--workers: must be >= 1 (got {requested})")
    n, reason = cap_workers(requested, SEARCH_WORKER_BYTES)
    args.workers_note = (f"plan-grasp: --workers {requested} capped at {n} ({reason})"
                         if reason and args.workers is not None else None)
    args.workers = min(n, args.search)  # no idle processes


def given(args, flags) -> list[str]:
    """The options of ``flags`` set on the command line (not None, not False; a 0 given is
    given: ``0 == False``, so the test is by identity)."""
    values = {f: getattr(args, f[2:].replace("-", "_")) for f in flags}
    return [f for f, v in values.items() if v is not None and v is not False]


def run(args, scene, out, err, plan) -> int:
    """Run the search of ``args`` on ``scene`` (checked by :func:`check_arguments` and the
    CLI); returns the exit code (raises GraspPlannerError on bad input).

    ``args.replan``: the analysis options given; with any, the best grasp is re-planned by
    ``plan(args, hand, scene, err)`` (plain ``plan-grasp``'s analysis and outputs).
    """
    from grasp_planner.analysis.kinematics import resolve
    from grasp_planner.report.document import DEFAULT_REQUIRE
    from grasp_planner.search.synthesis import SEARCH_SAMPLES, search_grasps

    hand, scene = resolve(args.robot, scene)
    note = args.workers_note
    log.info("search: %d candidates of %s with %s, %d workers, seed %d, rank %s", args.search,
             scene.source, hand.name, args.workers, args.seed or 0, args.rank)

    def progress(done: int, total: int) -> None:
        # said once the search runs, so that a bad object file still gets one line only
        nonlocal note
        if note:
            err.print(note, markup=False)
            note = None
        bar(done, total)

    with ProgressBar(err, "candidates") as bar:
        result = search_grasps(hand, scene, args.search,
                               seed=args.seed if args.seed is not None else 0,
                               rank=args.rank, safety=args.safety, workers=args.workers,
                               samples=args.samples if args.samples is not None
                               else SEARCH_SAMPLES,
                               model=args.model, require=args.require or DEFAULT_REQUIRE,
                               progress=progress, **{k: v for k, v in (
                                   ("strategy", args.start), ("pad_cap", args.pad_cap))
                                   if v is not None})
    _print(result, out, args.top)
    best = result.best
    doc = best.document if best is not None else None  # a holding candidate has one
    replan = None
    if best is not None and doc is not None and args.replan:
        from grasp_planner.io.object_file import Scene

        replan = plan(args, hand, Scene.from_dict(doc, source=f"candidate {best.index}"), err)
    if args.json:
        data = result.to_dict()
        if replan is not None:
            data["best_replan"] = replan.to_dict()
        text = json.dumps(data, indent=2, allow_nan=False)
        from grasp_planner.files import write_output

        write_output(args.json, text + "\n", "--json")
    for flag in [*args.replan, *(["--write-best"] if args.write_best else [])]:
        if doc is None and flag in ("--plot", "--html", "--export-mujoco", "--write-best"):
            err.print(f"plan-grasp: {flag}: no candidate holds; nothing written", markup=False)
    if args.write_best and best is not None and doc is not None:
        from grasp_planner.search.synthesis import write_document

        write_document(doc, args.write_best, best_header(args, result))
        out.print(f"best grasp written to {args.write_best}", markup=False)
    if replan is not None and best is not None:
        from grasp_planner.viz.tables import print_report

        options = [flag if value is True else f"{flag} {value}" for flag, value in
                   ((f, getattr(args, f[2:].replace("-", "_"))) for f in args.replan)]
        out.print(f"best grasp (candidate {best.index}) re-planned with "
                  f"{' '.join(options)}:", markup=False)
        print_report(replan, out)
    return ExitCode.OK if best is not None else ExitCode.FAILS


def best_header(args, result) -> str:
    """The comment lines of the ``--write-best`` file: where it comes from, its max α, the
    model that gave it, and the command that re-plans the file to that max α and verdict
    (plain ``plan-grasp`` uses the ``linear`` model and the ``stable`` gate unless told
    otherwise; the file cannot say)."""
    import shlex

    from grasp_planner.report.document import DEFAULT_REQUIRE

    best = result.best
    name = "FILE" if args.write_best == "-" else shlex.quote(args.write_best)
    model = "" if args.model == "linear" else f" --model {args.model}"
    gate = args.require or DEFAULT_REQUIRE
    require = "" if gate == DEFAULT_REQUIRE else f" --require {gate}"
    return (f"# Best of {args.search} candidates (seed {result.seed}, rank {result.rank}, "
            f"reaching {gate}): candidate {best.index}, max alpha {best.max_alpha:.6g} with "
            f"the {args.model} model.\n# Written by plan-grasp --search; re-plan it with: "
            f"plan-grasp {name}{model}{require}\n")


def _print(result, out, top: int) -> None:
    from rich.table import Table
    from rich.text import Text

    counts = result.counts()
    n = len(result.candidates)
    rate = n / result.elapsed if result.elapsed > 0 else math.inf
    out.print(f"{n} candidates in {_figures(result.elapsed)} s ({_figures(rate)}/s): "
              + ", ".join(f"{fate} {k}" for fate, k in counts.items()), markup=False)
    ranked = result.ranked[:top]
    if not ranked:
        return
    # survival's score is the slip fraction (a column of its own): its tie-breaker instead
    score = {"survival": "max margin [N]", "margin": "margin [N]"}.get(
        result.rank, f"squeeze [N] (s={result.safety:g})")
    table = Table(title=f"best {len(ranked)} by {result.rank}")
    for name in ("#", "candidate", score, "max α", "min margin [N]", "slip fraction",
                 "peak f_n [N]", "peak |τ| [N·m]", "IK residual [mm]", "penetration [mm]"):
        # Text: rich would read "[mm]" as console markup and drop it
        table.add_column(Text(name), justify="right")
    for k, c in enumerate(ranked, 1):
        value = c.margin if result.rank == "survival" else c.score
        table.add_row(str(k), str(c.index), _fmt(value), _fmt(c.max_alpha, 4),
                      _fmt(c.report.min_margin), _fmt(c.slip_fraction),
                      _fmt(c.peak_normal_force), _fmt(c.peak_joint_torque, 3),
                      _fmt((c.ik_distance or 0.0) * 1e3, 2), _fmt((c.penetration or 0.0) * 1e3, 2))
    out.print(table)


def _figures(x: float) -> str:
    """``x`` >= 0 with two significant figures and no exponent: 0.036, 4.1, 27, 1234."""
    if not math.isfinite(x) or x <= 0:
        return "inf" if x == math.inf else "0"
    return f"{x:.{max(0, 1 - math.floor(math.log10(x)))}f}"


def _fmt(x, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"
