"""MuJoCo contact parameters from this project's contact models (no MuJoCo import needed).

MuJoCo's frictional contact with ``condim = 4`` has a coefficient per frictional
dimension, ``friction = "μ μ_spin μ_roll"`` (a ``<pair>`` takes five: μ, μ, μ_spin,
μ_roll, μ_roll). Its elliptic friction cone is

    (‖f_t‖ / (μ f_n))² + (m_n / (μ_spin f_n))² ≤ 1,

i.e. this project's ``ellipse`` limit surface with shear capacity f_max = μ f_n and
torsion capacity m_max = μ_spin f_n. Matching the torsion capacity of the patch model
at the planned normal force f_n,

    μ_spin = m_max / f_n = μ / A(f_n) = ζ μ a(f_n)       [m],

with A = 1/(ζ a) the torsion–shear ratio, a the patch radius and ζ = m_max/(f_max a)
(3π/16 for Hertz pressure, 2/3 for uniform). μ here is the effective coefficient
f_max/f_n at the planned f_n (μ itself for Coulomb friction). The pyramidal cone with
the same coefficients is |f_1|/μ + |f_2|/μ + |m_n|/μ_spin ≤ f_n: the linear criterion
with the 1-norm of the tangential force (inside the linear model by up to √2 along
the diagonals). μ_spin is frozen at the planned f_n: MuJoCo does not grow the patch
with the load as the Hertz model does (a ∝ f_n^⅓).

A point contact gets ``condim = 3`` (no torsion). μ_roll = 0: the project does not
model rolling resistance (it does not enter a condim-4 contact anyway).

**Per-contact normal stiffness** (:func:`pad_solref`). MuJoCo's soft contact solves, per
constraint row, (A + R) f = a_ref − a₀ with a_ref = −b v − k d r, R = (1 − d)/d · Â (Â the
row's ``efc_diagApprox``: the two bodies' translational ``body_invweight0`` for a normal
row), d the impedance of ``solimp`` and, for a direct ``solref`` = (−s, −c), k = s/d_max²,
b = c/d_max. At rest (A f = −a₀) this leaves R f = −k d r: with a constant impedance
(``solimp`` d₀ = d_width = d) the normal row is a linear spring of stiffness

    k_N = f_n / (−r) = k d / R = s / ((1 − d) Â)      [N/m],

so the pad's normal stiffness k_n (:mod:`grasp_planner.mechanics.pad`, its tangent at the planned
f_n, the one the disturbance prediction S δw uses) is s = k_n (1 − d) Â. The frictional
rows have no position residual (r = 0): MuJoCo has no tangential or torsional spring to
set, and one damping b for every direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: DexGraspBench's torsional coefficient for every Allegro contact [m]
DEXGRASPBENCH_SPIN = 0.02


@dataclass(frozen=True)
class ContactParams:
    """MuJoCo parameters of one contact, from the planned force.

    ``condim`` 3 or 4; ``mu`` [-]; ``mu_spin`` [m] (0 for a point contact); ``fn`` the
    planned normal force [N]; ``A`` [1/m] (inf for a point contact); ``radius`` the pad
    sphere's radius [m]; ``patch_radius`` a(f_n) [m].
    """

    frame: str
    condim: int
    mu: float
    mu_spin: float
    fn: float
    A: float
    radius: float
    patch_radius: float

    @property
    def friction(self) -> list[float]:
        """The five friction numbers of a MuJoCo ``<pair>``: μ, μ, μ_spin, μ_roll, μ_roll."""
        return [self.mu, self.mu, self.mu_spin, 0.0, 0.0]

    @property
    def max_torsion(self) -> float:
        """MuJoCo's largest torque about the normal at the planned force, μ_spin f_n [N·m]."""
        return self.mu_spin * self.fn


#: fingertip sphere radius for contact models without one (point, very_soft) [m]
DEFAULT_PAD_RADIUS = 0.012


def pad_radius(model) -> float:
    """Radius [m] of the sphere that stands for this contact's fingertip in MuJoCo.

    The soft model's own fingertip radius R; a very-soft flat pad or a point contact gets
    a sphere of :data:`DEFAULT_PAD_RADIUS` (MuJoCo then makes one contact point, whose
    torsion capacity μ_spin f_n carries the pad's patch).
    """
    return float(getattr(model, "fingertip_radius", DEFAULT_PAD_RADIUS))


def contact_params(grasp, forces, spin: float | None = None) -> list[ContactParams]:
    """Per contact the MuJoCo parameters at the planned ``forces`` (m,) [N, N·m].

    ``spin``: None matches μ_spin = μ / A(f_n) per contact (module docstring); a number
    [m] uses that torsional coefficient everywhere (DexGraspBench: 0.02).
    """
    forces = np.asarray(forces, dtype=float)
    out = []
    for c, sl in zip(grasp.contacts, grasp.slices, strict=True):
        m = c.model
        fn = float(forces[sl][2])
        mu = float(m.max_shear(fn)) / fn if fn > 0 else float(m.capacity_law()[0])
        if m.has_torsion:
            A = float(m.torsion_shear_ratio(fn))
            mu_spin = mu / A if spin is None else float(spin)
            condim = 4
        else:
            A, mu_spin, condim = float("inf"), 0.0, 3
        out.append(ContactParams(c.frame, condim, mu, mu_spin, fn, A, pad_radius(m),
                                 float(m.patch_radius(fn))))
    return out


def pad_solref(k_n: float, diag_approx: float, impedance: float,
               damping: float) -> tuple[list[float], list[float]]:
    """(solref, solimp) of a MuJoCo ``<pair>`` whose normal row is a spring of ``k_n`` [N/m].

    ``diag_approx`` Â [1/kg]: the normal row's ``efc_diagApprox`` (the sum of the two
    bodies' translational ``body_invweight0``); ``impedance`` d in (0, 1), held constant
    (solimp d₀ = d_width = d); ``damping`` b [1/s] of the reference acceleration.
    Returns solref = (−k_n (1 − d) Â, −b d) and solimp = (d, d, 0.001, 0.5, 2) (module
    docstring: k_N = s / ((1 − d) Â)).
    """
    if not (k_n > 0 and diag_approx > 0 and 0 < impedance < 1 and damping > 0):
        raise ValueError(f"pad_solref: needs k_n, diag_approx, damping > 0 and impedance in "
                         f"(0, 1) (got {k_n}, {diag_approx}, {impedance}, {damping})")
    d = float(impedance)
    return ([-float(k_n) * (1.0 - d) * float(diag_approx), -float(damping) * d],
            [d, d, 0.001, 0.5, 2.0])


__all__ = ["DEFAULT_PAD_RADIUS", "DEXGRASPBENCH_SPIN", "ContactParams", "contact_params",
           "pad_radius", "pad_solref"]
