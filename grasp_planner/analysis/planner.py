"""The planner: from a hand and an object file to a :class:`~grasp_planner.report.document.Report`.

``plan`` chains the library's steps — load the hand (Pinocchio) and the scene, build
the grasp (G, J, w_ext), optimise the contact forces (Clarabel), evaluate the slip
ratios α_i and margins and the stability of the equilibrium
(:mod:`grasp_planner.analysis.stability`),
then, when the grasp holds, the compliant force changes under random disturbances and the
stiffness redistribution; the report's sections are assembled from the results
(:mod:`grasp_planner.analysis.assemble`) and its levels and verdict follow from these
(:mod:`grasp_planner.report.document`). Pad stiffnesses the object
file leaves out depend on the normal force (:mod:`grasp_planner.mechanics.pad`): the disturbance
analysis, the redistribution and the report use them at the planned forces, and the
``robust`` objective iterates its force change to that fixed point. Each step is a public
function of its own module, so a planner calling this thousands of times can skip
the steps it does not need.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from grasp_planner.analysis.assemble import force_report
from grasp_planner.analysis.kinematics import RobotLike, SceneLike, build_grasp, hand_notes, resolve
from grasp_planner.analysis.result import PlanResult
from grasp_planner.errors import (
    GraspPlannerError,
    InputError,
    available_memory,
    check_bool,
    check_callable,
    check_choice,
    check_count,
    check_int,
)
from grasp_planner.mechanics.grasp import Grasp, check_grasp
from grasp_planner.optimize.options import DEFAULT, UNSET, ForceOptions, Unset, merge
from grasp_planner.report.document import Report
from grasp_planner.robot.fingertip import contact_check

if TYPE_CHECKING:
    from grasp_planner.io.object_file import Scene
    from grasp_planner.report.sections import GripperSection

#: robust objective with force-dependent pads: at most this many solves, stopping when
#: no pad stiffness changes by more than PAD_RTOL between two of them (the map contracts
#: by about ½ per solve on the Allegro ball)
PAD_ITERATIONS, PAD_RTOL = 12, 1e-3

log = logging.getLogger(__name__)


def plan(robot: RobotLike = None, scene: SceneLike | None = None,
         options: ForceOptions | None = None, *, model: str | Unset = UNSET,
         objective: str | Unset = UNSET, backend: str | Unset = UNSET,
         soft: str | Unset = UNSET, alpha_target: float | Unset = UNSET,
         norm: str | Unset = UNSET, n_facets: int | Unset = UNSET, tol: float | Unset = UNSET,
         parametrize: bool | Unset = UNSET, disturbances: bool = True,
         redistribute: bool = True, samples: int | None = None, seed: int | None = None,
         robust_set: str = "box", progress: Callable[[int, int], None] | None = None
         ) -> Report:
    """Analyse a grasp and return its report (docs/report.md): :func:`analyse`'s ``report``.

    Takes the arguments of :func:`analyse`; use :func:`analyse` to keep the grasp, the
    forces and the disturbance samples (for figures, :mod:`grasp_planner.viz.plotting`).
    """
    return analyse(robot, scene, options, model=model, objective=objective, backend=backend,
                   soft=soft, alpha_target=alpha_target, norm=norm, n_facets=n_facets,
                   tol=tol, parametrize=parametrize, disturbances=disturbances,
                   redistribute=redistribute, samples=samples, seed=seed,
                   robust_set=robust_set, progress=progress).report


def analyse(robot: RobotLike = None, scene: SceneLike | None = None,
            options: ForceOptions | None = None, *, model: str | Unset = UNSET,
            objective: str | Unset = UNSET, backend: str | Unset = UNSET,
            soft: str | Unset = UNSET, alpha_target: float | Unset = UNSET,
            norm: str | Unset = UNSET, n_facets: int | Unset = UNSET,
            tol: float | Unset = UNSET, parametrize: bool | Unset = UNSET,
            disturbances: bool = True, redistribute: bool = True, samples: int | None = None,
            seed: int | None = None, robust_set: str = "box",
            progress: Callable[[int, int], None] | None = None) -> PlanResult:
    """Analyse a grasp: its report plus the grasp, forces and disturbance samples behind it.

    Loads the hand and the scene, builds the grasp, runs :func:`analyse_grasp` on it, then
    checks the contacts against the object and, when the grasp holds, evaluates the
    disturbances and the stiffness redistribution.

    Args:
        robot: a URDF path, an example-robot-data name, a loaded
            :class:`~grasp_planner.robot.hand.Hand`,
            or None to use the scene's ``robot`` field.
        scene: an object-file path or a loaded :class:`~grasp_planner.io.object_file.Scene`.
        options: the force problem's :class:`~grasp_planner.optimize.options.ForceOptions`
            (None: its defaults); each keyword below that names one of its fields replaces it.
        model: limit-surface model, one of ``linear``, ``ellipse``, ``exact``, ``box``.
        objective: ``min_alpha``, ``max_margin``, ``min_force`` or ``robust``.
        backend: ``clarabel`` (default) or ``cvxpy`` (reference).
        soft: ``refine`` (default) or ``conservative``: how soft contacts' A(f_n) is handled.
        alpha_target: the α bound of ``min_force``.
        norm: ``sum`` or ``max``: the norm of the normal forces ``min_force`` minimises.
        n_facets: facets of the ``exact`` surface's inner polygon.
        tol: the solver's tolerances.
        parametrize: cvxpy backend only: DPP parameters or a rebuild per solve.
        disturbances: evaluate random disturbances (the object file's ``disturbances``).
        redistribute: also optimise the finger stiffness scales (needs ``disturbances``).
        samples: override the object file's number of disturbance samples.
        seed: override the object file's disturbance seed.
        robust_set: the vertex set of the ``robust`` objective: ``box`` (64 vertices ±F, ±T per
            axis; contains the sampled balls, so robust forces hold for every sample) or
            ``cross`` (12 vertices ±F e_i, ±T e_i; inside the balls, less conservative).
        progress: called as ``progress(done, total)`` while disturbances are evaluated.
    """
    from grasp_planner.analysis.disturbances import VERTEX_SETS

    opts = merge(options, dict(model=model, objective=objective, backend=backend, soft=soft,
                               alpha_target=alpha_target, norm=norm, n_facets=n_facets,
                               tol=tol, parametrize=parametrize))
    check_choice("robust_set", robust_set, VERTEX_SETS)
    disturbances = check_bool("disturbances", disturbances)
    redistribute = check_bool("redistribute", redistribute)
    check_callable("progress", progress)
    start = time.perf_counter()
    hand, scene = resolve(robot, scene)
    log.debug("%s: hand %s (nq %d, nv %d)", scene.source, hand.name, hand.nq, hand.nv)
    if opts.objective == "min_alpha" and not scene.min_normal_force > 0:
        raise scene.error("limits.min_normal_force", f"must be > 0 for objective min_alpha "
                          f"(got {scene.min_normal_force:g}; a contact with f_n = 0 has "
                          "α = inf); raise it or use --objective max_margin or min_force")
    cfg = scene.disturbances
    n_samples = check_samples(cfg.samples if samples is None else samples,
                              "samples" if samples is not None
                              else f"{scene.source}: disturbances.samples")
    rng_seed = check_seed(cfg.seed if seed is None else seed,
                          "seed" if seed is not None else f"{scene.source}: disturbances.seed")
    grasp = build_grasp(hand, scene)
    log.debug("grasp: %d contacts, %d force coordinates (%.3g ms so far)", len(grasp.contacts),
              grasp.m, 1e3 * (time.perf_counter() - start))
    vertices = None
    label = ""
    if opts.objective == "robust":
        from grasp_planner.analysis.disturbances import vertex_wrenches

        vertices = vertex_wrenches(cfg.force, cfg.torque, kind=robust_set)
        label = f"{robust_set}: force {cfg.force:g} N, torque {cfg.torque:g} N·m"
    result = analyse_grasp(grasp, opts, vertices=vertices, vertex_label=label,
                           compliance=disturbances)
    report = result.report
    report.gripper = _gripper_section(result.grasp, scene)
    if scene.object.shape is None:
        report.notes.insert(0, "contacts not checked against the object: it has no shape, so "
                               "the explicit normals and contact points are trusted")
    report.contact_check, check_note = contact_check(hand, scene)
    if check_note:
        report.notes.append(check_note)
    report.notes.extend(hand_notes(hand, scene))
    if report.status == "holds" and disturbances and result.sensitivity is not None \
            and n_samples > 0:
        before = time.perf_counter()
        _disturbance_sections(result, cfg, n_samples, rng_seed, redistribute, opts.model,
                              progress)
        log.debug("disturbances: %d samples%s in %.3g s", n_samples,
                  " and the redistribution" if redistribute else "",
                  time.perf_counter() - before)
    log.info("%s with %s: %s, max alpha %.4g (%s model, %s) in %.3g s", report.object,
             report.robot, report.status, report.max_alpha, opts.model, opts.objective,
             time.perf_counter() - start)
    return result


def _gripper_section(grasp: Grasp, scene: Scene) -> GripperSection | None:
    """The report's ``gripper`` section: for every two-pad pinch, and required (InputError
    naming the file) when the object file has a ``gripper`` field."""
    from grasp_planner.analysis.gripper import SAFETY_FACTOR, pinch, pinch_problem

    spec = scene.spec.gripper if scene.spec is not None else None
    problem = pinch_problem(grasp)
    if problem:
        if spec is not None:
            raise scene.error("gripper", f"{problem}; remove the gripper field for other grasps")
        return None
    return pinch(grasp, spec.safety_factor if spec is not None else SAFETY_FACTOR)


def analyse_grasp(grasp: Grasp, options: ForceOptions | None = None, *,
                  vertices: ArrayLike | None = None, vertex_label: str = "",
                  compliance: bool = True) -> PlanResult:
    """The force analysis of a built grasp: the planned forces, the report's force, solver
    and stability sections, and (``compliance``) the compliant force change S.

    Optimises the contact forces with ``options`` (the ``robust`` objective over the
    disturbance wrenches ``vertices`` (k, 6) [N, N·m], described in its note by
    ``vertex_label``; with force-dependent pads it iterates S to the pads' fixed point);
    for ``min_force`` with no forces keeping α ≤ alpha_target, the min-α forces instead.
    The returned result's grasp has its pads at the planned forces. The object checks and
    the disturbance sampling are :func:`analyse`'s.
    """
    from grasp_planner.optimize import optimize_forces
    from grasp_planner.optimize.options import check_options

    check_grasp(grasp)
    opts = check_options(options)
    compliance = check_bool("compliance", compliance)
    notes: list[str] = []
    sensitivity = None
    if opts.objective == "robust":
        if vertices is None:
            raise InputError("vertices: the robust objective needs the disturbance vertices "
                             "(k, 6)")
        solution, grasp, sensitivity, note = _robust(grasp, opts, vertices)
        described = f" ({vertex_label})" if vertex_label else ""
        notes.append(f"robust over {len(np.asarray(vertices))} disturbance vertices"
                     f"{described}{note}")
    else:
        solution = optimize_forces(grasp, options=opts)
    threshold = opts.alpha_target if opts.objective == "min_force" else 1.0
    best_alpha = solution.best_max_alpha
    # the min-α forces another objective's report shows or quotes: the options but for the
    # objective's own fields
    min_alpha = opts.replace(objective="min_alpha", alpha_target=DEFAULT.alpha_target,
                             norm=DEFAULT.norm)
    if solution.forces is None and solution.status == "infeasible" \
            and opts.objective == "min_force":
        # α ≤ alpha_target is a constraint of min_force: without it the load may still be
        # balanced within the limits; the min_alpha forces say how close the grasp comes
        fallback = optimize_forces(grasp, options=min_alpha)
        if fallback.forces is not None:
            notes.append(f"min_force: no forces keep every α <= {threshold:g}; the forces "
                         f"shown minimise max α instead")
            solution, best_alpha = fallback, fallback.max_alpha
    if opts.objective != "robust" and solution.forces is not None:
        grasp = _at_planned_forces(grasp, solution.forces)
        if compliance:
            sensitivity, note = _sensitivity(grasp)
            if note:
                notes.append(note)
    log.debug("forces: %s (%s), %s %s, %d cone solves, %.3g ms", solution.status,
              opts.objective, opts.backend, solution.solver_status, solution.cone_solves,
              1e3 * solution.solve_time)
    report = force_report(grasp, solution, opts.model, opts.objective, threshold)
    if report.status == "slips" and best_alpha is None:
        best = optimize_forces(grasp, options=min_alpha)
        best_alpha = best.max_alpha if best.forces is not None else None
    if opts.objective == "min_alpha" and solution.forces is not None:
        best_alpha = solution.max_alpha
    report.best_max_alpha = best_alpha
    if solution.forces is not None:  # the level "stable" (grasp_planner.analysis.stability)
        from grasp_planner.analysis.stability import report_section

        report.stability, stability_note = report_section(grasp, solution.forces)
        notes.extend([stability_note] if stability_note else [])
    report.notes.extend(notes)
    return PlanResult(report, grasp, forces=solution.forces, sensitivity=sensitivity)


#: Bytes of memory one disturbance sample costs at its peak: the wrench (6 doubles), its
#: worst α and the per-chunk temporaries, times a margin for the redistribution's copies.
BYTES_PER_SAMPLE = 8 * (6 + 1) * 4
#: Samples allowed whatever the memory: 10⁸ take minutes already.
MAX_SAMPLES = 10**8


def check_samples(value, where: str = "samples") -> int:
    """The number of disturbance samples as an int >= 0, refused (ResourceError) when the
    samples would not fit in half the available memory or exceed :data:`MAX_SAMPLES`."""
    return check_count(where, value, BYTES_PER_SAMPLE, lo=0, limit=MAX_SAMPLES,
                       what="samples", memory=available_memory())


def check_seed(value, where: str = "seed") -> int:
    """The disturbance seed as an int >= 0 (numpy's generators refuse negative seeds)."""
    return check_int(where, value, 0)


def _at_planned_forces(grasp: Grasp, forces) -> Grasp:
    from grasp_planner.mechanics.pad import at_forces

    return at_forces(grasp, forces)


def _robust(grasp: Grasp, options: ForceOptions, vertices: ArrayLike):
    """(solution, grasp with pads at its forces, S, note) of the robust objective.

    S depends on the pads, and force-dependent pads on the forces: start from the
    ``max_margin`` forces, then re-solve with S at the last forces until the pads settle.
    """
    from grasp_planner.mechanics.pad import depends_on_forces, pad_change
    from grasp_planner.optimize import optimize_forces

    iterate = depends_on_forces(grasp)
    forces: Any = np.zeros(grasp.m)
    if iterate:
        # (the start keeps the solver's options, not the robust objective's own fields)
        start = optimize_forces(grasp, options=DEFAULT.replace(
            model=options.model, objective="max_margin", backend=options.backend,
            soft=options.soft, tol=options.tol, parametrize=options.parametrize,
            model_steps=options.model_steps, dual_certificate=options.dual_certificate,
            optimistic_start=options.optimistic_start))
        if start.feasible:
            forces = start.forces
    note = ""
    for solves in range(1, PAD_ITERATIONS + 1):
        resolved = _at_planned_forces(grasp, forces)
        S, problem = _sensitivity(resolved)
        if S is None:
            raise GraspPlannerError(f"robust objective: {problem}")
        solution = optimize_forces(grasp, options=options, disturbances=vertices,
                                   sensitivity=S)
        if solution.forces is None:  # no planned forces: the report shows only the file's pads
            return solution, grasp, None, note
        if not iterate:
            return solution, _at_planned_forces(grasp, solution.forces), S, note
        forces = solution.forces
        after = _at_planned_forces(grasp, forces)
        change = pad_change(resolved, after)
        note = (f"; pad stiffness at the planned forces after {solves} robust solve"
                f"{'s' if solves > 1 else ''} (last change {change:.1e})")
        if change <= PAD_RTOL:
            break
    S, _ = _sensitivity(after)
    return solution, after, S, note


def _sensitivity(grasp: Grasp):
    from grasp_planner.errors import SingularGraspError
    from grasp_planner.mechanics.stiffness import contact_stiffness, force_sensitivity

    try:
        return force_sensitivity(grasp, contact_stiffness(grasp)), None
    except SingularGraspError as exc:
        return None, f"no compliant force change: {exc}"


def _disturbance_sections(result: PlanResult, cfg, n_samples, seed, redistribute, model,
                          progress) -> None:
    from grasp_planner.analysis.disturbances import (
        evaluate_disturbances,
        sample_wrenches,
        worst_directions,
    )

    report, grasp, forces, sensitivity = (result.report, result.grasp, result.forces,
                                          result.sensitivity)
    wrenches = result.wrenches = sample_wrenches(cfg.force, cfg.torque, n_samples, seed)
    stats = evaluate_disturbances(grasp, forces, sensitivity, wrenches, model=model,
                                  progress=progress)
    result.before = stats
    # Which push (within the disturbance radii) raises each finger's V fastest, to first order.
    worst = result.worst = worst_directions(grasp, forces, sensitivity, model, cfg.force,
                                            cfg.torque)
    report.disturbances = stats.section(worst)
    if redistribute:
        from grasp_planner.analysis.redistribute import redistribute as redistribute_stiffness

        result.redistribution = redistribute_stiffness(grasp, forces, wrenches, model=model)
        report.stiffness = result.redistribution.section()
