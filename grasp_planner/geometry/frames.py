"""Contact frames and the grasp matrix (pure numpy, no robot needed).

A contact frame has columns (t1, t2, n): n the inward normal (finger → object),
t1 × t2 = n. For contact i at p_i [m] with rotation R_i and contact dimension
d_i ∈ {3, 4}, the block of the grasp matrix about the object COM c [m] is

    G_i = [ R_i[:, :3]              0   ]     (6 × d_i; the last column only for d_i = 4)
          [ (p_i − c)^ R_i[:, :3]   n_i ]

so that the object wrench [force; moment about c] in the hand frame is G f.
"""

from __future__ import annotations

import numpy as np

from grasp_planner.errors import InputError, check_shape


def tangent_basis(normal) -> np.ndarray:
    """Rotation (3 × 3) with columns (t1, t2, n) for a normal (3,), deterministic in n.

    t1 is the normalised projection of the world axis least aligned with n onto the
    tangent plane, t2 = n × t1 (so t1 × t2 = n).
    """
    n = np.asarray(normal, dtype=float)
    check_shape("normal", n, (3,))
    norm = np.linalg.norm(n)
    if not norm > 1e-12:
        raise InputError(f"normal: must be a non-zero vector (got {n.tolist()})")
    n = n / norm
    axis = np.eye(3)[int(np.argmin(np.abs(n)))]
    t1 = axis - axis.dot(n) * n
    t1 /= np.linalg.norm(t1)
    t2 = (n[1] * t1[2] - n[2] * t1[1], n[2] * t1[0] - n[0] * t1[2], n[0] * t1[1] - n[1] * t1[0])
    return np.column_stack([t1, t2, n])  # n × t1 written out: np.cross dominates this call


def block_slices(dims) -> list[slice]:
    """The slice of each contact's block in a stacked vector, for contact dimensions ``dims``."""
    ends = np.cumsum(dims)
    return [slice(int(e - d), int(e)) for d, e in zip(dims, ends, strict=True)]


def skew(v) -> np.ndarray:
    """Cross-product matrix: skew(v) @ w = v × w."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def grasp_matrix_block(position, rotation, dim: int, com) -> np.ndarray:
    """G_i (6 × dim) of one contact; see the module docstring."""
    if dim not in (3, 4):
        raise InputError(f"contact dimension must be 3 or 4 (got {dim})")
    R = np.asarray(rotation, dtype=float)
    r = np.asarray(position, dtype=float) - np.asarray(com, dtype=float)
    block = np.zeros((6, dim))
    block[:3, :3] = R
    block[3:, :3] = skew(r) @ R
    if dim == 4:
        block[3:, 3] = R[:, 2]
    return block


def grasp_matrix(positions, rotations, dims, com) -> np.ndarray:
    """G (6 × Σ dims) for contacts at ``positions`` (n, 3) with ``rotations`` (n, 3, 3)."""
    return np.hstack([grasp_matrix_block(p, R, d, com)
                      for p, R, d in zip(positions, rotations, dims, strict=True)])
