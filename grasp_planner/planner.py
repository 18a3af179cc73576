"""The planner: from a hand and an object file to a :class:`~grasp_planner.report.Report`.

``plan`` chains the library's steps — load the hand (Pinocchio) and the scene, build
the grasp (G, J, w_ext), optimise the contact forces (Clarabel), evaluate the slip
ratios α_i and margins, then, when the grasp holds, the compliant force changes
under random disturbances and the stiffness redistribution. Each step is a public
function of its own module, so a planner calling this thousands of times can skip
the steps it does not need.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .errors import GraspPlannerError, InputError, check_choice
from .grasp import Grasp
from .limit_surface import MODELS
from .optimize import BACKENDS, OBJECTIVES
from .report import ContactReport, Report

#: A grasp holds when max α ≤ 1 within the solver's tolerance (min_force with
#: alpha_target = 1 puts the worst contact exactly at the onset of slip). The disturbance
#: statistics count α ≥ 1 as slipping: a sample exactly at the onset is not safe.
ALPHA_TOLERANCE = 1e-6


def plan(robot=None, scene=None, *, model: str = "linear", objective: str = "min_alpha",
         backend: str = "clarabel", disturbances: bool = True, redistribute: bool = True,
         samples: int | None = None, seed: int | None = None, robust_set: str = "box",
         progress: Callable[[int, int], None] | None = None, **optimizer_options: Any) -> Report:
    """Analyse a grasp and return its report (DESIGN.md §4.3).

    Args:
        robot: a URDF path, an example-robot-data name, a loaded :class:`~grasp_planner.hand.Hand`,
            or None to use the scene's ``robot`` field.
        scene: an object-file path or a loaded :class:`~grasp_planner.scene.Scene`.
        model: limit-surface model, one of ``linear``, ``ellipse``, ``exact``, ``box``.
        objective: ``min_alpha``, ``max_margin``, ``min_force`` or ``robust``.
        backend: ``clarabel`` (default) or ``cvxpy`` (reference).
        disturbances: evaluate random disturbances (the object file's ``disturbances``).
        redistribute: also optimise the finger stiffness scales (needs ``disturbances``).
        samples: override the object file's number of disturbance samples.
        seed: override the object file's disturbance seed.
        robust_set: the vertex set of the ``robust`` objective: ``box`` (64 vertices ±F, ±T per
            axis; contains the sampled balls, so robust forces hold for every sample) or
            ``cross`` (12 vertices ±F e_i, ±T e_i; inside the balls, less conservative).
        progress: called as ``progress(done, total)`` while disturbances are evaluated.
        **optimizer_options: passed to :func:`~grasp_planner.optimize.optimize_forces`.
    """
    from .hand import Hand, load_hand
    from .optimize import optimize_forces
    from .scene import Scene, load_scene

    check_choice("limit-surface model", model, MODELS)
    check_choice("objective", objective, OBJECTIVES)
    check_choice("backend", backend, BACKENDS)
    if scene is None:
        raise InputError("plan: no object file given")
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    if robot is None:
        robot = scene.robot
        if robot is None:
            raise InputError(f"{scene.source}: robot: no robot given on the command line "
                             "or in the object file")
    hand = robot if isinstance(robot, Hand) else load_hand(robot)
    grasp = Grasp(hand, scene)
    cfg = scene.disturbances
    n_samples = int(cfg.samples if samples is None else samples)
    if n_samples < 0:
        raise InputError(f"samples: must be >= 0 (got {n_samples})")
    rng_seed = int(cfg.seed if seed is None else seed)
    notes: list[str] = []

    sensitivity = None
    if objective == "robust" or disturbances:
        sensitivity, note = _sensitivity(grasp)
        if note:
            notes.append(note)
    if objective == "robust":
        from .disturbances import vertex_wrenches

        if sensitivity is None:
            raise GraspPlannerError("robust objective: " + notes[-1])
        vertices = optimizer_options.setdefault(
            "disturbances", vertex_wrenches(cfg.force, cfg.torque, kind=robust_set))
        optimizer_options.setdefault("sensitivity", sensitivity)
        notes.append(f"robust over {len(vertices)} disturbance vertices ({robust_set}: "
                     f"force {cfg.force:g} N, torque {cfg.torque:g} N·m)")

    solution = optimize_forces(grasp, model=model, objective=objective, backend=backend,
                               **optimizer_options)
    report = _report(grasp, solution, model, objective)
    report.notes.extend(notes)
    if solution.feasible and disturbances and sensitivity is not None and n_samples > 0:
        _disturbance_sections(report, grasp, solution.forces, sensitivity, model, cfg,
                              n_samples, rng_seed, redistribute, progress)
    return report


def _sensitivity(grasp: Grasp):
    from .errors import SingularGraspError
    from .stiffness import contact_stiffness, force_sensitivity

    try:
        return force_sensitivity(grasp, contact_stiffness(grasp)), None
    except SingularGraspError as exc:
        return None, f"no compliant force change: {exc}"


def _disturbance_sections(report, grasp, forces, sensitivity, model, cfg, n_samples, seed,
                          redistribute, progress) -> None:
    from .disturbances import evaluate_disturbances, sample_wrenches, worst_directions

    wrenches = sample_wrenches(cfg.force, cfg.torque, n_samples, seed)
    stats = evaluate_disturbances(grasp, forces, sensitivity, wrenches, model=model,
                                  progress=progress)
    report.disturbances = stats.to_dict()
    # Which push (within the disturbance radii) raises each finger's V fastest, to first order.
    worst = worst_directions(grasp, forces, sensitivity, model, cfg.force, cfg.torque)
    report.disturbances["worst_directions"] = {
        frame: {"wrench": w.tolist(), "rate": float(r)}
        for frame, w, r in zip(worst.frames, worst.wrenches, worst.rates, strict=True)
    }
    if redistribute:
        from .stiffness import redistribute as redistribute_stiffness

        result = redistribute_stiffness(grasp, forces, wrenches, model=model)
        report.stiffness = result.to_dict()


def _report(grasp: Grasp, solution, model: str, objective: str) -> Report:
    frames = [c.frame for c in grasp.contacts]
    if not solution.feasible:
        status = "infeasible"
    else:
        status = "holds" if solution.max_alpha <= 1.0 + ALPHA_TOLERANCE else "slips"
    contacts = []
    forces = solution.forces if solution.forces is not None else np.full(grasp.m, np.nan)
    for i, (c, sl) in enumerate(zip(grasp.contacts, grasp.slices, strict=True)):
        f = forces[sl]
        fn = float(f[2])
        fmax = float(c.model.max_shear(fn)) if fn > 0 else 0.0
        contacts.append(ContactReport(
            frame=c.frame, model=c.model.name,
            position=c.position.tolist(), normal=c.normal.tolist(),
            tangents=c.tangents.tolist(), force=f.tolist(),
            mu=fmax / fn if fn > 0 else float(c.model.capacity_law()[0]),
            A=float(solution.A[i]) if c.model.has_torsion else None,
            patch_radius=float(solution.patch_radius[i]),
            alpha=float(solution.alpha[i]), margin=float(solution.margin[i]),
        ))
    torques = {}
    if solution.joint_torques is not None and grasp.joint_names is not None:
        torques = dict(zip(grasp.joint_names, map(float, solution.joint_torques), strict=True))
    internal = solution.internal.tolist() if solution.internal is not None else []
    worst = frames[solution.worst_contact] if solution.feasible else None
    return Report(
        robot=grasp.robot, object=grasp.name, model=model, objective=objective, status=status,
        max_alpha=float(solution.max_alpha), worst_contact=worst,
        min_margin=float(np.min(solution.margin)) if solution.feasible else float("nan"),
        contacts=contacts, joint_torques=torques, internal_forces=internal,
        solver=_solver_dict(solution), reason=solution.reason,
    )


def _solver_dict(solution) -> dict[str, Any]:
    return {
        "backend": solution.backend,
        "status": str(solution.solver_status),
        "iterations": int(solution.iterations),
        "solve_time_s": float(solution.solve_time),
        "outer_iterations": int(getattr(solution, "outer_iterations", 0)),
        "soft_contacts": getattr(solution, "soft_method", None),
    }

