"""Fingertip placement: joint angles and object pose that put every pad on the surface.

Unknowns x = [q (nq), t (3), δ (3)]: the joint angles and the object pose
p_hand = R p_obj + t with R = exp(δ) R_s (R_s the starting orientation). A pad is, in
the frame of its finger link (``contacts[i]`` of the object file):

- *spherical* (``offset`` only): a fingertip sphere centred on the frame's origin, of
  radius r = ‖offset‖, whose pad faces u_a = offset / r. It touches the object where the
  sphere is tangent to it: with c the sphere centre in the hand frame, φ(c) = r, and the
  contact point is c − r ν(c) (ν the outward normal), where the sphere's normal is the
  surface's by construction. The contact must be on the pad: the angle between −ν(c)
  and the pad axis a = R_f u_a at most ``PAD_CONE``;
- *flat* (``offset`` and ``pad_normal``): the pad point o (r = 0) must lie on the
  surface, φ(c) = 0, with the pad's outward normal a = R_f pad_normal against the
  surface's, a + ν = 0.

All fingertips at once, the residuals are φ(Rᵀ(c_i − t)) − r_i, w_n (a_i + ν_i) (flat),
w_n (cos θ_cap + ν_i·a_i)₊ (spherical: the contact rolls freely over the pad's cap of
half-angle θ_cap, :attr:`Placer.pad_cone`) and c_i − r_i ν_i − (R g_i + t) for a target
contact point g_i; with :attr:`Placer.avoid` set, also one row (c − d)₊ per pair of
collision geometries (every hand geometry but the pad spheres against the object, and the
fingers against each other), d coal's signed distance and c the clearance
(:meth:`~grasp_planner.robot.collision.CollisionChecker.avoidance`), so the whole hand is placed
outside the object, not only its pads. They are solved by :func:`levenberg_marquardt`
(bounded, projected) with q inside the joint limits as hard bounds (and t inside the
workspace box, if any). The Jacobian is analytic: Pinocchio's frame Jacobians
J_f = [J_v; J_ω]
(LOCAL_WORLD_ALIGNED) give dc/dq = J_v − [c − o_f]^ J_ω and da/dq = −[a]^ J_ω; for the
object, dφ/dt = −νᵀ, dφ/dω = (ν × (c − t))ᵀ, dν/dt = −H, dν/dω = −[ν]^ + H [c − t]^ for
a rotation ω of the object about t (H = R (∂ν/∂p_obj) Rᵀ, the shape's normal
derivative, by central differences of the shape's own normal), and dω = J_l(δ) dδ
(the left Jacobian of SO(3)).

Edges: a contact stays ``FACE_MARGIN`` inside a face of a box or cylinder, or away from
a mesh's *sharp* edges (:data:`~grasp_planner.geometry.mesh.SHARP_EDGE`), where the normal is
not defined. A mesh's other edges approximate a smooth surface (a scanned or finely
tessellated object has triangles of a millimetre or two): a contact may sit on them, and
there the pad's normal is checked against the edge's or vertex's normal cone (any
normal between its faces' is a normal of the smooth surface, see ``Placer._normal``).
On such a mesh ν is a staircase, constant over a triangle and turning across its edges;
a spherical pad's H is taken over the facets' width (``Mesh.curvature_step``), and its
cone row uses the matching smooth normal, so the solver sees the curvature the mesh
approximates.

Why a least-squares solver of its own rather than ``pin-pink`` or scipy: pink solves
differential IK for frame *tasks* with targets fixed in advance, but here the targets (the
surface point under each pad and its normal) move with q and with the object pose, which
are unknowns too; a bounded nonlinear least-squares over (q, pose) states that directly
and converges quadratically near a solution. scipy's ``least_squares`` (trust-region
reflective, an SVD per step and about 60 evaluations per solve) was 84 % of a search;
the projected Levenberg–Marquardt here takes one 22 × 22 solve per step and gives up on
a start that stalls.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from grasp_planner.errors import GraspPlannerError, InputError

if TYPE_CHECKING:
    from grasp_planner.io.object_file import Scene
    from grasp_planner.robot.hand import Hand
from grasp_planner.geometry.frames import skew

#: Placement tolerances: pad to surface [m], pad normal to surface normal [deg].
DISTANCE_TOLERANCE = 1e-4
ANGLE_TOLERANCE = 1.0
#: Largest angle between a spherical pad's axis and the direction of its contact [rad].
PAD_CONE = np.radians(50.0)
CONE_SLACK = np.radians(1.0)  # the solver aims this far inside the cone
#: Contacts stay this far inside a face of a box or cylinder, or from a mesh's sharp edges
#: (a normal is defined there) [m].
FACE_MARGIN = 0.005
EDGE_WEIGHT = 1.0
TARGET_TOLERANCE = 1e-3  # [m] pad point to its target contact point
NORMAL_WEIGHT = 0.01  # [m] per unit of normal residual: 1° weighs like 0.17 mm
LIMIT_MARGIN = 1e-9  # [rad] the start is kept strictly inside the joint limits
#: Accepted steps of < 1 % progress in a row after which a placement gives up.
STALL_STEPS = 6


class UnreachableError(GraspPlannerError):
    """The fingertips cannot be placed on the object (residuals above the tolerances)."""


@dataclass(frozen=True)
class Fingertip:
    """A pad on frame ``frame``: centre (3,) [m], radius [m] (0: flat) and unit axis (3,).

    Spherical: the sphere of ``radius`` about ``centre``, its pad facing ``axis``. Flat:
    the pad point ``centre`` with outward normal ``axis``.
    """

    frame: str
    frame_id: int
    centre: np.ndarray
    radius: float
    axis: np.ndarray

    @property
    def flat(self) -> bool:
        return self.radius == 0.0


def fingertips(hand, scene) -> list[Fingertip]:
    """The pads of a scene's contacts on ``hand`` (spherical unless ``pad_normal`` is given;
    a contact without ``offset`` gets the pad found from the collision geometry,
    :func:`grasp_planner.robot.pad_geometry.find_pads`)."""
    from grasp_planner.robot.pad_geometry import require_pad

    tips = []
    for c, spec in zip(scene.contacts, scene.spec.contacts, strict=True):
        try:
            fid = hand.frame_id(c.frame)
        except GraspPlannerError as exc:
            raise InputError(f"{scene.source}: {c.field}.frame: {exc.args[0]}") from None
        offset = np.asarray(c.offset, float)
        if spec.pad_normal is not None:
            axis = np.asarray(spec.pad_normal, float)
            if not np.linalg.norm(axis) > 1e-9:
                raise scene.error(f"{c.field}.pad_normal", "must be a non-zero vector")
            tips.append(Fingertip(c.frame, fid, offset, 0.0, axis / np.linalg.norm(axis)))
            continue
        radius = float(np.linalg.norm(offset))
        if not radius > 1e-6:  # no offset: the pad found from the collision geometry
            pad = require_pad(hand, c.frame, f"{scene.source}: {c.field}.offset")
            tips.append(Fingertip(c.frame, fid, pad.centre, 0.0 if pad.flat else pad.radius,
                                  pad.normal))
            continue
        tips.append(Fingertip(c.frame, fid, np.zeros(3), radius, offset / radius))
    return tips


@dataclass
class Placement:
    """A placement: q (nq,), object pose (position (3,), rotation (3, 3)) and its residuals.

    ``distance`` (k,) [m]: |φ| of each pad point; ``angle`` (k,) [deg] between each pad
    normal and the surface's inward normal; ``target_error`` (k,) [m] or None.
    """

    q: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    contacts: np.ndarray  # (k, 3) contact points, hand frame [m]
    offsets: np.ndarray  # (k, 3) the contact points in their finger frames [m]
    pad_angle: np.ndarray  # (k,) [deg] contact direction to pad axis (0 for flat pads)
    distance: np.ndarray
    angle: np.ndarray
    target_error: np.ndarray | None
    evaluations: int
    pad_cone: float = PAD_CONE  # [rad] the pad cap's half-angle the placement was held to

    @property
    def ok(self) -> bool:
        """All residuals within :data:`DISTANCE_TOLERANCE`, :data:`ANGLE_TOLERANCE` (targets)."""
        good = (float(np.max(self.distance)) <= DISTANCE_TOLERANCE
                and float(np.max(self.angle)) <= ANGLE_TOLERANCE
                and float(np.max(self.pad_angle)) <= np.degrees(self.pad_cone) + 1e-6)
        if self.target_error is not None:
            good = good and float(np.max(self.target_error)) <= TARGET_TOLERANCE
        return good

    def describe(self) -> str:
        text = (f"pad distance {np.max(self.distance) * 1e3:.3g} mm, normal misalignment "
                f"{np.max(self.angle):.3g} deg, contact {np.max(self.pad_angle):.3g} deg "
                "off the pad axis")
        if self.target_error is not None:
            text += f", target error {np.max(self.target_error) * 1e3:.3g} mm"
        return text


class Placer:
    """The placement problem of one hand, shape and set of pads, solved from many starts."""

    def __init__(self, hand, shape, tips: list[Fingertip], pad_cone: float = PAD_CONE):
        if hand.nq != hand.nv:
            raise InputError(f"{hand.name}: placement needs nq == nv (no continuous joints)")
        if shape is None:
            raise InputError("placement needs object.shape")
        self.hand, self.shape, self.tips = hand, shape, tips
        self.pad_cone = float(pad_cone)
        self.lower = hand.lower + LIMIT_MARGIN
        self.upper = hand.upper - LIMIT_MARGIN
        self.radii = np.array([tip.radius for tip in tips])
        # shapes with edges get the face-margin rows (a sphere and a smooth mesh have none)
        from grasp_planner.geometry.mesh import Mesh
        from grasp_planner.geometry.shapes import Sphere

        mesh = isinstance(shape, Mesh)
        self.edges = not isinstance(shape, Sphere) and not (mesh and len(shape.sharp_edges) == 0)
        self.bent = mesh and shape.facet_width is not None  # a mesh with smooth, curved edges
        self.flat = np.array([tip.flat for tip in tips])
        # the step [m] of each pad's normal derivative: a spherical pad rolls over a mesh's
        # triangles, so it sees the curvature they approximate; a flat pad sits on one
        step = getattr(shape, "step", 1e-6)
        self.steps = np.where(self.flat, step, getattr(shape, "curvature_step", step))
        self._key: bytes | None = None
        self.avoid: Any = None  # a CollisionChecker while collisions are being pushed apart
        self.clearance = 0.0
        self.regularize = 0.0  # weight [m/rad] of a pull of q towards the start posture
        self._q_ref = np.zeros(hand.nq)
        self.skip_frames = frozenset(hand.model.frames[t.frame_id].parentFrame for t in tips) \
            | frozenset(t.frame_id for t in tips)

    # ------------------------------------------------------------ kinematics
    def _pads(self, q):
        """Pad centres c (k, 3), axes a (k, 3), dc/dq (k, 3, nv), da/dq (k, 3, nv), hand frame."""
        model, data = self.hand.model, self.hand.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        k, nv = len(self.tips), self.hand.nv
        p, n = np.empty((k, 3)), np.empty((k, 3))
        dp, dn = np.empty((k, 3, nv)), np.empty((k, 3, nv))
        for i, tip in enumerate(self.tips):
            placement = data.oMf[tip.frame_id]
            rot, origin = placement.rotation, placement.translation
            p[i] = origin + rot @ tip.centre
            n[i] = rot @ tip.axis
            jac = np.reshape(pin.getFrameJacobian(model, data, tip.frame_id,  # (6, nv) for nv = 1
                                                  pin.ReferenceFrame.LOCAL_WORLD_ALIGNED), (6, -1))
            dp[i] = jac[:3] - skew(p[i] - origin) @ jac[3:]
            dn[i] = -skew(n[i]) @ jac[3:]
        return p, n, dp, dn

    def _surface(self, local):
        """φ (k,), ν (k, 3), ∂ν/∂p (k, 3, 3) and the pad-cone normal (k, 3) at object-frame
        points (k, 3).

        ∂ν/∂p by central differences of the shape's normal over the pad's step h
        (:attr:`steps`). The pad-cone normal is ν, except for a spherical pad on a curved
        mesh: there ν is a staircase (constant over a face, turning fast across an edge)
        that no derivative models, so the cone row uses the mean of the six normals a step
        h away, a normal smoothed over the scale the derivative is taken on.
        """
        h = self.steps[:, None, None, None]
        k = len(local)
        shifted = local[:, None, None, :] + h * np.array([1.0, -1.0])[None, :, None, None] \
            * np.eye(3)[None, None]
        normals = self.shape.gradient(np.concatenate([local[:, None], shifted.reshape(
            k, 6, 3)], axis=1))
        nu = normals[:, 0]
        plus, minus = normals[:, 1:4], normals[:, 4:7]
        dnu = np.transpose((plus - minus) / (2.0 * h[:, :, 0]), (0, 2, 1))  # [i, row, column]
        cone = nu
        if self.bent:
            mean = normals[:, 1:].mean(axis=1)
            mean /= np.linalg.norm(mean, axis=1)[:, None]
            cone = np.where(self.flat[:, None], nu, mean)
        return self.shape.signed_distance(local), nu, dnu, cone

    def _edge_rows(self, local):
        """Edge violation (k,) of each pad's contact and its gradient (k, 3) over ℓ."""
        h = getattr(self.shape, "step", 1e-7)
        radius = self.radii[:, None, None]
        pts = local[:, None, :] + h * np.concatenate([np.zeros((1, 3)), np.eye(3), -np.eye(3)])
        grad = self.shape.gradient(pts)
        contact = pts - radius * grad
        # a contact at an edge (any shape, meshes included): the sphere's normal there is
        # not its face's; ‖∇φ(c) − ν(contact)‖ grows smoothly as c rounds the edge
        misaligned = np.linalg.norm(grad - self._normal(contact, grad), axis=-1)
        v = self.shape.edge_violation(contact, FACE_MARGIN) + FACE_MARGIN * misaligned
        return v[:, 0], (v[:, 1:4] - v[:, 4:7]) / (2.0 * h)

    def _normal(self, contact, direction):
        """The outward normal (..., 3) at object-frame contacts (..., 3) touched along the
        pad's outward unit ``direction`` (..., 3), the normal the placement is checked against.

        The shape's normal, except on a mesh away from its sharp edges: a smooth edge or
        vertex approximates a smooth surface, so any normal in its normal cone is the
        normal there. That is ∇φ a step h outside the contact along ``direction`` (the
        direction itself when it is in the cone, the face's normal inside a face); within
        h of a sharp edge the face's normal is kept, so a contact there still fails.
        """
        normal = self.shape.outward_normal(contact)
        if not self.bent:
            return normal  # (on a flat-faced mesh, the same: smooth edges join coplanar faces)
        h = self.shape.step
        seen = self.shape.gradient(contact + h * direction)
        if not self.edges:
            return seen
        sharp = self.shape.edge_violation(contact, h) > 0.0
        return np.where(sharp[..., None], normal, seen)

    # ------------------------------------------------------------ residuals
    def _evaluate(self, x, rotation0, targets):
        key = x.tobytes()
        if key == self._key:
            return self._cache
        nq = self.hand.nq
        q, t, delta = x[:nq], x[nq:nq + 3], x[nq + 3:]
        R = pin.exp3(delta) @ rotation0
        p, n, dp, dn = self._pads(q)
        local = (p - t) @ R
        phi, nu_l, dnu_l, cone_l = self._surface(local)
        nu = nu_l @ R.T
        H = R @ dnu_l @ R.T
        Jl = pin.Jexp3(delta).T  # left Jacobian: dω = J_l(δ) dδ
        k = len(self.tips)
        radius = self.radii
        flat = self.flat
        r = p - t
        nu_skew = np.array([skew(v) for v in nu])
        # derivatives of ν (k, 3, ·) over q, t, ω
        dnu_q, dnu_t = H @ dp, -H
        dnu_w = -nu_skew + H @ np.array([skew(v) for v in r])
        rows = [phi - radius]
        jac_q = [np.einsum("ij,ijk->ik", nu, dp)]
        jac_t = [-nu]
        jac_w = [np.cross(nu, r)]
        if flat.any():
            w = NORMAL_WEIGHT
            rows.append((w * (n + nu))[flat].ravel())
            jac_q.append((w * (dn + dnu_q))[flat].reshape(-1, nq))
            jac_t.append((w * dnu_t)[flat].reshape(-1, 3))
            jac_w.append((w * dnu_w)[flat].reshape(-1, 3))
        if (~flat).any():
            w = NORMAL_WEIGHT
            cone = cone_l @ R.T
            # on a mesh, ν is within half a facet's angle of the smooth normal the row uses:
            # the angle the normal turns over the step h (a facet's width), h ‖H‖ / 2
            slack = CONE_SLACK + (0.5 * self.steps * np.linalg.norm(H, ord=2, axis=(1, 2))
                                  if self.bent else 0.0)
            gap = np.cos(self.pad_cone - slack) + np.einsum("ij,ij->i", cone, n)
            on = (gap > 0.0)[:, None]
            rows.append(w * np.clip(gap, 0.0, None)[~flat])
            jac_q.append((w * on * (np.einsum("ij,ijk->ik", n, dnu_q)
                                    + np.einsum("ij,ijk->ik", cone, dn)))[~flat])
            jac_t.append((w * on * np.einsum("ij,ijk->ik", n, dnu_t))[~flat])
            jac_w.append((w * on * np.einsum("ij,ijk->ik", n, dnu_w))[~flat])
        if self.edges:
            # (distance of the contact c − r ∇φ(c) to its face's edges − margin)₊, over the
            # centre's object coordinates ℓ by central differences; dℓ = Rᵀ(dc − dt + [c − t]^ ω)
            v, dv = self._edge_rows(local)
            Rt = R.T
            rows.append(EDGE_WEIGHT * v)
            jac_q.append(EDGE_WEIGHT * np.einsum("ij,jk,ikl->il", dv, Rt, dp))
            jac_t.append(EDGE_WEIGHT * -(dv @ Rt))
            jac_w.append(EDGE_WEIGHT * np.einsum("ij,jk,ikl->il", dv, Rt,
                                                 np.array([skew(v) for v in r])))
        if targets is not None:
            # contact point g = c − r ν; its derivatives include −r dν
            g = targets @ R.T
            rad = radius[:, None, None]
            rows.append((p - radius[:, None] * nu - g - t).ravel())
            jac_q.append((dp - rad * dnu_q).reshape(3 * k, -1))
            jac_t.append((-np.eye(3)[None] - rad * dnu_t).reshape(3 * k, 3))
            jac_w.append((np.array([skew(v) for v in g]) - rad * dnu_w).reshape(3 * k, 3))
        res = np.concatenate(rows)
        jac = np.hstack([np.vstack(jac_q), np.vstack(jac_t), np.vstack(jac_w) @ Jl])
        if self.regularize > 0.0:
            res = np.concatenate([res, self.regularize * (q - self._q_ref)])
            jac = np.vstack([jac, np.hstack([self.regularize * np.eye(nq),
                                             np.zeros((nq, 6))])])
        if self.avoid is not None:
            rows_c, jac_c = self.avoid.avoidance(t, R, self.clearance, self.skip_frames)
            jac_c[:, nq + 3:] = jac_c[:, nq + 3:] @ Jl
            res, jac = np.concatenate([res, rows_c]), np.vstack([jac, jac_c])
        self._key, self._cache = key, (res, jac, q, t, R, phi, nu, n, p)
        return self._cache

    def solve(self, q0, position0, rotation0, targets=None, position_bounds=None,
              max_rotation: float = np.pi, max_nfev: int = 60) -> Placement:
        """Place every pad from the start (q0, position0, rotation0); never raises.

        ``targets`` (k, 3) object-frame contact points or None; ``position_bounds`` a pair
        (lower (3,), upper (3,)) for t; ``max_rotation`` [rad] bounds each δ component.
        """
        nq = self.hand.nq
        rotation0 = np.asarray(rotation0, float)
        if targets is not None:
            targets = np.asarray(targets, float)
        t_lo, t_hi = ((np.full(3, -np.inf), np.full(3, np.inf)) if position_bounds is None
                      else (np.asarray(position_bounds[0], float),
                            np.asarray(position_bounds[1], float)))
        b = min(float(max_rotation), np.pi)
        lo = np.concatenate([self.lower, t_lo, np.full(3, -b)])
        hi = np.concatenate([self.upper, t_hi, np.full(3, b)])
        x0 = np.concatenate([np.asarray(q0, float), np.asarray(position0, float), np.zeros(3)])
        x0 = np.clip(x0, lo + 1e-12 * (hi > lo), hi - 1e-12 * (hi > lo))
        self._q_ref = x0[:nq].copy()
        self._key = None
        try:
            x, nfev = levenberg_marquardt(lambda x: self._evaluate(x, rotation0, targets)[:2],
                                          x0, lo, hi, max_nfev)
        except (ValueError, np.linalg.LinAlgError):
            x, nfev = x0, 0
        return self.measure(x, rotation0, targets, nfev)

    def measure(self, x, rotation0, targets=None, evaluations: int = 0) -> Placement:
        """The placement at x = [q, t, δ] with its residuals."""
        _res, _jac, q, t, R, phi, nu, n, p = self._evaluate(np.asarray(x, float), rotation0,
                                                             targets)
        radius = self.radii[:, None]
        contacts = p - radius * nu
        pad_normal = np.where(self.flat[:, None], n, -nu)  # a sphere's normal at its contact
        inward = -self._normal((contacts - t) @ R, -pad_normal @ R) @ R.T
        cosine = np.clip(np.einsum("ij,ij->i", pad_normal, inward), -1.0, 1.0)
        cone = np.clip(np.einsum("ij,ij->i", n, -nu), -1.0, 1.0)
        error = None
        if targets is not None:
            error = np.linalg.norm(contacts - (targets @ R.T + t), axis=1)
        data = self.hand.data
        pin.framesForwardKinematics(self.hand.model, data, q)  # the cache may be older
        offsets = np.array([data.oMf[tip.frame_id].actInv(contacts[i])
                            for i, tip in enumerate(self.tips)])
        return Placement(q=q.copy(), position=t.copy(), rotation=R.copy(), contacts=contacts,
                         offsets=offsets,
                         pad_angle=np.where(self.flat, 0.0, np.degrees(np.arccos(cone))),
                         distance=np.abs(phi - self.radii) + np.abs(
                             self.shape.signed_distance((contacts - t) @ R)) * ~self.flat,
                         angle=np.degrees(np.arccos(cosine)),
                         target_error=error, evaluations=evaluations,
                         pad_cone=self.pad_cone)


def levenberg_marquardt(residuals, x0, lower, upper, max_evaluations: int = 60,
                        stall: int = STALL_STEPS) -> tuple[np.ndarray, int]:
    """min ½‖r(x)‖² over lower ≤ x ≤ upper by projected Levenberg–Marquardt; (x, evaluations).

    ``residuals(x)`` returns (r (m,), J (m, n)). A step solves
    (JᵀJ + λ D) δ = −Jᵀr over the free variables (those not at a bound that the gradient
    Jᵀr pushes them against), D = diag(JᵀJ) floored at 10⁻⁹ of its largest entry
    (Marquardt's scaling: the step does not depend on the units of q [rad] and t [m]), and
    x + δ is clipped into the bounds. A step that lowers the cost is taken and λ shrinks
    3×, else λ grows 4× (the trial costs one evaluation). It stops at a cost below 10⁻¹⁸
    (every residual ~10⁻⁹), a step below 10⁻¹² in every variable, ``max_evaluations``,
    or — the early exit of a hopeless start — when ``stall`` accepted steps in a row have
    each lowered the cost by less than 1 % while it is still above 10⁻⁸ (residuals of
    0.1 mm): a start that converges does so quadratically near the end, one that stalls
    is in a local minimum with a pad off the surface or a link in the object.
    """
    x = np.asarray(x0, float).copy()
    r, J = residuals(x)
    cost = 0.5 * float(r @ r)
    lam, evaluations, slow = 1e-3, 1, 0
    while evaluations < max_evaluations and cost > 1e-18:
        g = J.T @ r
        A = J.T @ J
        free = ~(((x <= lower) & (g > 0.0)) | ((x >= upper) & (g < 0.0)))
        d = np.diag(A)
        d = np.maximum(d, 1e-9 * max(float(d.max()), 1e-30))
        step = np.zeros_like(x)
        Af = A[np.ix_(free, free)] + lam * np.diag(d[free])
        step[free] = -np.linalg.solve(Af, g[free])
        trial = np.clip(x + step, lower, upper)
        if np.all(np.abs(trial - x) <= 1e-12 * (1.0 + np.abs(x))):
            break
        r_new, J_new = residuals(trial)
        evaluations += 1
        cost_new = 0.5 * float(r_new @ r_new)
        if cost_new < cost:
            slow = slow + 1 if cost_new > 0.99 * cost and cost_new > 1e-8 else 0
            x, r, J, cost = trial, r_new, J_new, cost_new
            lam = max(lam / 3.0, 1e-12)
            if slow >= stall:
                break
        else:
            lam = min(lam * 4.0, 1e12)
            if lam >= 1e12:
                break
    return x, evaluations


def place_fingertips(hand: Hand, scene: Scene, targets: ArrayLike | None = None,
                     q0: ArrayLike | None = None,
                     pose0: tuple[ArrayLike, ArrayLike] | None = None) -> Placement:
    """Place every fingertip of ``scene`` on its object at once, for one grasp.

    Args:
        hand: a :class:`~grasp_planner.robot.hand.Hand`.
        scene: a :class:`~grasp_planner.io.object_file.Scene` with ``object.shape``.
        targets: wanted contact points (k, 3) in the object frame, or None (the file's
            ``contacts[].target`` if every contact gives one).
        q0: start configuration (nq,); default the middle of the joint limits.
        pose0: start object pose as (position (3,), rotation (3, 3)); default the file's
            ``search.pose_guess`` or ``object.pose``.

    Returns:
        the :class:`Placement` (residuals within the tolerances).

    Raises:
        UnreachableError: no placement within the tolerances (the message gives the
            residuals and the contacts that miss).
    """
    tips = fingertips(hand, scene)
    placer = Placer(hand, scene.object.shape, tips)
    if targets is None and scene.spec is not None:
        given = [c.target for c in scene.spec.contacts]
        if all(t is not None for t in given):
            targets = np.array(given, dtype=float)
    if targets is not None:
        targets = np.asarray(targets, dtype=float)
        if targets.shape != (len(tips), 3):
            raise InputError(f"targets: expected shape ({len(tips)}, 3), got {targets.shape}")
    q0 = 0.5 * (hand.lower + hand.upper) if q0 is None else hand.check_configuration(q0)
    if pose0 is None:
        from grasp_planner.search.sampling import guess_pose

        pose0 = guess_pose(scene)
    result = placer.solve(q0, pose0[0], pose0[1], targets, max_nfev=200)
    if not result.ok:
        worst = int(np.argmax(result.distance / DISTANCE_TOLERANCE
                              + result.angle / ANGLE_TOLERANCE))
        raise UnreachableError(f"{scene.source}: cannot place the fingertips on "
                               f"{scene.object.name}: {result.describe()} (worst: "
                               f"{tips[worst].frame}); try other targets or a pose guess")
    return result


__all__ = ["Fingertip", "Placement", "Placer", "UnreachableError", "fingertips",
           "place_fingertips"]
