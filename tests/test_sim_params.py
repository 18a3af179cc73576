"""MuJoCo hand-off without MuJoCo: the contact-parameter formulas and the install hint."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

import grasp_planner as gp
from grasp_planner import cli
from grasp_planner.sim.params import DEXGRASPBENCH_SPIN, contact_params

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
SPHERE = ROBOTS / "allegro_sphere.yaml"


@pytest.fixture(scope="module")
def planned():
    scene = gp.load_scene(SPHERE)
    grasp = gp.build_grasp("allegro_right_hand", scene)
    sol = gp.optimize_forces(grasp, model="linear", objective="min_alpha")
    return grasp, sol.forces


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


def test_contact_params_match_the_patch_formula(planned):
    grasp, forces = planned
    params = contact_params(grasp, forces)
    expected = _hertz_spin(grasp, forces)
    np.testing.assert_allclose([p.mu_spin for p in params], expected, rtol=1e-9)
    fn = forces[grasp.normal_index]
    # MuJoCo's torque limit μ_spin f_n is the patch's m_max = f_max / A at the planned force
    np.testing.assert_allclose([p.max_torsion for p in params],
                               [c.model.max_torsion(f) for c, f in zip(grasp.contacts, fn,
                                                                         strict=True)],
                               rtol=1e-9)
    assert all(p.condim == 4 and p.friction[:2] == pytest.approx([0.8, 0.8]) for p in params)
    assert 5e-4 < min(expected) and max(expected) < 2e-3  # ≈ 0.001 m, not DexGraspBench's 0.02
    fixed = contact_params(grasp, forces, spin=DEXGRASPBENCH_SPIN)
    assert all(p.friction[2] == 0.02 for p in fixed)



def test_cli_says_how_to_install_mujoco_when_missing(monkeypatch, capsys):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "mujoco" else real(name, *a))
    assert cli.main(["allegro_right_hand", str(SPHERE), "--simulate"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'grasp-planner[sim]'" in err
