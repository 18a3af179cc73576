"""The redistribution's SQP (default) against scipy's SLSQP on the shipped examples.

Both refine the same starting point on the same subsample; both are local methods. Per
finger (the CLI default) the SQP's answer is never worse than SLSQP's on these problems.
Both stop when an iteration changes the (merit) value by less than 10⁻¹⁰, but the value
still creeps by about 10⁻⁸–10⁻⁷ per iteration when they stop (the eigenvalue rows are only
piecewise smooth), so "never worse" is asserted to 10⁻⁶ relative: the SQP may be better by
any amount. Per joint both are local and may differ: on allegro_cylinder (max_alpha,
floor, the CLI's 2000-wrench subsample) the SQP ends at another local minimum, 6.5e-4
worse than SLSQP's, after its iteration limit; there only what the search guarantees is
asserted (test_per_joint_answer_is_feasible_and_no_worse_than_its_starts).
"""

from pathlib import Path

import numpy as np
import pytest

from grasp_planner.analysis import planner
from grasp_planner.analysis import redistribute as rd
from grasp_planner.mechanics import slip
from grasp_planner.mechanics.stiffness import (
    contact_stiffness,
    force_sensitivity,
    grasp_stiffness,
    stiffness_change,
)

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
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


def test_per_joint_answer_is_feasible_and_no_worse_than_its_starts():
    """allegro_cylinder per joint (max_alpha, floor) with the CLI's defaults (10⁴ disturbances,
    a 2000-wrench subsample): the SQP and SLSQP reach different local minima, the SQP at its
    iteration limit. Guaranteed: the chosen scales keep the stiffness floor and the bounds
    (recomputed here), the chosen candidate's subsample max α (recomputed) is no worse than
    the heuristic's and the start's, and an unconverged refinement is said so in the note."""
    res = planner.analyse(None, ROBOTS / "allegro_cylinder.yaml", redistribute=False)
    g, f, W = res.grasp, res.forces, res.wrenches
    r = rd.redistribute(g, f, W, per="joint", objective="max_alpha", constraint="floor",
                        n_opt=2000)
    Kg0 = grasp_stiffness(g)
    _, lo, _ = stiffness_change(Kg0, grasp_stiffness(g, contact_stiffness(g, r.joint_scale)))
    assert lo >= 0.8 - 1e-7
    assert np.all((r.scale >= 0.25 - 1e-12) & (r.scale <= 4.0 + 1e-12))
    sub = r.optimizer["subsample_metric"]
    assert sub[r.optimizer["chosen"]] <= min(sub["heuristic"], sub["start"])
    # the chosen candidate's max α, recomputed on the same subsample from its scales
    n_opt = r.optimizer["subsample"]
    rng = np.random.default_rng(0)
    Wsub = W if len(W) <= n_opt else W[np.sort(rng.choice(len(W), n_opt, replace=False))]
    S = force_sensitivity(g, contact_stiffness(g, r.joint_scale))
    F = f[None, :] + Wsub @ S.T
    # the optimiser's floor on f_n (module docstring): a separating contact stays finite
    F[:, g.normal_index] = np.maximum(F[:, g.normal_index],
                                      1e-3 * np.mean(np.abs(f[g.normal_index])))
    alpha = slip.alpha(F, [c.model for c in g.contacts], "linear")
    assert float(alpha.max()) == pytest.approx(sub[r.optimizer["chosen"]], rel=1e-9)
    # on the full set it is no worse than the nominal stiffness (kept if not better)
    assert r.after.alpha_max <= r.before.alpha_max
    if r.optimizer["status"] != 0:  # 200 iterations, status 1, when this test was written
        assert f"status {r.optimizer['status']}" in r.note
        assert f"after {r.optimizer['iterations']} iterations" in r.note
    else:
        assert "refinement stopped" not in r.note
