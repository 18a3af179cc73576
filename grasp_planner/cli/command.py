"""``plan-grasp ROBOT OBJECT``: the command-line front end (parsing and printing only).

Exit codes (the gate ``--require LEVEL``, default ``stable``: that level of the verdict and
every one before it, ``nominal`` < ``stable`` < ``robust`` < ``simulated``; see
:mod:`grasp_planner.report.document`):

- 0: the grasp passes the gate;
- 1: it does not: ``slips`` or ``infeasible`` (the ``nominal`` level fails: the load cannot
  be balanced inside the friction limits, or not within the force and torque limits at
  all), an unstable equilibrium (``stable``), too many disturbances that make a contact
  slip (``robust``), or MuJoCo loses the object (``simulated``);
- 2: bad input or an unusable output: one line on standard error naming the file,
  the field or the option and the problem;
- 3: the analysis failed (``status: failed``: the solver failed numerically even after
  rescaling and retrying, or an internal error): not a verdict about the grasp.

Whatever goes wrong, standard error gets one line and no traceback (set
``GRASP_PLANNER_DEBUG=1`` to see the traceback of an internal error).

With ``--search N`` (:mod:`grasp_planner.cli.search`): 0 some candidate holds, 1 none
holds, 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from grasp_planner.errors import ExitCode, OneLineParser, UsageError
from grasp_planner.viz.progress import ProgressBar

EXIT_HOLDS, EXIT_FAILS, EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED = (
    ExitCode.OK, ExitCode.FAILS, ExitCode.BAD_INPUT, ExitCode.FAILED, ExitCode.INTERRUPTED)
#: the simulators of ``--simulate --simulator``; the first is the default
SIMULATORS = ("mujoco", "drake")


def _say(line: str) -> None:
    """One line on standard error, control characters escaped; never raises."""
    from grasp_planner.errors import printable

    try:
        sys.stderr.write(printable(line.replace("\n", " ")) + "\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``plan-grasp``."""
    from grasp_planner.errors import install_hint
    from grasp_planner.mechanics.limit_surface import MODELS
    from grasp_planner.optimize import BACKENDS, OBJECTIVES

    parser = OneLineParser(
        prog="plan-grasp",
        description="Contact forces with the largest margin against slip for a multi-finger "
                    "grasp with soft fingertips (Howe-Kao-Cutkosky criterion).",
        epilog="exit codes: 0 passes the --require gate, 1 fails it (slips, infeasible, unstable, "
               "not robust, dropped in simulation), 2 bad input, 3 the solver failed. "
               "Many grasps at once: plan-grasp batch MANIFEST --out RESULTS.parquet plans "
               "every job of a manifest on Dask (plan-grasp batch --help; "
               "docs/search-and-batch.md).",
    )
    parser.add_argument("robot", nargs="?", help="URDF or MJCF path or example-robot-data "
                        "name (e.g. allegro_right_hand); may be omitted if the object file "
                        "names one")
    parser.add_argument("object", nargs="?",
                        help="object file (YAML), or the name of a bundled example "
                             "(e.g. allegro_sphere; see --list-examples)")
    parser.add_argument("--model", choices=MODELS, default="linear",
                        help="limit-surface model (default: linear)")
    # the analysis options default to None so that a search can tell which were given
    # (they apply to the re-plan of its best grasp); PLAIN_DEFAULTS fills them in
    parser.add_argument("--objective", choices=OBJECTIVES,
                        help="what to optimise (default: min_alpha)")
    parser.add_argument("--backend", choices=BACKENDS,
                        help="cone-program backend (default: clarabel)")
    parser.add_argument("--alpha-target", type=float, metavar="A",
                        help="min_force: the largest alpha allowed per contact (default 1.0; "
                             "1/s keeps a safety factor s)")
    parser.add_argument("--robust-set", choices=("box", "cross"),
                        help="robust: disturbance vertices, the box around the force and torque "
                             "balls (64, safe for every sample) or the cross-polytope (12)")
    parser.add_argument("--json", metavar="PATH",
                        help="write the JSON report to PATH ('-' for standard output)")
    parser.add_argument("--plot", metavar="PATH",
                        help="write a figure of the contacts on their limit surfaces "
                             "(PNG/PDF/SVG; a file, not '-')")
    parser.add_argument("--html", metavar="PATH",
                        help="write the grasp in 3-D as one self-contained HTML page, '-' for "
                             f"standard output (needs the viz extra: {install_hint('viz')})")
    parser.add_argument("--no-redistribute", action="store_true",
                        help="skip the stiffness redistribution")
    parser.add_argument("--no-disturbances", action="store_true",
                        help="skip the random-disturbance analysis (and the redistribution)")
    from grasp_planner.report.document import DEFAULT_REQUIRE, LEVELS

    parser.add_argument("--require", choices=LEVELS, metavar="LEVEL",
                        help="the level the exit code requires (with every level before it): "
                             f"{', '.join(LEVELS)} (default {DEFAULT_REQUIRE}; robust needs the "
                             "disturbance analysis, simulated needs --simulate)")
    parser.add_argument("--simulate", action="store_true",
                        help="verify the grasp in simulation (hold, then disturbances); needs "
                             f"the sim extra (MuJoCo): {install_hint('sim')}, or the drake "
                             "extra with --simulator drake")
    parser.add_argument("--simulator", choices=SIMULATORS,
                        help="the simulator of --simulate: mujoco (default) or drake "
                             "(hydroelastic fingertips)")
    parser.add_argument("--export-mujoco", metavar="PATH",
                        help="write the planned grasp as a MuJoCo MJCF scene to PATH ('-' for "
                             "standard output)")
    parser.add_argument("--list-hands", action="store_true",
                        help="list the known robots that are hands, with their fingertip "
                             "frames; with a ROBOT (a name, URDF or MJCF file): that hand's "
                             "fingertip frames and the pads found on them")
    parser.add_argument("--package-path", action="append", metavar="DIR", default=[],
                        help="a folder of ROS packages for package:// mesh files, searched "
                             "before ROS_PACKAGE_PATH and the URDF's folder and its parents "
                             "(repeatable)")
    parser.add_argument("--list-examples", action="store_true",
                        help="list the bundled example object files")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("--samples", type=int, help="override the number of disturbance samples")
    parser.add_argument("--seed", type=int, help="override the disturbance seed (with --search: "
                        "the seed of the candidates)")
    from grasp_planner.cli.search import add_arguments
    from grasp_planner.logs import add_arguments as add_log_arguments

    add_arguments(parser)
    add_log_arguments(parser)
    return parser


def _version() -> str:
    from grasp_planner.version import __version__

    return __version__


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``plan-grasp``; returns the exit code (see the module docstring)."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        _say("plan-grasp: interrupted")
        return EXIT_INTERRUPTED
    except MemoryError:
        _say("plan-grasp: error: out of memory; lower --samples or the number of contacts")
        return EXIT_BAD_INPUT
    except Exception as exc:  # a bug: one line, the traceback only on request
        import os

        if os.environ.get("GRASP_PLANNER_DEBUG"):
            raise
        _say(f"plan-grasp: internal error: {type(exc).__name__}: {str(exc)[:300]} "
             "(GRASP_PLANNER_DEBUG=1 shows the traceback)")
        return EXIT_FAILED
    finally:
        from grasp_planner.logs import reset

        reset()  # the run's -q/-v logging ends with it


#: The analysis options' defaults: the parser leaves them None (see build_parser)
PLAIN_DEFAULTS = {"objective": "min_alpha", "backend": "clarabel", "alpha_target": 1.0,
                  "robust_set": "box"}
#: The options of one analysis; with --search they apply to the re-plan of the best grasp
ANALYSIS_OPTIONS = ("--objective", "--backend", "--alpha-target", "--robust-set",
                    "--no-disturbances", "--no-redistribute", "--simulate", "--simulator",
                    "--plot", "--html", "--export-mujoco")


def _main(argv: Sequence[str] | None) -> int:
    import warnings

    from grasp_planner.errors import GraspPlannerError, InputError, SolverError

    # numpy's overflow warnings on absurd inputs would add lines to the one-line contract;
    # every answer is verified independently of the arithmetic that warned
    warnings.simplefilter("ignore", RuntimeWarning)

    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["batch"]:  # ``plan-grasp batch MANIFEST ...``: its own parser and module
        from grasp_planner.cli.batch import main as batch_main

        return batch_main(argv[1:])
    try:
        args = build_parser().parse_args(argv)
    except UsageError as exc:
        _say(f"plan-grasp: error: {exc}")
        return EXIT_BAD_INPUT
    from grasp_planner.logs import configure

    configure(args.quiet, args.verbose)
    if args.package_path or (args.list_hands and (args.robot or args.object)):
        from grasp_planner.io.catalog import hand_text
        from grasp_planner.robot.mesh_paths import set_package_path

        try:
            set_package_path(args.package_path)
            if args.list_hands and (args.robot or args.object):
                sys.stdout.write(hand_text(args.robot or args.object))
                return EXIT_HOLDS
        except GraspPlannerError as exc:
            _say(f"plan-grasp: error: {exc}")
            return EXIT_BAD_INPUT
    if args.list_hands or args.list_examples:
        from grasp_planner.io.catalog import catalog_text

        sys.stdout.write(catalog_text(hands=args.list_hands, examples=args.list_examples))
        return EXIT_HOLDS
    if args.object is None:  # one positional: it is the object file
        if args.robot is None:
            _say("plan-grasp: error: the following arguments are required: object")
            return EXIT_BAD_INPUT
        args.robot, args.object = None, args.robot
    from rich.console import Console

    outputs = [("--json", args.json), ("--plot", args.plot), ("--html", args.html),
               ("--export-mujoco", args.export_mujoco), ("--write-best", args.write_best)]
    # An output on standard output ('-') gets standard output alone: the table goes to stderr.
    to_stdout = any(value == "-" for _, value in outputs)
    # Piped output keeps whole frame names instead of rich's 80-column default.
    # --quiet: no table, progress bar or note (errors go through _say)
    out = Console(stderr=to_stdout, highlight=False, quiet=args.quiet)
    if not out.is_terminal:
        out = Console(stderr=to_stdout, highlight=False, width=120, quiet=args.quiet)
    err = Console(stderr=True, highlight=False, width=None if out.is_terminal else 200,
                  quiet=args.quiet)
    try:
        scene = _prepare(args, outputs)
        if args.search is not None:
            from grasp_planner.cli.search import run

            return run(args, scene, out, err, plan_and_write)
        report = plan_and_write(args, args.robot, scene, err, samples=args.samples,
                                seed=args.seed)
    except InputError as exc:
        _say(f"plan-grasp: error: {exc}")
        return EXIT_BAD_INPUT
    except SolverError as exc:
        _say(f"plan-grasp: failed: {exc}")
        return EXIT_FAILED
    except GraspPlannerError as exc:
        _say(f"plan-grasp: {exc}")
        return EXIT_FAILS
    from grasp_planner.viz.tables import print_report

    try:
        print_report(report, out)
        if args.json:
            report.write_json(args.json)
        sys.stdout.flush()
    except (OSError, InputError) as exc:
        _silence_stdout()
        what = exc if isinstance(exc, InputError) else f"cannot write the output: " \
            f"{exc.strerror or exc}"
        _say(f"plan-grasp: error: {what}")
        return EXIT_BAD_INPUT
    return report.exit_code


def _prepare(args, outputs):
    """Check the options, read the object file and check the outputs, before any work.

    An output may not replace any file the run reads
    (:func:`~grasp_planner.io.object_file.run_inputs`:
    the object file, the URDF, the object's mesh, the URDF's meshes) nor another output;
    ``--plot -`` is refused (the figure is binary), and so are outputs that would be
    refused after the analysis (a MuJoCo hand-off of an object MuJoCo cannot build, a
    missing extra). Returns the scene.
    """
    import math

    from grasp_planner.analysis.planner import check_samples, check_seed
    from grasp_planner.cli.search import check_arguments, given
    from grasp_planner.errors import InputError
    from grasp_planner.files import check_outputs
    from grasp_planner.io.catalog import find_example, looks_like_name
    from grasp_planner.io.object_file import load_scene, run_inputs

    if args.samples is not None:
        check_samples(args.samples, "--samples")
    if args.seed is not None:
        check_seed(args.seed, "--seed")
    if args.alpha_target is not None:
        if not (math.isfinite(args.alpha_target) and args.alpha_target > 0):
            raise InputError(f"--alpha-target: must be a finite number > 0 "
                             f"(got {args.alpha_target:g})")
        if args.objective != "min_force":
            raise InputError("--alpha-target: only with --objective min_force")
    if args.robust_set is not None and args.objective != "robust":
        raise InputError("--robust-set: only with --objective robust")
    if args.require == "robust" and args.no_disturbances:
        raise InputError("--require robust: needs the disturbance analysis (drop "
                         "--no-disturbances)")
    if args.require == "simulated" and not args.simulate:
        raise InputError("--require simulated: needs --simulate")
    if args.simulator is not None and not args.simulate:
        raise InputError("--simulator: only with --simulate")
    args.replan = given(args, ANALYSIS_OPTIONS) if args.search is not None else []
    check_arguments(args)
    for name, value in PLAIN_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    if args.plot == "-":
        raise InputError("--plot: the figure is binary (PNG, PDF); give a file name, not '-'")
    if looks_like_name(args.object):
        args.object = str(find_example(args.object))
    scene = load_scene(args.object)
    samples = args.samples if args.samples is not None else scene.disturbances.samples
    if args.require == "robust" and args.search is None and samples == 0:
        raise InputError("--require robust: needs the disturbance analysis (the samples are "
                         "0: set --samples or disturbances.samples)")
    inputs = run_inputs(scene, args.robot)
    check_outputs(outputs, inputs)
    if args.export_mujoco not in (None, "-"):
        from grasp_planner.sim.scene import check_mesh_folder

        check_mesh_folder(args.export_mujoco, inputs)
    if args.plot:
        from grasp_planner.viz.plotting import plot_format

        plot_format(args.plot)
    drake = args.simulate and args.simulator == "drake"
    if drake:
        from grasp_planner.sim.checks import check_handoff
        from grasp_planner.sim.drake import require_drake

        require_drake()
        check_handoff(scene, "--simulate", "drake")
    if (args.simulate and not drake) or args.export_mujoco:
        from grasp_planner.sim import require_mujoco
        from grasp_planner.sim.checks import check_handoff

        require_mujoco()
        check_handoff(scene, "--export-mujoco" if drake or not args.simulate else "--simulate")
    if args.html:
        from grasp_planner.viz.html_view import require_viz

        require_viz()
    if args.backend == "cvxpy":  # with --search, before the search rather than at the re-plan
        from grasp_planner.errors import require_modules

        require_modules("--backend cvxpy", "cvxpy", ("cvxpy",))
    return scene


def _silence_stdout() -> None:
    """Point fd 1 at /dev/null so that the interpreter's last flush cannot fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    except OSError:
        pass


def plan_and_write(args, robot, scene, err, *, samples=None, seed=None):
    """The analysis of ``scene`` with ``args``' options, then ``--plot``, ``--html``,
    ``--simulate`` and ``--export-mujoco``; returns the report (``robot`` None: the file's).

    ``samples`` and ``seed`` override the file's disturbances (and seed the simulation).
    """
    from grasp_planner.analysis.planner import analyse
    from grasp_planner.optimize.options import DEFAULT, ForceOptions

    options = ForceOptions(model=args.model, objective=args.objective, backend=args.backend,
                           alpha_target=(args.alpha_target if args.objective == "min_force"
                                         else DEFAULT.alpha_target))
    with ProgressBar(err, "disturbances", min_total=100_000) as progress:
        result = analyse(robot, scene, options, disturbances=not args.no_disturbances,
                         redistribute=not args.no_redistribute, samples=samples,
                         seed=seed, progress=progress, robust_set=args.robust_set)
    report = result.report
    if args.plot:
        from grasp_planner.viz.plotting import plot_result

        plot_result(result, args.plot)
    if args.html:
        from grasp_planner.viz.html_view import write_html

        write_html(result, args.html)
    if args.simulate or args.export_mujoco:
        from grasp_planner.sim.handoff import hand_off

        hand_off(report, robot, scene, simulate=args.simulate,
                 export=args.export_mujoco, seed=seed, engine=args.simulator or SIMULATORS[0])
    report.judge(args.require)  # the gate of the exit code (report.DEFAULT_REQUIRE if None)
    return report


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
