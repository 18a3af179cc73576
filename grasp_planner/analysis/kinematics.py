"""Building a grasp: hand + object file + q → :class:`~grasp_planner.mechanics.grasp.Grasp`.

The one place that resolves the robot (a :class:`~grasp_planner.robot.hand.Hand`, a URDF path,
a robot name, or the object file's ``robot``) and the scene (:func:`resolve`), and the
one place that turns them into contact frames, the hand Jacobian and the load
(:func:`build_grasp`). Frames and signs: docs/conventions.md.

For contact i on finger frame f with placement (R_f, o) in the hand frame at q:

- contact point p = o + R_f · offset [m];
- inward normal n: the file's (normalised), or, for ``normal: auto``, n = −ν(p) with
  ν the outward normal of the object's shape; p must lie within
  ``surface_tolerance`` of the surface whenever the object has a shape. An explicit
  normal is not required to match the shape's (it may model an edge), but it must
  point into the object, n · (−ν) > 0, which catches a flipped sign;
- p must also lie within the same tolerance of the finger's own surface (its URDF
  collision geometry), with the pad facing the object there (:mod:`grasp_planner.robot.fingertip`),
  whenever that link has collision geometry;
- contact frame R = tangent_basis(n) (columns t1, t2, n);
- Jacobian rows: with J_f = [J_v; J_ω] (6 × nv) the frame Jacobian in
  LOCAL_WORLD_ALIGNED (velocity of o and angular velocity, hand axes), the point
  velocity is v_p = J_v q̇ + ω × (p − o) = (J_v − [p − o]^ J_ω) q̇, and the contact
  rows are Rᵀ (J_v − [p − o]^ J_ω) (3 × nv) plus, for a 4-dim contact, nᵀ J_ω.

The load is w_ext = [m g + f_ext; m_ext] about the COM c = pose · object.com.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from os import PathLike
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from grasp_planner.errors import (
    GraspPlannerError,
    InputError,
    UnknownNameError,
    check_real,
    with_context,
)
from grasp_planner.geometry.frames import skew, tangent_basis
from grasp_planner.io.object_file import Scene, load_scene
from grasp_planner.mechanics.contact import on_surface
from grasp_planner.mechanics.grasp import Contact, ForceLimits, Grasp
from grasp_planner.robot.hand import Hand, load_hand

#: [m] how far a contact point may be from the object's surface (``surface_tolerance``)
SURFACE_TOLERANCE = 1e-3


#: what :func:`resolve` (and the planner) take as the robot: a hand, a URDF path or an
#: example-robot-data name, or None (the object file's)
RobotLike = Hand | str | PathLike[str] | None
#: ... and as the object file: a scene, its path or a mapping of its fields
SceneLike = Scene | str | PathLike[str] | Mapping[str, Any]


def resolve(robot: RobotLike, scene: SceneLike | None) -> tuple[Hand, Scene]:
    """The loaded hand and scene of a robot and an object file.

    The hand has the file's ``locked_joints`` fixed (:meth:`Hand.locked`): every q, J
    and search of the grasp is over the other joints.

    Args:
        robot: a :class:`Hand`, a URDF path, an example-robot-data name, or None for the
            object file's ``robot``.
        scene: a :class:`Scene`, an object-file path or a mapping of its fields.

    Raises:
        InputError: no object file, no robot anywhere, or one that cannot be loaded.
    """
    if scene is None:
        raise InputError("scene: no object file given")
    scene = load_scene(scene)
    if robot is None:
        if scene.robot is None:
            raise InputError(f"{scene.source}: robot: no robot given (argument or command "
                             "line) and the object file names none")
        robot = scene.robot
    hand = load_hand(robot)
    try:
        hand = hand.locked(scene.locked_joints)
    except GraspPlannerError as exc:
        raise with_context(f"{scene.source}: locked_joints: ", exc) from None
    return hand, scene


def hand_notes(hand: Hand, scene: Scene) -> list[str]:
    """The report's notes on the hand model: coupled and locked joints, collision meshes
    given a convex stand-in, and URDF effort limits that make ``joint_torque: urdf``
    meaningless (above 50 N·m, or none)."""
    from grasp_planner.robot.collision import CONVEX_VERTICES, simplified_meshes

    notes = []
    if hand.mimic:
        notes.append("mimic joints follow their primary (not in q): "
                     + ", ".join(m.describe() for m in hand.mimic.values()))
    if hand.locked_joints:
        notes.append("locked joints (not in q): " + ", ".join(
            f"{n} = {v:g}" for n, v in hand.locked_joints.items()))
    simplified = simplified_meshes(hand)
    if simplified:
        notes.append(f"collision meshes of the hand replaced by convex hulls of at most "
                     f"{CONVEX_VERTICES} vertices: " + _few(
                         [f"{n} ({a} → {b} triangles)" for n, a, b in simplified]))
    if scene.joint_torque == "urdf":
        large, missing = hand.effort_problems()
        if large:
            peak = max(hand.effort[hand.joint_names.index(n)] for n in large)
            notes.append(f"joint_torque: urdf: the URDF effort limits of {_few(large)} are "
                         f"implausibly large for a hand joint (up to {peak:g} N·m), so they "
                         "do not limit the grasp; give joint_torque in N·m")
        if missing:
            notes.append(f"joint_torque: urdf: {_few(missing)} have no URDF effort limit "
                         "(0 or missing): their torque is not limited")
    return notes


def _few(names: list[str], shown: int = 4) -> str:
    more = f" and {len(names) - shown} more" if len(names) > shown else ""
    return ", ".join(names[:shown]) + more


def contact_kinematics(hand: Hand, q: ArrayLike, frames: Sequence[str], offsets: ArrayLike
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contact points and point Jacobians of points fixed on finger frames, at q.

    Args:
        hand: the :class:`~grasp_planner.robot.hand.Hand`.
        q: joint configuration (nq,).
        frames: frame names, length k.
        offsets: points in those frames (k, 3) [m].

    Returns:
        positions (k, 3) [m] in the hand frame, linear point Jacobians (k, 3, nv)
        (hand axes) and angular Jacobians (k, 3, nv) of the frames.
    """
    model, data = hand.model, hand.data
    q = hand.check_configuration(q)
    pin.computeJointJacobians(model, data, q)  # also runs the forward kinematics
    pin.updateFramePlacements(model, data)
    k = len(frames)
    positions = np.empty((k, 3))
    linear = np.empty((k, 3, hand.nv))
    angular = np.empty((k, 3, hand.nv))
    for i, (name, offset) in enumerate(zip(frames, np.asarray(offsets, dtype=float),
                                           strict=True)):
        fid = hand.frame_id(name)
        placement = data.oMf[fid]
        origin = np.asarray(placement.translation)
        positions[i] = origin + np.asarray(placement.rotation) @ offset
        # (6, nv): eigenpy hands a one-column matrix back as a vector (a gripper whose
        # fingers are one joint, its second finger a mimic)
        jac = np.reshape(pin.getFrameJacobian(model, data, fid,
                                              pin.ReferenceFrame.LOCAL_WORLD_ALIGNED), (6, -1))
        angular[i] = jac[3:]
        linear[i] = jac[:3] - skew(positions[i] - origin) @ jac[3:]
    return positions, linear, angular


def _joint_stiffness(hand: Hand, scene: Scene) -> np.ndarray:
    spec = scene.joint_stiffness
    if not isinstance(spec, Mapping):
        return np.full(hand.nv, float(spec))
    from grasp_planner.io.object_schema import (
        DEFAULT_JOINT_STIFFNESS,  # (the schema: imported when validating)
    )

    stiffness = np.full(hand.nv, DEFAULT_JOINT_STIFFNESS)
    for name, value in spec.items():
        if name not in hand.joint_names:
            raise with_context(f"{scene.source}: stiffness.joint: ",
                               UnknownNameError("joint", name, hand.joint_names))
        stiffness[hand.joint_names.index(name)] = value
    return stiffness


def _force_limits(hand: Hand, scene: Scene) -> ForceLimits:
    torque = scene.joint_torque
    if torque == "urdf":
        joint_torque = hand.effort.copy()
    elif torque is None:
        joint_torque = None
    else:
        joint_torque = np.full(hand.nv, float(torque))
    groups: dict[str, list[int]] = {}
    for i, c in enumerate(scene.contacts):
        groups.setdefault(c.frame, []).append(i)
    shared = tuple(tuple(g) for g in groups.values() if len(g) > 1)
    return ForceLimits(min_normal=scene.min_normal_force, max_normal=scene.max_normal_force,
                       joint_torque=joint_torque, shared_normal=shared)


def _normals(scene: Scene, positions: np.ndarray, tolerance: float) -> np.ndarray:
    """Inward unit normals (k, 3), checking the contact points against the object's shape."""
    obj = scene.object
    if obj.shape is None:
        for c in scene.contacts:
            if c.normal is None:
                raise scene.error(f"{c.field}.normal",
                                  "auto needs object.shape; give the normal or the shape")
        return np.array([c.normal for c in scene.contacts])
    distances = obj.signed_distance(positions)
    inward = -obj.outward_normal(positions)
    normals = inward.copy()
    for i, c in enumerate(scene.contacts):
        distance = float(distances[i])
        if abs(distance) > tolerance:
            side = "outside" if distance > 0 else "inside"
            raise scene.error(c.field, f"the contact point of {c.frame} is "
                              f"{abs(distance) * 1e3:.3g} mm {side} the object surface "
                              f"(tolerance {tolerance * 1e3:g} mm); check the configuration, "
                              f"the offset and object.pose")
        if c.normal is None:
            continue
        if float(c.normal @ inward[i]) <= 0.0:
            raise scene.error(f"{c.field}.normal", f"{c.normal.tolist()} points out of the "
                              f"object (the surface's inward normal is "
                              f"{np.round(inward[i], 4).tolist()}); n goes from finger to object")
        normals[i] = c.normal
    return normals


def _check_pads(hand: Hand, scene: Scene, q, positions, normals, tolerance: float) -> None:
    """InputError naming ``contacts[i].offset`` when a contact point is not on its pad."""
    from grasp_planner.robot.fingertip import check_pads, pad_problem

    checks = check_pads(hand, q, [c.frame for c in scene.contacts], positions, normals)
    for c, check in zip(scene.contacts, checks, strict=True):
        problem = pad_problem(check, tolerance)
        if problem:
            raise scene.error(f"{c.field}.offset", f"{problem}; check the offset and the "
                              "configuration")


def build_grasp(hand: RobotLike, scene: SceneLike | None, q: ArrayLike | None = None, *,
                surface_tolerance: float = SURFACE_TOLERANCE) -> Grasp:
    """The :class:`~grasp_planner.mechanics.grasp.Grasp` of a hand holding the object of a
    file at q.

    Args:
        hand: a :class:`Hand`, a URDF path or a robot name; None uses ``scene.robot``.
        scene: a :class:`Scene`, an object file path or a mapping.
        q: joint configuration (nq,); None uses the scene's configuration.
        surface_tolerance: largest distance [m] of a contact point from the object surface.

    Raises:
        InputError: unknown frame (UnknownNameError), contact point off the object's or
            the fingertip's surface,
            ``normal: auto`` without a shape, bad q, no robot.
    """
    hand, scene = resolve(hand, scene)
    q = scene.configuration_for(hand) if q is None else hand.check_configuration(q)
    surface_tolerance = check_real("surface_tolerance", surface_tolerance, 0, finite=False)
    frames = [c.frame for c in scene.contacts]
    for c in scene.contacts:
        try:
            hand.frame_id(c.frame)
        except GraspPlannerError as exc:
            raise with_context(f"{scene.source}: {c.field}.frame: ", exc) from None
    stiffness, limits = _joint_stiffness(hand, scene), _force_limits(hand, scene)
    positions, linear, angular = contact_kinematics(
        hand, q, frames, [c.offset for c in scene.contacts])
    normals = _normals(scene, positions, surface_tolerance)
    _check_pads(hand, scene, q, positions, normals, surface_tolerance)

    contacts, rows = [], []
    shape = scene.object.shape
    # the Hertz patch of a soft pad depends on the object's curvature at the contact
    curvatures = (shape.curvatures(scene.object.pose.transform_hand_to_object(positions))
                  if shape is not None else np.zeros((len(positions), 2)))
    for i, c in enumerate(scene.contacts):
        rotation = tangent_basis(normals[i])
        # (the scene's contacts are validated, the points and frames computed here)
        contacts.append(Contact._checked(frame=c.frame, position=positions[i], rotation=rotation,
                                         model=on_surface(c.model, curvatures[i]), pad=c.pad))
        rows.append(rotation.T @ linear[i])
        if c.model.dim == 4:
            rows.append((rotation[:, 2] @ angular[i])[None, :])
    return Grasp(contacts, scene.object.com_in_hand, scene.w_ext, J=np.vstack(rows),
                 limits=limits, joint_stiffness=stiffness, name=scene.object.name,
                 robot=hand.name, q=q, joint_names=hand.joint_names, hand=hand, scene=scene)


__all__ = ["SURFACE_TOLERANCE", "build_grasp", "contact_kinematics", "hand_notes", "resolve"]
