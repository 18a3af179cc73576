"""Limit surfaces of a soft contact in the (‖f_t‖, |m_n|) plane.

Coordinates are normalised by the contact's capacities at its normal force:
x = ‖f_t‖ / f_max, y = |m_n| / m_max, so every model has intercepts (1, 0)
and (0, 1). A model is a convex set containing the origin; its gauge

    α(x, y) = min {s > 0 : (x, y) / s inside}

is the factor by which the tangential load would have to be scaled to reach the
boundary (Howe, Kao & Cutkosky's eq. 3 for the linear model: α = x + y).

- ``box``:     max(x, y) ≤ 1 (torsion and shear independent);
- ``linear``:  x + y ≤ 1, i.e. ‖f_t‖ + A|m_n| ≤ f_max (eq. 1; conservative);
- ``ellipse``: x² + y² ≤ 1;
- ``exact``:   the curve obtained by integrating the local shear limit over the
  patch for every instantaneous centre of rotation (see :func:`exact_curve`).

Polyhedral models also give facets (c_k, d_k) with the set {c_k x + d_k y ≤ 1};
the exact curve gives a polygonal *inner* approximation, so a force that
satisfies the facets satisfies the exact criterion.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import lru_cache

import numpy as np

from .errors import UnknownNameError
from .friction import Coulomb, FrictionLaw
from .pressure import PressureProfile, PressureSpec, as_profile

_COULOMB = Coulomb(1.0)


def _stress_profile(pressure: PressureSpec, friction: FrictionLaw | None) -> PressureProfile:
    return (friction or _COULOMB).stress_shape(as_profile(pressure))


def max_torsion_ratio(pressure: PressureSpec, friction: FrictionLaw | None = None) -> float:
    """ζ with m_max = ζ · f_max · a: ζ = ∫₀¹ τ̂ r² dr / ∫₀¹ τ̂ r dr for the shear-limit profile τ̂.

    ``pressure``: ``"uniform"`` (ζ = 2/3), ``"hertz"`` (ζ = 3π/16), a Xydas–Kao
    exponent k, or a callable p̂(r); ``friction`` defaults to Coulomb (τ̂ = p̂).
    """
    return _zeta(_stress_profile(pressure, friction))


@lru_cache(maxsize=256)
def _zeta(stress: PressureProfile) -> float:
    return stress.moment(2) / stress.moment(1)


def paper_A(radius) -> np.ndarray:
    """Howe–Kao–Cutkosky's approximation A ≈ 2 / r [1/m] for a patch of radius r [m]."""
    return 2.0 / np.asarray(radius, dtype=float)


def linear_A(pressure: PressureSpec, radius, friction: FrictionLaw | None = None) -> np.ndarray:
    """A = f_max / m_max = 1 / (ζ a) [1/m]: the linear fit through both intercepts of the exact curve."""
    return 1.0 / (max_torsion_ratio(pressure, friction) * np.asarray(radius, dtype=float))


class LimitSurface(ABC):
    """A convex limit set in normalised coordinates (x, y) = (‖f_t‖/f_max, |m_n|/m_max)."""

    name: str

    @abstractmethod
    def gauge(self, x, y) -> np.ndarray:
        """α(x, y) ≥ 0, positively homogeneous; broadcasts over x, y ≥ 0."""

    @abstractmethod
    def gauge_gradient(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """(∂α/∂x, ∂α/∂y), same broadcast shape (a subgradient at kinks)."""

    def facets(self) -> np.ndarray | None:
        """Rows (c_k, d_k), shape (K, 2), with the set {c_k x + d_k y ≤ 1}; None if not polyhedral."""
        return None

    def boundary(self, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
        """n points (x, y) of the boundary from (1, 0) to (0, 1)."""
        theta = np.linspace(0.0, np.pi / 2, n)
        c, s = np.cos(theta), np.sin(theta)
        g = self.gauge(c, s)
        return c / g, s / g

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name}>"


class _Polyhedral(LimitSurface):
    _facets: np.ndarray

    def facets(self) -> np.ndarray:
        return self._facets

    def gauge(self, x, y) -> np.ndarray:
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        c, d = self._facets[:, 0], self._facets[:, 1]
        return np.max(c * x[..., None] + d * y[..., None], axis=-1)

    def gauge_gradient(self, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        k = np.argmax(self._facets[:, 0] * x[..., None] + self._facets[:, 1] * y[..., None], axis=-1)
        return self._facets[k, 0], self._facets[k, 1]


class BoxSurface(_Polyhedral):
    """Independent limits: ‖f_t‖ ≤ f_max and |m_n| ≤ m_max."""

    name = "box"
    _facets = np.array([[1.0, 0.0], [0.0, 1.0]])


class LinearSurface(_Polyhedral):
    """Howe–Kao–Cutkosky's linear criterion ‖f_t‖/f_max + |m_n|/m_max ≤ 1."""

    name = "linear"
    _facets = np.array([[1.0, 1.0]])


class EllipseSurface(LimitSurface):
    """(‖f_t‖/f_max)² + (m_n/m_max)² ≤ 1: one second-order cone."""

    name = "ellipse"

    def gauge(self, x, y) -> np.ndarray:
        return np.hypot(x, y)

    def gauge_gradient(self, x, y):
        r = np.hypot(x, y)
        safe = np.where(r > 0, r, 1.0)
        return np.where(r > 0, x / safe, 1.0), np.where(r > 0, y / safe, 0.0)


def exact_curve(pressure: PressureSpec, cor_distance, friction: FrictionLaw | None = None):
    """Exact limit curve; see the module docstring (implemented in issue #2)."""
    raise NotImplementedError


class ExactSurface(LimitSurface):
    """The exact quasi-elliptical curve of a shear-limit profile (implemented in issue #2)."""

    name = "exact"

    def __init__(self, pressure: PressureSpec = "uniform", friction: FrictionLaw | None = None,
                 n_facets: int = 16):
        raise NotImplementedError

    def gauge(self, x, y) -> np.ndarray:
        raise NotImplementedError

    def gauge_gradient(self, x, y):
        raise NotImplementedError


MODELS = ("linear", "ellipse", "exact", "box")
_SIMPLE = {"box": BoxSurface(), "linear": LinearSurface(), "ellipse": EllipseSurface()}


def get_surface(name: str, pressure: PressureSpec = "uniform",
                friction: FrictionLaw | None = None, n_facets: int = 16) -> LimitSurface:
    """The limit surface ``name`` (one of :data:`MODELS`) for a patch's pressure and friction law."""
    if name in _SIMPLE:
        return _SIMPLE[name]
    if name == "exact":
        return _exact_surface(as_profile(pressure), friction or _COULOMB, n_facets)
    raise UnknownNameError("limit-surface model", name, MODELS)


@lru_cache(maxsize=64)
def _exact_surface(pressure: PressureProfile, friction: FrictionLaw, n_facets: int) -> ExactSurface:
    return ExactSurface(pressure, friction, n_facets)
