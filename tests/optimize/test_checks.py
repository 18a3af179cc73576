"""optimize.checks: the independent judge of candidate forces rejects what it must."""

from __future__ import annotations

import numpy as np
import pytest

from grasp_planner.io.reference_grasps import sphere_grasp
from grasp_planner.mechanics import slip
from grasp_planner.mechanics.grasp import ForceLimits
from grasp_planner.optimize import optimize_forces
from grasp_planner.optimize.checks import Verifier
from grasp_planner.optimize.spec import make_spec


@pytest.mark.parametrize("objective", ["max_margin", "min_alpha"])
def test_forces_off_equilibrium_by_1e_5_are_rejected(objective):
    grasp = sphere_grasp(4)
    forces = optimize_forces(grasp, objective=objective).forces
    verifier = Verifier(make_spec(grasp, "linear", objective))
    assert verifier.evaluate(forces, grasp.w_ext).problems == ()
    # a push along the least-squares direction that moves G f + w_ext by exactly 1e-5 N
    rng = np.random.default_rng(1)
    for _ in range(3):
        target = rng.normal(size=6)
        target *= 1e-5 / np.abs(target).max()
        push = np.linalg.pinv(grasp.G) @ target
        off = forces + push
        moved = grasp.equilibrium_residual(off) - grasp.equilibrium_residual(forces)
        assert np.abs(moved).max() == pytest.approx(1e-5, rel=1e-6)
        problems = verifier.evaluate(off, grasp.w_ext).problems
        assert any("equilibrium residual" in p for p in problems), problems
        # the same push without its G-component (an internal force) stays in equilibrium
        internal = push - np.linalg.pinv(grasp.G) @ (grasp.G @ push)
        assert verifier.evaluate(forces + internal, grasp.w_ext).problems == ()
    # solver noise (1e-9 N) is not a violation
    tiny = forces + np.linalg.pinv(grasp.G) @ np.full(6, 1e-9)
    assert verifier.evaluate(tiny, grasp.w_ext).problems == ()


@pytest.mark.parametrize("whole_contact", [False, True])
def test_a_contact_at_exactly_zero_normal_force(whole_contact):
    """max_margin with f_min = 0 allows f_n = 0 exactly: that contact has no capacity, so its
    α is inf (slip.alpha's convention) and the objective −(worst margin) is inf (a margin of
    −inf); the other contacts' α are slip.alpha's. ``whole_contact``: its shear and torsion
    are 0 too (0/0, which must not become NaN)."""
    grasp = sphere_grasp(4, limits=ForceLimits(min_normal=0.0))
    spec = make_spec(grasp, "linear", "max_margin")
    forces = optimize_forces(grasp, objective="max_margin").forces.copy()
    if whole_contact:
        forces[grasp.slices[0]] = 0.0
    else:
        forces[spec.state_columns[2][0]] = 0.0
    assert forces[spec.state_columns[2][0]] == 0.0
    with np.errstate(all="raise"):  # the judge itself divides by no zero
        ev = Verifier(spec).evaluate(forces, grasp.w_ext)
    assert ev.alpha[0, 0] == np.inf
    expected = slip.alpha(forces, grasp.contacts, "linear")
    assert expected[0] == np.inf
    np.testing.assert_allclose(ev.alpha[0, 1:], expected[1:], rtol=1e-12)
    assert ev.value == np.inf
    assert not any("normal force" in p for p in ev.problems)  # 0 ≥ f_min = 0
