"""Grasp as plain data: the public constructor, from_contacts, checks, and the deprecated shim."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grasp_planner.contact import PointContact, SoftContact
from grasp_planner.errors import InputError
from grasp_planner.frames import tangent_basis
from grasp_planner.friction import Coulomb
from grasp_planner.grasp import Contact, ForceLimits, Grasp
from grasp_planner.hand import load_hand
from grasp_planner.kinematics import build_grasp
from grasp_planner.scene import load_scene

ROBOTS = Path(__file__).resolve().parent.parent / "robots"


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


def test_deprecated_hand_scene_constructor_is_build_grasp():
    """The shim ``Grasp(hand, scene, q)`` warns and gives what build_grasp gives.

    It works only once ``grasp_planner.kinematics`` is imported (that module installs the
    builder into ``grasp`` at import time); the package ``__init__`` always imports it.
    """
    scene = load_scene(ROBOTS / "tri_hand_sphere.yaml")
    reference = build_grasp(None, scene)
    with pytest.warns(DeprecationWarning, match=r"kinematics\.build_grasp"):
        shim = Grasp(None, scene)
    assert type(shim) is Grasp
    for name in ("G", "J", "w_ext", "com", "joint_stiffness", "q"):
        np.testing.assert_array_equal(getattr(shim, name), getattr(reference, name))
    assert [c.frame for c in shim.contacts] == [c.frame for c in reference.contacts]
    assert (shim.robot, shim.name, shim.scene) == (reference.robot, reference.name, scene)
    hand = load_hand(reference.hand.urdf_path)
    q = reference.q.copy()
    with pytest.warns(DeprecationWarning):  # q positionally and by keyword
        np.testing.assert_array_equal(Grasp(hand, scene, q).J, reference.J)
    with pytest.warns(DeprecationWarning):
        np.testing.assert_array_equal(Grasp(hand, scene, q=q).J, reference.J)
    with pytest.warns(DeprecationWarning), pytest.raises(InputError, match=r"q: expected"):
        Grasp(hand, scene, q=np.zeros(1))
