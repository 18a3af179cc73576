"""Is the grasp's equilibrium stable? The hand–object stiffness with the geometric terms.

A grasp in equilibrium (G f + w_ext = 0, max α ≤ 1) may still be unstable: pushed a
little, the contact forces, acting through the curved contact geometry and the fingers'
kinematics, push the object (or a finger) further away instead of back. Following
Cutkosky & Kao (1989, "Computing and controlling the compliance of a robotic hand",
IEEE T-RA 5(2): the grasp stiffness is the structural one plus the terms of the forces
acting through the changing geometry, on the object (∂G/∂x f) and on the hand
(∂Jᵀ/∂θ f)) and Howard & Kumar (1996, "On the stability of grasped objects", IEEE T-RA
12(6): contact curvature, rolling, stability as positive definiteness of the stiffness),
the equilibrium is judged on the second variation of the potential energy of hand and
object together.

**Coordinates** (hand frame, docs/conventions.md): joint deflections δq (nv,) [rad] and
the object's displacement ξ = [δp; φ] (6,): its COM moves by δp [m] and it turns by
exp(φ̂) [rad] about the COM, so a point x of it goes to c + δp + exp(φ̂)(x − c).

**Potential.** U(δq, ξ) = ½ δqᵀ K_θ δq − τᵀ δq − w_extᵀ ξ + Σ_i U_i, with the servos
K_θ = diag(k_θ ⊙ s) [N·m/rad] and their torques τ = Jᵀ f, and per contact i (planned
force f_i = [f_l, f_m, f_n(, m_n)], pads k_n, k_t [N/m], k_τ [N·m/rad]):

    U_i = −f_n g + ½ k_n g² − F_tᵀ Δ + ½ k_t ‖P Δ‖² − m_n θ + ½ k_τ θ²

- g: the gap between the fingertip and the object, the distance from the centre c_f(q) of
  the fingertip sphere (radius ρ; ρ = 0: a point) to the object's surface, minus ρ. The
  normal force thus acts through the centre of the fingertip's curvature (a rolling
  contact) and turns with the common normal. The geometry is the loaded one: the planned
  f_n presses the pad in by δ (f_n/k_n for a linear pad, a²/R = 3 f_n/(2 k_n) for a Hertz
  one: :func:`indentation`), so the centre sits ρ' = ρ − δ from the surface, at
  c_f = p − ρ' n (a point fingertip, ρ = 0, keeps δ = 0: its pad is only a spring
  constant). On a squeezed box this matters: the rocking lever of the squeeze is a + ρ',
  and grasps stable by a few % of their elastic stiffness with the spheres just touching
  turn over once the pads are pressed in (MuJoCo's soft contacts, pressed in ~0.35 mm at
  20 N, drop them: docs/report.md);
- Δ = x_o(ξ) − x_f(q): the displacement of the object's material contact point minus the
  finger's (the pad is stuck to both), P = I − n nᵀ, F_t = R_i [f_l, f_m, 0] (3,) [N]
  the planned tangential force: a preload fixed in space (a zero-length spring);
- θ = n · φ − J_θ,i δq: the relative twist about n (torsion; m_n enters linearly only).

At the planned state U is stationary (G f + w_ext = 0, τ = Jᵀ f), and to first order
g, P Δ and θ are the rows of u = Gᵀ ξ − J δq in contact coordinates, so the Hessian is

    H = [K_θ 0; 0 0] + Bᵀ K_pad B + Σ_i H_geo,i,     B = [−J, Gᵀ] (m × (nv + 6))

whose elastic part reduces, eliminating δq (Woodbury), to G K Gᵀ with
K = (J K_θ⁻¹ Jᵀ + C_pad)⁻¹ of :mod:`grasp_planner.mechanics.stiffness`. The geometric part:

- normal: −f_n ∇²g. With s = c_f − c, the fingertip centre moved by δc and the object by
  ξ, the centre seen from the object is c + exp(−φ̂)(s + δc − δp), and the distance to a
  surface of shape operator S_o (3 × 3 in the tangent plane, [1/m], positive where
  convex: (1/R) P on a sphere, κ w wᵀ on a cylinder's side with w = n × axis, 0 on a box
  or mesh face) has gradient −n and Hessian S_c = S_o (P + ρ' S_o)⁻¹ at distance ρ'. So in
  [δc; δp; φ] (9,), ∇²g = L₁ᵀ S_c L₁ + M with L₁ = [I, −I, ŝ] and M: (δc, φ) block n̂,
  (δp, φ) block −n̂ (and their transposes), (φ, φ) block −½(n sᵀ + s nᵀ) + (n·s) I;
  δc = J_c δq, J_c (3 × nv) the Jacobian of the fingertip centre, plus the hand's own
  curvature: ∇²_q g gains −∂²(n · c_f)/∂q²;
- tangential: −F_t · ∂²x_o/∂ξ² = −½(F_t rᵀ + r F_tᵀ) + (F_t·r) I on (φ, φ) (r = p − c)
  and +∂²(F_t · x_f)/∂q² on (δq, δq).

The hand terms ∂²(w · x)/∂q² = ∂(J_x(q)ᵀ w)/∂q come from central differences (step
:data:`KINEMATIC_STEP`) of Pinocchio's point Jacobians (:func:`grasp_planner.analysis.kinematics.
contact_kinematics`). A grasp with a constant J and no hand model has no hand curvature
(its fingertips translate by J); one without J has its fingertips held (the pads are the
only compliance; then H is the 6 × 6 object block alone).

**Closed forms** (tests/analysis/test_stability.py). Two opposed fingertips (radius ρ, pads only,
tangential stiffness k_t) squeezing a sphere of radius R with N: the lateral translation
has stiffness 2 k_t − 2 N / (R + ρ') (the normals keep pointing at the centre: the
squeeze pushes the ball sideways), so the pinch turns unstable at N* = k_t (R + ρ) for
pads just touching (δ = 0) and at N* = k_t (R + ρ) / (1 + k_t / k_n) for linear pads
pressed in by N / k_n. A face between two fingertips (half-thickness a) gains
2 N (a + ρ') against tilting. With
compliant fingers the fingertips give way under the turning normals: the cross terms
(δc, φ) can make a squeezed box unstable that the fingertips-held terms call stable.

**Stability.** The equilibrium is stable when H is positive definite on the directions the
grasp constrains. Eliminating the joints: A = H_qq (nv × nv) [N·m/rad] must be positive
definite (else a finger gives way even with the object held: its joint mode is
reported), and then the object stiffness S = H_ξξ − H_ξq A⁻¹ H_qξ (6 × 6, the
Cutkosky–Kao K_total = G K Gᵀ plus the geometric terms) must be, in the length-scaled
coordinates [δp; L δφ] (L = :func:`~grasp_planner.mechanics.stiffness.grasp_length`,
S̃ = D S D, D = diag(1, 1, 1, 1/L, 1/L, 1/L), entries in N/m). Directions in which neither
the contacts' stiffness (null space of G K Gᵀ) nor a geometric term acts (e.g. a sphere
held by two point contacts spinning about the line through them) are *neutral* and left
out (named in :attr:`Stability.neutral`). Reported: the smallest eigenvalue λ_min
[N/m] (or [N·m/rad] for a finger mode), its mode (which way the object, or which joints,
go) and the contacts whose geometric terms zᵀ H_geo,i z are most negative along it, with
z the mode and the fingers' response δq = −A⁻¹ H_qξ ξ (the drivers).

**Not modelled.** The torsional moment's geometric term (−m_n ∂²θ: the planned m_n are a
few mN·m, so |m_n| / L² ≲ 1 N/m in the length-scaled stiffness, against eigenvalues of
tens to hundreds), the curvature of a mesh (its faces are flat: the source says so) and
of edges and corners, and gravity on the fingers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grasp_planner.errors import InputError, check_shape
from grasp_planner.geometry.frames import skew
from grasp_planner.mechanics.contact import SoftContact
from grasp_planner.mechanics.stiffness import (
    SINGULAR_RTOL,
    contact_stiffness,
    describe_twist,
    grasp_length,
    grasp_stiffness,
    length_scale,
    pad_compliance,
    scaled_joint_stiffness,
)

#: [m] largest distance of a contact point from a fingertip sphere taken as its surface
SPHERE_TOLERANCE = 1e-3
#: [rad] central-difference step of the hand's second-order kinematics
KINEMATIC_STEP = 1e-5


@dataclass(frozen=True)
class ContactGeometry:
    """The geometry the stability analysis needs at one contact (hand frame).

    ``curvature`` (3 × 3) [1/m]: the object's shape operator S_o at the contact (symmetric,
    in the tangent plane, positive where convex); ``fingertip_radius`` ρ [m] (0: a point);
    ``source``: where both come from, in words; ``indentation`` δ [m]: how far the pad is
    pressed in at the planned force (:func:`indentation`), so that the fingertip's centre
    lies ``centre_distance`` ρ − δ from the surface.
    """

    curvature: np.ndarray
    fingertip_radius: float
    source: str = ""
    indentation: float = 0.0

    @property
    def centre_distance(self) -> float:
        """ρ − δ [m]: the distance of the fingertip's centre of curvature from the object's
        surface under the load (``indentation`` δ [m]: how far the pad is pressed in)."""
        rho, delta = float(self.fingertip_radius), float(self.indentation)
        if not (rho >= 0.0 and np.isfinite(rho)):
            raise InputError(f"fingertip_radius: must be finite and >= 0 m (got {rho})")
        if not (delta >= 0.0 and np.isfinite(delta)):
            raise InputError(f"indentation: must be finite and >= 0 m (got {delta})")
        if delta and delta >= rho:
            raise InputError(f"contact geometry: the pad is pressed in by {delta * 1e3:.3g} mm, "
                             f"as far as the fingertip radius {rho * 1e3:.3g} mm: the "
                             "small-deformation stability model does not apply")
        return rho - delta

    def principal_curvatures(self) -> list[float]:
        """The two principal curvatures [1/m] of the object at the contact, largest first."""
        lam = np.linalg.eigvalsh(0.5 * (self.curvature + self.curvature.T))
        return sorted((float(x) for x in lam[np.argsort(-np.abs(lam))][:2]), reverse=True)


def _projector(n: np.ndarray) -> np.ndarray:
    return np.eye(3) - np.outer(n, n)


def object_curvature(scene, point, normal) -> tuple[np.ndarray, str]:
    """(S_o (3 × 3) [1/m], source) of the object of ``scene`` at a contact point (hand frame).

    Sphere: (1/R) P; cylinder side: κ w wᵀ with w = n × axis (round the axis), flat caps;
    box and mesh faces: 0. Without a shape the surface is taken as flat (source says so).
    """
    from grasp_planner.geometry.shapes import Cylinder, Sphere

    n = np.asarray(normal, dtype=float)
    P = _projector(n)
    shape = None if scene is None else scene.object.shape
    if shape is None:
        return np.zeros((3, 3)), "object curvature unknown (no shape): flat"
    pose = scene.object.pose
    k = np.asarray(shape.curvatures(pose.transform_hand_to_object(point)), dtype=float)
    if isinstance(shape, Sphere):
        return float(k[0]) * P, f"sphere R={shape.radius:g} m"
    if isinstance(shape, Cylinder):
        if k[0] <= 0.0:
            return np.zeros((3, 3)), "cylinder cap: flat"
        w = np.cross(n, pose.rotation[:, 2])
        w /= np.linalg.norm(w)
        return float(k[0]) * np.outer(w, w), f"cylinder side r={shape.radius:g} m"
    if not np.any(k):
        kind = "mesh face: flat (curvature of a mesh not modelled)" if shape.kind == "mesh" \
            else f"{shape.kind} face: flat"
        return np.zeros((3, 3)), kind
    # a shape with curvature but no principal directions here: the smaller one, isotropic
    return float(np.min(k)) * P, f"{shape.kind}: isotropic {float(np.min(k)):g} 1/m (assumed)"


def _frame_placements(grasp) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(R_f, o_f) of each contact's finger frame at the grasp's q (own Pinocchio data)."""
    import pinocchio as pin

    hand = grasp.hand
    data = pin.Data(hand.model)
    pin.framesForwardKinematics(hand.model, data, np.asarray(grasp.q, dtype=float))
    out = {}
    for c in grasp.contacts:
        M = data.oMf[hand.frame_id(c.frame)]
        out[c.frame] = (np.array(M.rotation), np.array(M.translation))
    return out


def _tip_spheres(grasp) -> dict[str, float]:
    """Per contact frame, the radius [m] of a URDF collision sphere on its link that the
    contact point lies on (within :data:`SPHERE_TOLERANCE`); frames without one are absent."""
    if not _has_hand(grasp):
        return {}
    import coal
    import pinocchio as pin

    from grasp_planner.robot.collision import hand_geometry

    hand = grasp.hand
    data = pin.Data(hand.model)
    pin.forwardKinematics(hand.model, data, np.asarray(grasp.q, dtype=float))
    objects = hand_geometry(hand).geometryObjects
    found: dict[str, float] = {}
    for c in grasp.contacts:
        joint = int(hand.model.frames[hand.frame_id(c.frame)].parentJoint)
        for g in objects:
            if int(g.parentJoint) != joint or not isinstance(g.geometry, coal.Sphere):
                continue
            centre = (data.oMi[joint] * pin.SE3(g.placement)).translation
            radius = float(g.geometry.radius)
            if abs(np.linalg.norm(c.position - centre) - radius) <= SPHERE_TOLERANCE:
                found[c.frame] = radius
                break
    return found


def _has_hand(grasp) -> bool:
    return (getattr(grasp, "hand", None) is not None and getattr(grasp, "q", None) is not None
            and grasp.J is not None)


def indentation(contact, f_n: float) -> float:
    """δ [m]: how far the pad of ``contact``
    (complete: :func:`grasp_planner.mechanics.pad.at_forces`)
    is pressed in by the normal force f_n [N]: f_n / k_n for a linear pad, a²/R = 3 f_n /
    (2 k_n) for a Hertz one (pad source ``hertz``: k_n = 3 f_n / (2δ),
    :mod:`~grasp_planner.mechanics.pad`)."""
    k_n = 1.0 / float(contact.pad.compliance(contact.dim)[2, 2])
    return (1.5 if contact.pad.source == "hertz" else 1.0) * max(float(f_n), 0.0) / k_n


def contact_geometry(grasp, forces=None) -> list[ContactGeometry]:
    """Per contact, the object curvature and fingertip radius (see :class:`ContactGeometry`).

    ρ: a soft contact's ``fingertip_radius``; otherwise the URDF collision sphere of the
    contact's link that the point lies on; otherwise 0 (a point: on a curved object the
    least stable choice). The object's curvature from the scene's shape
    (:func:`object_curvature`); a grasp without a scene takes a soft contact's
    ``object_curvatures`` when they are equal (isotropic), else a flat surface.
    ``forces`` (m,) [N, N·m]: the planned forces, whose normal components press each pad in
    by δ (:func:`indentation`; the grasp's pads must be complete); None, or a point
    fingertip (ρ = 0, whose pad is only a spring constant): δ = 0.
    """
    spheres = _tip_spheres(grasp)
    scene = getattr(grasp, "scene", None)
    if forces is not None:
        forces = np.asarray(forces, dtype=float)
        check_shape("forces", forces, (grasp.m,))
    out = []
    for c, sl in zip(grasp.contacts, grasp.slices, strict=True):
        if isinstance(c.model, SoftContact):
            rho, tip = c.model.fingertip_radius, f"soft pad ρ={c.model.fingertip_radius:g} m"
        elif c.frame in spheres:
            rho, tip = spheres[c.frame], f"fingertip sphere (URDF) ρ={spheres[c.frame]:g} m"
        else:
            rho, tip = 0.0, "fingertip taken as a point (no sphere found)"
        if scene is None and isinstance(c.model, SoftContact) and \
                c.model.object_curvatures[0] == c.model.object_curvatures[1]:
            k = c.model.object_curvatures[0]
            S, obj = k * _projector(c.normal), f"object curvature {k:g} 1/m (contact model)"
        else:
            S, obj = object_curvature(scene, c.position, c.normal)
        delta = 0.0 if forces is None or rho == 0.0 else indentation(c, forces[sl][2])
        if delta:
            tip += f", pressed in {delta * 1e3:.3g} mm by f_n"
        out.append(ContactGeometry(S, float(rho), f"{obj}; {tip}", delta))
    return out


def offset_curvature(normal, geometry: ContactGeometry) -> np.ndarray:
    """S_c = S_o (P + ρ' S_o)⁻¹ (3 × 3) [1/m]: the Hessian of the distance to the object's
    surface at the fingertip's centre, ρ' = ρ − δ (:attr:`ContactGeometry.centre_distance`)
    along −n from the contact (tangent plane)."""
    n = np.asarray(normal, dtype=float)
    P = _projector(n)
    rho = geometry.centre_distance
    S = np.asarray(geometry.curvature, dtype=float)
    check_shape("curvature", S, (3, 3))
    S = P @ (0.5 * (S + S.T)) @ P
    lam, V = np.linalg.eigh(P + rho * S)
    tangent = np.abs(V.T @ n) < 0.5
    if np.any(lam[tangent] <= 1e-12):
        raise InputError("contact geometry: the fingertip is flatter than the concave surface "
                         "it touches (P + ρ S_o is singular in the tangent plane)")
    inv = (V[:, tangent] / lam[tangent]) @ V[:, tangent].T
    Sc = S @ inv
    return 0.5 * (Sc + Sc.T)


def gap_hessian(position, normal, com, geometry: ContactGeometry) -> np.ndarray:
    """∇²g (9 × 9) over [δc; δp; φ]: the gap's Hessian in the fingertip centre's motion δc
    [m] and the object's twist (δp [m], φ [rad]) (module docstring)."""
    n = np.asarray(normal, dtype=float)
    s = np.asarray(position, dtype=float) - geometry.centre_distance * n \
        - np.asarray(com, dtype=float)
    L1 = np.hstack([np.eye(3), -np.eye(3), skew(s)])
    H = L1.T @ offset_curvature(n, geometry) @ L1
    N = skew(n)
    H[0:3, 6:9] += N
    H[6:9, 0:3] += N.T
    H[3:6, 6:9] -= N
    H[6:9, 3:6] -= N.T
    H[6:9, 6:9] += -0.5 * (np.outer(n, s) + np.outer(s, n)) + float(n @ s) * np.eye(3)
    return H


def _dead_load_hessian(force, lever) -> np.ndarray:
    """−F·∂²x/∂φ² (3 × 3) of a constant force F at a point of the object at lever r."""
    F, r = np.asarray(force, dtype=float), np.asarray(lever, dtype=float)
    return -0.5 * (np.outer(F, r) + np.outer(r, F)) + float(F @ r) * np.eye(3)


@dataclass
class HandKinematics:
    """What the hand contributes per contact: ``centre`` (3 × nv), the Jacobian of the
    fingertip centre [m/rad], and ``hessian`` (nv × nv) [N·m/rad], ∂²(f_n n · c_f +
    F_t · x_f)/∂q² at the planned forces; ``modelled``: whether these come from a hand model
    (False: constant J, no hand curvature)."""

    centre: list[np.ndarray]
    hessian: list[np.ndarray]
    modelled: bool


def hand_kinematics(grasp, forces, geometry, step: float = KINEMATIC_STEP) -> HandKinematics:
    """:class:`HandKinematics` of ``grasp`` (needs J; a hand model for the second order)."""
    import pinocchio as pin

    from grasp_planner.analysis.kinematics import contact_kinematics

    nv = grasp.J.shape[1]
    loads = []
    for c, sl in zip(grasp.contacts, grasp.slices, strict=True):
        f = forces[sl]
        loads.append((f[2] * c.normal, c.rotation[:, :2] @ f[:2]))
    if not _has_hand(grasp):
        centre = [c.rotation @ grasp.J[sl][:3] for c, sl in zip(grasp.contacts, grasp.slices,
                                                                 strict=True)]
        return HandKinematics(centre, [np.zeros((nv, nv)) for _ in grasp.contacts], False)
    hand = grasp.hand
    frames = [c.frame for c in grasp.contacts]
    placements = _frame_placements(grasp)
    offsets = []
    for c, g in zip(grasp.contacts, geometry, strict=True):
        R, o = placements[c.frame]
        offsets += [R.T @ (c.position - o),
                    R.T @ (c.position - g.centre_distance * c.normal - o)]
    q = np.asarray(grasp.q, dtype=float)
    doubled = [f for f in frames for _ in range(2)]
    _, linear, _ = contact_kinematics(hand, q, doubled, offsets)
    centre = [linear[2 * i + 1].copy() for i in range(len(frames))]
    hessian = [np.zeros((nv, nv)) for _ in frames]
    for k in range(nv):
        e = np.zeros(nv)
        e[k] = step
        _, plus, _ = contact_kinematics(hand, pin.integrate(hand.model, q, e), doubled, offsets)
        _, minus, _ = contact_kinematics(hand, pin.integrate(hand.model, q, -e), doubled,
                                         offsets)
        d = (plus - minus) / (2.0 * step)  # (2k, 3, nv): ∂J/∂q_k
        for i, (normal_load, tangent_load) in enumerate(loads):
            hessian[i][:, k] = d[2 * i + 1].T @ normal_load + d[2 * i].T @ tangent_load
    contact_kinematics(hand, q, frames, offsets[::2])  # leave hand.data at the grasp's q
    return HandKinematics(centre, [0.5 * (h + h.T) for h in hessian], True)


def hessian(grasp, forces, geometry=None, joint_scale=None, parts: bool = False):
    """H ((nv + 6) × (nv + 6)) over [δq; ξ] (module docstring); nv = 0 without J.

    ``geometry``: a :class:`ContactGeometry` per contact (default :func:`contact_geometry`);
    ``joint_scale``: factors on the joint stiffness
    (as in :mod:`grasp_planner.mechanics.stiffness`);
    ``parts``: return (H_elastic, [H_geo,i per contact], HandKinematics or None) instead.
    The grasp's pads must be complete (:func:`grasp_planner.mechanics.pad.at_forces`).
    """
    forces = np.asarray(forces, dtype=float)
    check_shape("forces", forces, (grasp.m,))
    geometry = contact_geometry(grasp, forces) if geometry is None else list(geometry)
    if len(geometry) != len(grasp.contacts):
        raise InputError(f"geometry: need one entry per contact ({len(grasp.contacts)}), "
                         f"got {len(geometry)}")
    nv = 0 if grasp.J is None else grasp.J.shape[1]
    K_pad = np.linalg.inv(pad_compliance(grasp))
    if nv:
        B = np.hstack([-grasp.J, grasp.G.T])
        elastic = B.T @ K_pad @ B
        elastic[:nv, :nv] += np.diag(scaled_joint_stiffness(grasp, joint_scale))
        kin = hand_kinematics(grasp, forces, geometry)
    else:
        if joint_scale is not None:
            raise InputError("joint_scale: this grasp has no hand Jacobian, so no joints to scale")
        elastic, kin = grasp.G @ K_pad @ grasp.G.T, None
    geo = []
    for i, (c, sl, g) in enumerate(zip(grasp.contacts, grasp.slices, geometry, strict=True)):
        f = forces[sl]
        T = np.zeros((9, nv + 6))
        T[3:, nv:] = np.eye(6)
        if kin is not None:
            T[:3, :nv] = kin.centre[i]
        Hi = -f[2] * (T.T @ gap_hessian(c.position, c.normal, grasp.com, g) @ T)
        Hi[nv + 3:, nv + 3:] += _dead_load_hessian(c.rotation[:, :2] @ f[:2],
                                                   c.position - grasp.com)
        if kin is not None:
            Hi[:nv, :nv] += kin.hessian[i]
        geo.append(0.5 * (Hi + Hi.T))
    if parts:
        return 0.5 * (elastic + elastic.T), geo, kin
    return 0.5 * (elastic + elastic.T) + np.sum(geo, axis=0)


@dataclass
class Stability:
    """Result of :func:`analyse` (see the module docstring).

    ``kind``: ``object`` (λ_min of the object stiffness S̃ [N/m], length-scaled) or
    ``finger`` (a finger gives way with the object held: λ_min of A [N·m/rad]);
    ``mode``: the object twist [δp (m); δφ (rad)] with ‖[δp; L δφ]‖ = 1, or the joint
    deflections (nv,) [rad] of a finger mode; ``elastic`` + ``geometric`` = λ_min along it;
    ``drivers``: (contact frame, zᵀ H_geo,i z) of the contacts whose geometric terms are
    negative along the mode, most negative first; ``eigenvalues``: S̃'s on the evaluated
    subspace, ascending [N/m]; ``finger_eigenvalue``: λ_min(A) [N·m/rad] (None without
    joints); ``neutral``: the directions left out; ``object_stiffness``: S (6 × 6) in
    `[δp; φ]` [N/m, N/rad; N, N·m/rad] (None for a finger mode).
    """

    stable: bool
    kind: str
    min_eigenvalue: float
    mode: np.ndarray
    mode_description: str
    elastic: float
    geometric: float
    drivers: list[tuple[str, float]]
    eigenvalues: np.ndarray
    length: float
    finger_eigenvalue: float | None = None
    neutral: list[str] = field(default_factory=list)
    geometry: list[ContactGeometry] = field(default_factory=list)
    frames: list[str] = field(default_factory=list)
    hand_model: bool = False
    object_stiffness: np.ndarray | None = None

    @property
    def units(self) -> str:
        return "N/m" if self.kind == "object" else "N·m/rad"

    def reason(self) -> str:
        """One line: why the grasp is (un)stable."""
        lam = f"{self.min_eigenvalue:.3g} {self.units}"
        if self.stable:
            return (f"stable: smallest stiffness eigenvalue {lam} (length-scaled, L = "
                    f"{self.length * 1e3:.3g} mm) along {self.mode_description}")
        drivers = ", ".join(f"{f} ({v:+.3g} {self.units})" for f, v in self.drivers[:3]) \
            or "none"
        what = "the object can move" if self.kind == "object" else "a finger gives way"
        return (f"unstable: {what} along {self.mode_description} (smallest stiffness "
                f"eigenvalue {lam}): the contact forces acting through the geometry "
                f"({self.geometric:+.3g} {self.units}, driven by {drivers}) outweigh the "
                f"elastic stiffness ({self.elastic:+.3g} {self.units})")

    def section(self):
        """The report's ``stability`` section (a
        :class:`~grasp_planner.report.sections.StabilitySection`)."""
        from grasp_planner.report.sections import (
            StabilityContact,
            StabilityDriver,
            StabilitySection,
        )

        return StabilitySection(
            stable=self.stable, kind=self.kind, min_eigenvalue=self.min_eigenvalue,
            units=self.units, mode=self.mode.tolist(), mode_description=self.mode_description,
            elastic=self.elastic, geometric=self.geometric,
            drivers=[StabilityDriver(f, v) for f, v in self.drivers],
            eigenvalues=self.eigenvalues.tolist(), length=self.length,
            finger_eigenvalue=self.finger_eigenvalue, neutral=list(self.neutral),
            hand_model=self.hand_model,
            contacts={f: StabilityContact(g.fingertip_radius, g.principal_curvatures(),
                                          g.source)
                      for f, g in zip(self.frames, self.geometry, strict=True)},
            reason=self.reason())


def _sign(v: np.ndarray) -> np.ndarray:
    """v with its largest component positive (a deterministic sign for a mode)."""
    return v * (1.0 if v[np.argmax(np.abs(v))] >= 0 else -1.0)


def _finger_mode(grasp, u: np.ndarray) -> str:
    """A finger mode (nv,) in words: its largest joint deflections and the contacts they move."""
    names = grasp.joint_names or [f"joint_{j}" for j in range(len(u))]
    big = [int(j) for j in np.argsort(-np.abs(u)) if abs(u[j]) >= 0.2 * np.abs(u).max()][:4]
    moved = [c.frame for c, sl in zip(grasp.contacts, grasp.slices, strict=True)
             if np.abs(grasp.J[sl][:, big]).max() > 0.0]
    joints = ", ".join(f"{names[j]} {u[j]:+.2f}" for j in big)
    return f"joints [{joints}] (rad, unit norm) of the finger(s) of {', '.join(moved) or '?'}"


def analyse(grasp, forces, geometry=None, joint_scale=None,
            rtol: float = SINGULAR_RTOL) -> Stability:
    """Stability of ``grasp`` holding ``forces`` (m,) [N, N·m] (see the module docstring).

    ``geometry``: per contact :class:`ContactGeometry` (default :func:`contact_geometry`);
    ``joint_scale``: factors on the joint stiffness (default 1); ``rtol``: eigenvalues
    below ``rtol`` × the largest count as zero (neutral directions, and the margin λ_min
    must clear to be stable). The grasp's pads must be complete
    (:func:`grasp_planner.mechanics.pad.at_forces`).
    """
    forces = np.asarray(forces, dtype=float)
    check_shape("forces", forces, (grasp.m,))
    if not np.all(np.isfinite(forces)):
        raise InputError("forces: the stability analysis needs finite planned forces")
    geometry = contact_geometry(grasp, forces) if geometry is None else list(geometry)
    elastic, geo, kin = hessian(grasp, forces, geometry, joint_scale, parts=True)
    H = elastic + np.sum(geo, axis=0)
    nv = H.shape[0] - 6
    L = grasp_length(grasp)
    D = length_scale(grasp)
    frames = [c.frame for c in grasp.contacts]
    common = {"length": L, "geometry": geometry, "frames": frames,
              "hand_model": bool(kin is not None and kin.modelled)}
    finger_eig = None
    response = np.zeros((nv, 6))
    if nv:
        A = H[:nv, :nv]
        lam_a, V_a = np.linalg.eigh(A)
        finger_eig = float(lam_a[0])
        if not lam_a[0] > rtol * max(float(lam_a[-1]), np.finfo(float).tiny):
            u = _sign(V_a[:, 0])
            parts = [(f, float(u @ Gi[:nv, :nv] @ u)) for f, Gi in zip(frames, geo, strict=True)]
            return Stability(
                stable=False, kind="finger", min_eigenvalue=finger_eig, mode=u,
                mode_description=_finger_mode(grasp, u),
                elastic=float(u @ elastic[:nv, :nv] @ u), geometric=sum(p[1] for p in parts),
                drivers=sorted((p for p in parts if p[1] < 0.0), key=lambda p: p[1]),
                eigenvalues=np.zeros(0), finger_eigenvalue=finger_eig, **common)
        response = -np.linalg.solve(A, H[:nv, nv:])  # δq = response ξ: the fingers give way
    S = H[nv:, nv:] + H[nv:, :nv] @ response
    S = 0.5 * (S + S.T)
    St = D[:, None] * S * D[None, :]
    Kg = D[:, None] * grasp_stiffness(grasp, contact_stiffness(grasp, joint_scale)) * D[None, :]
    lam_g, V_g = np.linalg.eigh(Kg)
    scale = max(float(lam_g[-1]), float(np.abs(np.linalg.eigvalsh(St)).max()),
                np.finfo(float).tiny)
    free = V_g[:, lam_g <= rtol * scale]  # directions no contact spring resists
    neutral = np.zeros((6, 0))
    if free.shape[1]:
        mu, U = np.linalg.eigh(free.T @ St @ free)
        neutral = free @ U[:, np.abs(mu) <= rtol * scale]
    Q = np.linalg.svd(np.eye(6) - neutral @ neutral.T)[0][:, :6 - neutral.shape[1]] \
        if neutral.shape[1] else np.eye(6)
    lam, W = np.linalg.eigh(Q.T @ St @ Q)
    v = _sign(Q @ W[:, 0])
    z = np.concatenate([response @ (D * v), D * v])  # the mode with the fingers' response
    parts = [(f, float(z @ Gi @ z)) for f, Gi in zip(frames, geo, strict=True)]
    top = max(float(np.max(np.abs(lam))), np.finfo(float).tiny)
    return Stability(
        stable=bool(lam[0] > rtol * top), kind="object", min_eigenvalue=float(lam[0]),
        mode=D * v, mode_description=describe_twist(v, L), elastic=float(z @ elastic @ z),
        geometric=sum(p[1] for p in parts),
        drivers=sorted((p for p in parts if p[1] < 0.0), key=lambda p: p[1]),
        eigenvalues=lam, finger_eigenvalue=finger_eig,
        neutral=[describe_twist(_sign(neutral[:, k]), L) for k in range(neutral.shape[1])],
        object_stiffness=S, **common)


def report_section(grasp, forces):
    """(the report's ``stability`` section, None) of a planned grasp, or (None, a note saying
    why it could not be evaluated): the planner's entry point (pads at the planned forces)."""
    from grasp_planner.errors import GraspPlannerError

    try:
        return analyse(grasp, forces).section(), None
    except GraspPlannerError as exc:
        return None, f"stability not evaluated: {exc}"


__all__ = ["KINEMATIC_STEP", "SPHERE_TOLERANCE", "ContactGeometry", "HandKinematics",
           "Stability", "analyse", "contact_geometry", "gap_hessian", "hand_kinematics",
           "hessian", "indentation", "object_curvature", "offset_curvature", "report_section"]
