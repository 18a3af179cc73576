"""Grasp as plain data: the public constructor, from_contacts, checks, and the deprecated shim."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grasp_planner.analysis.kinematics import build_grasp
from grasp_planner.errors import InputError
from grasp_planner.geometry.frames import tangent_basis
from grasp_planner.io.object_file import load_scene
from grasp_planner.mechanics.contact import PointContact, SoftContact
from grasp_planner.mechanics.friction import Coulomb
from grasp_planner.mechanics.grasp import Contact, ForceLimits, Grasp

ROBOTS = Path(__file__).resolve().parents[2] / "robots"


def two_contacts():
    """A point contact at +x pressing along −x and a soft one at −y pressing along +y."""
    return [
        Contact("a", np.array([0.03, 0.0, 0.0]), tangent_basis([-1.0, 0.0, 0.0]),
                PointContact(Coulomb(0.5))),
        Contact("b", np.array([0.0, -0.02, 0.0]), tangent_basis([0.0, 1.0, 0.0]),
                SoftContact(Coulomb(0.5))),
    ]


def test_constructor_builds_the_grasp_matrix():
    contacts = two_contacts()
    com = np.array([0.0, 0.0, 0.01])
    grasp = Grasp(contacts, com, [0, 0, -1.0, 0, 0, 0], name="pair")
    assert grasp.dims == [3, 4] and grasp.m == 7 and grasp.J is None
    assert [s.start for s in grasp.slices] == [0, 3] and list(grasp.normal_index) == [2, 5]
    # G f as the sum of the contact forces and their moments about the COM, computed here
    rng = np.random.default_rng(3)
    f = rng.normal(size=7)
    force, moment = np.zeros(3), np.zeros(3)
    for c, sl in zip(contacts, grasp.slices, strict=True):
        block = f[sl]
        fc = c.rotation @ block[:3]
        force += fc
        moment += np.cross(c.position - com, fc) + (block[3] * c.normal if c.dim == 4 else 0.0)
    np.testing.assert_allclose(grasp.G @ f, np.concatenate([force, moment]), atol=1e-15)
    np.testing.assert_allclose(grasp.equilibrium_residual(f),
                               np.concatenate([force, moment]) + [0, 0, -1.0, 0, 0, 0])
    assert grasp.limits == ForceLimits() and grasp.hand is None and grasp.robot == ""
    assert repr(grasp) == "<Grasp 'pair': 2 contacts (a, b), m=7>"


def test_from_contacts_matches_the_constructor():
    contacts = two_contacts()
    grasp = Grasp.from_contacts([c.position for c in contacts], [c.normal for c in contacts],
                                [c.model for c in contacts], [0, 0, 0.01], frames=["a", "b"])
    direct = Grasp(contacts, [0, 0, 0.01])
    np.testing.assert_array_equal(grasp.G, direct.G)
    assert [c.frame for c in grasp.contacts] == ["a", "b"]


def test_bad_shapes_are_input_errors():
    contacts = two_contacts()
    with pytest.raises(InputError, match=r"com: expected shape \(3,\), got \(2,\)"):
        Grasp(contacts, [0.0, 0.0])
    with pytest.raises(InputError, match="com: .* required"):
        Grasp(contacts)
    with pytest.raises(InputError, match=r"w_ext: expected shape \(6,\)"):
        Grasp(contacts, np.zeros(3), np.zeros(5))
    with pytest.raises(InputError, match=r"J: expected shape \(7, \*\), got \(6, 2\)"):
        Grasp(contacts, np.zeros(3), J=np.zeros((6, 2)))
    with pytest.raises(InputError, match="no hand Jacobian"):
        Grasp(contacts, np.zeros(3)).joint_torques(np.zeros(7))
    J = np.arange(14.0).reshape(7, 2)
    np.testing.assert_allclose(Grasp(contacts, np.zeros(3), J=J).joint_torques(np.ones(7)),
                               J.sum(axis=0))


def test_a_hand_in_the_contacts_slot_is_an_input_error():
    """The old ``Grasp(hand, scene, q)`` form is gone: a hand (or anything but a list of
    contacts) first is a one-line error that names build_grasp."""
    scene = load_scene(ROBOTS / "tri_hand_sphere.yaml")
    hand = build_grasp(None, scene).hand
    with pytest.raises(InputError, match=r"^contacts: must be a list of Contact .*build_grasp"):
        Grasp(hand, scene)
