"""Fingertip pads found from a hand's collision geometry (no offsets in the object file).

For each fingertip frame f given (e.g. :func:`grasp_planner.io.catalog.finger_tips`), the
*distal body* is the joint j that carries f; its collision geometries
(URDF/MJCF spheres, capsules, cylinders and boxes sampled on their surface, meshes by
their vertices) are taken in j's frame, and the pad lies on the *tip geometry*, the one
whose centroid is farthest along the finger (the Allegro's 12 mm tip sphere, not the
phalanx box it sits on), through its convex hull H.

The pad faces the *flexion direction* of the finger's last joint: with a the joint's
unit axis (the angular part of its motion subspace) and r the direction from the joint
origin to the fingertip frame (to the geometry's centroid if the frame is within
:data:`TIP_DISTANCE` of the joint), a positive joint velocity moves the tip along a × r;
the flexion sign s is the sign of the middle of the joint's range (a finger flexes
further than it extends: Allegro, LEAP and Shadow distal joints have ranges like
[−0.2, 1.6] rad), so d = s (a × r)/|a × r|. A prismatic last joint closes toward
its lower limit (the Franka's fingers: 0 closed, 0.04 m open): d = −a_lin. A mimic
last joint (no coordinate of its own, the Franka's second finger) gets no pad yet.

Pad centre p: where the ray along d, from just under the support set of H along d (the
hull vertices within :data:`SUPPORT_BAND` of the highest, a face's centroid for a flat
face), leaves H. Shape, from the hull vertices within :data:`PATCH` of p (at least the
:data:`PATCH_POINTS` nearest):

- *flat* (ρ = inf, normal: the face's) when p lies on a planar face of H at least
  :data:`FLAT_WIDTH` wide (a box's face), or the larger principal curvature k₁ is
  below 1/:data:`FLAT_RADIUS`;
- *sphere* when the principal curvatures agree within :data:`SPHERE_RATIO` and a sphere
  fits the vertices within :data:`FIT_TOLERANCE` (rms): ρ its radius, n = d and p the
  sphere's point facing d (c + ρ d);
- otherwise *curved*: ρ = 1/k₁ (the most curved direction), no larger than the largest
  sphere tangent at p that leaves H by at most :data:`POKE_TOLERANCE` (the Shadow's
  distal pad curves at 16 mm across its middle but is only 18 mm wide: a contact rolling
  on a 16 mm sphere leaves the finger), n = d (p is the support point along d).

The *pad region* is the part of H facing d within :data:`REGION_ANGLE` (facet normal ν
with ν·d ≥ cos REGION_ANGLE): its hull vertices (``points``) and its cap half-angle (the
largest angle between a region facet's normal and n).

Everything is in the fingertip frame f. :func:`find_pads` is the function the grasp
search uses when a contact gives no ``offset`` (a spherical pad of radius ρ centred at
p − ρ n facing n, or a flat pad at p with normal n); rolling contacts may use ``points``
and ``half_angle`` to bound where the pad may touch.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from grasp_planner.errors import InputError

#: [rad] largest angle between a region facet's normal and the flexion direction
REGION_ANGLE = np.deg2rad(45.0)
#: [m] hull vertices within this distance of the pad centre are used for the curvature fit
PATCH = 8e-3
#: ... or the nearest this many (a cylinder's hull has vertices on its rims only)
PATCH_POINTS = 12
#: a planar face of the hull (facets within FACE_ANGLE [rad]) at least this wide [m] in
#: every direction under the pad centre is a flat pad
FACE_ANGLE = np.deg2rad(0.5)
FLAT_WIDTH = 6e-3
#: [m] a fitted radius above this is a flat pad
FLAT_RADIUS = 0.05
#: [m] largest rms distance of the cap's vertices from the fitted sphere
FIT_TOLERANCE = 0.2e-3
#: [m] a curved pad's sphere may leave the hull by this much (its radius is capped so)
POKE_TOLERANCE = 0.5e-3
#: principal curvatures within this ratio (and a sphere fit within FIT_TOLERANCE): a sphere
SPHERE_RATIO = 1.25
#: [m] hull vertices this close to the highest along d make the support set (a flat face)
SUPPORT_BAND = 0.2e-3
#: [m] a fingertip frame farther than this from its joint gives the finger's direction
TIP_DISTANCE = 5e-3
_SAMPLES = 162  # surface points of a sphere (and of each end of a capsule or cylinder)

_lock = threading.Lock()
_cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class Pad:
    """A fingertip pad, in the fingertip frame ``frame`` [m].

    ``point`` (3,): the pad's centre on the surface; ``normal`` (3,): its outward unit
    normal; ``radius``: local radius of curvature ρ (inf: flat); ``half_angle`` [rad]:
    the region's cap half-angle about ``normal``; ``points`` (m, 3): the region's hull
    vertices; ``flexion`` (3,): the unit flexion direction d of the finger's last joint.
    """

    frame: str
    point: np.ndarray
    normal: np.ndarray
    radius: float
    half_angle: float
    points: np.ndarray
    flexion: np.ndarray

    @property
    def flat(self) -> bool:
        return not np.isfinite(self.radius)

    @property
    def centre(self) -> np.ndarray:
        """Centre of curvature p − ρ n (3,) [m]; the pad point itself for a flat pad."""
        return self.point if self.flat else self.point - self.radius * self.normal

    def describe(self) -> str:
        mm = np.round(1e3 * self.point, 1) + 0.0
        n = np.round(self.normal, 2) + 0.0  # + 0.0: no "-0.00"
        shape = "flat" if self.flat else f"radius {1e3 * self.radius:.3g} mm"
        return (f"pad at [{mm[0]:g}, {mm[1]:g}, {mm[2]:g}] mm, normal "
                f"[{n[0]:.2f}, {n[1]:.2f}, {n[2]:.2f}], {shape}, "
                f"cap {np.rad2deg(self.half_angle):.0f}°")


def _fibonacci(n: int) -> np.ndarray:
    """n nearly uniform unit vectors (n, 3) on the sphere (a Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0 ** 0.5) * k
    s = np.sqrt(1.0 - z * z)
    return np.column_stack([s * np.cos(phi), s * np.sin(phi), z])


def geometry_points(geometry) -> np.ndarray:
    """Points (m, 3) of a coal geometry's surface, in its own frame, whose convex hull is
    the geometry's (primitives sampled; a mesh or convex by its vertices)."""
    import coal

    u = _fibonacci(_SAMPLES)
    if isinstance(geometry, coal.Sphere):
        return geometry.radius * u
    if isinstance(geometry, coal.Box):
        h = np.asarray(geometry.halfSide, float)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                         for sz in (-1, 1)], float) * h
    if isinstance(geometry, coal.Capsule):
        ends = np.array([0.0, 0.0, geometry.halfLength])
        return np.vstack([geometry.radius * u + ends, geometry.radius * u - ends])
    if isinstance(geometry, coal.Cylinder):
        angle = np.linspace(0.0, 2.0 * np.pi, 48, endpoint=False)
        circle = geometry.radius * np.column_stack([np.cos(angle), np.sin(angle)])
        h = geometry.halfLength  # rings along the side too: the hull sees its straight lines
        return np.vstack([np.column_stack([circle, np.full(len(angle), z)])
                          for z in np.linspace(-h, h, 9)])
    if isinstance(geometry, coal.Convex):
        return np.array([np.asarray(geometry.points(i), float)
                         for i in range(geometry.num_points)])
    if isinstance(geometry, coal.BVHModelBase):
        return np.asarray(geometry.vertices(), float)
    return np.zeros((0, 3))


def _moved(M: pin.SE3, points: np.ndarray) -> np.ndarray:
    """Points (m, 3) mapped by the placement M: R x + t."""
    return points @ np.asarray(M.rotation).T + np.asarray(M.translation)


def _flexion(hand, joint: int, r: np.ndarray) -> np.ndarray | None:
    """The flexion direction d (3,) of joint ``joint`` in its frame for a point along r."""
    model = hand.model
    jm = model.joints[joint]
    if jm.nv != 1:
        return None
    data = model.createData()
    q = hand.neutral()
    pin.computeJointJacobians(model, data, q)
    # (6, nv) even when nv = 1: Pinocchio then returns a vector
    S = np.reshape(pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.LOCAL),
                   (6, -1))[:, jm.idx_v]
    lin, ang = np.asarray(S[:3]), np.asarray(S[3:])
    lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
    if np.linalg.norm(ang) <= 1e-9:  # prismatic: a finger closes toward its lower limit
        d = -lin
    else:  # revolute: flexion is the way of the larger part of the range
        d = (-1.0 if np.isfinite(lo + hi) and lo + hi < 0.0 else 1.0) * np.cross(ang, r)
    norm = np.linalg.norm(d)
    return d / norm if norm > 1e-9 else None


def _curvatures(points: np.ndarray, p: np.ndarray, n: np.ndarray) -> tuple[float, float]:
    """The principal curvatures k₁ ≥ k₂ [1/m] of the surface through the points (m, 3)
    near p with outward normal n: the depth below the tangent plane, h = (p − x)·n,
    fitted by h = ½ (k₁₁ u² + 2 k₁₂ u v + k₂₂ v²) in tangent coordinates (u, v) stretched
    by √(1 + h²/s²) (exact for a sphere or a cylinder: a circle of curvature κ tangent at
    p has 2h = κ (s² + h²)); k₁, k₂ are the eigenvalues of [[k₁₁, k₁₂], [k₁₂, k₂₂]]."""
    t1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    rel = points - p
    u, v, h = rel @ t1, rel @ t2, -(rel @ n)
    keep = u * u + v * v > 1e-12
    if keep.sum() < 3:
        return 0.0, 0.0
    stretch = np.sqrt(1.0 + h * h / np.where(keep, u * u + v * v, 1.0))
    u, v = u * stretch, v * stretch
    A = 0.5 * np.column_stack([u * u, 2.0 * u * v, v * v])[keep]
    (k11, k12, k22), *_ = np.linalg.lstsq(A, h[keep], rcond=None)
    low, high = np.linalg.eigvalsh(np.array([[k11, k12], [k12, k22]]))
    return float(high), float(low)


def _width(points: np.ndarray) -> float:
    """The smaller extent [m] of planar points (m, 3) along their two principal axes."""
    if len(points) < 3:
        return 0.0
    rel = points - points.mean(axis=0)
    _, _, axes = np.linalg.svd(rel, full_matrices=False)
    return float(np.ptp(rel @ axes[1]))


def _inscribed_radius(normals: np.ndarray, offsets: np.ndarray, p: np.ndarray,
                      n: np.ndarray) -> float:
    """The radius of the largest sphere tangent to the hull {x: ν_k·x + o_k ≤ 0} at p
    (outward normal n) that pokes out of no facet plane by more than
    :data:`POKE_TOLERANCE`: centre p − ρ n, ρ (1 − ν_k·n) ≤ POKE_TOLERANCE − (ν_k·p + o_k).
    The tolerance keeps the facets next to p (a few degrees apart) from binding."""
    slack = POKE_TOLERANCE - (normals @ p + offsets)
    tilt = 1.0 - normals @ n
    mask = tilt > 1e-9
    return float(np.min(slack[mask] / tilt[mask])) if mask.any() else np.inf


def _sphere_fit(points: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least-squares sphere (centre (3,), radius, rms distance) through points (m, 3)."""
    A = np.column_stack([2.0 * points, np.ones(len(points))])
    b = np.einsum("ij,ij->i", points, points)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    c = sol[:3]
    radius = float(np.sqrt(max(sol[3] + c @ c, 0.0)))
    rms = float(np.sqrt(np.mean((np.linalg.norm(points - c, axis=1) - radius) ** 2)))
    return c, radius, rms


def pad_of_frame(hand, frame: str) -> Pad | None:
    """The pad of fingertip frame ``frame`` found from its body's collision geometry
    (the module docstring), or None when the body has none or the last joint gives no
    flexion direction."""
    from scipy.spatial import ConvexHull, QhullError

    from grasp_planner.robot.collision import hand_geometry

    model = hand.model
    fid = hand.frame_id(frame)
    joint = int(model.frames[fid].parentJoint)
    parts = [_moved(g.placement, geometry_points(g.geometry))
             for g in hand_geometry(hand).geometryObjects if int(g.parentJoint) == joint]
    parts = [p for p in parts if len(p)]
    if not parts or joint == 0:
        return None
    tip = np.asarray(model.frames[fid].placement.translation, float)
    middle = tip if np.linalg.norm(tip) > TIP_DISTANCE else np.vstack(parts).mean(axis=0)
    if np.linalg.norm(middle) < 1e-6:
        return None
    axis = middle / np.linalg.norm(middle)
    d = _flexion(hand, joint, axis)
    if d is None:
        return None
    # the distal-most geometry: the tip sphere, not the phalanx box it sits on
    points = max(parts, key=lambda p: float(p.mean(axis=0) @ axis))
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return None
    normals, offsets = hull.equations[:, :3], hull.equations[:, 3]
    region = normals @ d >= np.cos(REGION_ANGLE)
    if not region.any():
        return None
    # the support point along d; a flat face's support set is the face: its centroid
    height = points[hull.vertices] @ d
    top = points[hull.vertices][height >= height.max() - SUPPORT_BAND]
    start = top.mean(axis=0) - SUPPORT_BAND * d  # inside the hull, under the support set
    facing = normals @ d
    with np.errstate(divide="ignore"):
        t = np.where(facing > 1e-9, -(normals @ start + offsets) / facing, np.inf)
    exit_facet = int(np.argmin(t))
    p = start + t[exit_facet] * d
    n_facet = normals[exit_facet]
    near = points[hull.vertices]
    gap = np.linalg.norm(near - p, axis=1)
    cap_points = near[(gap <= PATCH) | (gap <= np.sort(gap)[min(PATCH_POINTS, len(gap)) - 1])]
    face = (normals @ n_facet >= np.cos(FACE_ANGLE)) & (np.abs(offsets - offsets[exit_facet])
                                                        <= 1e-5)
    radius, normal = np.inf, n_facet
    if _width(points[hull.simplices[face]].reshape(-1, 3)) < FLAT_WIDTH and len(cap_points) >= 6:
        k1, k2 = _curvatures(cap_points, p, n_facet)  # not on a flat face
        c, rho, rms = _sphere_fit(cap_points)
        if k1 <= 1.0 / FLAT_RADIUS:
            pass  # flat
        elif k2 >= k1 / SPHERE_RATIO and rms <= FIT_TOLERANCE:
            radius, normal, p = rho, d, c + rho * d  # a sphere: its point facing the flexion
        else:  # p is the support point along d: its normal is d
            radius = min(1.0 / k1, _inscribed_radius(normals, offsets, p, n_facet))
            normal = d
    half_angle = float(np.arccos(np.clip((normals[region] @ normal).min(), -1.0, 1.0)))
    region_points = np.unique(points[hull.simplices[region]].reshape(-1, 3), axis=0)
    # joint frame → fingertip frame
    fMj = model.frames[fid].placement.inverse()
    R = np.asarray(fMj.rotation)
    return Pad(frame, _moved(fMj, p[None])[0], R @ normal, float(radius), half_angle,
               _moved(fMj, region_points), R @ d)


def find_pads(hand, frames) -> dict[str, Pad | None]:
    """The pad of each of the fingertip ``frames`` (e.g. ``catalog.finger_tips(hand)``),
    cached per hand; None for a frame whose body has no usable collision geometry."""
    with _lock:
        cached = _cache.setdefault(hand, {})
    out = {}
    for name in frames:
        if name not in cached:
            pad = pad_of_frame(hand, name)
            with _lock:
                cached[name] = pad
        out[name] = cached[name]
    return out


def require_pad(hand, frame: str, where: str) -> Pad:
    """The pad of ``frame``; InputError naming ``where`` (the file and field) if none."""
    pad = find_pads(hand, [frame])[frame]
    if pad is None:
        raise InputError(f"{where}: no pad found on {frame} (its link has no collision "
                         "geometry facing the flexion of its joint): give offset "
                         "(and pad_normal for a flat pad)")
    return pad


__all__ = ["PATCH", "FLAT_RADIUS", "Pad", "REGION_ANGLE", "find_pads", "geometry_points",
           "pad_of_frame", "require_pad"]
