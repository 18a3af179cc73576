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
  mesh's axes of inertia, :meth:`~grasp_planner.geometry.shapes.Shape.principal_axes`), chosen
  at random, is turned onto the pads' opposition direction — the dominant direction of
  the pad normals (the top eigenvector of Σ n_i n_iᵀ) — and spun about it at random,
  so that a box is squeezed between opposite faces; otherwise (and always when
  ``max_angle`` < π) the guess's orientation (``object.pose``'s when the guess gives
  none, identity without either) turned by a rotation of uniform axis and angle
  θ ≤ ``max_angle`` with density ∝ sin²(θ/2) (uniform on SO(3) when ``max_angle`` = π,
  by rejection).

That is the *object-first* start (``strategy="object"``). The *hand-first* start
(``strategy="hand"``, GraspIt's auto-grasp, DexGraspNet's initialisation) poses the hand
around the object instead, in the hand frame (the object moves, the palm does not):

- an *approach* direction a: the palm's axis a₀ — from the centre of the palm's
  collision geometry to the pads' opposition centre at the middle of the joint ranges —
  turned by an angle uniform in area within ``APPROACH_CONE`` about a random axis; the
  object's orientation as above with a in place of the pads' opposition direction (a
  principal axis along it three times in four, spun about it at random: the roll);
- a *pre-shape*: each pad finger's *closing* joints (those that move its pad along the
  way it faces, n_iᵀ ∂c_i/∂q_j, at the middle of the ranges, at a rate of at least
  ``CLOSING_SHARE`` of the finger's fastest joint — the flexion joints, not the spread —
  the direction that does so their closing direction) at a random
  fraction ``OPEN_SPAN`` of the way from their open limit, the other joints uniform in the
  middle ``POSTURE_SPAN``;
- the *stand-off*: the object centre on the ray from the palm centre along a, at the
  nearest distance (5 mm steps, then bisection) where every hand geometry at the
  pre-shape is ``STAND_OFF`` (uniform) clear of the object (coal distances);
- *closing*: every pad finger's closing joints move together from the pre-shape to
  ``CLOSED`` of the way to their closing limit, and stop where its pad sphere first
  touches the surface (``CLOSING_STEPS`` steps, the touch refined by ``CLOSING_REFINE`` bisection
  steps, keeping the last point outside); a finger
  that never touches stops where its sphere came closest.

The placement starts from there, with every pad on or near the surface and the links
outside the object, which on flat faces is far more often collision-free than the
object-first start (where the distal links of the Allegro hand — boxes wider than the
fingertip sphere — end up inside a box's faces).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from grasp_planner.io.object_file import _rotation

POSTURE_SPAN = 0.6
ALIGNED = 0.75  # share of free-orientation starts with a principal axis on the opposition
POSITION_NOISE = 0.005  # [m]
GUESS_NOISE = 0.01  # [m]
#: Start strategies of a search: hand-first (approach, pre-shape, close) or object-first.
STRATEGIES = ("hand", "object")
APPROACH_CONE = np.radians(30.0)  # [rad] approach directions about the palm's axis
OPEN_SPAN = (0.05, 0.35)  # pre-shape: share of the way from the open limit to the closed
CLOSED = 0.95  # closing stops this share of the way to the closing limit at the latest
CLOSING_SHARE = 0.3  # closing joints: pad speed along its axis ≥ this × the finger's best
CLOSING_STEPS = 12
CLOSING_REFINE = 4  # bisection steps on the touch (1/16 of a step)
STAND_OFF = (0.01, 0.04)  # [m] clearance of the pre-shaped hand from the object
MAX_STAND_OFF = 0.3  # [m] farthest the object centre is put from the palm centre


class StartSampler:
    """Random starts of the placement for one hand and scene."""

    def __init__(self, hand, scene, placer, collisions=None, strategy: str = "object"):
        self.hand, self.placer, self.collisions = hand, placer, collisions
        self.strategy = strategy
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
        self.shape = scene.object.shape
        self.used = used
        if strategy == "hand":
            self._hand_first_setup()

    # ------------------------------------------------------------ hand-first
    def _hand_first_setup(self) -> None:
        """The palm centre and axis, and each pad finger's closing joints and directions."""
        hand, model = self.hand, self.hand.model
        mid = 0.5 * (hand.lower + hand.upper)
        p, n, dp, _ = self.placer._pads(mid)
        centre = self._opposition_centre(p, n)
        data = hand.data
        from grasp_planner.robot.collision import hand_geometry

        palm = [data.oMi[g.parentJoint].act(g.placement.translation)
                for g in hand_geometry(hand).geometryObjects
                if g.parentJoint == hand.palm_joint]
        self.palm = (np.mean(palm, axis=0) if palm
                     else np.array(data.oMi[hand.palm_joint].translation))
        axis = centre - self.palm
        self.approach = axis / max(np.linalg.norm(axis), 1e-9)
        # n_iᵀ dc_i/dq over each finger's joints: the closing joints move the pad along the
        # way it faces fastest (flexion; a spread joint moves it sideways), in that direction
        self.closing = np.zeros(hand.nq)  # +1 / −1: closing direction; 0: not a closing joint
        self.finger_joints = []
        for i, tip in enumerate(self.placer.tips):
            chain = np.zeros(hand.nq, dtype=bool)
            for j in model.supports[model.frames[tip.frame_id].parentJoint]:
                if j > 0 and j != hand.palm_joint:
                    chain[model.joints[j].idx_q:model.joints[j].idx_q + model.joints[j].nq] = True
            rate = n[i] @ dp[i]
            fast = np.abs(rate) >= CLOSING_SHARE * np.max(np.abs(rate[chain]), initial=1e-12)
            self.closing = np.where(chain & fast, np.sign(rate), self.closing)
            self.finger_joints.append(chain)

    def _hand_first(self, rng: np.random.Generator):
        hand = self.hand
        closing = self.closing != 0.0
        open_end = np.where(self.closing > 0, hand.lower, hand.upper)
        closed_end = np.where(self.closing > 0, hand.upper, hand.lower)
        q_open = rng.uniform(self.q_lo, self.q_hi)
        q_open = np.where(closing, open_end + rng.uniform(*OPEN_SPAN, hand.nq)
                          * (closed_end - open_end), q_open)
        q_closed = np.where(closing, open_end + CLOSED * (closed_end - open_end), q_open)
        a = _turn_within(self.approach, APPROACH_CONE, rng)
        if self.max_angle >= math.pi and rng.uniform() < ALIGNED:
            R = self._aligned(rng, a[None, :])
        else:
            R = self._rotation(rng) @ self.R_guess
        t = self._stand_off(q_open, a, R, rng.uniform(*STAND_OFF))
        if self.position_bounds is not None:
            t = np.clip(t, *self.position_bounds)
        return self._close(q_open, q_closed, t, R), t, R

    def _stand_off(self, q, a, R, gap: float) -> np.ndarray:
        """The object centre palm + s a at the least s (≤ MAX_STAND_OFF) where the hand at q
        clears the object by ``gap`` (coal), by 5 mm steps and then bisection."""
        def clear(s: float) -> bool:
            hit = self.collisions.check(q, self.palm + s * a, R)
            return hit.object_distance >= gap

        step, s = 0.005, 0.0
        while s < MAX_STAND_OFF and not clear(s):
            s += step
        if s > 0.0 and s < MAX_STAND_OFF:
            lo, hi = s - step, s
            for _ in range(4):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if clear(mid) else (mid, hi)
            s = hi
        return self.palm + min(s, MAX_STAND_OFF) * a

    def _close(self, q_open, q_closed, t, R) -> np.ndarray:
        """Each pad finger closed from q_open towards q_closed until its sphere touches."""
        steps = np.linspace(0.0, 1.0, CLOSING_STEPS + 1)
        gaps = np.empty((len(steps), len(self.placer.tips)))
        for k, s in enumerate(steps):
            p, _, _, _ = self.placer._pads(q_open + s * (q_closed - q_open))
            gaps[k] = self.shape.signed_distance((p - t) @ R) - self.placer.radii
        k = len(self.placer.tips)
        s = np.empty(k)
        bracket = np.full((k, 2), np.nan)  # (s above the surface, s inside), to refine
        for i in range(k):
            g = gaps[:, i]
            touch = np.flatnonzero(g <= 0.0)
            if len(touch) == 0:
                s[i] = steps[int(np.argmin(g))]
            elif touch[0] == 0:
                s[i] = 0.0
            else:
                bracket[i] = steps[touch[0] - 1], steps[touch[0]]
        refine = np.isfinite(bracket[:, 0])
        for _ in range(CLOSING_REFINE if refine.any() else 0):
            # bisection of every bracketed finger at once (one FK for all)
            guess = bracket.mean(axis=1)
            s = np.where(refine, guess, s)
            p, _, _, _ = self.placer._pads(self._blend(q_open, q_closed, s))
            g = self.shape.signed_distance((p - t) @ R) - self.placer.radii
            above = refine & (g > 0.0)
            below = refine & ~above
            bracket[above, 0] = s[above]
            bracket[below, 1] = s[below]
        # the last point outside the surface (within the refined bracket of the touch)
        s = np.where(refine, bracket[:, 0], s)
        return self._blend(q_open, q_closed, s)

    def _blend(self, q_open, q_closed, s) -> np.ndarray:
        """Each pad finger i's joints s_i of the way from q_open to q_closed."""
        q = q_open.copy()
        for chain, si in zip(self.finger_joints, s, strict=True):
            q = np.where(chain, q_open + si * (q_closed - q_open), q)
        return q

    def sample(self, rng: np.random.Generator):
        """(q_s (nq,), t_s (3,), R_s (3, 3))."""
        if self.strategy == "hand":
            return self._hand_first(rng)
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


def _turn_within(axis, angle: float, rng: np.random.Generator) -> np.ndarray:
    """A unit vector uniform in area on the cap of half-angle ``angle`` about ``axis``."""
    cos_t = rng.uniform(math.cos(angle), 1.0)
    spin = rng.uniform(0.0, 2.0 * math.pi)
    u = _perpendicular(axis)
    v = np.cross(axis, u)
    sin_t = math.sqrt(max(0.0, 1.0 - cos_t**2))
    return cos_t * axis + sin_t * (math.cos(spin) * u + math.sin(spin) * v)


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


__all__ = ["STRATEGIES", "StartSampler", "guess_pose"]
