"""pressure: the profiles, their radial moments against closed forms, and bad specs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grasp_planner.errors import InputError
from grasp_planner.mechanics.pressure import HERTZ, UNIFORM, PressureProfile, as_profile, xydas_kao


@pytest.mark.parametrize("k", [0.0, 1.0, 2.0, 3.5])
def test_moments_match_closed_forms(k):
    assert UNIFORM.moment(k) == pytest.approx(1.0 / (k + 1.0), rel=1e-10)
    # ∫₀¹ √(1 − r²) r^k dr = B((k + 1)/2, 3/2) / 2
    hertz = math.gamma((k + 1) / 2) * math.gamma(1.5) / math.gamma(k / 2 + 2) / 2
    assert HERTZ.moment(k) == pytest.approx(hertz, rel=1e-8)
    # Xydas–Kao: ∫₀¹ (1 − r^q)^(1/q) r^k dr = B((k + 1)/q, 1/q + 1) / q
    q = 4.0
    beta = math.gamma((k + 1) / q) * math.gamma(1 / q + 1) / math.gamma((k + 1) / q + 1 / q + 1)
    assert xydas_kao(q).moment(k) == pytest.approx(beta / q, rel=1e-8)


def test_profiles_by_name_number_and_callable():
    r = np.linspace(0.0, 1.0, 11)
    assert as_profile(" Hertz ") is HERTZ and as_profile("uniform") is UNIFORM
    np.testing.assert_allclose(as_profile(2)(r), HERTZ(r), atol=1e-15)  # k = 2 is Hertz
    assert as_profile(2.0) is as_profile(2)  # one object per k (caches key on it)
    assert np.all(np.diff(xydas_kao(50.0)(r[:-1])) <= 0) and xydas_kao(50.0)(r[-1]) == 0
    assert xydas_kao(50.0)(np.array(0.5)) == pytest.approx(1.0, abs=1e-12)  # near uniform

    def cone(x):
        return 1.0 - x

    custom = as_profile(cone)
    assert isinstance(custom, PressureProfile) and custom.name == "cone"
    assert custom.moment(1) == pytest.approx(1.0 / 6.0, rel=1e-10)
    assert as_profile(custom) is custom


@pytest.mark.parametrize("spec, message", [
    ("parabolic", "unknown distribution 'parabolic'"),
    (True, "expected a name, a number or a callable"),
    (-1.0, "exponent must be > 0"),
    ([1, 2], "expected a name, a number or a callable"),
])
def test_bad_pressure_specs(spec, message):
    with pytest.raises(InputError, match=message):
        as_profile(spec)
