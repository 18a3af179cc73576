"""Limit surfaces: closed forms, the exact curve against a brute-force 2-D quadrature,
asymptotics, convexity and the inner polygon."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate, special

from grasp_planner.errors import InputError, UnknownNameError
from grasp_planner.mechanics import limit_surface as ls
from grasp_planner.mechanics.friction import Coulomb, PowerLaw


def _cos_profile(r):
    return np.cos(0.5 * np.pi * np.clip(r, 0.0, 1.0))


# (pressure spec, friction, τ̂(r) written out independently of the package)
PROFILES = {
    "uniform": ("uniform", None, lambda r: 1.0),
    "hertz": ("hertz", None, lambda r: math.sqrt(max(1.0 - r * r, 0.0))),
    "k4": (4, None, lambda r: max(1.0 - r**4, 0.0) ** 0.25),
    "callable": (_cos_profile, None, lambda r: math.cos(0.5 * math.pi * r)),
    "hertz_power": ("hertz", PowerLaw(2.0, 2.0 / 3.0),
                    lambda r: max(1.0 - r * r, 0.0) ** (1.0 / 3.0)),
}


def xydas_kao_moment(k: float, j: int) -> float:
    """M_j = ∫₀¹ (1 − r^k)^(1/k) r^j dr = B((j+1)/k, 1 + 1/k) / k (substitute u = r^k)."""
    if math.isinf(k):
        return 1.0 / (j + 1)
    return special.beta((j + 1) / k, 1.0 + 1.0 / k) / k


def brute_force_curve(tau, d: float, tol: float = 1e-11) -> tuple[float, float]:
    """(x, y) by nested scalar quadrature of the 2-D integrals in polar coordinates.

    f = ∫∫ τ̂ (d − ρ cos φ)/R ρ dρ dφ, m = ∫∫ τ̂ ρ (ρ − d cos φ)/R ρ dρ dφ, over φ ∈ [0, π]
    twice by symmetry, both divided by f_max = 2π ∫ τ̂ ρ dρ.
    """

    def inner(rho: float, which: int) -> float:
        gap = abs(rho - d)

        def g(phi: float) -> float:
            c = math.cos(phi)
            big_r = math.sqrt(gap * gap + 2.0 * rho * d * (1.0 - c))
            if big_r == 0.0:
                return 0.0
            return (d - rho * c) / big_r if which == 0 else rho * (rho - d * c) / big_r

        # the slip direction turns over within ~|ρ − d|/d of φ = 0: split there
        knee = min(math.pi / 2, 4.0 * gap / d) if d > 0 else math.pi / 2
        return 2.0 * sum(integrate.quad(g, a, b, epsabs=1e-14, epsrel=tol, limit=200)[0]
                         for a, b in ((0.0, knee), (knee, math.pi)))

    cuts = [0.0, d, 1.0] if 0.0 < d < 1.0 else [0.0, 1.0]
    f, m = (sum(integrate.quad(lambda rho, w=which: tau(rho) * rho * inner(rho, w), a, b,
                               epsabs=1e-14, epsrel=tol, limit=200)[0]
                for a, b in zip(cuts[:-1], cuts[1:], strict=True))
            for which in (0, 1))
    f_max = 2.0 * math.pi * integrate.quad(lambda r: tau(r) * r, 0.0, 1.0, epsabs=1e-15,
                                           epsrel=1e-13)[0]
    return f / f_max, m / f_max


# --- the angular integrals the implementation reduces to ------------------------------------

@pytest.mark.parametrize("rho,d", [(0.3, 0.7), (0.7, 0.3), (0.5, 0.5001), (0.9, 3.0), (1e-3, 0.8)])
def test_angular_integrals_are_complete_elliptic(rho, d):
    k2 = 4 * rho * d / (rho + d) ** 2
    k2c = ((rho - d) / (rho + d)) ** 2  # 1 − k², without cancellation: K is log-sensitive to it

    def big_r(phi):
        return np.sqrt((rho - d) ** 2 + 4 * rho * d * np.sin(phi / 2) ** 2)

    def around(g):
        # ∫₀^{2π} = 2 ∫₀^π (even in φ); R is smallest at φ = 0, over a width ~|ρ − d|/d:
        # split geometrically from there so that quad resolves the near-log peak
        cuts = np.concatenate([[0.0], abs(rho - d) / d * 4.0 ** np.arange(8), [np.pi]])
        cuts = np.unique(np.clip(cuts, 0.0, np.pi))
        return 2 * sum(integrate.quad(g, a, b, epsabs=1e-15, epsrel=1e-13, limit=200)[0]
                       for a, b in zip(cuts[:-1], cuts[1:], strict=True))

    inv = around(lambda p: 1 / big_r(p))
    lin = around(big_r)
    assert inv == pytest.approx(4 * special.ellipkm1(k2c) / (rho + d), rel=1e-11)
    assert lin == pytest.approx(4 * (rho + d) * special.ellipe(k2), rel=1e-11)
    # the Landen-reduced kernels used by exact_curve: t = min/max, B(m) = (E − (1 − m) K)/m
    t = min(rho, d) / max(rho, d)
    e = special.ellipe(t * t)
    b = (e - (1 - t * t) * special.ellipk(t * t)) / t**2
    kf = around(lambda p: (d - rho * np.cos(p)) / big_r(p))
    km = around(lambda p: (rho * rho - d * rho * np.cos(p)) / big_r(p))
    want_f, want_m = (4 * e, 4 * rho * t * b) if rho < d else (4 * t * b, 4 * rho * e)
    assert kf == pytest.approx(want_f, rel=1e-9)
    assert km == pytest.approx(want_m, rel=1e-9)


# --- ζ, A ------------------------------------------------------------------------------------

def test_zeta_closed_forms():
    assert ls.max_torsion_ratio("uniform") == pytest.approx(2 / 3, rel=1e-12)
    assert ls.max_torsion_ratio("hertz") == pytest.approx(3 * np.pi / 16, rel=1e-10)
    # Coulomb of any μ has the same shape; a power law β changes τ̂ = p̂^β
    assert ls.max_torsion_ratio("hertz", Coulomb(0.3)) == ls.max_torsion_ratio("hertz")
    beta = 0.5
    # τ̂ = (1 − r²)^(β/2): M_j = B((j+1)/2, β/2 + 1)/2
    want = special.beta(1.5, beta / 2 + 1) / special.beta(1.0, beta / 2 + 1)
    assert ls.max_torsion_ratio("hertz", PowerLaw(1.0, beta)) == pytest.approx(want, rel=1e-9)
    # β = 0: constant shear strength, uniform τ̂ whatever the pressure
    assert ls.max_torsion_ratio("hertz", PowerLaw(1.0, 0.0)) == pytest.approx(2 / 3, rel=1e-12)


@pytest.mark.parametrize("k", [1.0, 1.5, 2.0, 3.0, 4.0, 8.0, 25.0])
def test_zeta_xydas_kao(k):
    g = special.gamma
    closed = g(3 / k) * g(3 / k + 1) / (g(2 / k) * g(4 / k + 1))
    assert closed == pytest.approx(xydas_kao_moment(k, 2) / xydas_kao_moment(k, 1), rel=1e-12)
    assert ls.max_torsion_ratio(k) == pytest.approx(closed, rel=1e-9)
    # and the pure-torsion end of the exact curve is the same number
    assert ls.exact_curve(k, 0.0)[1] == pytest.approx(closed, rel=1e-9)


def test_zeta_xydas_kao_limits():
    g = special.gamma

    def closed(k):
        return g(3 / k) * g(3 / k + 1) / (g(2 / k) * g(4 / k + 1))

    assert closed(2.0) == pytest.approx(3 * np.pi / 16, rel=1e-14)
    assert closed(1e4) == pytest.approx(2 / 3, rel=1e-3)
    assert ls.max_torsion_ratio(200.0) == pytest.approx(2 / 3, rel=2e-2)


def test_linear_and_paper_A():
    assert ls.linear_A("uniform", 0.01) == pytest.approx(150.0)
    assert ls.linear_A("hertz", 0.002) == pytest.approx(16 / (3 * np.pi * 0.002), rel=1e-10)
    np.testing.assert_allclose(ls.paper_A([0.01, 0.004]), [200.0, 500.0])


# --- the exact curve -------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(PROFILES))
@pytest.mark.parametrize("d", [0.05, 0.3, 0.8, 1.0, 1.2, 2.5])
def test_exact_curve_matches_2d_quadrature(name, d):
    spec, friction, tau = PROFILES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        xb, yb = brute_force_curve(tau, d)
    x, y = ls.exact_curve(spec, d, friction)
    assert float(x) == pytest.approx(xb, rel=1e-8)
    assert float(y) == pytest.approx(yb, rel=1e-8)


@pytest.mark.parametrize("spec,k", [("uniform", math.inf), ("hertz", 2.0), (4, 4.0)])
def test_exact_curve_endpoints_and_asymptotics(spec, k):
    m0, m1, m2, m3 = (xydas_kao_moment(k, j) for j in range(4))
    zeta = m2 / m1
    x, y = ls.exact_curve(spec, np.array([0.0, np.inf]))
    np.testing.assert_allclose(x, [0.0, 1.0], rtol=0, atol=1e-14)
    np.testing.assert_allclose(y, [zeta, 0.0], rtol=1e-10, atol=1e-14)
    # small d: x ≈ d M0/(2 M1), y − ζ ≈ −d² M0/(4 M1) (relative corrections O(d²))
    for d in (1e-2, 1e-3):
        x, y = ls.exact_curve(spec, d)
        assert x / d == pytest.approx(m0 / (2 * m1), rel=d)
        assert (y - zeta) / d**2 == pytest.approx(-m0 / (4 * m1), rel=d)
    # large d: y ≈ M3/(2 d M1), 1 − x ≈ M3/(4 d² M1) (relative corrections O(1/d²))
    for d in (1e2, 1e3):
        x, y = ls.exact_curve(spec, d)
        assert y * d == pytest.approx(m3 / (2 * m1), rel=1 / d)
        assert (1 - x) * d * d == pytest.approx(m3 / (4 * m1), rel=1e-3)
    # no cancellation at the extremes: still the leading terms
    x, y = ls.exact_curve(spec, 1e-9)
    assert x == pytest.approx(1e-9 * m0 / (2 * m1), rel=1e-9)
    x, y = ls.exact_curve(spec, 1e9)
    assert y == pytest.approx(m3 / (2e9 * m1), rel=1e-9)


def test_exact_curve_asymptotics_against_2d_quadrature():
    # the asymptotic forms checked on the brute-force integral itself, not only on the code
    tau = PROFILES["hertz"][2]
    m0, m1, m3 = (xydas_kao_moment(2.0, j) for j in (0, 1, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        x, y = brute_force_curve(tau, 0.01)
        assert x / 0.01 == pytest.approx(m0 / (2 * m1), rel=1e-3)
        assert (y - 3 * np.pi / 16) / 1e-4 == pytest.approx(-m0 / (4 * m1), rel=1e-3)
        x, y = brute_force_curve(tau, 50.0)
        assert y * 50 == pytest.approx(m3 / (2 * m1), rel=1e-3)


def test_exact_curve_normal_is_d_one():
    # tangent of (x(d), y(d)) ⟂ (d, 1): maximum dissipation; linear_gap and the table rely on it
    d = np.array([0.05, 0.4, 1.0, 1.7, 6.0])
    h = 1e-5 * d
    xp, yp = ls.exact_curve("hertz", d + h)
    xm, ym = ls.exact_curve("hertz", d - h)
    tx, ty = xp - xm, yp - ym
    np.testing.assert_allclose((tx * d + ty) / np.hypot(tx, ty) / np.hypot(d, 1), 0, atol=1e-8)


def test_exact_curve_shapes_and_errors():
    x, y = ls.exact_curve("uniform", np.full((2, 3), 0.5))
    assert x.shape == y.shape == (2, 3)
    x, y = ls.exact_curve("uniform", 0.5)
    assert np.shape(x) == ()
    with pytest.raises(InputError, match="cor_distance"):
        ls.exact_curve("uniform", -0.1)
    with pytest.raises(InputError, match="cor_distance"):
        ls.exact_curve("uniform", [0.2, np.nan])
    with pytest.raises(InputError):
        ls.exact_curve("flat", 0.5)


# --- the models as sets ----------------------------------------------------------------------

def _surfaces():
    out = [ls.get_surface(n) for n in ("box", "linear", "ellipse")]
    out += [ls.get_surface("exact", p, f) for p, f in
            [("uniform", None), ("hertz", None), (4, None), ("hertz", PowerLaw(1.0, 0.4))]]
    return out


SURFACES = _surfaces()
quadrant = st.tuples(st.floats(0.0, 2.0), st.floats(0.0, 2.0))


@settings(max_examples=150, deadline=None, database=None)
@given(p=quadrant, q=quadrant, lam=st.floats(0.0, 1.0),
       i=st.integers(0, len(SURFACES) - 1))
def test_gauge_is_convex(p, q, lam, i):
    s = SURFACES[i]
    mid = lam * np.array(p) + (1 - lam) * np.array(q)
    assert s.gauge(*mid) <= lam * s.gauge(*p) + (1 - lam) * s.gauge(*q) + 1e-9


@pytest.mark.parametrize("s", SURFACES, ids=repr)
def test_boundary_turns_one_way(s):
    # consecutive boundary edges turn counter-clockwise: a convex curve
    x, y = s.boundary(400)
    ex, ey = np.diff(x), np.diff(y)
    assert np.all(ex[:-1] * ey[1:] - ey[:-1] * ex[1:] >= -1e-15)
    assert (x[0], y[0]) == pytest.approx((1, 0), abs=1e-12)
    assert (x[-1], y[-1]) == pytest.approx((0, 1), abs=1e-12)


@pytest.mark.parametrize("spec,friction", [("uniform", None), ("hertz", None), (4, None),
                                           (_cos_profile, PowerLaw(1.0, 0.5))])
def test_linear_inside_exact_inside_box(spec, friction):
    zeta = ls.max_torsion_ratio(spec, friction)
    x, y = ls.exact_curve(spec, zeta / np.tan(np.linspace(1e-4, np.pi / 2 - 1e-4, 2000)),
                          friction)
    y = y / zeta
    assert np.all(x + y >= 1.0)  # linear: x + y ≤ 1 is inside the exact set
    assert np.all(np.maximum(x, y) <= 1.0 + 1e-12)  # the box holds it
    # the exact curve is strictly between them away from the intercepts
    assert np.all(x + y > 1.0 + 1e-6)


@pytest.mark.parametrize("spec", ["uniform", "hertz", 4])
def test_exact_gauge_is_one_on_the_curve(spec):
    s = ls.get_surface("exact", spec)
    d = np.geomspace(1e-4, 1e4, 500)
    x, y = ls.exact_curve(spec, d)
    y = y / s.zeta
    np.testing.assert_allclose(s.gauge(x, y), 1.0, atol=1e-10)
    np.testing.assert_allclose(s.gauge(3 * x, 3 * y), 3.0, atol=1e-9)  # homogeneous
    # the gradient is the outward normal (d, ζ), scaled so that ∇α · p = α
    gx, gy = s.gauge_gradient(x, y)
    np.testing.assert_allclose(gx * x + gy * y, 1.0, atol=1e-10)
    np.testing.assert_allclose(np.arctan2(gy, gx), np.arctan2(s.zeta, d), atol=1e-8)
    assert s.gauge(0.0, 0.0) == 0.0
    np.testing.assert_allclose(s.gauge([1.0, 0.0], [0.0, 1.0]), 1.0, atol=1e-12)


@pytest.mark.parametrize("name", ["box", "linear", "ellipse", "exact"])
def test_gauge_gradient_matches_finite_differences(name):
    s = ls.get_surface(name, "hertz")
    rng = np.random.default_rng(3)
    x, y = rng.uniform(0.05, 1.5, (2, 200))
    keep = np.abs(x - y) > 1e-3  # the box's kink
    x, y = x[keep], y[keep]
    h = 1e-6
    gx, gy = s.gauge_gradient(x, y)
    np.testing.assert_allclose(gx, (s.gauge(x + h, y) - s.gauge(x - h, y)) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(gy, (s.gauge(x, y + h) - s.gauge(x, y - h)) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(gx * x + gy * y, s.gauge(x, y), rtol=1e-12)  # Euler


@pytest.mark.parametrize("spec", ["uniform", "hertz"])
def test_exact_boundary_points_are_exact(spec):
    s = ls.get_surface("exact", spec)
    x, y = s.boundary(50)
    theta = np.arctan2(y, x)
    np.testing.assert_allclose(theta, np.linspace(0, np.pi / 2, 50), atol=1e-5)
    np.testing.assert_allclose(s.gauge(x, y), 1.0, atol=1e-10)


def _polygon_gap(spec, n):
    """Largest radial gap between the exact curve and the facet polygon, and min facet value."""
    facets = ls.ExactSurface(spec, None, n).facets()
    zeta = ls.max_torsion_ratio(spec)
    x, y = ls.exact_curve(spec, zeta / np.tan(np.linspace(0.0, np.pi / 2, 4001)[1:-1]))
    y = y / zeta
    poly = np.max(facets[:, 0] * x[:, None] + facets[:, 1] * y[:, None], axis=1)
    return facets, poly, float(np.max(np.hypot(x, y) * (1 - 1 / poly)))


@pytest.mark.parametrize("spec", ["uniform", "hertz", 4])
def test_facets_are_an_inner_approximation(spec):
    gaps = []
    for n in (8, 16, 32, 64):
        facets, poly, gap = _polygon_gap(spec, n)
        assert facets.shape == (n, 2)
        assert np.all(facets >= 0)
        # every exact point is on or outside the polygon: the polygon is inside the curve
        assert poly.min() >= 1.0 - 1e-12
        # both intercepts are vertices: on the polygon's boundary
        assert np.max(facets[:, 0]) == pytest.approx(1.0, abs=1e-12)
        assert np.max(facets[:, 1]) == pytest.approx(1.0, abs=1e-12)
        gaps.append(gap)
    ratios = np.array(gaps[:-1]) / np.array(gaps[1:])
    np.testing.assert_allclose(ratios, 4.0, rtol=0.1)  # gap ~ 1/N²
    assert gaps[1] < 2e-3  # 16 facets: within 0.2 % of the curve


def test_ellipse_overestimates_the_exact_curve():
    for spec in ("uniform", "hertz"):
        worst = ls.ellipse_overestimate(spec)
        zeta = ls.max_torsion_ratio(spec)
        d = zeta / np.tan(np.linspace(0.0, np.pi / 2, 20001)[1:-1])
        x, y = ls.exact_curve(spec, d)
        excess = 1 / np.hypot(x, y / zeta) - 1
        i = np.argmax(excess)
        assert worst.value > 0.03
        assert worst.value == pytest.approx(excess[i], rel=1e-7)
        assert worst.angle == pytest.approx(np.arctan2(y[i] / zeta, x[i]), abs=1e-3)
        # the circle really reaches outside the exact set there
        s = ls.get_surface("exact", spec)
        assert s.gauge(np.cos(worst.angle), np.sin(worst.angle)) == pytest.approx(
            1 + worst.value, rel=1e-9)


def test_linear_gap():
    for spec in ("uniform", "hertz"):
        gap = ls.linear_gap(spec)
        zeta = ls.max_torsion_ratio(spec)
        d = np.geomspace(1e-3, 1e3, 20001)
        x, y = ls.exact_curve(spec, d)
        dist = (x + y / zeta - 1) / np.sqrt(2)
        assert gap.value == pytest.approx(dist.max(), rel=1e-7)
        assert gap.value > 0.2
        i = np.argmax(dist)
        assert gap.angle == pytest.approx(np.arctan2(y[i] / zeta, x[i]), abs=1e-3)


def test_get_surface():
    assert ls.get_surface("exact", "hertz") is ls.get_surface("exact", "hertz")
    assert ls.get_surface("exact", "hertz", Coulomb(0.9), 8).facets().shape == (8, 2)
    with pytest.raises(UnknownNameError, match="ellipse"):
        ls.get_surface("elipse")
    for bad in (0, -3, 2.5, True):
        with pytest.raises(InputError, match="n_facets"):
            ls.ExactSurface("uniform", None, bad)
    assert set(ls.MODELS) == {"box", "linear", "ellipse", "exact"}
    for name in ls.__all__:
        assert hasattr(ls, name)
