"""Stiffness redistribution: improves slip, keeps the grasp stiffness, respects the bounds."""

import json

import numpy as np
import pytest

from grasp_planner.analysis import redistribute as rd
from grasp_planner.analysis.disturbances import evaluate_disturbances, sample_wrenches
from grasp_planner.errors import InputError
from grasp_planner.io.reference_grasps import TETRA, squeeze_forces, tetra_grasp
from grasp_planner.mechanics.contact import SoftContact
from grasp_planner.mechanics.friction import Coulomb
from grasp_planner.mechanics.grasp import Grasp
from grasp_planner.mechanics.stiffness import (
    contact_stiffness,
    force_sensitivity,
    grasp_stiffness,
    stiffness_change,
)


def make_grasp(mus=(0.4, 0.9, 0.9, 0.9), seed=0, nj=4):
    """Four soft fingers on a sphere; finger 0 has the lowest friction (the clear worst)."""
    g = tetra_grasp([SoftContact(Coulomb(mu)) for mu in mus], joints_per_finger=nj,
                    joint_stiffness=np.full(4 * nj, 2.0), seed=seed)
    return g, squeeze_forces(g)


@pytest.fixture(scope="module")
def case():
    g, f = make_grasp()
    W = sample_wrenches(1.0, 0.03, 6000, seed=0)
    return g, f, W


def check_constraint(g, result, tol, band=True):
    Kg0 = grasp_stiffness(g)
    Kg = grasp_stiffness(g, contact_stiffness(g, result.joint_scale))
    log_det, lo, hi = stiffness_change(Kg0, Kg)  # recomputed, not read back from the result
    assert lo >= 1 - tol - 1e-7
    if band:
        assert hi <= 1 + tol + 1e-7
    assert (log_det, lo, hi) == (pytest.approx(result.logdet_ratio),
                                 pytest.approx(result.min_ratio), pytest.approx(result.max_ratio))


@pytest.mark.parametrize("objective", ["max_alpha", "slip_fraction"])
def test_per_finger_improves_within_constraint_and_bounds(case, objective):
    g, f, W = case
    r = rd.redistribute(g, f, W, objective=objective, bounds=(0.25, 4.0),
                        stiffness_tolerance=0.2)
    assert r.before.slip_fraction > 0.02  # the test grasp does slip
    assert r.improved and r.note == ""
    assert r.after.alpha_max < r.before.alpha_max
    assert r.after.slip_fraction < r.before.slip_fraction
    # after is an honest re-evaluation on the full set with the reported scales
    again = evaluate_disturbances(g, f, force_sensitivity(g, contact_stiffness(g, r.joint_scale)),
                                  W)
    assert again.alpha_max == pytest.approx(r.after.alpha_max)
    assert np.all((r.scale >= 0.25 - 1e-12) & (r.scale <= 4.0 + 1e-12))
    check_constraint(g, r, 0.2)
    # the paper's heuristic direction: the worst finger relaxed, the others stiffened
    assert r.worst_finger == "contact_0"
    assert r.heuristic_scale[0] < 1 and np.all(r.heuristic_scale[1:] > 1)
    assert r.optimizer["heuristic_factor"] == pytest.approx(1 / r.heuristic_scale[0])


def test_per_joint_and_floor_constraint(case):
    g, f, W = case
    r = rd.redistribute(g, f, W, per="joint", bounds=(0.5, 2.0), stiffness_tolerance=0.1)
    assert r.names == tuple(f"joint_{j}" for j in range(16))
    assert np.all((r.scale >= 0.5 - 1e-12) & (r.scale <= 2.0 + 1e-12))
    np.testing.assert_allclose(r.joint_scale, r.scale)
    check_constraint(g, r, 0.1)
    assert r.after.alpha_max < r.before.alpha_max
    finger = rd.redistribute(g, f, W, per="finger", bounds=(0.5, 2.0), stiffness_tolerance=0.1)
    # the finger solution is one of the joint search's starting points
    assert r.optimizer["subsample_metric"][r.optimizer["chosen"]] <= \
        finger.optimizer["subsample_metric"][finger.optimizer["chosen"]] + 1e-12
    floor = rd.redistribute(g, f, W, constraint="floor", stiffness_tolerance=0.1)
    check_constraint(g, floor, 0.1, band=False)
    assert floor.max_ratio > 1.1  # the floor lets the grasp stiffen; the band would not
    assert floor.after.alpha_max <= r.after.alpha_max + 0.05


def test_to_dict_matches_the_report_layout(case):
    g, f, W = case
    d = rd.redistribute(g, f, W[:1000]).to_dict()
    assert set(d["before"]) >= {"scale", "slip_fraction", "alpha_max"}
    assert d["before"]["scale"] == {f"contact_{i}": 1.0 for i in range(4)}
    assert list(d["after"]["scale"]) == [f"contact_{i}" for i in range(4)]
    json.dumps(d, allow_nan=False)


def test_cannot_improve_says_so(case):
    g, f, W = case
    r = rd.redistribute(g, f, W[:500], bounds=(1.0, 1.0))
    assert not r.improved
    assert "cannot improve" in r.note and f"{r.before.alpha_max:.4g}" in r.note
    np.testing.assert_array_equal(r.scale, 1.0)
    assert r.after is r.before


@pytest.mark.parametrize("per", ["finger", "joint"])
@pytest.mark.parametrize("objective", ["max_alpha", "slip_fraction"])
def test_surrogate_and_constraint_gradients(case, per, objective):
    g, f, W = case
    prob = rd._Problem(g, f, W[:300], "linear", per, objective, 0.2, True, 0.02, 16)
    x = np.random.default_rng(1).normal(size=prob.size) * 0.3
    h = 1e-6
    E = np.eye(prob.size)
    fd = np.array([(prob.surrogate(x + h * e) - prob.surrogate(x - h * e)) / (2 * h) for e in E])
    np.testing.assert_allclose(prob.surrogate_grad(x), fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max())
    cfd = np.array([(prob.constraints(x + h * e) - prob.constraints(x - h * e)) / (2 * h)
                    for e in E]).T
    np.testing.assert_allclose(prob.constraints_jac(x), cfd, rtol=1e-5,
                               atol=1e-7 * np.abs(cfd).max())


def test_bad_inputs(case):
    g, f, W = case
    with pytest.raises(InputError, match="bounds"):
        rd.redistribute(g, f, W, bounds=(2.0, 4.0))
    with pytest.raises(InputError, match="per"):
        rd.redistribute(g, f, W, per="palm")
    with pytest.raises(InputError, match="objective"):
        rd.redistribute(g, f, W, objective="min_force")
    with pytest.raises(InputError, match="stiffness_tolerance"):
        rd.redistribute(g, f, W, stiffness_tolerance=1.5)
    bare = Grasp.from_contacts(0.035 * TETRA, -TETRA, g.models, [0, 0, 0])
    with pytest.raises(InputError, match="no hand Jacobian"):
        rd.redistribute(bare, f, W)


def test_the_default_band_is_twenty_percent_and_binds_on_the_ball():
    """The planner's default path (no tolerance given): every principal grasp-stiffness
    ratio within [0.8, 1.2], and the band binding at its top for the Allegro ball, so a
    looser default band would move it outside. (The box used to bind at both ends with a
    stiffness that raised its slip fraction; it now keeps the nominal stiffness.)"""
    from pathlib import Path

    import grasp_planner as gp

    ball = Path(__file__).resolve().parents[2] / "robots" / "allegro_sphere.yaml"
    report = gp.plan(None, ball).to_dict()
    band = report["stiffness"]["grasp_stiffness"]
    assert report["stiffness"]["improved"]
    assert band["constraint"] == "band" and band["tolerance"] == 0.2
    assert 0.8 - 1e-9 <= band["min_ratio"] <= band["max_ratio"] <= 1.2 + 1e-9
    assert band["min_ratio"] < 0.95
    assert band["max_ratio"] == pytest.approx(1.2, abs=1e-6)
