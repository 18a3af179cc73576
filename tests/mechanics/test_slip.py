"""Slip measures: α (eq. 3), potential V (eq. 4), δV (eqs. 5–6), gradients, worst contact."""

from __future__ import annotations

import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from grasp_planner.errors import InputError
from grasp_planner.mechanics import slip
from grasp_planner.mechanics.contact import PointContact, SoftContact, VerySoftContact
from grasp_planner.mechanics.friction import Coulomb, PowerLaw
from grasp_planner.mechanics.limit_surface import ExactSurface, exact_curve, get_surface

MODELS = ["linear", "ellipse", "exact", "box"]

POINT = PointContact(Coulomb(0.6))
SOFT = SoftContact(Coulomb(0.8), fingertip_radius=0.012, modulus=2.0e6, poisson=0.5)
VSOFT = VerySoftContact(Coulomb(0.5), radius=0.004)
SOFT_PW = SoftContact(PowerLaw(3.0e3, 2 / 3), fingertip_radius=0.012, modulus=2.0e6, poisson=0.5)
VSOFT_PW = VerySoftContact(PowerLaw(3.0e3, 0.5), radius=0.004, pressure="hertz")
CONTACTS = [POINT, SOFT, VSOFT, SOFT_PW, VSOFT_PW]
# one well-inside load per contact: ‖f_t‖ and A|m_n| different (away from the box's kink)
FORCES = np.array([0.3, 0.4, 1.0,
                   0.3, -0.4, 2.0, 0.001,
                   0.1, 0.0, 1.0, -0.0005,
                   -0.2, 0.15, 1.5, 0.0012,
                   0.05, 0.02, 0.8, -0.0003])


def hertz_radius(f_n):
    return (3 * f_n * 0.012 / (4 * 2.0e6 / 0.75)) ** (1 / 3)


def test_linear_alpha_by_hand():
    f = FORCES[:11]
    a = hertz_radius(2.0)
    A_soft = 16 / (3 * math.pi * a)  # 1 / (ζ a), ζ = 3π/16
    want = [0.5 / 0.6, (0.5 + A_soft * 0.001) / (0.8 * 2.0), (0.1 + 375.0 * 0.0005) / 0.5]
    got = slip.alpha(f, CONTACTS[:3], "linear")
    np.testing.assert_allclose(got, want, rtol=1e-10)
    np.testing.assert_allclose(slip.margin(f, CONTACTS[:3]),
                               [0.6 - 0.5, 1.6 - 0.5 - A_soft * 0.001, 0.5 - 0.1 - 0.1875],
                               rtol=1e-10)


def test_box_and_ellipse_alpha_by_hand():
    f = FORCES[3:7]
    fmax, A = 0.8 * 2.0, 16 / (3 * math.pi * hertz_radius(2.0))
    x, y = 0.5 / fmax, A * 0.001 / fmax
    assert float(slip.alpha(f, [SOFT], "box")[0]) == pytest.approx(max(x, y), rel=1e-12)
    assert float(slip.alpha(f, [SOFT], "ellipse")[0]) == pytest.approx(math.hypot(x, y),
                                                                        rel=1e-12)


def _scale_tangential(forces, contacts, s):
    """Divide every contact's (f_l, f_m, m_n) by its entry of s, keeping f_n."""
    out, i = forces.copy(), 0
    for c, si in zip(contacts, s, strict=True):
        idx = [i, i + 1] + ([i + 3] if c.has_torsion else [])
        out[..., idx] /= si
        i += c.dim
    return out


@pytest.mark.parametrize("model", MODELS)
def test_alpha_is_the_scale_factor_to_the_boundary(model):
    a = slip.alpha(FORCES, CONTACTS, model)
    assert np.all((a > 0) & (a < 1))
    on = _scale_tangential(FORCES, CONTACTS, a)
    np.testing.assert_allclose(slip.alpha(on, CONTACTS, model), 1.0, rtol=1e-12)
    np.testing.assert_allclose(slip.potential(on, CONTACTS, model), 0.0, atol=1e-12)
    # and on the model's own surface in normalised coordinates
    i = 0
    for c in CONTACTS:
        fi = on[i:i + c.dim]
        i += c.dim
        if not c.has_torsion:
            continue
        fmax = c.max_shear(fi[2])
        x, y = np.hypot(fi[0], fi[1]) / fmax, c.torsion_shear_ratio(fi[2]) * abs(fi[3]) / fmax
        assert float(slip.surface_of(c, model).gauge(x, y)) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("contact", [SOFT, VSOFT, SOFT_PW, VSOFT_PW], ids=lambda c: c.name)
@pytest.mark.parametrize("d", [0.0, 0.3, 1.0, 2.0, np.inf])
def test_exact_alpha_on_the_exact_curve(contact, d):
    # a load built from exact_curve (x = f_t/f_max, y = m_n/(f_max a)) scaled by s has α = s
    f_n, s = 1.7, 0.83
    x, y = exact_curve(contact.pressure, d, contact.friction)
    fmax, a = float(contact.max_shear(f_n)), float(contact.patch_radius(f_n))
    f = np.array([s * x * fmax * 0.6, -s * x * fmax * 0.8, f_n, -s * y * fmax * a])
    assert float(slip.alpha(f, [contact], "exact")[0]) == pytest.approx(s, rel=1e-9)
    assert float(slip.potential(f, [contact], "exact")[0]) == pytest.approx(fmax * (s - 1),
                                                                            rel=1e-8)


@pytest.mark.parametrize("model", MODELS)
def test_separated_contacts(model):
    f = FORCES.copy()
    f[[2, 5, 9]] = [0.0, -1.0, -1e-3]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = slip.alpha(f, CONTACTS, model)
        v = slip.potential(f, CONTACTS, model)
        g = slip.potential_gradient(f, CONTACTS, model)
    assert np.all(np.isinf(a[:3])) and np.all(np.isfinite(a[3:]))
    assert np.all(np.isposinf(v[:3])) and np.all(np.isfinite(v[3:]))
    assert not np.any(np.isnan(g))
    np.testing.assert_array_equal(g[:11], 0.0)


@pytest.mark.parametrize("model", MODELS)
def test_batches(model):
    rng = np.random.default_rng(1)
    f = FORCES * rng.uniform(0.5, 1.5, (4, 3, FORCES.size))
    a = slip.alpha(f, CONTACTS, model)
    v = slip.potential(f, CONTACTS, model)
    assert a.shape == v.shape == (4, 3, len(CONTACTS))
    assert slip.potential_gradient(f, CONTACTS, model).shape == f.shape
    assert slip.worst_contact(a).shape == (4, 3)
    for idx in np.ndindex(4, 3):
        np.testing.assert_allclose(a[idx], slip.alpha(f[idx], CONTACTS, model), rtol=1e-14)
    # V = f_max (α − 1)
    fmax = np.stack([c.max_shear(f[..., i]) for c, i in
                     zip(CONTACTS, [2, 5, 9, 13, 17], strict=True)], axis=-1)
    np.testing.assert_allclose(v, fmax * (a - 1), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("model", MODELS)
def test_potential_gradient_matches_finite_differences(model):
    grad = slip.potential_gradient(FORCES, CONTACTS, model)
    fd = np.zeros_like(FORCES)
    for j in range(FORCES.size):
        h = 1e-6 * max(abs(FORCES[j]), 1e-3)
        e = np.zeros_like(FORCES)
        e[j] = h
        fd[j] = np.sum(slip.potential(FORCES + e, CONTACTS, model)
                       - slip.potential(FORCES - e, CONTACTS, model)) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-7)
    # the soft contact's A(f_n) enters ∂V/∂f_n: with A frozen the derivative would differ
    frozen = -SOFT.max_shear_derivative(2.0)
    assert abs(grad[5] - frozen) > 1e-3


@pytest.mark.parametrize("model", MODELS)
def test_potential_change_first_order(model):
    rng = np.random.default_rng(7)
    direction = rng.normal(size=FORCES.size) * np.abs(FORCES)
    errors = []
    for eps in (1e-3, 1e-4):
        delta = eps * direction
        exact = slip.potential_change(FORCES, delta, CONTACTS, model)  # eq. 5
        linear = slip.potential_change(FORCES, delta, CONTACTS, model, first_order=True)
        assert exact.shape == linear.shape == (len(CONTACTS),)
        np.testing.assert_allclose(exact, slip.potential(FORCES + delta, CONTACTS, model)
                                   - slip.potential(FORCES, CONTACTS, model), rtol=1e-12)
        errors.append(np.max(np.abs(exact - linear)))
    assert errors[0] > 0
    assert errors[1] < errors[0] / 30  # O(|δf|²): a factor 100 expected for 10× smaller δf
    # and eq. 6 is the gradient dotted with δf
    delta = 1e-3 * direction
    grad = slip.potential_gradient(FORCES, CONTACTS, model)
    lin = slip.potential_change(FORCES, delta, CONTACTS, model, first_order=True)
    assert lin.sum() == pytest.approx(grad @ delta, rel=1e-12)


def test_worst_contact():
    alphas = np.array([[0.2, 0.9, 0.5], [1.2, 0.1, np.inf]])
    np.testing.assert_array_equal(slip.worst_contact(alphas), [1, 2])
    a = slip.alpha(FORCES, CONTACTS)
    assert slip.worst_contact(a) == int(np.argmax(a))


def test_contacts_and_surfaces():
    wrapped = [SimpleNamespace(model=c) for c in CONTACTS]
    np.testing.assert_array_equal(slip.alpha(FORCES, wrapped), slip.alpha(FORCES, CONTACTS))
    assert slip.surface_of(POINT, "exact") is None
    s = slip.surface_of(SOFT, "exact", 8)
    assert isinstance(s, ExactSurface) and s.facets().shape == (8, 2)
    assert s is get_surface("exact", SOFT.pressure, SOFT.friction, 8)
    with pytest.raises(InputError, match="last dimension 19"):
        slip.alpha(FORCES[:-1], CONTACTS)
    with pytest.raises(InputError, match="contacts\\[1\\]"):
        slip.alpha(FORCES[:3], [POINT, "soft"])
    # a point contact is the Coulomb cone under every model
    for model in MODELS:
        assert float(slip.alpha(FORCES[:3], [POINT], model)[0]) == pytest.approx(0.5 / 0.6)
