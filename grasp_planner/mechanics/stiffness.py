"""Kao–Cutkosky stiffness model: contact stiffness, grasp stiffness, force change under a load.

Each finger's joints have servo stiffness K_θ = diag(k_θ ⊙ s) [N·m/rad] (k_θ =
``grasp.joint_stiffness`` (nv,), s (nv,) dimensionless scale factors: what the stiffness
redistribution tunes) and act in series with the fingertip pads, whose compliance in
contact coordinates [l, m, n(, θ)] is C_pad = blockdiag(diag(1/k_t, 1/k_t, 1/k_n(, 1/k_τ)))
[m/N, rad/(N·m)]. Joint deflections δθ move the contacts by J δθ, so the compliance the
object sees at the contacts, and the contact stiffness, are

    C = J K_θ⁻¹ Jᵀ + C_pad    (m × m),        K = C⁻¹.

C is a full matrix: a joint that moves several contacts couples them. Without a hand
Jacobian (``grasp.J is None``) only the pads deform: K = C_pad⁻¹.

A small object displacement δx = [δp; δφ] (6,) (translation [m], rotation [rad] about the
COM, hand frame) displaces the contacts by Gᵀ δx in contact coordinates, so the fingers'
forces on the object change by δf = −K Gᵀ δx and the grasp stiffness is

    K_g = G K Gᵀ    (6 × 6; blocks [N/m, N/rad; N, N·m/rad]).

Equilibrium under an extra wrench δw (6,) [N, N·m] on the object, G δf + δw = 0, gives
δx = K_g⁻¹ δw and

    δf = S δw,    S = −K Gᵀ K_g⁻¹    (m × 6),    so that G S = −I.

K_g is singular when the object can move without deforming any contact (G of rank < 6,
e.g. two point contacts let the object spin about the line through them):
:func:`force_sensitivity` raises :class:`~grasp_planner.errors.SingularGraspError` naming
the unresisted directions.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from grasp_planner.errors import (
    InputError,
    SingularGraspError,
    UnknownNameError,
    check_array,
    check_real,
    check_shape,
)
from grasp_planner.mechanics.grasp import check_grasp
from grasp_planner.numerics.linalg import cho_solve, cholesky, generalized_eigh

#: relative eigenvalue below which a (length-scaled) stiffness is treated as singular
SINGULAR_RTOL = 1e-9


def pad_compliance(grasp) -> np.ndarray:
    """C_pad (m × m): block-diagonal pad compliances [m/N, rad/(N·m)], contact coordinates."""
    check_grasp(grasp)
    C = np.zeros((grasp.m, grasp.m))
    for c, sl in zip(grasp.contacts, grasp.slices, strict=True):
        C[sl, sl] = c.pad.compliance(c.dim)
    return C


def scaled_joint_stiffness(grasp, joint_scale=None) -> np.ndarray:
    """k_θ ⊙ s (nv,) [N·m/rad], validated (+inf is a rigid joint); s = ``joint_scale``
    (nv,) or one number, None = 1."""
    nv = grasp.J.shape[1]
    if grasp.joint_stiffness is None:
        raise InputError("joint_stiffness: this grasp has a hand Jacobian but no joint "
                         "stiffness (stiffness.joint in the object file, or "
                         "Grasp.from_contacts(joint_stiffness=...))")
    k = np.asarray(grasp.joint_stiffness, dtype=float)
    check_shape("joint_stiffness", k, (nv,))
    if np.any(~(k > 0)):
        bad = int(np.flatnonzero(~(k > 0))[0])
        raise InputError(f"joint_stiffness[{bad}]: must be > 0 N·m/rad (got {k[bad]})")
    if joint_scale is None:
        return k
    s = check_array("joint_scale", joint_scale, finite=False)
    if s.ndim == 0:
        s = np.full(nv, float(s))
    check_shape("joint_scale", s, (nv,))
    if np.any(~((s > 0) & np.isfinite(s))):
        bad = int(np.flatnonzero(~((s > 0) & np.isfinite(s)))[0])
        raise InputError(f"joint_scale[{bad}]: must be finite and > 0 (got {s[bad]})")
    return k * s


def contact_stiffness(grasp, joint_scale=None) -> np.ndarray:
    """Contact stiffness K = (J K_θ⁻¹ Jᵀ + C_pad)⁻¹ (m × m) [N/m, N/rad; N, N·m/rad].

    ``joint_scale``: factors s (nv,) (or one number) multiplying ``grasp.joint_stiffness``;
    None = 1. Without a hand Jacobian, K = C_pad⁻¹ and ``joint_scale`` must be None.
    C is symmetric positive definite (the pads alone make it so), so K comes from a
    Cholesky solve rather than a general inverse.
    """
    C = pad_compliance(grasp)
    if grasp.J is None:
        if joint_scale is not None:
            raise InputError("joint_scale: this grasp has no hand Jacobian, so no joints to scale")
    else:
        k = scaled_joint_stiffness(grasp, joint_scale)
        C = C + (grasp.J / k) @ grasp.J.T
    L = cholesky(C, "contact compliance C = J K_θ⁻¹ Jᵀ + C_pad (pad and joint stiffness)")
    K = cho_solve(L, np.eye(grasp.m))
    return 0.5 * (K + K.T)


def finger_joints(grasp, rtol: float = 1e-12) -> list[np.ndarray]:
    """Per contact, the indices of the joints (columns of J) that move it.

    A joint belongs to contact i when its column of J has an entry larger than
    ``rtol · max|J|`` in contact i's rows. Returns a list of int arrays, one per contact.
    """
    if check_grasp(grasp).J is None:
        raise InputError("this grasp has no hand Jacobian (built from contacts only): no joints")
    J = np.abs(grasp.J)
    tol = rtol * max(float(J.max(initial=0.0)), np.finfo(float).tiny)
    return [np.flatnonzero(np.any(J[sl] > tol, axis=0)) for sl in grasp.slices]


def finger_incidence(grasp) -> np.ndarray:
    """Boolean (n_contacts × nv): entry (i, j) true when joint j moves contact i."""
    B = np.zeros((len(grasp.contacts), grasp.J.shape[1] if grasp.J is not None else 0), bool)
    for i, joints in enumerate(finger_joints(grasp)):
        B[i, joints] = True
    return B


def finger_scale_to_joint_scale(grasp, finger_scale) -> np.ndarray:
    """Joint scale factors (nv,) from one factor per finger (contact).

    ``finger_scale``: (n_contacts,) factors, or a mapping contact frame → factor (missing
    frames keep 1). Each joint takes the geometric mean of the factors of the contacts it
    moves (a palm or wrist joint shared by several fingers), so that opposite requests
    (×2 and ×½) cancel; a joint that moves no contact keeps 1.
    """
    frames = [c.frame for c in check_grasp(grasp).contacts]
    if isinstance(finger_scale, Mapping):
        unknown = [k for k in finger_scale if k not in frames]
        if unknown:
            raise UnknownNameError("contact frame", unknown[0], frames)
        finger_scale = [finger_scale.get(f, 1.0) for f in frames]
    s = check_array("finger_scale", finger_scale, (len(frames),), finite=False)
    if np.any(~((s > 0) & np.isfinite(s))):
        bad = int(np.flatnonzero(~((s > 0) & np.isfinite(s)))[0])
        raise InputError(f"finger_scale[{bad}] ({frames[bad]}): must be finite and > 0 "
                         f"(got {s[bad]})")
    B = finger_incidence(grasp).astype(float)
    count = B.sum(axis=0)
    log_s = (B.T @ np.log(s)) / np.where(count > 0, count, 1.0)
    return np.exp(log_s)


def grasp_stiffness(grasp, K=None) -> np.ndarray:
    """Grasp stiffness K_g = G K Gᵀ (6 × 6) for contact stiffness K (m × m), default nominal."""
    K = contact_stiffness(grasp) if K is None else check_array("K", K, (grasp.m, grasp.m))
    Kg = grasp.G @ K @ grasp.G.T
    return 0.5 * (Kg + Kg.T)


def grasp_length(grasp) -> float:
    """Characteristic length L [m]: the largest contact distance from the COM (≥ 1 mm).

    Used to compare translations [m] and rotations [rad] (a rotation δφ moves the contacts
    by about L·δφ), so eigenvalue thresholds do not depend on the choice of units.
    """
    r = np.linalg.norm(np.array([c.position for c in check_grasp(grasp).contacts]) - grasp.com,
                       axis=1)
    return max(float(r.max(initial=0.0)), 1e-3)


def length_scale(grasp) -> np.ndarray:
    """D = diag(1, 1, 1, 1/L, 1/L, 1/L) as a vector (6,), L = :func:`grasp_length` [m].

    D M D is a 6 × 6 object stiffness M in the coordinates [δp; L δφ], all entries in N/m.
    """
    L = grasp_length(grasp)
    return np.array([1.0, 1.0, 1.0, 1.0 / L, 1.0 / L, 1.0 / L])


def describe_twist(v: np.ndarray, length: float) -> str:
    """A readable name for a unit twist in length-scaled coordinates [δp; L δφ]."""
    p, r = v[:3], v[3:]

    def fmt(a):
        a = a / np.linalg.norm(a)
        return "[" + ", ".join(f"{0.0 if abs(x) < 5e-4 else x:+.3f}" for x in a) + "]"  # no -0.000

    if np.linalg.norm(r) > 0.95:
        return f"rotation about axis {fmt(r)} through the COM"
    if np.linalg.norm(p) > 0.95:
        return f"translation along {fmt(p)}"
    twist = np.concatenate([p, r / length])
    return "twist [δp (m); δφ (rad)] ∝ [" + ", ".join(f"{x:+.3g}" for x in twist) + "]"


_describe_twist = describe_twist  # the name it had when it was private


def check_resisted(grasp, M, what: str = "grasp stiffness", rtol: float = SINGULAR_RTOL) -> None:
    """Raise :class:`SingularGraspError` if the 6 × 6 object-space matrix M is singular.

    M (an object stiffness such as K_g, or G Gᵀ) is length-scaled, M̃ = D M D with
    D = diag(1, 1, 1, 1/L, 1/L, 1/L) (:func:`grasp_length`), so that all entries are in the
    same units; it is singular when its smallest eigenvalue is ≤ ``rtol`` × its largest.
    The message names each unresisted direction.
    """
    L = grasp_length(grasp)
    D = length_scale(grasp)
    M = D[:, None] * np.asarray(M, dtype=float) * D[None, :]
    if not np.all(np.isfinite(M)):
        raise InputError(f"{what}: holds inf or NaN entries")
    lam, V = np.linalg.eigh(M)
    top = max(float(lam[-1]), 0.0)
    weak = lam <= rtol * top
    if top == 0.0 or np.any(weak):
        dirs = "; ".join(describe_twist(V[:, k], L) for k in np.flatnonzero(weak))
        raise SingularGraspError(f"{what} is singular (relative eigenvalue "
                                 f"{lam[0] / top if top > 0 else 0.0:.1e} <= {rtol:g}): "
                                 f"the object can move without deforming any contact: {dirs}")


def force_sensitivity(grasp, K=None, rtol: float = SINGULAR_RTOL) -> np.ndarray:
    """S = −K Gᵀ K_g⁻¹ (m × 6) [N/N, N/(N·m), ...]: contact-force change δf = S δw.

    ``K``: contact stiffness (m × m), default :func:`contact_stiffness` at nominal joint
    stiffness. G S = −I, i.e. the force change balances the disturbance wrench δw.
    Raises :class:`SingularGraspError` if K_g is singular (see :func:`check_resisted`).
    """
    m = check_grasp(grasp).m
    K = contact_stiffness(grasp) if K is None else check_array("K", K, (m, m))
    rtol = check_real("rtol", rtol, 0.0, lo_open=True)
    GK = grasp.G @ K  # (6, m); K symmetric so (K Gᵀ)ᵀ = G K
    Kg = 0.5 * (GK @ grasp.G.T + (GK @ grasp.G.T).T)
    check_resisted(grasp, Kg, "grasp stiffness K_g = G K Gᵀ", rtol)
    return -cho_solve(cholesky(Kg, "grasp stiffness K_g = G K Gᵀ", SingularGraspError), GK).T


def stiffness_change(Kg_before, Kg_after) -> tuple[float, float, float]:
    """(log det K_g' − log det K_g, λ_min, λ_max) of two grasp stiffnesses (6 × 6).

    λ are the generalized eigenvalues of (K_g', K_g): the stiffness ratios along the
    principal directions, independent of units. λ_min ≥ 1 − tol exactly when
    K_g' ⪰ (1 − tol) K_g (the grasp is nowhere softer than 1 − tol of before).
    Raises :class:`~grasp_planner.errors.InputError` if K_g (before) is not positive
    definite.
    """
    lam, _ = generalized_eigh(check_array("Kg_after", Kg_after, (6, 6)),
                              check_array("Kg_before", Kg_before, (6, 6)),
                              "grasp stiffness K_g (before)")
    return float(np.sum(np.log(lam))), float(lam[0]), float(lam[-1])


_joint_stiffness = scaled_joint_stiffness  # the name it had when it was private

__all__ = ["pad_compliance", "scaled_joint_stiffness", "contact_stiffness", "finger_joints",
           "finger_incidence", "finger_scale_to_joint_scale", "grasp_stiffness", "grasp_length",
           "length_scale", "describe_twist", "check_resisted",
           "force_sensitivity", "stiffness_change", "SINGULAR_RTOL"]
