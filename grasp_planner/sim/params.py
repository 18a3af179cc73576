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


__all__ = ["DEFAULT_PAD_RADIUS", "DEXGRASPBENCH_SPIN", "ContactParams", "contact_params",
           "pad_radius"]
