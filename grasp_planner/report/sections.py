"""Typed sections of the planner's report, and the one JSON serialiser of the package.

The analysis modules build these objects (:meth:`DisturbanceStats.section`,
:meth:`Redistribution.section`, the planner's :class:`SolverSection`); the report holds
them, the tables and figures read their attributes, and JSON comes from
:func:`to_jsonable`. The field names are the report's JSON keys, in the order written.
Units: forces [N], torques [N·m], times [s]; α is unit-free.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


def to_jsonable(value: Any) -> Any:
    """``value`` as plain JSON data: dataclasses and mappings → dicts, arrays and sequences →
    lists, numpy scalars → Python numbers, and every non-finite float (inf, NaN) → None.

    The single serialiser of non-finite numbers: strict JSON has no Infinity or NaN.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value


class _Section:
    def to_dict(self) -> dict[str, Any]:
        """This section as JSON data (non-finite numbers → None)."""
        return to_jsonable(self)


@dataclass
class PadSection(_Section):
    """A contact's pad stiffness the compliance model used, at the planned forces
    (``contacts[i].pad_stiffness``): ``normal``, ``tangential`` [N/m], ``torsional``
    [N·m/rad] and ``source`` (:mod:`grasp_planner.mechanics.pad`)."""

    normal: float
    tangential: float
    torsional: float
    source: str


@dataclass
class WorstSample(_Section):
    """The sampled disturbance with the largest α: its index, wrench (6,) and worst contact."""

    index: int
    wrench: list[float]
    contact: str


@dataclass
class WorstPush(_Section):
    """First-order hardest push on one contact: wrench δw* (6,) [N, N·m], rate of V [N]."""

    wrench: list[float]
    rate: float


@dataclass
class DisturbanceSection(_Section):
    """Monte Carlo slip statistics over random disturbance wrenches (``disturbances``).

    ``first_slip``: per contact, the fraction of slipping samples in which it has the
    largest α; ``contact_slip_fraction``: the fraction of all samples in which it slips;
    ``worst_directions``: per contact, :class:`WorstPush`; ``separated_fraction``: the
    fraction of samples in which some contact separates (f_n ≤ 0, α = inf: a quantile that
    falls among them is inf, null in JSON).
    """

    samples: int
    slip_fraction: float
    alpha_p50: float
    alpha_p95: float
    alpha_max: float
    model: str
    worst_sample: WorstSample
    first_slip: dict[str, float]
    contact_slip_fraction: dict[str, float]
    worst_directions: dict[str, WorstPush] = field(default_factory=dict)
    separated_fraction: float = 0.0


@dataclass
class StiffnessSide(_Section):
    """One side of the redistribution: scale per finger or joint, slip fraction, α max, p95."""

    scale: dict[str, float]
    slip_fraction: float
    alpha_max: float
    alpha_p95: float


@dataclass
class GraspStiffnessChange(_Section):
    """How the grasp stiffness moved: log det ratio and the extreme principal ratios."""

    logdet_ratio: float
    min_ratio: float
    max_ratio: float
    constraint: str
    tolerance: float


@dataclass
class StiffnessSection(_Section):
    """The stiffness redistribution (``stiffness``): ``before`` and ``after``, and how."""

    before: StiffnessSide
    after: StiffnessSide
    per: str
    objective: str
    model: str
    worst_finger: str
    grasp_stiffness: GraspStiffnessChange
    improved: bool
    note: str


@dataclass
class StabilityDriver(_Section):
    """A contact whose geometric terms drive the least stable mode: zᵀ H_geo,i z < 0 (in
    the section's ``units``)."""

    contact: str
    geometric: float


@dataclass
class StabilityContact(_Section):
    """The contact geometry the stability analysis used: fingertip radius ρ [m] (0: a point),
    the object's principal curvatures there [1/m] (largest first), and where they come from."""

    fingertip_radius: float
    object_curvatures: list[float]
    source: str


@dataclass
class StabilitySection(_Section):
    """Is the equilibrium stable (``stability``, :mod:`grasp_planner.analysis.stability`)?

    The second variation of the hand–object potential with the geometric terms of the
    contact forces. ``kind`` ``object``: eigenvalues [N/m] of the length-scaled object
    stiffness (rotations count as L·δφ, L = ``length`` [m]) on the directions the grasp
    constrains, ``mode`` (6,) the least stable twist [δp (m); δφ (rad)] with
    ‖[δp; L δφ]‖ = 1; ``finger``: a finger gives way with the object held,
    ``min_eigenvalue`` [N·m/rad] and ``mode`` its joint deflections (nv,) [rad]. ``units``
    names which; ``elastic`` + ``geometric`` = ``min_eigenvalue`` along the mode;
    ``finger_eigenvalue`` [N·m/rad]: the fingers' smallest with the object held (null
    without joints); ``neutral``: directions neither resisted nor driven by any contact
    (left out); ``hand_model``: whether the hand's second-order kinematics were used.
    """

    stable: bool
    kind: str
    min_eigenvalue: float
    units: str
    mode: list[float]
    mode_description: str
    elastic: float
    geometric: float
    drivers: list[StabilityDriver]
    eigenvalues: list[float]
    length: float
    finger_eigenvalue: float | None
    neutral: list[str]
    hand_model: bool
    contacts: dict[str, StabilityContact]
    reason: str


@dataclass
class GripperSection(_Section):
    """A two-pad pinch (``gripper``; :mod:`grasp_planner.analysis.gripper` has the closed forms).

    ``contacts`` the two pads' frames; ``axis`` (3,) the pinch axis from pad 0 to pad 1 and
    ``width`` [m] between the pads; ``squeeze`` [N] the normal force the pads may press
    with (``limits.max_normal_force``) and ``alpha`` the smallest max α there (linear
    criterion); ``torsion`` [N·m] the load's moment about the pinch axis and
    ``torsion_capacity`` [N·m] the two pads' at the squeeze; ``offset_axis`` (3,) the
    direction along the object (⟂ the axis and the load; null without shear) in which
    ``offset`` [m] is the present offset of the COM from the pinch and ``max_offset`` [m]
    the largest before α reaches 1 (null: none holds, or no limit); ``grip_force`` [N] the
    squeeze that holds ``safety_factor`` times the load (null above 10⁶ N); ``exact``:
    whether the closed form is exact for this load (else ``max_offset`` is an estimate).
    """

    contacts: list[str]
    axis: list[float]
    width: float
    squeeze: float
    alpha: float
    torsion: float
    torsion_capacity: float
    offset_axis: list[float] | None
    offset: float
    max_offset: float
    safety_factor: float
    grip_force: float
    criterion: str
    exact: bool
    notes: list[str] = field(default_factory=list)


@dataclass
class LevelSection(_Section):
    """One level of the verdict (``levels.<name>``): ``value`` true/false, or null when it
    was not evaluated, and ``reason`` in one line."""

    value: bool | None
    reason: str


@dataclass
class VerdictSection(_Section):
    """The verdict under a gate (``verdict``): the gate ``require`` (a level; every level up
    to it must be true), ``passed``, the first level of the gate that is not true
    (``failed``, null when it passed), the one-line ``reason``, the ``exit_code``, the
    ``robust_gate`` (largest disturbance slip fraction of ``robust``) and the
    ``simulated_gate`` (largest fraction of simulated disturbances that lose the object)."""

    require: str
    passed: bool
    failed: str | None
    reason: str
    exit_code: int
    robust_gate: float
    simulated_gate: float


@dataclass
class SolverSection(_Section):
    """How the forces were found (``solver``): backend, its last status, iterations, time.

    ``cone_solves``: convex solves (Dinkelbach steps and soft-contact refinements);
    ``soft_contacts``: how soft contacts' A(f_n) was handled.
    """

    backend: str
    status: str
    iterations: int
    solve_time_s: float
    soft_contacts: str | None = None
    cone_solves: int = 0


@dataclass
class SimulationHold(_Section):
    """The MuJoCo hold phase: ``force_error`` (n,) ‖f_sim − f_plan‖ over [f_l, f_m, f_n]
    relative to f_n, ``force_error_N`` the same [N], ``moment_error_Nm`` (n,) |Δm_n| [N·m]
    against ``moment_tolerance_Nm``; ``contacts``: frame → measurements; drift [m],
    rotation [rad]."""

    time: float
    holds: bool
    force_error: list[float]
    force_error_N: list[float]
    moment_error_Nm: list[float]
    moment_tolerance_Nm: float
    on_cone: list[str]
    contacts: dict[str, dict[str, Any]]
    drift: float
    rotation: float


@dataclass
class SimulationSection(_Section):
    """The MuJoCo verification (``simulation``, ``--simulate``): settings, the hold, and the
    disturbances against the planner's predictions (:mod:`grasp_planner.sim.verify`).
    ``agreement`` is None and ``disturbed`` False when the hold failed (not disturbed)."""

    summary: str
    engine: str
    cone: str
    impratio: float
    timestep: float
    solref: list[float]
    solimp: list[float]
    joint_damping: float
    contacts: dict[str, dict[str, Any]]
    hold: SimulationHold
    six_direction_success: float
    force_change_error: dict[str, float]
    agreement: dict[str, dict[str, dict[str, int]]] | None
    disturbances: list[dict[str, Any]]
    disturbed: bool = True


__all__ = ["DisturbanceSection", "GraspStiffnessChange", "LevelSection", "PadSection",
           "SimulationHold", "SimulationSection", "SolverSection", "StabilityContact",
           "StabilityDriver", "StabilitySection", "StiffnessSection", "StiffnessSide",
           "VerdictSection", "WorstPush", "WorstSample", "to_jsonable"]
