"""The redistribution's SQP (default) against scipy's SLSQP on the shipped examples.

Both refine the same starting point on the same subsample, so on these problems they
should reach the same local optimum of the surrogate. Both stop when an iteration changes
the (merit) value by less than 10⁻¹⁰, but on these problems the value still creeps by
about 10⁻⁸–10⁻⁷ per iteration when they stop (the eigenvalue rows are only piecewise
smooth), so "the same optimum" is asserted to 10⁻⁶ relative: the SQP may be better by
any amount, never worse by more than that.
"""

from pathlib import Path

import numpy as np
import pytest

from grasp_planner import planner
from grasp_planner import redistribute as rd
from grasp_planner.stiffness import contact_stiffness, grasp_stiffness, stiffness_change

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
RTOL = 1e-6
CASES = [(ex, "finger", obj) for ex in ("allegro_sphere", "allegro_box", "allegro_cylinder",
                                         "tri_hand_sphere")
         for obj in ("max_alpha", "slip_fraction")]
CASES += [(ex, "joint", obj) for ex in ("allegro_sphere", "tri_hand_sphere")
          for obj in ("max_alpha", "slip_fraction")]


@pytest.fixture(scope="module")
def planned():
    cache = {}

    def get(example):
        if example not in cache:
            res = planner.analyse(None, ROBOTS / f"{example}.yaml", redistribute=False,
                                  samples=1000)
            assert res.report.status == "holds"
            cache[example] = (res.grasp, res.forces, res.wrenches)
        return cache[example]

    return get


def refined(r) -> float:
    """The refinement's best feasible surrogate value: its end point or best iterate."""
    s = r.optimizer["surrogate"]
    return min(s.get(r.optimizer["method"], np.inf), s.get("best_iterate", np.inf))


@pytest.mark.parametrize(("example", "per", "objective"), CASES)
def test_sqp_reaches_slsqps_optimum(planned, example, per, objective):
    g, f, W = planned(example)
    r = {m: rd.redistribute(g, f, W, per=per, objective=objective, method=m, n_opt=200)
         for m in rd.METHODS}
    sqp, slsqp = r["sqp"], r["slsqp"]
    assert sqp.optimizer["method"] == "sqp" and slsqp.optimizer["method"] == "slsqp"
    assert refined(sqp) <= refined(slsqp) + RTOL * abs(refined(slsqp))
    # the SQP's answer respects the band (recomputed, not read back) and the bounds
    Kg = grasp_stiffness(g, contact_stiffness(g, sqp.joint_scale))
    _, lo, hi = stiffness_change(grasp_stiffness(g), Kg)
    assert 0.8 - 1e-7 <= lo <= hi <= 1.2 + 1e-7
    assert np.all((sqp.scale >= 0.25 - 1e-12) & (sqp.scale <= 4.0 + 1e-12))
    # and on the full set it improves wherever SLSQP's answer did
    assert sqp.improved or not slsqp.improved


def test_unknown_method(planned):
    g, f, W = planned("tri_hand_sphere")
    with pytest.raises(rd.InputError, match="method"):
        rd.redistribute(g, f, W, method="cobyla")
