"""Fixtures and closed forms shared by the MuJoCo hand-off tests."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import grasp_planner as gp

SPHERE = Path(__file__).resolve().parent.parent / "robots" / "allegro_sphere.yaml"


def _hertz_spin(grasp, forces):
    """μ_spin = ζ μ a from the closed forms: Hertz a, ζ = 3π/16, Coulomb μ."""
    out = []
    for c, sl in zip(grasp.contacts, grasp.slices, strict=True):
        m = c.model
        e_star = m.modulus / (1 - m.poisson**2)
        k1, k2 = m.object_curvatures  # the ball's curvature at the contact (Hertz R*)
        r_star = 1 / math.sqrt((1 / m.fingertip_radius + k1) * (1 / m.fingertip_radius + k2))
        a = (3 * forces[sl][2] * r_star / (4 * e_star)) ** (1 / 3)
        out.append(3 * math.pi / 16 * m.friction.coefficient * a)
    return np.array(out)


@pytest.fixture(scope="session")
def hertz_spin():
    """The closed-form μ_spin per contact (a function of grasp and forces)."""
    return _hertz_spin


@pytest.fixture(scope="module")
def planned():
    """The Allegro ball grasp and its min-α linear forces."""
    scene = gp.load_scene(SPHERE)
    grasp = gp.build_grasp("allegro_right_hand", scene)
    sol = gp.optimize_forces(grasp, model="linear", objective="min_alpha")
    return grasp, sol.forces
