"""frames: contact frames, cross-product matrices, block slices and the grasp matrix."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grasp_planner.errors import InputError
from grasp_planner.geometry.frames import (
    block_slices,
    grasp_matrix,
    grasp_matrix_block,
    skew,
    tangent_basis,
)

vectors = st.lists(st.floats(-10, 10, allow_nan=False), min_size=3, max_size=3).filter(
    lambda v: np.linalg.norm(v) > 1e-6)


@settings(max_examples=200, deadline=None)
@given(vectors)
def test_tangent_basis_is_a_right_handed_frame_around_n(v):
    R = tangent_basis(v)
    n = np.asarray(v) / np.linalg.norm(v)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(R[:, 2], n, atol=1e-12)
    np.testing.assert_allclose(np.cross(R[:, 0], R[:, 1]), n, atol=1e-12)
    np.testing.assert_array_equal(tangent_basis(v), R)  # deterministic
    np.testing.assert_allclose(tangent_basis(3.0 * np.asarray(v)), R, atol=1e-12)  # scale-free


def test_tangent_basis_uses_the_least_aligned_axis():
    # n = z: the least aligned axis is x (first of the ties), so t1 = x, t2 = n × t1 = y
    np.testing.assert_allclose(tangent_basis([0, 0, 2.0]), np.eye(3), atol=1e-15)
    R = tangent_basis([1.0, 0.0, 0.0])  # x: t1 from y, t2 = x × y = z
    np.testing.assert_allclose(R, np.column_stack([[0, 1, 0], [0, 0, 1], [1, 0, 0]]), atol=1e-15)
    with pytest.raises(InputError, match="non-zero"):
        tangent_basis([0, 0, 0])
    with pytest.raises(InputError, match=r"normal: expected shape \(3,\)"):
        tangent_basis([1, 0])


def test_skew_is_the_cross_product():
    rng = np.random.default_rng(0)
    for _ in range(5):
        v, w = rng.normal(size=(2, 3))
        np.testing.assert_allclose(skew(v) @ w, np.cross(v, w), atol=1e-14)
        np.testing.assert_allclose(skew(v).T, -skew(v))


def test_block_slices():
    assert block_slices([4, 3, 4]) == [slice(0, 4), slice(4, 7), slice(7, 11)]
    assert block_slices([]) == []


def test_grasp_matrix_is_force_and_moment_about_the_com():
    rng = np.random.default_rng(5)
    positions = rng.normal(size=(3, 3)) * 0.05
    rotations = [tangent_basis(n) for n in rng.normal(size=(3, 3))]
    dims, com = [4, 3, 4], np.array([0.01, -0.02, 0.03])
    G = grasp_matrix(positions, rotations, dims, com)
    assert G.shape == (6, 11)
    f = rng.normal(size=11)
    force, moment = np.zeros(3), np.zeros(3)
    for p, R, sl in zip(positions, rotations, block_slices(dims), strict=True):
        fc = R @ f[sl][:3]  # contact coordinates → hand frame
        force += fc
        moment += np.cross(p - com, fc)
        if sl.stop - sl.start == 4:
            moment += f[sl][3] * R[:, 2]  # torsion about the normal
    np.testing.assert_allclose(G @ f, np.concatenate([force, moment]), atol=1e-14)
    with pytest.raises(InputError, match="dimension must be 3 or 4"):
        grasp_matrix_block(positions[0], rotations[0], 6, com)
