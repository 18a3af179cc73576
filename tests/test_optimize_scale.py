"""Force-scale invariance: a grasp at kN loads gets the answer it gets at newton loads.

Independent truth: multiplying every force quantity of a grasp by s — the load, the
normal-force and joint-torque limits, and for a Hertz pad its modulus, which keeps the
patch radius a = (3 f_n R* / 4 E*)^⅓ and so A(f_n) at the scaled forces — multiplies the
optimal forces by s and leaves every α unchanged (Coulomb friction: capacity μ f_n).
So min_alpha's optimum must be the same number at every s, max_margin's margin and
min_force's Σ f_n must scale by s. The solver's tolerances are absolute, so this is
checked upwards from the examples' newtons, where grasps of heavy objects live.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from grasp_planner.contact import SoftContact
from grasp_planner.grasp import ForceLimits, Grasp
from grasp_planner.optimize import optimize_forces
from grasp_planner.problems import random_grasp

SCALES = (1e3, 1e4)


def _scaled(g: Grasp, s: float) -> Grasp:
    models = [dataclasses.replace(m, modulus=m.modulus * s) if isinstance(m, SoftContact)
              else m for m in g.models]
    lim = g.limits
    limits = ForceLimits(lim.min_normal * s, lim.max_normal * s,
                         None if lim.joint_torque is None else lim.joint_torque * s)
    return Grasp.from_contacts(np.array([c.position for c in g.contacts]),
                               np.array([c.rotation[:, 2] for c in g.contacts]), models, g.com,
                               g.w_ext * s, J=g.J, limits=limits)


def _grasps(kinds: list[str], seeds) -> list[Grasp]:
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        n = int(rng.integers(3, 7))
        out.append(random_grasp(rng, kinds=[str(k) for k in rng.choice(kinds, n)],
                                torque_limits=seed % 3 == 0))
    return out


def _compare(grasps, model: str, objective: str) -> None:
    power = 0 if objective == "min_alpha" else 1  # α is invariant; margins and Σ f_n scale
    for g in grasps:
        ref = optimize_forces(g, model, objective, cache=False)
        assert ref.status == "optimal"
        for s in SCALES:
            sol = optimize_forces(_scaled(g, s), model, objective, cache=False)
            assert sol.status == "optimal", (s, sol.reason)
            expected = ref.objective_value * s**power
            # (only the optimum is unique: the forces of the contacts that do not bind it
            # are not)
            assert sol.objective_value == pytest.approx(expected, rel=1e-6, abs=1e-12 * s), s


@pytest.mark.parametrize("model", ["linear", "ellipse", "box"])
@pytest.mark.parametrize("objective", ["min_alpha", "max_margin", "min_force"])
def test_constant_A_contacts_scale(model, objective):
    # points and very soft pads: A independent of f_n, the program exactly homogeneous
    _compare(_grasps(["point", "very_soft"], range(4)), model, objective)


@pytest.mark.parametrize("objective", ["min_alpha", "max_margin"])
def test_hertz_contacts_scale_with_their_modulus(objective):
    # the default soft="refine" path (A(f_n) linearised, Dinkelbach model steps)
    _compare(_grasps(["soft", "soft", "point"], range(4)), "linear", objective)
