"""Drake hydroelastic pads: the Hertz-matched modulus, and slip onsets against the closed forms.

The closed forms are grasp_planner/sim/hydroelastic.py's: a Drake sphere of modulus E_h
pressed with f on a plane has the patch a = (4R²f/(πE_h))^(1/4) and the paraboloid pressure
1 − r², whose limits are μ f (shear) and (8/15) μ f a (torsion). The Drake cases need
``pydrake`` (skipped without it) and take ~2 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from grasp_planner.errors import InputError
from grasp_planner.mechanics.limit_surface import max_torsion_ratio
from grasp_planner.mechanics.pad import hertz_radius
from grasp_planner.sim.hydroelastic import (
    PARABOLOID,
    PARABOLOID_ZETA,
    disc_force,
    flat_pad_modulus,
    matched_modulus,
    pad_scene,
    sphere_depth,
    sphere_patch_radius,
)

R, E_STAR, MU, F_N = 0.012, 2.0e6 / 0.75, 0.8, 4.0  # the Allegro example's fingertip


def test_matched_modulus_gives_the_hertz_patch_at_its_force_only():
    for f in (0.5, 4.0, 20.0):
        e_h = matched_modulus(R, E_STAR, f)
        assert sphere_patch_radius(R, e_h, f) == pytest.approx(float(hertz_radius(f, R, E_STAR)),
                                                               rel=1e-12)
        # f = π E_h δ² with a² = 2Rδ
        assert math.pi * e_h * sphere_depth(e_h, f) ** 2 == pytest.approx(f, rel=1e-12)
    e_h = matched_modulus(R, E_STAR, F_N)
    # the patch grows as f^(1/4), Hertz's as f^(1/3): 2^(-1/12) at twice the force
    ratio = sphere_patch_radius(R, e_h, 2 * F_N) / float(hertz_radius(2 * F_N, R, E_STAR))
    assert ratio == pytest.approx(2 ** (-1 / 12), rel=1e-12)
    # E_h ∝ f^(-1/3)
    assert matched_modulus(R, E_STAR, 8 * F_N) == pytest.approx(e_h / 2, rel=1e-12)


@pytest.mark.parametrize("args, name", [((0.0, E_STAR, F_N), "radius"),
                                        ((R, -1.0, F_N), "e_star"),
                                        ((R, E_STAR, 0.0), "force"),
                                        ((R, E_STAR, float("nan")), "force"),
                                        ((R, "2e6", F_N), "e_star")])
def test_matched_modulus_refuses_bad_input(args, name):
    with pytest.raises(InputError, match=rf"^{name}: "):
        matched_modulus(*args)


def test_paraboloid_torsion_ratio_and_flat_disc_stiffness():
    assert max_torsion_ratio(PARABOLOID) == pytest.approx(PARABOLOID_ZETA, rel=1e-10)
    assert PARABOLOID_ZETA < max_torsion_ratio("hertz")
    # the disc's E_h gives the asked k_n at small depth (f linear in δ to O(δ/R))
    e_h = flat_pad_modulus(0.006, 3.2e4)
    d = 1e-8
    assert disc_force(0.006, 0.012, e_h, d) / d == pytest.approx(3.2e4, rel=1e-5)


@pytest.fixture(scope="module")
def sphere():
    pytest.importorskip("pydrake")
    scene = pad_scene("sphere", R, matched_modulus(R, E_STAR, F_N), MU, resolution=0.002)
    return scene, scene.press(F_N)


def test_drake_patch_is_the_hertz_patch_at_the_matched_force(sphere):
    """Drake's contact surface (radius of the disc of its area) within 2 % of a_H; the depth
    within 12 % of √(f/(πE_h)), above it (the piecewise-linear field is below 1 − |x|/R)."""
    scene, patch = sphere
    assert patch.force[2] == pytest.approx(F_N, rel=1e-3)
    assert patch.radius == pytest.approx(float(hertz_radius(F_N, R, E_STAR)), rel=0.02)
    # f = π E_h δ²: the tessellated field sinks the pad a little deeper (2 mm mesh: 9 %)
    assert patch.depth == pytest.approx(sphere_depth(scene.modulus, F_N), rel=0.12)
    assert patch.depth > sphere_depth(scene.modulus, F_N)


def test_drake_slip_onsets_match_the_paraboloid_closed_forms(sphere):
    """Pure shear slips at μ f_n and pure torsion at (8/15) μ f_n a (Drake's patch), each
    within 3 % (the onset is 20 µm of slip: ~1 % after the limit); torsion is below the
    Hertz value (3π/16) μ f_n a by more than 5 %."""
    scene, patch = sphere
    shear = scene.ramp(MU * F_N, 0.0, duration=0.75, limit=1.2)
    torque = PARABOLOID_ZETA * MU * F_N * patch.radius
    twist = scene.ramp(0.0, torque, duration=0.75, limit=1.2)
    assert shear is not None and twist is not None
    assert shear.shear / (MU * F_N) == pytest.approx(1.0, abs=0.03)
    assert abs(shear.rotation) < 1e-9
    assert twist.torque / torque == pytest.approx(1.0, abs=0.03)
    assert abs(twist.displacement) < 1e-9
    assert twist.torque < 0.95 * max_torsion_ratio("hertz") * MU * F_N * patch.radius


def test_pad_scene_refuses_bad_input():
    pytest.importorskip("pydrake")
    with pytest.raises(InputError, match="pad shape"):
        pad_scene("cube", R, 1e6, MU)
    with pytest.raises(InputError, match=r"^mu: "):
        pad_scene("sphere", R, 1e6, -0.1)
    scene = pad_scene("disc", 0.006, 1e6, MU)
    with pytest.raises(InputError, match="press"):
        scene.ramp(1.0, 0.0)
    assert np.isfinite(scene.press(1.0).radius)
