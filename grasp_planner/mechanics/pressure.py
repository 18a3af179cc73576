"""Pressure distributions over a circular contact patch of radius a.

A profile is the relative pressure p̂(r), r = ρ/a ∈ [0, 1], with the absolute
pressure p(ρ) = p0 · p̂(ρ/a). Its radial moments M_k = ∫₀¹ p̂(r) r^k dr give
the normal force f_n = 2π a² p0 M_1.

- ``"uniform"``: p̂ = 1 (flat, very soft pad);
- ``"hertz"``: p̂ = √(1 − r²) (elastic sphere on a rigid flat);
- a number k: the Xydas–Kao family p̂ = (1 − r^k)^(1/k) (k = 2 is Hertz, k → ∞ uniform);
- a callable ``f(r)`` accepting a numpy array of r ∈ [0, 1].
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Union

import numpy as np

from grasp_planner.errors import InputError

PressureSpec = Union[str, float, int, Callable[[np.ndarray], np.ndarray], "PressureProfile"]


@dataclass(frozen=True)
class PressureProfile:
    """A relative pressure profile p̂(r) on the unit disc; hashable so results can be cached."""

    name: str
    function: Callable[[np.ndarray], np.ndarray]
    exponent: float | None = None  # Xydas–Kao k; inf for uniform, 2 for Hertz

    def __call__(self, r: np.ndarray) -> np.ndarray:
        """Relative pressure at r = ρ/a, same shape as ``r``."""
        return np.asarray(self.function(np.asarray(r, dtype=float)), dtype=float)

    def moment(self, k: float) -> float:
        """M_k = ∫₀¹ p̂(r) r^k dr."""
        return _moment(self, float(k))


@lru_cache(maxsize=256)
def _moment(profile: PressureProfile, k: float) -> float:
    """M_k in closed form for the named profiles, by quadrature for any other.

    Xydas–Kao, p̂ = (1 − r^n)^(1/n): with u = r^n, M_k = (1/n) B((k + 1)/n, 1 + 1/n)
    (Hertz: n = 2); uniform (n → ∞): 1/(k + 1).
    """
    n = profile.exponent
    if n is not None and profile.function in _NAMED:
        if math.isinf(n):
            return 1.0 / (k + 1.0)
        a, b = (k + 1.0) / n, 1.0 + 1.0 / n
        return math.exp(math.lgamma(a) + math.lgamma(b) - math.lgamma(a + b)) / n
    return quadrature_moment(profile, k)


def quadrature_moment(profile: PressureProfile, k: float) -> float:
    """M_k = ∫₀¹ p̂(r) r^k dr by adaptive quadrature (scipy), for any profile."""
    from scipy import integrate

    value, _ = integrate.quad(lambda r: float(profile(np.array(r))) * r**k, 0.0, 1.0, limit=200)
    return value


def _uniform(r: np.ndarray) -> np.ndarray:
    return np.ones_like(r)


def _hertz(r: np.ndarray) -> np.ndarray:
    return np.sqrt(np.clip(1.0 - r * r, 0.0, None))


UNIFORM = PressureProfile("uniform", _uniform, float("inf"))
HERTZ = PressureProfile("hertz", _hertz, 2.0)
#: the profile functions whose exponent really is their Xydas–Kao k (closed-form moments)
_NAMED: set[Callable] = {_uniform, _hertz}


@lru_cache(maxsize=64)
def xydas_kao(k: float) -> PressureProfile:
    """The Xydas–Kao profile (1 − r^k)^(1/k), k > 0."""
    if not k > 0:
        raise InputError(f"pressure: Xydas-Kao exponent must be > 0 (got {k})")

    def shape(r: np.ndarray) -> np.ndarray:
        return np.clip(1.0 - r**k, 0.0, None) ** (1.0 / k)

    profile = PressureProfile(f"xydas_kao(k={k:g})", shape, float(k))
    _NAMED.add(shape)
    return profile


def as_profile(spec: PressureSpec) -> PressureProfile:
    """Turn ``"uniform"``, ``"hertz"``, a number k or a callable into a :class:`PressureProfile`."""
    if isinstance(spec, PressureProfile):
        return spec
    if isinstance(spec, str):
        key = spec.strip().lower()
        if key == "uniform":
            return UNIFORM
        if key == "hertz":
            return HERTZ
        raise InputError(f"pressure: unknown distribution {spec!r}; use 'uniform', 'hertz', "
                         "a Xydas-Kao exponent k or a callable")
    if isinstance(spec, bool):
        raise InputError(f"pressure: expected a name, a number or a callable (got {spec!r})")
    if isinstance(spec, int | float):
        return xydas_kao(float(spec))
    if callable(spec):
        return PressureProfile(getattr(spec, "__name__", "custom"), spec)
    raise InputError(f"pressure: expected a name, a number or a callable (got {spec!r})")
