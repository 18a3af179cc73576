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
  patch for every instantaneous centre of rotation (see :func:`exact_curve`, whose
  y is m_n / (f_max a), so y / ζ is this plane's y; m_max = ζ f_max a).

Polyhedral models also give facets (c_k, d_k) with the set {c_k x + d_k y ≤ 1};
the exact curve gives a polygonal *inner* approximation, so a force that
satisfies the facets satisfies the exact criterion.

ζ = :func:`max_torsion_ratio` (uniform 2/3, Hertz 3π/16), A = :func:`linear_A` = 1/(ζ a);
:func:`linear_gap` and :func:`ellipse_overestimate` measure how far the linear and
ellipse models are from the exact curve (linear: inside by up to 0.229 for uniform
pressure; ellipse: outside by up to 7.0 %, i.e. not conservative).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from grasp_planner.errors import InputError, check_array, check_choice, check_int
from grasp_planner.mechanics.friction import Coulomb, FrictionLaw
from grasp_planner.mechanics.pressure import PressureProfile, PressureSpec, as_profile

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
    return 2.0 / check_array("radius", radius, finite=False)


def linear_A(pressure: PressureSpec, radius, friction: FrictionLaw | None = None) -> np.ndarray:
    """A = f_max / m_max = 1 / (ζ a) [1/m]: the line through both intercepts of the exact curve."""
    return 1.0 / (max_torsion_ratio(pressure, friction) * check_array("radius", radius,
                                                                      finite=False))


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
        """Rows (c_k, d_k), shape (K, 2), of the set {c_k x + d_k y ≤ 1}; None if not polyhedral."""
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
        # A loop over the few facets beats a reduction over a short trailing axis.
        out = self._facets[0, 0] * x + self._facets[0, 1] * y
        for c, d in self._facets[1:]:
            out = np.maximum(out, c * x + d * y)
        return out

    def gauge_gradient(self, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        c, d = self._facets[:, 0], self._facets[:, 1]
        k = np.argmax(c * x[..., None] + d * y[..., None], axis=-1)
        return c[k], d[k]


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


# --- the exact curve ------------------------------------------------------------------------

def _tanh_sinh(h: float = 1.0 / 8.0, kmax: int = 25) -> tuple[np.ndarray, np.ndarray]:
    """Nodes q ∈ (0, 1) and weights of the tanh-sinh rule for ∫₀¹ (2 kmax + 1 points).

    Double-exponential clustering at both ends integrates the √(1 − ρ) edge of Hertz-type
    profiles and the (1 − t²) log(1 − t²) kink at ρ = d to ~1e-14 with 51 points.
    """
    k = np.arange(-kmax, kmax + 1) * h
    s = 0.5 * np.pi * np.sinh(k)
    q = 1.0 / (1.0 + np.exp(-2.0 * s))  # (1 + tanh s) / 2 without cancellation near 0
    w = 0.25 * np.pi * h * np.cosh(k) / np.cosh(s) ** 2
    return q, w


_Q, _W = _tanh_sinh()


def _assoc_b(t: np.ndarray) -> np.ndarray:
    """B(t²) = (E − (1 − t²) K) / t² = ((1 − t²)/3) R_D(0, 1, 1 − t²), t ∈ [0, 1].

    Carlson's form has no cancellation at small t (B(0) = π/4); B(1) = 1.
    """
    from scipy import special  # only the exact curve needs it
    p = np.maximum((1.0 - t) * (1.0 + t), 1e-300)
    return p / 3.0 * special.elliprd(0.0, 1.0, p)


def _exact_xy(stress: PressureProfile, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) = (f, m) / (2π M₁) of the shear-limit profile ``stress`` for COR distances d (n,).

    With the angular integrals done in closed form (Landen's transformation of the
    4K/(ρ+d), 4(ρ+d)E pair), per unit angle-integrated area ρ dρ:

        ρ < d, t = ρ/d:  ∫ (d − ρ cos φ)/R dφ = 4 E(t²),    ∫ (ρ² − dρ cos φ)/R dφ = 4ρ t B(t²)
        ρ > d, t = d/ρ:  ∫ (d − ρ cos φ)/R dφ = 4 t B(t²),  ∫ (ρ² − dρ cos φ)/R dφ = 4ρ E(t²)

    so f = ∫₀¹ τ̂ ρ (...) dρ, split at ρ = d, each piece by tanh-sinh. No term is a
    difference of large numbers, so d → 0 and d → ∞ (and d = 0, ∞ exactly) are accurate.
    """
    from scipy import special
    d = d[:, None]
    f = np.zeros(d.shape[0])
    m = np.zeros(d.shape[0])
    inner = np.flatnonzero(d[:, 0] > 0)  # ρ ∈ (0, min(d, 1)): ρ < d
    if inner.size:
        di = d[inner]
        span = np.minimum(di, 1.0)
        rho = span * _Q
        t = rho / di
        weight = stress(rho) * rho * (span * _W)
        f[inner] = 4.0 * np.sum(weight * special.ellipe(t * t), axis=1)
        m[inner] = 4.0 * np.sum(weight * rho * t * _assoc_b(t), axis=1)
    outer = np.flatnonzero(d[:, 0] < 1)  # ρ ∈ (d, 1): ρ > d
    if outer.size:
        do = d[outer]
        rho = do + (1.0 - do) * _Q
        t = do / rho
        weight = stress(rho) * rho * ((1.0 - do) * _W)
        f[outer] += 4.0 * np.sum(weight * t * _assoc_b(t), axis=1)
        m[outer] += 4.0 * np.sum(weight * rho * special.ellipe(t * t), axis=1)
    # f_max = 2π M₁ with the same rule, so that x(∞) = 1 to rounding
    f_max = 2.0 * np.pi * float(np.sum(stress(_Q) * _Q * _W))
    return f / f_max, m / f_max


def exact_curve(pressure: PressureSpec, cor_distance, friction: FrictionLaw | None = None):
    """Exact limit curve (x, y) = (f_t / f_max, m_n / (f_max a)) for COR distances d.

    The patch (radius a, lengths below in units of a) slips rigidly about an
    instantaneous centre of rotation c = (d, 0); each element carries its shear limit
    τ̂(ρ) = ``friction.stress_shape(pressure)`` against its slip velocity, so with
    R² = ρ² + d² − 2ρd cos φ:

        f(d) = ∫∫ τ̂ (ρ cos φ − d)/R dA   (magnitude),   m(d) = ∫∫ τ̂ (ρ² − dρ cos φ)/R dA,

    normalised by f_max = ∫∫ τ̂ dA. d = 0 is pure torsion, (0, ζ); d = ∞ pure shear, (1, 0).
    Note y(0) = ζ: divide y by :func:`max_torsion_ratio` for the y of a :class:`LimitSurface`.
    The curve's outward normal at d is (d, 1) in (x, y) (maximum dissipation).

    ``cor_distance``: d ≥ 0, any shape (np.inf allowed); returns x, y of that shape
    (relative accuracy ~1e-13; 200 points take a few ms).
    """
    d = check_array("cor_distance", cor_distance, finite=False)
    bad = d[~(d >= 0)]
    if bad.size:
        raise InputError(f"cor_distance: must be >= 0 (in patch radii), got {bad[0]}")
    x, y = _exact_xy(_stress_profile(pressure, friction), d.ravel())
    return x.reshape(d.shape), y.reshape(d.shape)


def _cot(angle: np.ndarray) -> np.ndarray:
    """cot on [0, π/2] with cot 0 = inf and cot(π/2) = 0 exactly."""
    angle = np.asarray(angle, dtype=float)
    with np.errstate(divide="ignore"):
        out = np.cos(angle) / np.sin(angle)
    return np.where(angle >= 0.5 * np.pi, 0.0, out)


class _Table(NamedTuple):
    """The exact curve sampled at near-equal polar angles θ (ascending, from (1, 0) to (0, 1))."""

    d: np.ndarray      # COR distance [a], descending from inf to 0
    x: np.ndarray      # f_t / f_max
    y: np.ndarray      # m_n / m_max
    theta: np.ndarray  # polar angle of (x, y)
    normal: np.ndarray  # angle of the outward normal (d, ζ)
    g: np.ndarray      # gauge on the unit ray at θ: 1 / radius
    dg: np.ndarray     # dg/dθ = g tan(normal − θ)


_TABLE_SIZE = 1025


@lru_cache(maxsize=64)
def _curve_table(stress: PressureProfile) -> _Table:
    zeta = _zeta(stress)
    # a coarse pass to learn θ(d), then d at equal θ (d = ζ cot ν with ν the normal angle)
    nu = np.linspace(0.0, 0.5 * np.pi, 257)
    x, y = _exact_xy(stress, zeta * _cot(nu))
    nu = np.interp(np.linspace(0.0, 0.5 * np.pi, _TABLE_SIZE), np.arctan2(y / zeta, x), nu)
    d = zeta * _cot(nu)
    x, y = _exact_xy(stress, d)
    y = y / zeta
    theta = np.arctan2(y, x)
    if not np.all(np.diff(theta) > 0):
        raise InputError(f"pressure: the exact limit curve of {stress.name!r} is not "
                         "star-shaped about the origin (is the profile non-negative?)")
    normal = np.arctan2(zeta, d)
    g = 1.0 / np.hypot(x, y)
    return _Table(d, x, y, theta, normal, g, g * np.tan(normal - theta))


def _hermite(t, h, g0, g1, dg0, dg1, derivative: bool = False):
    """The cubic Hermite interpolant of g on cells of width h, at t ∈ [0, 1] within each cell.

    From the end values g0, g1 and slopes dg0, dg1 (per unit θ): with s = h · dg,
    g = g0 + s0 t + a2 t² + a3 t³, a2 = 3 (g1 − g0) − 2 s0 − s1, a3 = 2 (g0 − g1) + s0 + s1.
    Returns (g, dg/dθ), the derivative None unless asked for.
    """
    s0, s1 = h * dg0, h * dg1
    a2 = 3.0 * (g1 - g0) - 2.0 * s0 - s1
    a3 = 2.0 * (g0 - g1) + s0 + s1
    g = g0 + t * (s0 + t * (a2 + t * a3))
    return g, ((s0 + t * (2.0 * a2 + 3.0 * t * a3)) / h if derivative else None)


class CurveExtremum(NamedTuple):
    """Where a simple model departs most from the exact curve."""

    value: float  # the departure (see the function that returns it)
    angle: float  # polar angle θ [rad] in the normalised plane where it happens


#: cells of the uniform θ grid on which ExactSurface.gauge evaluates its interpolant
_UNIFORM_CELLS = 8192


class ExactSurface(LimitSurface):
    """The exact quasi-elliptical curve of a shear-limit profile, in normalised coordinates.

    y = |m_n| / m_max with m_max = ζ f_max a, so the intercepts are (1, 0) and (0, 1).
    The gauge is a cubic Hermite interpolation of 1/radius(θ) over a 1025-point table of
    :func:`exact_curve` (slopes from the exact normal (d, ζ)); its gradient is the
    interpolant's derivative (error ~1e-12 and ~1e-9). ``facets()``: ``n_facets`` chords
    between points of the curve from (1, 0) to (0, 1), spaced so that every chord's sagitta is
    about equal (equal ∫ √κ ds); their polygon lies inside the curve (an inner approximation:
    a load satisfying every facet satisfies the exact criterion); its gap shrinks as 1/n².
    """

    name = "exact"

    def __init__(self, pressure: PressureSpec = "uniform", friction: FrictionLaw | None = None,
                 n_facets: int = 16):
        self.n_facets = check_int("n_facets", n_facets, 1, MAX_FACETS)
        self.pressure = as_profile(pressure)
        self.friction = friction or _COULOMB
        self._stress = self.friction.stress_shape(self.pressure)
        self.zeta = _zeta(self._stress)
        self._table = _curve_table(self._stress)
        self._facets = self._chords()
        # The Hermite interpolant resampled on a uniform grid in θ: gauge() then finds a
        # sample's cell by one multiplication instead of a binary search (10x faster).
        grid = np.linspace(0.0, 0.5 * np.pi, _UNIFORM_CELLS + 1)
        g, dg = self._unit_gauge(grid)
        self._uniform = (grid[1] - grid[0], g, dg)

    def _points(self, normal_angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact curve points (x, y) where the outward normal has angle ν: d = ζ cot ν."""
        x, y = _exact_xy(self._stress, self.zeta * _cot(normal_angle))
        return x, y / self.zeta

    def _chords(self) -> np.ndarray:
        tab = self._table
        # the sagitta of a chord over arc s is κ s²/8, so equal ∫ √κ ds = Σ √(Δν Δs) per chord
        # makes the gaps about equal; κ ds = dν
        step = np.sqrt(np.hypot(np.diff(tab.x), np.diff(tab.y)) * np.diff(tab.normal))
        measure = np.concatenate([[0.0], np.cumsum(step)])
        nu = np.interp(np.linspace(0.0, measure[-1], self.n_facets + 1), measure, tab.normal)
        x, y = self._points(nu)
        x[0], y[0], x[-1], y[-1] = 1.0, 0.0, 0.0, 1.0  # the intercepts, by definition
        det = x[:-1] * y[1:] - x[1:] * y[:-1]
        return np.column_stack([(y[1:] - y[:-1]) / det, (x[:-1] - x[1:]) / det])

    def facets(self) -> np.ndarray:
        return self._facets

    def boundary(self, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
        """n points of the exact curve (from :func:`exact_curve`) at about equal polar angles."""
        tab = self._table
        return self._points(np.interp(np.linspace(0.0, 0.5 * np.pi, n), tab.theta, tab.normal))

    def _unit_gauge(self, theta: np.ndarray, derivative: bool = True):
        """(g, dg/dθ) of the Hermite interpolant at polar angles θ ∈ [0, π/2] (dg None if not
        asked for)."""
        tab = self._table
        i = np.clip(np.searchsorted(tab.theta, theta, side="right") - 1, 0, tab.theta.size - 2)
        h = tab.theta[i + 1] - tab.theta[i]
        return _hermite((theta - tab.theta[i]) / h, h, tab.g[i], tab.g[i + 1], tab.dg[i],
                        tab.dg[i + 1], derivative)

    def gauge(self, x, y) -> np.ndarray:
        x, y = np.broadcast_arrays(np.abs(np.asarray(x, float)), np.abs(np.asarray(y, float)))
        h, g_nodes, dg_nodes = self._uniform
        u = np.arctan2(y, x) / h
        i = np.minimum(u.astype(np.intp), _UNIFORM_CELLS - 1)
        g, _ = _hermite(u - i, h, g_nodes[i], g_nodes[i + 1], dg_nodes[i], dg_nodes[i + 1])
        # sqrt(x² + y²) rather than hypot: loads are O(1) here and hypot's scaling costs 3x
        return np.sqrt(x * x + y * y) * g

    def gauge_gradient(self, x, y):
        """∇α = (g cos θ − g' sin θ, g sin θ + g' cos θ): constant along rays, ∇α·(x, y) = α."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        theta = np.arctan2(np.abs(y), np.abs(x))
        g, dg = self._unit_gauge(theta)
        c, s = np.cos(theta), np.sin(theta)
        return (np.copysign(g * c - dg * s, x), np.copysign(g * s + dg * c, y))


def ellipse_overestimate(pressure: PressureSpec = "uniform",
                         friction: FrictionLaw | None = None) -> CurveExtremum:
    """Largest relative excess of the ellipse's radius over the exact curve's, max_θ (1/r(θ) − 1).

    In the normalised plane the ellipse is the unit circle, so this is how much load the
    ellipse model allows beyond the exact limit (> 0: the ellipse is not conservative).
    The extremum is where the exact curve's normal (d, ζ) is radial, d·y = ζ·x, found by
    root bracketing on :func:`exact_curve`.
    """
    return _ellipse_overestimate(_stress_profile(pressure, friction))


def _point(stress: PressureProfile, d: float) -> tuple[float, float]:
    """One exact point (x, y = m_n / m_max) at COR distance d."""
    x, y = _exact_xy(stress, np.array([d], dtype=float))
    return float(x[0]), float(y[0]) / _zeta(stress)


@lru_cache(maxsize=64)
def _ellipse_overestimate(stress: PressureProfile) -> CurveExtremum:
    from scipy import optimize
    tab, zeta = _curve_table(stress), _zeta(stress)
    i = int(np.argmax(tab.g))
    x, y = float(tab.x[i]), float(tab.y[i])
    if 0 < i < tab.d.size - 1:
        def radial(d: float) -> float:
            x, y = _point(stress, d)
            return d * y - zeta * x

        lo, hi = float(tab.d[i + 1]), float(tab.d[i - 1])
        if radial(lo) * radial(hi) < 0:
            d = optimize.brentq(radial, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps)
            x, y = _point(stress, d)
    return CurveExtremum(1.0 / float(np.hypot(x, y)) - 1.0, float(np.arctan2(y, x)))


def linear_gap(pressure: PressureSpec = "uniform",
               friction: FrictionLaw | None = None) -> CurveExtremum:
    """Largest distance from the linear line x + y = 1 out to the exact curve (normalised plane).

    How conservative the linear criterion is. The farthest point is where the exact
    curve's normal (d, ζ) is parallel to (1, 1), i.e. at d = ζ: value = (x + y − 1)/√2 there.
    """
    stress = _stress_profile(pressure, friction)
    x, y = _point(stress, _zeta(stress))
    return CurveExtremum((x + y - 1.0) / math.sqrt(2.0), math.atan2(y, x))


MODELS = ("linear", "ellipse", "exact", "box")
#: the most facets of the ``exact`` surface's inner polygon: its gap to the curve shrinks as
#: 1/n² (16 facets: ~1e-3), and each facet is a row per contact of every force program
MAX_FACETS = 1024
_SIMPLE = {"box": BoxSurface(), "linear": LinearSurface(), "ellipse": EllipseSurface()}


def get_surface(name: str, pressure: PressureSpec = "uniform",
                friction: FrictionLaw | None = None, n_facets: int = 16) -> LimitSurface:
    """The limit surface ``name`` (one of :data:`MODELS`) for a patch's pressure and friction."""
    check_choice("limit-surface model", name, MODELS)
    if name in _SIMPLE:
        return _SIMPLE[name]
    return _exact_surface(as_profile(pressure), friction or _COULOMB,
                          check_int("n_facets", n_facets, 1, MAX_FACETS))


@lru_cache(maxsize=64)
def _exact_surface(pressure: PressureProfile, friction: FrictionLaw, n_facets: int) -> ExactSurface:
    return ExactSurface(pressure, friction, n_facets)


__all__ = ["LimitSurface", "BoxSurface", "LinearSurface", "EllipseSurface", "ExactSurface",
           "CurveExtremum", "MODELS", "get_surface", "exact_curve", "max_torsion_ratio",
           "linear_A", "paper_A", "ellipse_overestimate", "linear_gap"]
