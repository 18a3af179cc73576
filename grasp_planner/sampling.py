"""Starting points of a grasp search: a hand posture and an object pose in opposition.

A start is (q_s, t_s, R_s):

- q_s uniform in the middle ``POSTURE_SPAN`` of every joint's range (away from the
  limits, where the fingers can still move both ways), except the joints of fingers
  without a pad, which start at the neutral pose (straight, out of the way);
- t_s the *opposition centre* of the pads at q_s: the point c minimising
  Σ_i ‖(I − n_i n_iᵀ)(c − p_i)‖² (p_i, n_i the pad points and outward pad normals),
  the least-squares meeting point of the lines along which the pads push; when those
  lines are near parallel (a singular 3 × 3 system) the mean pad point pushed by the
  object's size along the mean normal. ``POSITION_NOISE`` of Gaussian noise is added
  and t_s is clipped into the workspace box. With ``search.pose_guess`` the centre is
  the guess's position plus ``GUESS_NOISE`` (the guess wins over ``object.pose``);
- R_s: with a free orientation (``max_angle`` = π), three times in four one of the
  object's principal axes (a box's face normals, a cylinder's axis or a radius; a
  mesh's axes of inertia, :meth:`~grasp_planner.shapes.Shape.principal_axes`), chosen
  at random, is turned onto the pads' opposition direction — the dominant direction of
  the pad normals (the top eigenvector of Σ n_i n_iᵀ) — and spun about it at random,
  so that a box is squeezed between opposite faces; otherwise (and always when
  ``max_angle`` < π) the guess's orientation (``object.pose``'s when the guess gives
  none, identity without either) turned by a rotation of uniform axis and angle
  θ ≤ ``max_angle`` with density ∝ sin²(θ/2) (uniform on SO(3) when ``max_angle`` = π,
  by rejection).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .scene import _rotation

POSTURE_SPAN = 0.6
ALIGNED = 0.75  # share of free-orientation starts with a principal axis on the opposition
POSITION_NOISE = 0.005  # [m]
GUESS_NOISE = 0.01  # [m]


class StartSampler:
    """Random starts of the placement for one hand and scene."""

    def __init__(self, hand, scene, placer):
        self.hand, self.placer = hand, placer
        search = scene.spec.search
        span = hand.upper - hand.lower
        mid = 0.5 * (hand.upper + hand.lower)
        self.q_lo, self.q_hi = mid - 0.5 * POSTURE_SPAN * span, mid + 0.5 * POSTURE_SPAN * span
        # fingers without a pad start at the neutral pose (straight), out of the way
        model, used = hand.model, np.zeros(hand.nq, dtype=bool)
        for tip in placer.tips:
            for j in model.supports[model.frames[tip.frame_id].parentJoint]:
                if j > 0:
                    used[model.joints[j].idx_q:model.joints[j].idx_q + model.joints[j].nq] = True
        neutral = hand.neutral()
        self.q_lo = np.where(used, self.q_lo, neutral)
        self.q_hi = np.where(used, self.q_hi, neutral)
        self.guess = search.pose_guess if search is not None else None
        self.t_guess, self.R_guess = guess_pose(scene)
        workspace = search.workspace if search is not None else None
        self.max_angle = float(workspace.max_angle) if workspace is not None else math.pi
        box = workspace.position if workspace is not None else None
        self.position_bounds = (None if box is None
                                else (np.array(box.min, float), np.array(box.max, float)))
        self.size = _size(scene.object.shape)
        self.axes = scene.object.shape.principal_axes()

    def sample(self, rng: np.random.Generator):
        """(q_s (nq,), t_s (3,), R_s (3, 3))."""
        q = rng.uniform(self.q_lo, self.q_hi)
        p, n, _, _ = self.placer._pads(q)
        if self.guess is not None:
            t = self.t_guess + rng.normal(0.0, GUESS_NOISE, 3)
        else:
            t = self._opposition_centre(p, n) + rng.normal(0.0, POSITION_NOISE, 3)
        if self.position_bounds is not None:
            t = np.clip(t, *self.position_bounds)
        if self.max_angle >= math.pi and rng.uniform() < ALIGNED:
            return q, t, self._aligned(rng, n)
        return q, t, self._rotation(rng) @ self.R_guess

    def _aligned(self, rng: np.random.Generator, normals) -> np.ndarray:
        """A rotation taking a random principal axis of the object onto the opposition."""
        _, vectors = np.linalg.eigh(normals.T @ normals)
        d = vectors[:, -1]
        a = self.axes[:, rng.integers(3)]
        axis = np.cross(a, d)
        s, c = np.linalg.norm(axis), float(a @ d)
        turn = (np.asarray(pin.exp3(axis / s * math.atan2(s, c))) if s > 1e-9
                else np.eye(3) if c > 0 else np.asarray(pin.exp3(_perpendicular(a) * math.pi)))
        spin = np.asarray(pin.exp3(d * rng.uniform(-math.pi, math.pi)))
        return spin @ turn

    def _opposition_centre(self, p, n) -> np.ndarray:
        A = np.zeros((3, 3))
        b = np.zeros(3)
        for pi, ni in zip(p, n, strict=True):
            P = np.eye(3) - np.outer(ni, ni)
            A += P
            b += P @ pi
        if np.linalg.cond(A) < 1e6:
            return np.linalg.solve(A, b)
        mean = n.mean(axis=0)
        return p.mean(axis=0) + 0.5 * self.size * mean / max(np.linalg.norm(mean), 1e-9)

    def _rotation(self, rng: np.random.Generator) -> np.ndarray:
        if self.max_angle <= 0.0:
            return np.eye(3)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        top = math.sin(self.max_angle / 2.0) ** 2
        while True:  # Haar measure on SO(3): angle density ∝ sin²(θ/2), by rejection
            theta = rng.uniform(0.0, self.max_angle)
            if rng.uniform() * top <= math.sin(theta / 2.0) ** 2:
                return np.asarray(pin.exp3(axis * theta))

    def within(self, rotation) -> bool:
        """Whether a rotation is within ``max_angle`` of the guess's orientation."""
        if self.max_angle >= math.pi:
            return True
        relative = np.asarray(rotation) @ self.R_guess.T
        angle = math.acos(max(-1.0, min(1.0, (np.trace(relative) - 1.0) / 2.0)))
        return angle <= self.max_angle + 1e-9


def guess_pose(scene) -> tuple[np.ndarray, np.ndarray]:
    """The pose (position (3,) [m], rotation (3, 3)) a placement starts near.

    ``search.pose_guess`` (with ``object.pose``'s rotation when the guess gives none), else
    ``object.pose`` (the hand frame without one).
    """
    search = scene.spec.search
    guess = search.pose_guess if search is not None else None
    pose = scene.object.pose
    if guess is None:
        return pose.position, pose.rotation
    rotation = (_rotation(guess) if guess.rpy is not None or guess.quaternion is not None
                else pose.rotation)
    return np.array(guess.position, dtype=float), rotation


def _perpendicular(a) -> np.ndarray:
    v = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    return v / np.linalg.norm(v)


def _size(shape) -> float:
    """A characteristic diameter of a shape [m] (its bounding sphere's)."""
    params = shape.params()
    if "radius" in params and "length" in params:
        return 2.0 * math.hypot(float(params["radius"]), float(params["length"]) / 2.0)
    if "radius" in params:
        return 2.0 * float(params["radius"])
    if "size" in params:
        return float(np.linalg.norm(params["size"]))
    return float(getattr(shape, "diameter", 0.05))


__all__ = ["StartSampler", "guess_pose"]
