"""Fixtures and closed forms shared by the tests: the MuJoCo hand-off's, an unstable grasp."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import grasp_planner as gp

SPHERE = Path(__file__).resolve().parent.parent / "robots" / "allegro_sphere.yaml"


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


@pytest.fixture(scope="session")
def hertz_spin():
    """The closed-form μ_spin per contact (a function of grasp and forces)."""
    return _hertz_spin


@pytest.fixture(scope="module")
def planned():
    """The Allegro ball grasp and its min-α linear forces."""
    scene = gp.load_scene(SPHERE)
    grasp = gp.build_grasp("allegro_right_hand", scene)
    sol = gp.optimize_forces(grasp, model="linear", objective="min_alpha")
    return grasp, sol.forces


#: robots/allegro_box.yaml with the hand and two fingertips moved (candidate 96 of
#: ``plan-grasp robots/allegro_box.yaml --search 200 --seed 1``): index and thumb squeeze
#: ~19–20 N on opposite faces at offset points; MuJoCo drops it under gravity alone
OFFSET_PINCH = {
    "configuration": {
        "joint_0.0": -0.21095644325443944, "joint_1.0": 0.859252899844149,
        "joint_2.0": 0.42773563394017444, "joint_3.0": 0.48263241088281406,
        "joint_12.0": 0.9749052949009326, "joint_13.0": 0.6483672832282917,
        "joint_14.0": 0.6559075776535194, "joint_15.0": 0.9538494213986473,
        "joint_4.0": 0.019024811730304743, "joint_5.0": 0.3863370622824074,
        "joint_6.0": 0.7430781648108769, "joint_7.0": 1.3157206196945799,
        "joint_8.0": -0.002160889254647907, "joint_9.0": -0.0017753147542815765,
        "joint_10.0": 0.0004663777043481741, "joint_11.0": -0.024931155048177084},
    "pose": {"position": [0.08263087462723828, -0.00038961819911782574, 0.022038811390726665],
             "quaternion": [0.6988390129139936, -0.3204864020413943, 0.52435153426582,
                            0.3660163502482332]},
    "offsets": [[0.011912675776810367, 0.0011238082692106854, -0.0009084165158011748],
                [0.00968853992572505, 0.0008248511170614484, 0.007032198457177117],
                [-0.0018615373896291184, -0.0044572959576180075, 0.010984861899827095]],
}


@pytest.fixture()
def offset_pinch_document() -> dict:
    """The unstable Allegro box grasp as an object-file mapping (robots/allegro_box.yaml,
    hand and contacts moved)."""
    import yaml

    doc = yaml.safe_load((SPHERE.parent / "allegro_box.yaml").read_text())
    doc["configuration"] = dict(OFFSET_PINCH["configuration"])
    doc["object"]["pose"] = dict(OFFSET_PINCH["pose"])
    for contact, offset in zip(doc["contacts"], OFFSET_PINCH["offsets"], strict=True):
        contact["offset"] = list(offset)
    return doc
