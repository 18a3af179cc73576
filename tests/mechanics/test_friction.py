"""friction: local laws and the patch capacity they integrate to, against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grasp_planner.errors import InputError
from grasp_planner.mechanics.friction import Coulomb, PowerLaw
from grasp_planner.mechanics.pressure import HERTZ, UNIFORM, xydas_kao


@pytest.mark.parametrize("pressure", [UNIFORM, HERTZ, xydas_kao(4.0)])
def test_coulomb_capacity_is_mu_fn_whatever_the_patch(pressure):
    law = Coulomb(0.7)
    f_n = np.array([0.1, 1.0, 7.5])
    for radius in (0.002, 0.01):
        np.testing.assert_allclose(law.patch_capacity(f_n, radius, pressure), 0.7 * f_n,
                                   rtol=1e-10)
    assert law.stress_shape(pressure) is pressure


@pytest.mark.parametrize("beta", [0.0, 0.5, 2.0 / 3.0, 1.0])
def test_power_law_capacity_closed_forms(beta):
    c, a, f_n = 40.0, 0.004, np.array([0.5, 2.0])
    law = PowerLaw(c, beta)
    # uniform p = f_n / (π a²) over the disc: f_max = c p^β π a²
    uniform = c * (f_n / (math.pi * a * a)) ** beta * math.pi * a * a
    np.testing.assert_allclose(law.patch_capacity(f_n, a, UNIFORM), uniform, rtol=1e-10)
    # Hertz p = p0 √(1 − r²), p0 = 3 f_n / (2π a²): f_max = 2π a² c p0^β / (β + 2)
    p0 = 3.0 * f_n / (2.0 * math.pi * a * a)
    hertz = 2.0 * math.pi * a * a * c * p0**beta / (beta + 2.0)
    np.testing.assert_allclose(law.patch_capacity(f_n, a, HERTZ), hertz, rtol=1e-7)


def test_power_law_shape_and_edge_cases():
    law = PowerLaw(30.0, 0.5)
    r = np.linspace(0.0, 1.0, 7)
    shape = law.stress_shape(HERTZ)
    np.testing.assert_allclose(shape(r), HERTZ(r) ** 0.5, atol=1e-15)
    assert law.stress_shape(HERTZ) is shape  # cached: one profile object per (profile, β)
    np.testing.assert_array_equal(law.patch_capacity(np.array([0.0, 1.0]), 0.0, UNIFORM), 0.0)
    assert law.patch_capacity(0.0, 0.003, UNIFORM) == 0.0
    assert PowerLaw(30.0).exponent == pytest.approx(2.0 / 3.0)
    assert Coulomb(0.9).describe() == "mu=0.9" and law.describe() == "c=30, beta=0.5"


@pytest.mark.parametrize("make, message", [
    (lambda: Coulomb(0.0), r"friction\.mu: must be > 0"),
    (lambda: Coulomb(math.inf), r"friction\.mu: must be a finite number > 0 \(got inf\)"),
    (lambda: PowerLaw(-1.0), r"friction\.coefficient: must be > 0"),
    (lambda: PowerLaw(1.0, 1.5), r"friction\.exponent: must be in \[0, 1\]"),
])
def test_bad_laws(make, message):
    with pytest.raises(InputError, match=message):
        make()
