"""problems: the shared reference grasps are what their docstrings say."""

from __future__ import annotations

import numpy as np

from grasp_planner.io import reference_grasps as problems
from grasp_planner.mechanics.contact import PointContact, SoftContact
from grasp_planner.mechanics.friction import Coulomb


def test_tetra_grasp_geometry_and_joints():
    g = problems.tetra_grasp(palm=True, seed=3)
    positions = np.array([c.position for c in g.contacts])
    np.testing.assert_allclose(np.linalg.norm(positions, axis=1), 0.035, rtol=1e-12)
    for c in g.contacts:  # inward normals: from the contact point towards the centre
        np.testing.assert_allclose(c.normal, -c.position / 0.035, atol=1e-12)
    # regular tetrahedron: every pair of vertex directions at cos = −1/3
    cos = problems.TETRA @ problems.TETRA.T
    np.testing.assert_allclose(cos[~np.eye(4, dtype=bool)], -1.0 / 3.0, atol=1e-12)
    assert g.J.shape == (16, 13)
    for i, sl in enumerate(g.slices):  # finger i moves only its own 3 joints and the palm
        own = np.zeros(13, bool)
        own[3 * i:3 * i + 3] = True
        own[-1] = i < 2
        assert np.all(g.J[sl][:, ~own] == 0) and np.all(np.abs(g.J[sl][:, own]).max(0) > 0)
    np.testing.assert_allclose(g.w_ext, [0, 0, -0.1 * problems.GRAVITY, 0, 0, 0])
    assert np.all((1 <= g.joint_stiffness) & (g.joint_stiffness <= 3))
    assert problems.tetra_grasp(seed=3).J.shape == (16, 12)  # no palm by default


def test_squeeze_forces_balance_the_load():
    models = [SoftContact(Coulomb(0.5)), PointContact(Coulomb(0.9))] * 2
    g = problems.tetra_grasp(models)
    f = problems.squeeze_forces(g, squeeze=2.0)
    np.testing.assert_allclose(g.equilibrium_residual(f), 0.0, atol=1e-12)
    # the squeeze itself is internal (the normals sum to zero), so only the load is corrected
    f_n = f[g.normal_index]
    assert np.all(np.abs(f_n - 2.0) < 0.5) and np.ptp(f_n) > 0  # corrected, not untouched


def test_fibonacci_sphere_is_spread():
    d = problems.fibonacci_sphere(50)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=1e-12)
    assert np.linalg.norm(d.mean(axis=0)) < 0.02  # balanced over the sphere
    nearest = np.sort(d @ d.T, axis=1)[:, -2]  # cos of the angle to the nearest neighbour
    assert nearest.max() < np.cos(0.2)
