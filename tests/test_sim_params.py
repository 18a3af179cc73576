"""MuJoCo hand-off without MuJoCo: the contact-parameter formulas and the install hint."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from grasp_planner import cli
from grasp_planner.sim.params import DEXGRASPBENCH_SPIN, contact_params

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
SPHERE = ROBOTS / "allegro_sphere.yaml"


def test_contact_params_match_the_patch_formula(planned, hertz_spin):
    grasp, forces = planned
    params = contact_params(grasp, forces)
    expected = hertz_spin(grasp, forces)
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
