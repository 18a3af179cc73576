"""Contact models: Hertz patch, friction scaling per contact type, torsion–shear ratio A."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special

from grasp_planner.errors import InputError, UnknownNameError
from grasp_planner.mechanics.contact import PointContact, SoftContact, VerySoftContact, make_contact
from grasp_planner.mechanics.friction import Coulomb, PowerLaw
from grasp_planner.mechanics.pressure import as_profile

F_N = np.geomspace(0.05, 40.0, 9)


def slope(f, y):
    """Least-squares slope of log y against log f."""
    return np.polyfit(np.log(f), np.log(y), 1)[0]


def soft(friction=None, **kw):
    return SoftContact(friction or Coulomb(0.8), fingertip_radius=0.012, modulus=2.0e6,
                       poisson=0.5, **kw)


def very_soft(friction=None, **kw):
    return VerySoftContact(friction or Coulomb(0.8), radius=0.004, **kw)


def test_hertz_patch_radius_by_hand():
    c = soft()
    # E* = 2e6 / (1 − 0.25) = 8/3 MPa; a³ = 3 · 1 N · 0.012 m / (4 · 8/3e6 Pa) = 3.375e-9 m³
    assert c.effective_modulus == pytest.approx(8e6 / 3)
    assert float(c.patch_radius(1.0)) == pytest.approx(1.5e-3, rel=1e-12)
    assert float(c.patch_radius(8.0)) == pytest.approx(3.0e-3, rel=1e-12)
    assert slope(F_N, c.patch_radius(F_N)) == pytest.approx(1 / 3, abs=1e-12)
    np.testing.assert_allclose(very_soft().patch_radius(F_N), 0.004)
    assert float(c.patch_radius(0.0)) == 0.0


@pytest.mark.parametrize("make", [PointContact, soft, very_soft])
def test_coulomb_capacity_is_mu_fn(make):
    c = make(Coulomb(0.7))
    np.testing.assert_allclose(c.max_shear(F_N), 0.7 * F_N, rtol=1e-12)
    np.testing.assert_allclose(c.max_shear_derivative(F_N), 0.7, rtol=1e-12)
    if c.has_torsion:
        # integrating τ = μ p over the patch gives μ f_n whatever the radius and profile
        cap = c.friction.patch_capacity(F_N, c.patch_radius(F_N), c.pressure)
        np.testing.assert_allclose(cap, 0.7 * F_N, rtol=1e-10)


@pytest.mark.parametrize("beta", [0.0, 1 / 3, 2 / 3, 0.9])
def test_power_law_scaling(beta):
    law = PowerLaw(3.0e3, beta)
    for c, gamma in [(very_soft(law), beta), (soft(law), (2 + beta) / 3)]:
        cap = law.patch_capacity(F_N, c.patch_radius(F_N), c.pressure)
        fmax = c.max_shear(F_N)
        np.testing.assert_allclose(fmax, cap, rtol=1e-10)
        assert slope(F_N, cap) == pytest.approx(gamma, abs=1e-10)
        assert c.capacity_law()[1] == pytest.approx(gamma)
        h = 1e-6 * F_N
        fd = (c.max_shear(F_N + h) - c.max_shear(F_N - h)) / (2 * h)
        np.testing.assert_allclose(c.max_shear_derivative(F_N), fd, rtol=1e-7)


def test_power_law_capacity_by_hand():
    c_coef, beta = 3.0e3, 2 / 3
    law = PowerLaw(c_coef, beta)
    # very soft, uniform pressure p = f_n / (π a²): f_max = c π a² p^β
    a = 0.004
    for f in (0.5, 5.0):
        want = c_coef * math.pi * a * a * (f / (math.pi * a * a)) ** beta
        assert float(very_soft(law).max_shear(f)) == pytest.approx(want, rel=1e-10)
    # soft, Hertz p = p0 √(1 − r²), p0 = 3 f_n / (2π a²):
    # f_max = 2π a² c p0^β ∫₀¹ (1 − r²)^(β/2) r dr = 2π a² c p0^β / (β + 2)
    c = soft(law)
    for f in (0.5, 5.0):
        a = float(c.patch_radius(f))
        p0 = 3 * f / (2 * math.pi * a * a)
        want = 2 * math.pi * a * a * c_coef * p0**beta / (beta + 2)
        assert float(c.max_shear(f)) == pytest.approx(want, rel=1e-9)


def test_constant_shear_strength():
    law = PowerLaw(5.0e3, 0.0)  # τ_max = c everywhere on the patch: f_max = c · area
    np.testing.assert_allclose(very_soft(law).max_shear(F_N), 5.0e3 * math.pi * 0.004**2,
                               rtol=1e-10)
    c = soft(law)
    np.testing.assert_allclose(c.max_shear(F_N), 5.0e3 * math.pi * c.patch_radius(F_N) ** 2,
                               rtol=1e-10)
    assert slope(F_N, c.max_shear(F_N)) == pytest.approx(2 / 3, abs=1e-10)


def test_torsion_shear_ratio():
    c = soft()
    zeta = 3 * math.pi / 16  # Hertz, Coulomb
    assert c.zeta == pytest.approx(zeta, rel=1e-10)
    assert float(c.torsion_shear_ratio(1.0)) == pytest.approx(1 / (zeta * 1.5e-3), rel=1e-10)
    A = c.torsion_shear_ratio(F_N)
    np.testing.assert_allclose(A, 1 / (zeta * c.patch_radius(F_N)), rtol=1e-10)
    assert slope(F_N, A) == pytest.approx(-1 / 3, abs=1e-12)
    h = 1e-6 * F_N
    fd = (c.torsion_shear_ratio(F_N + h) - c.torsion_shear_ratio(F_N - h)) / (2 * h)
    np.testing.assert_allclose(c.torsion_shear_ratio_derivative(F_N), fd, rtol=1e-7)
    # m_max = ζ a f_max
    np.testing.assert_allclose(c.max_torsion(F_N), zeta * c.patch_radius(F_N) * 0.8 * F_N,
                               rtol=1e-10)
    # very soft, uniform: A = 3 / (2 a), constant
    v = very_soft()
    np.testing.assert_allclose(v.torsion_shear_ratio(F_N), 1.5 / 0.004, rtol=1e-12)
    np.testing.assert_allclose(v.torsion_shear_ratio_derivative(F_N), 0.0)
    # a power law changes the shear-limit profile and so ζ: τ̂ = (1 − r²)^(β/2)
    beta = 2 / 3
    zb = special.beta(1.5, beta / 2 + 1) / special.beta(1.0, beta / 2 + 1)
    assert soft(PowerLaw(1e3, beta)).zeta == pytest.approx(zb, rel=1e-9)
    # an explicit A wins
    e = soft(A=300.0)
    np.testing.assert_allclose(e.torsion_shear_ratio(F_N), 300.0)
    np.testing.assert_allclose(e.torsion_shear_ratio_derivative(F_N), 0.0)
    np.testing.assert_allclose(very_soft(A=250.0).torsion_shear_ratio(F_N), 250.0)
    # a point contact carries no torsion
    p = PointContact(Coulomb(0.5))
    assert p.dim == 3 and not p.has_torsion
    assert np.all(np.isinf(p.torsion_shear_ratio(F_N)))
    assert soft().dim == very_soft().dim == 4


def test_make_contact():
    c = make_contact("soft", friction=Coulomb(0.9), fingertip_radius=0.01, pressure="hertz")
    assert isinstance(c, SoftContact) and c.pressure is as_profile("hertz")
    v = make_contact("very_soft", radius=0.003, pressure=4)
    assert v.pressure.exponent == 4.0
    assert isinstance(make_contact("point"), PointContact)


@pytest.mark.parametrize("build", [
    lambda: SoftContact(fingertip_radius=0.0),
    lambda: SoftContact(fingertip_radius=-0.01),
    lambda: SoftContact(modulus=0.0),
    lambda: SoftContact(poisson=0.6),
    lambda: SoftContact(poisson=-0.1),
    lambda: SoftContact(A=0.0),
    lambda: SoftContact(A=-5.0),
    lambda: VerySoftContact(radius=0.0),
    lambda: VerySoftContact(A=math.inf),
    lambda: VerySoftContact(pressure="flat"),
    lambda: PointContact(PowerLaw(1e3)),
    lambda: Coulomb(0.0),
    lambda: Coulomb(-0.5),
    lambda: Coulomb(math.nan),
    lambda: PowerLaw(0.0),
    lambda: PowerLaw(1e3, 1.5),
    lambda: PowerLaw(1e3, -0.1),
    lambda: make_contact("sof"),
])
def test_bad_parameters_raise_input_error(build):
    with pytest.raises(InputError):
        build()


def test_unknown_contact_lists_close_names():
    with pytest.raises(UnknownNameError, match="very_soft"):
        make_contact("verysoft")
