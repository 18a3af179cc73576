"""The stiffness redistribution never reports a stiffness that raises the slip fraction.

It minimises max α (default) or the slip fraction on a subsample; a stiffness that lowers
max α can still make more of the full set's samples slip (the Allegro box: 0.8218 → 0.8269,
the tri-hand ball: 0.8703 → 0.8714). Whatever it reports is judged against the nominal
stiffness on the same samples, and the nominal one is kept when it is not better.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hs

import grasp_planner as gp
from grasp_planner.analysis import redistribute as rd
from grasp_planner.analysis.disturbances import evaluate_disturbances, sample_wrenches
from grasp_planner.io.reference_grasps import squeeze_forces, tetra_grasp
from grasp_planner.mechanics.contact import PointContact, SoftContact, VerySoftContact
from grasp_planner.mechanics.friction import Coulomb
from grasp_planner.mechanics.stiffness import contact_stiffness, force_sensitivity

ROBOTS = Path(__file__).resolve().parents[2] / "robots"


def _slip_fraction(grasp, forces, joint_scale, wrenches) -> float:
    """The slip fraction at a joint scale, recomputed from the stiffness model."""
    S = force_sensitivity(grasp, contact_stiffness(grasp, joint_scale))
    return evaluate_disturbances(grasp, forces, S, wrenches).slip_fraction


@pytest.mark.parametrize("name", ["allegro_box", "tri_hand_sphere"])
def test_the_shipped_examples_no_longer_raise_their_slip_fraction(name):
    """Before: after 0.8269 > before 0.8218 (box), 0.8714 > 0.8703 (tri hand)."""
    st = gp.plan(None, ROBOTS / f"{name}.yaml").stiffness
    assert st.after.slip_fraction <= st.before.slip_fraction
    assert not st.improved and set(st.after.scale.values()) == {1.0}
    assert "raise the slip fraction" in st.note and f"{st.before.slip_fraction:.4g}" in st.note


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=hs.integers(0, 10_000),
       kinds=hs.lists(hs.sampled_from(["soft", "very_soft", "point"]), min_size=4, max_size=4),
       mu=hs.floats(0.3, 1.0), force=hs.floats(1.0, 4.0), torque=hs.floats(0.005, 0.05),
       squeeze=hs.floats(0.5, 3.0), objective=hs.sampled_from(rd.OBJECTIVES))
def test_the_reported_slip_fraction_is_never_above_the_nominal_one(seed, kinds, mu, force,
                                                                  torque, squeeze, objective):
    """Tetrahedral grasps (problems.tetra_grasp) of random contact types, squeezed so that a
    good part of the disturbances slip: where a stiffness lowers max α on the subsample at
    the price of more slipping samples on the full set (about 1 draw in 13 before the fix),
    the nominal stiffness is kept."""
    make = {"soft": lambda: SoftContact(Coulomb(mu)),
            "very_soft": lambda: VerySoftContact(Coulomb(mu), radius=0.005),
            "point": lambda: PointContact(Coulomb(mu))}
    g = tetra_grasp([make[k]() for k in kinds], joints_per_finger=3, seed=seed)
    f = squeeze_forces(g, squeeze)
    W = sample_wrenches(force, torque, 400, seed=seed)
    r = rd.redistribute(g, f, W, objective=objective, n_opt=200, maxiter=15, seed=seed)
    nominal = _slip_fraction(g, f, None, W)
    reported = _slip_fraction(g, f, r.joint_scale, W)
    assert r.before.slip_fraction == nominal and r.after.slip_fraction == reported
    assert reported <= nominal
    if r.improved:
        assert (r.after.alpha_max, r.after.slip_fraction) < (r.before.alpha_max, nominal) \
            if objective == "max_alpha" else \
            (reported, r.after.alpha_max) < (nominal, r.before.alpha_max)
    else:
        assert np.all(r.joint_scale == 1.0) and r.note.startswith("cannot improve")
