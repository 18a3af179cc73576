"""optimize.checks: the independent judge of candidate forces rejects what it must."""

from __future__ import annotations

import numpy as np
import pytest

from grasp_planner.optimize import optimize_forces
from grasp_planner.optimize.checks import Verifier
from grasp_planner.optimize.spec import make_spec
from grasp_planner.problems import sphere_grasp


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
