"""MuJoCo hand-off without MuJoCo: the contact-parameter formulas and the install hint."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from grasp_planner.cli import command as cli
from grasp_planner.sim.params import DEXGRASPBENCH_SPIN, contact_params

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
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
    assert len(err.splitlines()) == 1 and "pip install '.[sim]'" in err


def _phase(n, held=True, cone=0.5):
    from grasp_planner.sim.run import PhaseResult

    return PhaseResult(force=np.zeros((n, 4)), cone=np.full(n, cone), slip=np.zeros(n),
                       spin=np.zeros(n), slip_speed=np.zeros(n), spin_speed=np.zeros(n),
                       in_contact=np.ones(n, bool), drift=0.0 if held else 0.05, rotation=0.0)


def _result(held_labels, slip_labels=()):
    """A SimulationResult over the twelve axis pushes + two Monte Carlo ones, without MuJoCo:
    held where the label is in ``held_labels``; linear α = 1.2, ellipse α = 0.9 (slip
    predicted by linear only) and MuJoCo on its cone where the label is in ``slip_labels``."""
    from grasp_planner.sim.scene import SimOptions
    from grasp_planner.sim.verify import AXES, Disturbance, SimulationResult

    n = 2
    planned = np.tile([0.0, 0.0, 1.0, 0.0], (n, 1))
    result = SimulationResult(["a", "b"], planned, [], SimOptions(), 2.0, _phase(n))
    for label in (*AXES, "mc0", "mc1"):
        lin = 1.2 if label in slip_labels else 0.3
        alpha = {m: np.full(n, lin) for m in ("linear", "exact", "box")}
        alpha["ellipse"] = np.full(n, 0.9 if label in slip_labels else 0.3)
        result.disturbances.append(Disturbance(
            label, np.zeros(6), np.zeros((n, 4)), alpha,
            _phase(n, label in held_labels, 1.0 if label in slip_labels else 0.5)))
    return result


def test_six_direction_success_is_over_the_six_force_pushes_only():
    """DexGraspBench: the mean of 'held' over exactly ±Fx, ±Fy, ±Fz (torques and Monte Carlo
    samples do not count)."""
    result = _result({"+Fx", "-Fy", "+Fz", "+Tx", "+Ty", "+Tz", "-Tx", "mc0", "mc1"})
    assert result.six_direction_success() == pytest.approx(3 / 6)
    assert _result({"+Tx", "-Tz", "mc0"}).six_direction_success() == 0.0


def test_summary_words_the_agreement_as_a_fraction_of_the_disturbances():
    result = _result(set(), slip_labels={"+Tz", "-Tz", "+Fx"})
    line = result.summary()
    # linear predicts the three onsets MuJoCo shows: all 14 agree; ellipse predicts none.
    # No gross slip: linear's three predictions miss it (11/14), ellipse agrees on all
    assert "agree on linear 14/14 (onset), 11/14 (gross); ellipse 11/14 (onset), 14/14" in line
    onset = result.agreement("onset")
    assert onset["linear"]["both"] == 3 and onset["ellipse"]["observed_only"] == 3


def test_pad_solref_is_the_spring_of_the_closed_form():
    """s = k_n (1 − d) Â, so k_N = s / ((1 − d) Â) gives k_n back; the impedance is held
    constant (solimp d₀ = d_width = d) and the damping is −b d."""
    from grasp_planner.sim.params import pad_solref

    for k_n, diag, d, b in ((12432.2, 3.7, 0.99, 500.0), (1.8e4, 0.21, 0.9, 50.0)):
        solref, solimp = pad_solref(k_n, diag, d, b)
        assert solimp[:2] == [d, d]
        assert -solref[0] / ((1.0 - d) * diag) == pytest.approx(k_n, rel=1e-12)
        assert solref[1] == pytest.approx(-b * d)
    with pytest.raises(ValueError, match="impedance"):
        pad_solref(1e4, 1.0, 1.0, 500.0)
