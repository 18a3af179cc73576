"""Local friction laws: the shear stress a patch element can carry at pressure p.

- :class:`Coulomb`: τ_max = μ p.
- :class:`PowerLaw`: τ_max = c p^β, the elastomer law of Cutkosky, Jourdain &
  Wright (1987), β = 2/3 by default; β = 0 is a constant interfacial shear
  strength τ_max = c.

Integrated over a patch of radius a with pressure p0·p̂(ρ/a), the total shear
capacity is f_max = 2π a² c p0^β ∫₀¹ p̂^β r dr. How it scales with the normal
force depends on the contact type (see :mod:`grasp_planner.mechanics.contact`):

==============  ===========  ======================  ===============
law             point        very_soft (a const.)    soft (Hertz a ∝ f_n^⅓)
==============  ===========  ======================  ===============
Coulomb         μ f_n        μ f_n                   μ f_n
power β         (undefined)  ∝ f_n^β                 ∝ f_n^((2+β)/3)
constant (β=0)  (undefined)  constant                ∝ f_n^(2/3)
==============  ===========  ======================  ===============
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from grasp_planner.errors import check_real
from grasp_planner.mechanics.pressure import PressureProfile


class FrictionLaw(ABC):
    """A local law τ_max(p) = c · p^β."""

    coefficient: float
    exponent: float

    def stress_shape(self, pressure: PressureProfile) -> PressureProfile:
        """The relative shear-limit profile τ̂(r) = p̂(r)^β the exact limit surface integrates."""
        if self.exponent == 1.0:
            return pressure
        return _power_shape(pressure, float(self.exponent))

    def patch_capacity(self, f_n, radius, pressure: PressureProfile) -> np.ndarray:
        """Total shear capacity f_max [N] of a patch of radius [m] carrying f_n [N] (any shape)."""
        f_n = np.asarray(f_n, dtype=float)
        radius = np.asarray(radius, dtype=float)
        area_scale = 2.0 * math.pi * radius**2
        p0 = np.divide(f_n, area_scale * pressure.moment(1), out=np.zeros_like(f_n * radius),
                       where=area_scale > 0)
        shape_integral = self.stress_shape(pressure).moment(1)
        p0_beta = np.clip(p0, 0.0, None) ** self.exponent
        return self.coefficient * area_scale * p0_beta * shape_integral

    @abstractmethod
    def describe(self) -> str:
        """A short human-readable form, e.g. ``mu=0.9``."""


@lru_cache(maxsize=256)
def _power_shape(pressure: PressureProfile, beta: float) -> PressureProfile:
    # one object per (profile, β): the profile's hash is its function's identity, so a
    # fresh lambda per call would defeat every cache keyed on it (moments, ζ, exact tables)
    def shape(r: np.ndarray) -> np.ndarray:
        p = pressure(r)
        return np.where(p > 0.0, np.abs(p) ** beta, 0.0)

    return PressureProfile(f"{pressure.name}^{beta:g}", shape)


@dataclass(frozen=True)
class Coulomb(FrictionLaw):
    """Coulomb friction τ_max = μ p; the total is μ f_n whatever the patch."""

    mu: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu", check_real("friction.mu", self.mu, 0, lo_open=True))

    @property
    def coefficient(self) -> float:  # type: ignore[override]
        return self.mu

    @property
    def exponent(self) -> float:  # type: ignore[override]
        return 1.0

    def describe(self) -> str:
        return f"mu={self.mu:g}"


@dataclass(frozen=True)
class PowerLaw(FrictionLaw):
    """Elastomer friction τ_max = c · p^β [Pa], c in Pa^(1−β); β = 0 is constant shear strength."""

    coefficient: float
    exponent: float = 2.0 / 3.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "coefficient", check_real("friction.coefficient",
                                                           self.coefficient, 0, lo_open=True))
        object.__setattr__(self, "exponent", check_real("friction.exponent", self.exponent,
                                                        0.0, 1.0))

    def describe(self) -> str:
        return f"c={self.coefficient:g}, beta={self.exponent:g}"
