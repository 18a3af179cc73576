"""Is a contact point on its fingertip? coal distances to the URDF's collision geometry.

A contact is the point p = o + R_f · offset fixed on a finger frame f. Nothing in the
object file ties ``offset`` to the finger's pad, so p is checked against the finger:
the *fingertip surface* of frame f is the union of the URDF ``<collision>`` geometries
on the joint that carries f (the rigid body f moves with; for the Allegro
``link_3.0_tip`` that is the 12 mm tip sphere and the box of ``link_3.0``). With
``d_g(p)`` coal's signed distance from p (a zero-radius ``coal.Sphere``) to geometry g
(negative inside, by GJK/EPA), the distance of p from the fingertip is
d(p) = min_g d_g(p), and the check is

- |d(p)| ≤ tolerance (default :data:`FINGERTIP_TOLERANCE`, 1 mm, the object surface
  tolerance): p lies on the fingertip's surface;
- the pad's outward normal at p, ν_f = (x − w)/|x − w| with w the nearest point of the
  fingertip to the probe x = p + h n (h = :data:`PROBE`), satisfies ν_f · n ≥
  cos :data:`MAX_TILT` — the pad faces the object along the contact normal n (which
  points from finger to object, so ν_f ≈ n, i.e. ν_f ≈ −ν with ν the object's outward
  normal). For a convex fingertip with p on its surface and ν_f(p) = n, w = p exactly.

A frame whose joint carries no collision geometry cannot be checked: the caller says
so (``contact_check`` in the report), it never passes silently. The geometry is read
once per hand (:func:`~grasp_planner.robot.collision.hand_geometry`).
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from grasp_planner.robot.collision import hand_geometry

#: [m] largest distance of a contact point from its fingertip's collision surface
FINGERTIP_TOLERANCE = 1e-3
#: [m] how far along n, outside the fingertip, the probe of the pad's normal is put
PROBE = 2e-3
#: [rad] largest angle between the pad's outward normal at p and the contact normal n
MAX_TILT = np.deg2rad(30.0)

_lock = threading.Lock()
_pads: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class PadCheck:
    """The check of one contact point: distance d [m] (None: no geometry), tilt [rad]."""

    frame: str
    distance: float | None
    tilt: float | None = None

    @property
    def checked(self) -> bool:
        return self.distance is not None


def _by_joint(hand) -> dict[int, list]:
    """(coal geometry, placement in its joint) of the hand's collision objects, by joint."""
    with _lock:
        cached = _pads.get(hand)
        if cached is None:
            cached = {}
            for g in hand_geometry(hand).geometryObjects:
                cached.setdefault(int(g.parentJoint), []).append(
                    (g.geometry, pin.SE3(g.placement)))
            _pads[hand] = cached
    return cached


def has_geometry(hand, frame: str) -> bool:
    """Whether the joint carrying ``frame`` has collision geometry (so it can be checked)."""
    joint = hand.model.frames[hand.frame_id(frame)].parentJoint
    return bool(_by_joint(hand).get(int(joint)))


def _distance(geoms, oMi: pin.SE3, x: np.ndarray) -> tuple[float, np.ndarray]:
    """Smallest signed distance of the point x (hand frame) to geoms, and its nearest point."""
    import coal

    point = coal.Sphere(0.0)
    at = coal.Transform3s(np.eye(3), np.asarray(x, float))
    best, nearest = np.inf, np.asarray(x, float)
    for geometry, placement in geoms:
        M = oMi * placement
        result = coal.DistanceResult()
        d = coal.distance(geometry, coal.Transform3s(M.rotation, M.translation), point, at,
                          coal.DistanceRequest(), result)
        if d < best:
            best, nearest = float(d), np.asarray(result.getNearestPoint1(), float)
    return best, nearest


def check_pads(hand, q, frames, positions, normals) -> list[PadCheck]:
    """Distance and tilt of contact points p (k, 3) with normals n (k, 3) on their frames.

    q (nq,) is the configuration the positions were computed at; hand frame throughout.
    """
    data = pin.Data(hand.model)  # own data: the caller's kinematics stay untouched
    pin.forwardKinematics(hand.model, data, np.asarray(q, float))
    checks = []
    for frame, p, n in zip(frames, positions, normals, strict=True):
        joint = int(hand.model.frames[hand.frame_id(frame)].parentJoint)
        geoms = _by_joint(hand).get(joint)
        if not geoms:
            checks.append(PadCheck(frame, None))
            continue
        d, _ = _distance(geoms, data.oMi[joint], p)
        tilt = None
        if n is not None:
            probe = p + PROBE * np.asarray(n, float)
            dp, w = _distance(geoms, data.oMi[joint], probe)
            if dp > 0.0:  # the probe is outside: the direction to it is the pad's normal
                nu = (probe - w) / np.linalg.norm(probe - w)
                tilt = float(np.arccos(np.clip(nu @ n, -1.0, 1.0)))
        checks.append(PadCheck(frame, d, tilt))
    return checks


def pad_problem(check: PadCheck, tolerance: float = FINGERTIP_TOLERANCE) -> str | None:
    """Why a checked contact point is not on its pad (None when it is, or is unchecked)."""
    if check.distance is None:
        return None
    if abs(check.distance) > tolerance:
        side = "outside" if check.distance > 0 else "inside"
        return (f"the contact point of {check.frame} is {abs(check.distance) * 1e3:.3g} mm "
                f"{side} the fingertip's surface (tolerance {tolerance * 1e3:g} mm; the "
                "fingertip is the URDF collision geometry of its link)")
    if check.tilt is not None and check.tilt > MAX_TILT:
        return (f"the fingertip surface of {check.frame} at the contact point faces "
                f"{np.rad2deg(check.tilt):.3g}° away from the contact normal (at most "
                f"{np.rad2deg(MAX_TILT):g}°): the pad does not face the object there")
    return None


def contact_check(hand, scene) -> tuple[str, str | None]:
    """The report's ``contact_check`` of a hand and object file, and a note if incomplete.

    ``surface``: points checked on the object's shape and on every fingertip;
    ``object_only``: on the object, but some frame has no collision geometry;
    ``fingertip_only``: the object has no shape; ``unchecked``: neither.
    """
    frames = [c.frame for c in scene.contacts]
    missing = [f for f in dict.fromkeys(frames) if not has_geometry(hand, f)]
    shape = scene.object.shape is not None
    tips = not missing
    value = {(True, True): "surface", (True, False): "object_only",
             (False, True): "fingertip_only", (False, False): "unchecked"}[(shape, tips)]
    note = (f"contact points not checked against the fingertip (no collision geometry on "
            f"the link of {', '.join(missing)})" if missing else None)
    return value, note


__all__ = ["FINGERTIP_TOLERANCE", "MAX_TILT", "PadCheck", "check_pads", "contact_check",
           "has_geometry", "pad_problem"]
