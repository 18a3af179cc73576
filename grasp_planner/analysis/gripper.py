"""Two-pad pinches (parallel-jaw grippers): the grip force that holds, and how far off its
centre of mass an object may be pinched before it turns between the pads.

A *pinch* is a grasp of exactly two contacts whose inward normals are opposed (within
:data:`MAX_OPPOSITION_ANGLE`) and whose points lie on one line along them (within
:data:`MAX_MISALIGNMENT`): the pinch axis e = (n₀ − n₁)/‖n₀ − n₁‖ runs from pad 0 to
pad 1, the pads sit at p_m ∓ (w/2) e, w the width [m]. The load w_ext = [F; M] (about the
COM c) is taken about p_m: M_m = M + (c − p_m) × F, and split along e:
F_n = F·e, F_t = F − F_n e, M_n = M_m·e (the torsion about the pinch axis), M_t = M_m − M_n e.

With the pad forces f_i on the object (normal f_n,i, shear f_t,i ⟂ e, torsion m_i about
n_i), equilibrium fixes everything but the squeeze and the split of the torsion:

- shear: f_t,0 = (−F_t − D)/2, f_t,1 = (−F_t + D)/2 with D = (2/w) e × M_t (the couple
  that balances M_t); s_i = ‖f_t,i‖;
- normal: f_n,0 − f_n,1 = −F_n; at the squeeze f (the larger normal force)
  f_n,0 = f − max(F_n, 0), f_n,1 = f − max(−F_n, 0);
- torsion: m₀ − m₁ = −M_n.

Under the linear criterion ‖f_t,i‖ + A_i |m_i| ≤ C_i (C_i = f_max(f_n,i) = μ f_n,i for
Coulomb friction, A_i = f_max/m_max, T_i = C_i/A_i the pad's torsion capacity), pad i is
at α_i = (s_i + A_i |m_i|)/C_i, so α ≥ x_i = s_i/C_i and |m_i| ≤ T_i (α − x_i); the
torsion is shared best when Σ_i T_i (α − x_i) ≥ |M_n|. The smallest max α is therefore

    α* = max( x₀, x₁, (|M_n| + T₀ x₀ + T₁ x₁) / (T₀ + T₁) ),

exact for the two pads (the optimiser's ``min_alpha`` under ``--model linear`` finds the
same number when the joint torques do not bind first). α* falls as the squeeze rises, so
the best is at f = ``max_normal_force``.

**The largest offset.** With the load ⟂ e (F_n = 0, gravity across the pinch axis) and
D = 0, moving the pinch by d along u = e × F_t/‖F_t‖ (for a bar pinched across, along the
bar) changes only the torsion: M_n = −‖F_t‖ d (plus any external moment about e), so the
object turns between the pads (α* = 1) at

    d* = (T₀ (1 − x₀) + T₁ (1 − x₁)) / ‖F_t‖;

for a bar of weight m g pinched by two equal flat pads (μ, A) at squeeze f:
x = m g/(2 μ f), T = μ f/A, so d* = (2 μ f/(m g) − 1)/A. ``offset`` d₀ = −M_n/‖F_t‖ is the
present offset (the COM's position from the pinch along u, with any external moment
about e counted as a lever arm; u is turned so that d₀ ≥ 0). When F_n ≠ 0 the shear couple
changes with d and d* is an
estimate (the section's ``exact`` is false).

**The grip force.** ``grip_force`` is the smallest squeeze f at which the load times the
safety factor S (``gripper.safety_factor``, default :data:`SAFETY_FACTOR`) holds,
α*(S w_ext, f) = 1: the pads hold S times the load at the present grasp point. For
equal Coulomb pads with F_n = 0 and D = 0 it is f = S ‖F_t‖ (1 + A |d₀|)/(2 μ).
"""

from __future__ import annotations

import math

import numpy as np

from grasp_planner.errors import InputError, check_real
from grasp_planner.mechanics.grasp import Grasp
from grasp_planner.report.sections import GripperSection

#: [rad] largest angle between n₀ and −n₁ for two contacts to be a pinch
MAX_OPPOSITION_ANGLE = math.radians(10.0)
#: [m] largest distance of either contact point from the pinch axis through the other
MAX_MISALIGNMENT = 2e-3
#: the default safety factor on the load for ``grip_force`` (the factor of 2 that gripper
#: makers use for friction grips: Schunk's and Zimmer's grip force calculations)
SAFETY_FACTOR = 2.0
#: [N] the largest grip force searched for; beyond it ``grip_force`` is null
MAX_GRIP_FORCE = 1e6


def pinch_problem(grasp: Grasp) -> str | None:
    """Why ``grasp`` is not a two-pad pinch (None when it is)."""
    contacts = grasp.contacts
    if len(contacts) != 2:
        return (f"a pinch needs exactly two contacts, one per jaw (got {len(contacts)})")
    if contacts[0].frame == contacts[1].frame:
        return f"both contacts are on {contacts[0].frame!r}: a pinch needs one per jaw"
    n0, n1 = contacts[0].normal, contacts[1].normal
    angle = math.acos(float(np.clip(-(n0 @ n1), -1.0, 1.0)))
    if angle > MAX_OPPOSITION_ANGLE:
        return (f"the contact normals are {math.degrees(angle):.3g}° from opposed (at most "
                f"{math.degrees(MAX_OPPOSITION_ANGLE):g}°): the pads do not face each other")
    e = _axis(n0, n1)
    gap = contacts[1].position - contacts[0].position
    if gap @ e <= 0.0:
        return "the pads face away from each other (contact 1 is behind contact 0)"
    lateral = float(np.linalg.norm(gap - (gap @ e) * e))
    if lateral > MAX_MISALIGNMENT:
        return (f"the contact points are {lateral * 1e3:.3g} mm off a common pinch axis (at "
                f"most {MAX_MISALIGNMENT * 1e3:g} mm)")
    return None


def is_pinch(grasp) -> bool:
    """Whether ``grasp`` is a two-pad pinch (see the module docstring)."""
    return pinch_problem(grasp) is None


def _axis(n0: np.ndarray, n1: np.ndarray) -> np.ndarray:
    e = n0 - n1
    return e / np.linalg.norm(e)


class _Pinch:
    """The load of a pinch split along its axis (module docstring), per unit load scale."""

    def __init__(self, grasp):
        c0, c1 = grasp.contacts
        self.models = (c0.model, c1.model)
        self.e = e = _axis(c0.normal, c1.normal)
        self.width = float((c1.position - c0.position) @ e)
        pm = 0.5 * (c0.position + c1.position)
        F = grasp.w_ext[:3]
        M = grasp.w_ext[3:] + np.cross(grasp.com - pm, F)
        self.F_n = float(F @ e)
        self.F_t = F - self.F_n * e
        self.M_n = float(M @ e)
        M_t = M - self.M_n * e
        D = 2.0 / self.width * np.cross(e, M_t)
        self.shear = (np.linalg.norm(-self.F_t - D) / 2.0, np.linalg.norm(-self.F_t + D) / 2.0)
        self.couple = float(np.linalg.norm(D))

    def normals(self, squeeze: float, scale: float = 1.0) -> tuple[float, float]:
        """(f_n,0, f_n,1) [N] at the squeeze (the larger normal force) and load scale."""
        F_n = scale * self.F_n
        return squeeze - max(F_n, 0.0), squeeze - max(-F_n, 0.0)

    def alpha(self, squeeze: float, scale: float = 1.0) -> float:
        """α* (module docstring) of the load times ``scale`` at the squeeze [N] (0 for an
        unbounded squeeze: the capacities grow without bound)."""
        if math.isinf(squeeze):
            return 0.0
        fn = self.normals(squeeze, scale)
        if min(fn) <= 0.0:
            return math.inf
        caps = [float(m.max_shear(f)) for m, f in zip(self.models, fn, strict=True)]
        torsion = [float(m.max_torsion(f)) if m.has_torsion else 0.0
                   for m, f in zip(self.models, fn, strict=True)]
        x = [scale * s / cap for s, cap in zip(self.shear, caps, strict=True)]
        total = sum(torsion)
        moment = scale * abs(self.M_n)
        if total <= 0.0:
            shared = 0.0 if moment == 0.0 else math.inf
        else:
            shared = (moment + sum(t * xi for t, xi in zip(torsion, x, strict=True))) / total
        return max(*x, shared)

    def capacities(self, squeeze: float) -> tuple[float, float]:
        """(torsion capacity T₀ + T₁ [N·m], torsion left for a lever arm Σ T_i (1 − x_i))."""
        if math.isinf(squeeze):
            return math.inf, math.inf
        fn = self.normals(squeeze)
        total = spare = 0.0
        for model, f, s in zip(self.models, fn, self.shear, strict=True):
            if f <= 0.0 or not model.has_torsion:
                continue
            cap, t = float(model.max_shear(f)), float(model.max_torsion(f))
            total += t
            spare += t * (1.0 - s / cap)
        return total, spare

    def grip_force(self, scale: float, least: float) -> float:
        """The smallest squeeze ≥ ``least`` [N] with α*(scale · load) ≤ 1 (inf beyond
        :data:`MAX_GRIP_FORCE`); α* decreases with the squeeze, so bisection finds it."""
        from scipy import optimize

        lo = max(least, scale * abs(self.F_n)) * (1.0 + 1e-12) + 1e-12
        if self.alpha(lo, scale) <= 1.0:
            return lo
        hi = max(2.0 * lo, 1.0)
        while self.alpha(hi, scale) > 1.0:
            if hi >= MAX_GRIP_FORCE:
                return math.inf
            hi = min(2.0 * hi, MAX_GRIP_FORCE)
        return float(optimize.brentq(lambda f: self.alpha(f, scale) - 1.0, lo, hi,
                                     xtol=1e-9, rtol=1e-12))


def pinch(grasp: Grasp, safety_factor: float = SAFETY_FACTOR) -> GripperSection:
    """The report's ``gripper`` section of a two-pad pinch (closed forms: module docstring).

    Args:
        grasp: a :class:`~grasp_planner.mechanics.grasp.Grasp` of two opposed contacts.
        safety_factor: S ≥ 1, the factor on the load that ``grip_force`` must hold.

    Raises:
        InputError: the grasp is not a pinch (one line: why) or S < 1.
    """
    problem = pinch_problem(grasp)
    if problem:
        raise InputError(f"gripper: {problem}")
    safety_factor = check_real("gripper.safety_factor", safety_factor, 1.0)
    p = _Pinch(grasp)
    squeeze = float(grasp.limits.max_normal)
    alpha = p.alpha(squeeze)
    total, spare = p.capacities(squeeze)
    shear = float(np.linalg.norm(p.F_t))
    notes = []
    fn = p.normals(squeeze)
    holds_centred = all(f > 0.0 and s <= float(m.max_shear(f))
                        for f, s, m in zip(fn, p.shear, p.models, strict=True))
    if shear > 1e-12:
        u = np.cross(p.e, p.F_t) / shear
        offset = -p.M_n / shear
        if offset < 0.0:  # u from the pinch towards the COM: the offset is a distance
            u, offset = -u, -offset
        max_offset = spare / shear if holds_centred else math.nan
        if not holds_centred:
            notes.append("a pad slips under the shear alone: no offset holds")
    else:
        u, offset, max_offset = None, 0.0, math.inf
        notes.append("the load has no shear across the pinch axis: no offset turns the object")
    exact = abs(p.F_n) <= 1e-9 * max(1.0, shear) and p.couple <= 1e-9 * max(1.0, shear)
    if not exact:
        notes.append(f"the load has a component along the pinch axis ({p.F_n:.3g} N) or "
                     f"tilts the object about it (pad shear couple {p.couple:.3g} N): "
                     "max_offset is an estimate")
    grip = p.grip_force(safety_factor, float(grasp.limits.min_normal))
    if grip > squeeze:
        notes.append(f"the grip force for safety factor {safety_factor:g} ({grip:.3g} N) "
                     f"exceeds max_normal_force ({squeeze:g} N)")
    if grasp.J is not None and grasp.limits.joint_torque is not None and math.isfinite(alpha):
        tau = grasp.joint_torques(_forces(grasp, p, squeeze))
        over = np.abs(tau) > grasp.limits.joint_torque * (1.0 + 1e-9)
        if over.any():
            notes.append("the joint torque limits bind before max_normal_force: the "
                         "planner's alpha is higher than this section's")
    return GripperSection(
        contacts=[c.frame for c in grasp.contacts], axis=p.e.tolist(), width=p.width,
        squeeze=squeeze, alpha=alpha, torsion=abs(p.M_n), torsion_capacity=total,
        offset_axis=None if u is None else u.tolist(), offset=offset, max_offset=max_offset,
        safety_factor=safety_factor, grip_force=grip, criterion="linear", exact=exact,
        notes=notes)


def _forces(grasp, p: _Pinch, squeeze: float) -> np.ndarray:
    """The stacked contact forces (m,) of the closed form at the squeeze (joint-torque check):
    shears from equilibrium, torsion split in proportion to the pads' torsion capacities."""
    fn = p.normals(squeeze)
    total, _ = p.capacities(squeeze)
    out = np.zeros(grasp.m)
    F_t, e = p.F_t, p.e
    pm = 0.5 * (grasp.contacts[0].position + grasp.contacts[1].position)
    M = grasp.w_ext[3:] + np.cross(grasp.com - pm, grasp.w_ext[:3])
    D = 2.0 / p.width * np.cross(e, M - p.M_n * e)
    shears = ((-F_t - D) / 2.0, (-F_t + D) / 2.0)
    for i, (c, sl) in enumerate(zip(grasp.contacts, grasp.slices, strict=True)):
        f = np.zeros(c.dim)
        f[:2] = c.rotation[:, :2].T @ shears[i]
        f[2] = fn[i]
        if c.dim == 4 and total > 0:
            t = float(c.model.max_torsion(fn[i]))
            # m₀ n₀ + m₁ n₁ = −M_n e with n₀ = e, n₁ = −e: m₀ = −M_n t₀/T, m₁ = +M_n t₁/T
            f[3] = (-1.0 if i == 0 else 1.0) * p.M_n * t / total
        out[sl] = f
    return out


__all__ = ["MAX_MISALIGNMENT", "MAX_OPPOSITION_ANGLE", "SAFETY_FACTOR", "is_pinch", "pinch",
           "pinch_problem"]
