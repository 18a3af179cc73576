"""The closed-form radial moments of the named pressure profiles against quadrature."""

import math

import numpy as np
import pytest

from grasp_planner.mechanics import pressure
from grasp_planner.mechanics.pressure import (
    HERTZ,
    UNIFORM,
    as_profile,
    quadrature_moment,
    xydas_kao,
)


@pytest.mark.parametrize("profile", [UNIFORM, HERTZ, xydas_kao(1.0), xydas_kao(3.0),
                                     xydas_kao(8.0), xydas_kao(1.5)], ids=lambda p: p.name)
@pytest.mark.parametrize("k", [0.0, 1.0, 2.0, 3.0, 0.5, 4.5])
def test_closed_form_moment_matches_quadrature(profile, k):
    closed = pressure._moment(profile, k)
    # the cache would hand back the closed form: integrate p̂(r) r^k with scipy directly
    assert closed == pytest.approx(quadrature_moment(profile, k), rel=1e-10, abs=1e-12)


def test_moments_by_hand():
    """Uniform 1/(k+1); Hertz M_1 = 1/3 and M_2 = π/16 (∫ √(1−r²) r² dr)."""
    assert UNIFORM.moment(2.0) == pytest.approx(1.0 / 3.0, rel=1e-15)
    assert HERTZ.moment(1.0) == pytest.approx(1.0 / 3.0, rel=1e-14)
    assert HERTZ.moment(2.0) == pytest.approx(math.pi / 16.0, rel=1e-14)


def test_custom_profile_uses_quadrature():
    """A callable profile has no closed form: p̂ = 1 − r gives M_1 = 1/6 by quadrature."""
    profile = as_profile(lambda r: np.clip(1.0 - r, 0.0, None))
    assert profile.moment(1.0) == pytest.approx(1.0 / 6.0, rel=1e-10)
