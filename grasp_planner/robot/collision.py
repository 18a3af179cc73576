"""Collision checks of a grasp with coal, on the URDF's collision geometry.

The hand's collision geometry comes from :meth:`grasp_planner.robot.hand.Hand.geometry` (one
``GeometryObject`` per URDF ``<collision>`` or MJCF ``<geom>``, the URDF's mesh files
found by :mod:`grasp_planner.robot.mesh_paths`); the object is one more geometry, a coal
shape (``coal.Sphere``, ``coal.Box``, ``coal.Cylinder``, or the mesh's ``coal.Convex``
/ ``coal.BVHModelOBBRSS``, see :meth:`grasp_planner.geometry.shapes.Shape.coal_geometry`), on
the universe joint at the object pose. coal gives the signed distance of each pair
(negative: penetration depth, by GJK/EPA); nothing here computes a distance itself.

Pairs checked, at a configuration q and an object pose:

- every hand geometry against the object: penetration at most ``tolerance``. The
  contact fingertips touch the object at distance 0 by construction, so they pass and
  are still checked (a fingertip pressed into the object fails);
- geometries of two different fingers (a finger is the subtree below a joint whose
  parent is the palm, :attr:`~grasp_planner.robot.hand.Hand.palm_joint`: the root body of a
  bare hand, the wrist of a hand on an arm), and the palm (with the arm or forearm
  links above it) against finger links not attached to it directly: penetration at
  most ``tolerance``. Links of one finger and a finger's first link against the palm
  touch at their joints in the URDF and are not checked, nor are pairs that already
  overlap at the hand's neutral configuration (coarse boxes where a finger is mounted:
  the Allegro thumb's second link and the palm box overlap by 7 mm at rest).

A hand's collision mesh of more than :data:`MAX_MESH_TRIANGLES` triangles (the LEAP
hand's fingertips have 12.5k, and its 71 meshes made ``avoidance`` 90 % of a search)
is replaced, once per hand, by a convex stand-in: the convex hull (``coal.Convex``) of
at most :data:`CONVEX_VERTICES` of its vertices, spread by farthest-point sampling.
For a convex fingertip the distances agree up to the facetting (a hull vertex spacing
of s on a pad of radius r: r − √(r² − s²/4) ≈ 0.1 mm for r = 10 mm); a concave mesh
loses its hollows. :func:`simplified_meshes` says which meshes were replaced.

For a non-convex mesh the object is a surface (BVH): coal reports the depth of each
triangle pair, which underestimates how deep a link is inside; such a mesh counts a
pair as colliding when any triangle pair penetrates more than ``tolerance``.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

#: Largest penetration accepted between hand links and the object or between fingers [m].
COLLISION_TOLERANCE = 1e-3


#: A hand collision mesh with more triangles than this gets a convex stand-in.
MAX_MESH_TRIANGLES = 2000
#: Vertices kept for a convex stand-in (its hull has at most 2 n − 4 triangles).
CONVEX_VERTICES = 256

_geometry_lock = threading.Lock()
_geometry: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_simplified: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def hand_geometry(hand) -> pin.GeometryModel:
    """The hand's URDF collision geometry (one ``GeometryObject`` per ``<collision>``),
    read once per hand and cached, heavy meshes replaced by convex stand-ins (see the
    module docstring); callers that add objects work on a copy."""
    with _geometry_lock:
        model = _geometry.get(hand)
        if model is None:
            model = hand.geometry("collision")  # mesh files: grasp_planner.robot.mesh_paths
            _simplified[hand] = _convexify(model)
            _geometry[hand] = model
    return model


def simplified_meshes(hand) -> list[tuple[str, int, int]]:
    """(geometry name, triangles before, after) of each mesh given a convex stand-in."""
    hand_geometry(hand)
    return list(_simplified[hand])


def _convexify(model: pin.GeometryModel) -> list[tuple[str, int, int]]:
    """Replace each mesh of more than MAX_MESH_TRIANGLES triangles by the convex hull of
    CONVEX_VERTICES of its vertices (farthest-point sampling); returns what was replaced."""
    import coal

    done = []
    for g in model.geometryObjects:
        geometry = g.geometry
        triangles = int(getattr(geometry, "num_tris", 0) or 0)
        if not isinstance(geometry, coal.BVHModelBase) or triangles <= MAX_MESH_TRIANGLES:
            continue
        points = coal.StdVec_Vec3s()
        for p in _spread(np.asarray(geometry.vertices(), dtype=float), CONVEX_VERTICES):
            points.append(p)
        hull = coal.Convex.convexHull(points, True, "Qt")  # Qt: triangulated facets
        g.geometry = hull
        done.append((str(g.name), triangles, int(hull.num_polygons)))
    return done


def _spread(points: np.ndarray, n: int) -> np.ndarray:
    """n of the points (k, 3), each the farthest from those chosen before it (all if k ≤ n);
    the first is the farthest from the centroid, so the choice is deterministic."""
    if len(points) <= n:
        return points
    chosen = [int(np.argmax(np.linalg.norm(points - points.mean(axis=0), axis=1)))]
    gap = np.linalg.norm(points - points[chosen[0]], axis=1)
    for _ in range(n - 1):
        chosen.append(int(np.argmax(gap)))
        gap = np.minimum(gap, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return points[chosen]


@dataclass(frozen=True)
class Collisions:
    """Signed distances of a grasp: the smallest per kind [m] and the worst pair's names."""

    object_distance: float  # smallest hand–object signed distance (< 0: penetration)
    object_pair: str
    hand_distance: float  # smallest finger–finger / palm–finger signed distance
    hand_pair: str

    @property
    def penetration(self) -> float:
        """The deepest penetration of any checked pair [m] (0 if none)."""
        return max(0.0, -self.object_distance, -self.hand_distance)

    def describe(self) -> str:
        if self.object_distance <= self.hand_distance:
            return f"{self.object_pair} penetrates {-self.object_distance * 1e3:.3g} mm"
        return f"{self.hand_pair} penetrate {-self.hand_distance * 1e3:.3g} mm"


class CollisionChecker:
    """coal distances between a hand's collision geometry and an object shape."""

    def __init__(self, hand, shape, tolerance: float = COLLISION_TOLERANCE):
        import coal  # noqa: F401  (coal's types must be registered before building)

        self.hand, self.tolerance = hand, float(tolerance)
        self.geom_model = pin.GeometryModel(hand_geometry(hand))  # a copy: objects are added
        self.n_hand = len(self.geom_model.geometryObjects)
        geometry, self._convex = shape.coal_geometry()
        self.object_id = self.geom_model.addGeometryObject(
            pin.GeometryObject("object", 0, 0, pin.SE3.Identity(), geometry))
        finger = self._fingers(hand.model, hand.palm_joint)
        self._avoided_cache: dict = {}
        self._sphere_cache: dict = {}
        # each geometry's bounding sphere (centre in its frame, radius [m]), for the
        # broad phase of avoidance
        for g in self.geom_model.geometryObjects:
            g.geometry.computeLocalAABB()
        self._centres = [np.array(g.geometry.aabb_center, float)
                         for g in self.geom_model.geometryObjects]
        self._radii = np.array([float(g.geometry.aabb_radius)
                                for g in self.geom_model.geometryObjects])
        self._object_pairs, self._hand_pairs = [], []
        for a in range(self.n_hand):
            self._object_pairs.append(self._add(a, self.object_id))
        for a in range(self.n_hand):
            for b in range(a + 1, self.n_hand):
                ja = self.geom_model.geometryObjects[a].parentJoint
                jb = self.geom_model.geometryObjects[b].parentJoint
                if self._checked(hand.model, finger, ja, jb):
                    self._hand_pairs.append(self._add(a, b))
        self.reset()
        self._hand_pairs = self._separate_at_neutral(self._hand_pairs)

    def reset(self) -> None:
        """Fresh coal results: GJK starts from guesses cached by earlier queries, so a new
        ``GeometryData`` makes the answers independent of what was computed before."""
        self.geom_data = self.geom_model.createData()
        for k in range(len(self.geom_model.collisionPairs)):
            self.geom_data.collisionRequests[k].enable_contact = True
            self.geom_data.collisionRequests[k].num_max_contacts = 64

    def _separate_at_neutral(self, pairs: list[int]) -> list[int]:
        """The pairs apart at the neutral configuration (the others are the URDF's coarse
        boxes overlapping where a finger is mounted, e.g. the Allegro thumb on the palm)."""
        pin.updateGeometryPlacements(self.hand.model, self.hand.data, self.geom_model,
                                     self.geom_data, self.hand.neutral())
        keep = []
        for k in pairs:
            pin.computeDistance(self.geom_model, self.geom_data, k)
            if self.geom_data.distanceResults[k].min_distance > 0.0:
                keep.append(k)
        return keep

    def _add(self, a: int, b: int) -> int:
        self.geom_model.addCollisionPair(pin.CollisionPair(a, b))
        return len(self.geom_model.collisionPairs) - 1

    @staticmethod
    def _fingers(model, palm: int = 0) -> dict[int, int]:
        """Joint id → the id of its finger's first joint (0 for the palm and the joints
        above it: the wrist and arm of a hand that has them)."""
        arm, j = {0}, palm
        while j != 0:
            arm.add(j)
            j = int(model.parents[j])
        finger: dict[int, int] = {}
        for j in range(model.njoints):
            parent = int(model.parents[j])
            finger[j] = 0 if j in arm else j if parent in arm else finger[parent]
        return finger

    @staticmethod
    def _checked(model, finger, ja: int, jb: int) -> bool:
        if ja == jb or finger[ja] == finger[jb] == 0:
            return False
        if finger[ja] == 0 or finger[jb] == 0:  # the palm: only links not attached to it
            other = jb if finger[ja] == 0 else ja
            return finger[other] != other
        return finger[ja] != finger[jb]

    def check(self, q, position, rotation) -> Collisions:
        """The smallest signed distances at q (nq,) and the object pose (position, rotation)."""
        model, data = self.hand.model, self.hand.data
        self.geom_model.geometryObjects[self.object_id].placement = pin.SE3(
            np.asarray(rotation, float), np.asarray(position, float))
        pin.updateGeometryPlacements(model, data, self.geom_model, self.geom_data,
                                     np.asarray(q, float))
        names = [g.name for g in self.geom_model.geometryObjects]

        pin.computeDistances(self.geom_model, self.geom_data)
        distances = [float(r.min_distance) for r in self.geom_data.distanceResults]

        def smallest(pairs: list[int]) -> tuple[float, str]:
            best, label = np.inf, ""
            for k in pairs:
                d = self._signed_distance(k, distances[k])
                if d < best:
                    pair = self.geom_model.collisionPairs[k]
                    best, label = d, f"{names[pair.first]} / {names[pair.second]}"
            return float(best), label

        d_obj, obj_pair = smallest(self._object_pairs)
        d_hand, hand_pair = smallest(self._hand_pairs)
        return Collisions(d_obj, obj_pair, d_hand, hand_pair)

    def _signed_distance(self, k: int, distance: float) -> float:
        pair = self.geom_model.collisionPairs[k]
        if self.object_id in (pair.first, pair.second) and not self._convex and distance <= 0:
            # a surface mesh: the depth of the deepest triangle contact
            pin.computeCollision(self.geom_model, self.geom_data, k)
            contacts = self.geom_data.collisionResults[k].getContacts()
            depths = [c.penetration_depth for c in contacts]
            distance = min([distance, *depths]) if depths else distance
        return distance

    def avoidance(self, t, R, clearance: float, skip_frames: frozenset[int] = frozenset()):
        """Penalty rows of the placement: (clearance − d)₊ per checked pair, and their Jacobian.

        The object is at (t, R). Uses the hand's current kinematics
        (``computeJointJacobians`` at q already run).
        With witness points x₁, x₂ and the unit normal ν from geometry 1 to 2,
        dd = νᵀ(ẋ₂ − ẋ₁); a point x on joint j moves as ẋ = (J_v,j − [x − o_j]^ J_ω,j) q̇,
        and a point of the object as ẋ = ṫ + ω × (x − t). Hand–object pairs of the
        geometries on ``skip_frames`` (the contact fingertips, which touch by design) are
        left out. Returns rows (p,) and the Jacobian (p, nv + 6) over [q, t, ω].
        """
        model, data = self.hand.model, self.hand.data
        self.geom_model.geometryObjects[self.object_id].placement = pin.SE3(R, t)
        pin.updateGeometryPlacements(model, data, self.geom_model, self.geom_data)
        pairs, sides = self._avoided(skip_frames)
        nv = self.hand.nv
        rows = np.zeros(len(pairs))
        jac = np.zeros((len(pairs), nv + 6))
        # broad phase: a pair whose bounding spheres are apart by the clearance has d ≥ it
        # (a zero row); coal computes the others only
        centres = np.array([np.asarray(M.act(c)) for M, c in zip(
            self.geom_data.oMg, self._centres, strict=True)])
        first, second, reach = self._spheres(skip_frames)
        gap = np.linalg.norm(centres[first] - centres[second], axis=1) - reach
        results = self.geom_data.distanceResults
        jacobians: dict[int, np.ndarray] = {}  # joint → J (6, nv), once per call
        for r in np.flatnonzero(gap < clearance):
            k = pairs[r]
            pin.computeDistance(self.geom_model, self.geom_data, k)
            result = results[k]
            d = float(result.min_distance)
            if d >= clearance:
                continue
            normal = np.asarray(result.normal, float)
            rows[r] = clearance - d
            for sign, joint, x in ((-1.0, sides[r][0], result.getNearestPoint1()),
                                   (1.0, sides[r][1], result.getNearestPoint2())):
                x = np.asarray(x, float)
                if joint < 0:  # the object
                    jac[r, nv:nv + 3] -= sign * normal
                    jac[r, nv + 3:] -= sign * np.cross(x - t, normal)
                    continue
                if joint == 0:
                    continue
                J = jacobians.get(joint)
                if J is None:
                    J = jacobians[joint] = pin.getJointJacobian(
                        model, data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
                # dd = νᵀ(J_v − [x − o_j]^ J_ω) q̇ = νᵀJ_v q̇ + ((x − o_j) × ν)ᵀ J_ω q̇
                lever = np.cross(x - data.oMi[joint].translation, normal)
                jac[r, :nv] -= sign * (normal @ J[:3] + lever @ J[3:])
        return rows, jac

    def _avoided(self, skip_frames: frozenset[int]) -> tuple[list[int], list[tuple[int, int]]]:
        """The pairs of :meth:`avoidance` without those on ``skip_frames``, and each pair's
        two parent joints (−1 for the object), once per set of frames."""
        cached = self._avoided_cache.get(skip_frames)
        if cached is None:
            objects = self.geom_model.geometryObjects
            pairs = ([k for k in self._object_pairs
                      if objects[self.geom_model.collisionPairs[k].first].parentFrame
                      not in skip_frames] + self._hand_pairs)
            def joint(g: int) -> int:
                return -1 if g == self.object_id else int(objects[g].parentJoint)

            sides = [(joint(self.geom_model.collisionPairs[k].first),
                      joint(self.geom_model.collisionPairs[k].second)) for k in pairs]
            cached = self._avoided_cache[skip_frames] = (pairs, sides)
        return cached

    def _spheres(self, skip_frames: frozenset[int]) -> tuple[np.ndarray, np.ndarray,
                                                             np.ndarray]:
        """Geometry indices (p,), (p,) of the pairs of :meth:`_avoided` and the sums of
        their bounding-sphere radii (p,) [m]."""
        cached = self._sphere_cache.get(skip_frames)
        if cached is None:
            pairs, _ = self._avoided(skip_frames)
            first = np.array([self.geom_model.collisionPairs[k].first for k in pairs], int)
            second = np.array([self.geom_model.collisionPairs[k].second for k in pairs], int)
            cached = (first, second, self._radii[first] + self._radii[second])
            self._sphere_cache[skip_frames] = cached
        return cached

    def collides(self, collisions: Collisions) -> bool:
        """Whether any checked pair penetrates more than the tolerance."""
        return collisions.penetration > self.tolerance


__all__ = ["COLLISION_TOLERANCE", "CONVEX_VERTICES", "MAX_MESH_TRIANGLES", "CollisionChecker",
           "Collisions", "hand_geometry", "simplified_meshes"]
