"""Triangle meshes and line sets of a grasp for 3-D pictures (hand frame, metres).

Pure numpy (and Pinocchio for the hand's skeleton); shared by the matplotlib report
figure (:mod:`grasp_planner.viz.plotting`) and the browser page
(:mod:`grasp_planner.viz.html_view`). A mesh is (V (k, 3), F (t, 3) vertex indices).

- :func:`object_mesh`: the object's shape (sphere, box, cylinder) at its pose;
- :func:`cone_mesh`: the friction cone of a contact, apex at the contact point p,
  axis the inward normal n (into the object, clear of the finger), half-angle atan μ:
  a force the finger applies, f ∈ {‖f_t‖ ≤ μ f_n}, drawn as an arrow from p, lies in it;
- :func:`hand_skeleton`: the joint origins joined parent → child, and each named
  frame joined to its joint, at configuration q;
- :func:`force_arrows`: arrows f_i from p_i, scaled to a common length.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Mesh(NamedTuple):
    """A triangle mesh: vertices (k, 3) [m], faces (t, 3) int."""

    vertices: np.ndarray
    faces: np.ndarray


def _grid_faces(rows: int, cols: int, wrap: bool = True) -> np.ndarray:
    """Two triangles per cell of a rows × cols vertex grid (columns wrap around)."""
    faces = []
    last = cols if wrap else cols - 1
    for i in range(rows - 1):
        for j in range(last):
            a, b = i * cols + j, i * cols + (j + 1) % cols
            c, d = a + cols, b + cols
            faces += [(a, b, d), (a, d, c)]
    return np.array(faces, dtype=int)


def sphere_mesh(radius: float, n: int = 24) -> Mesh:
    """A UV sphere of ``radius`` about the origin (n latitude rings, 2n meridians)."""
    theta = np.linspace(0.0, np.pi, n + 1)
    phi = np.linspace(0.0, 2.0 * np.pi, 2 * n, endpoint=False)
    T, P = np.meshgrid(theta, phi, indexing="ij")
    V = radius * np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1)
    return Mesh(V.reshape(-1, 3), _grid_faces(n + 1, 2 * n))


def box_mesh(size) -> Mesh:
    """A box of edge lengths ``size`` (x, y, z) centred on the origin (12 triangles)."""
    h = np.asarray(size, dtype=float) / 2.0
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = [(a, b, c) for a, b, c, _ in quads] + [(a, c, d) for a, _, c, d in quads]
    return Mesh(corners, np.array(faces, dtype=int))


def cylinder_mesh(radius: float, length: float, n: int = 40) -> Mesh:
    """A closed cylinder along z, centred, with ``n`` segments around."""
    phi = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring = np.stack([radius * np.cos(phi), radius * np.sin(phi), np.zeros(n)], axis=-1)
    bottom, top = ring - [0, 0, length / 2], ring + [0, 0, length / 2]
    V = np.vstack([bottom, top, [[0, 0, -length / 2], [0, 0, length / 2]]])
    side = _grid_faces(2, n)
    caps = [(2 * n, (j + 1) % n, j) for j in range(n)]
    caps += [(2 * n + 1, n + j, n + (j + 1) % n) for j in range(n)]
    return Mesh(V, np.vstack([side, np.array(caps, dtype=int)]))


def object_mesh(scene) -> Mesh | None:
    """The object's shape in the hand frame, or None when the object file gives no shape."""
    shape = scene.object.shape
    if shape is None:
        return None
    if shape.kind == "sphere":
        mesh = sphere_mesh(shape.radius)
    elif shape.kind == "box":
        mesh = box_mesh(shape.size)
    elif shape.kind == "cylinder":
        mesh = cylinder_mesh(shape.radius, shape.length)
    else:  # a new shape kind without a mesh yet: draw nothing rather than something wrong
        return None
    return Mesh(scene.object.pose.transform_object_to_hand(mesh.vertices), mesh.faces)


def cone_mesh(apex, rotation, mu: float, height: float, n: int = 24) -> Mesh:
    """Friction cone: apex p (3,), contact frame ``rotation`` (columns t1, t2, n), axis n.

    The cone {x = p + s n + r (cos φ t1 + sin φ t2), 0 ≤ s ≤ height, r = μ s}.
    """
    R = np.asarray(rotation, dtype=float)
    phi = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    rim = (np.asarray(apex, float) + height * R[:, 2]
           + mu * height * (np.cos(phi)[:, None] * R[:, 0] + np.sin(phi)[:, None] * R[:, 1]))
    V = np.vstack([np.asarray(apex, float)[None, :], rim])
    F = np.array([(0, 1 + j, 1 + (j + 1) % n) for j in range(n)], dtype=int)
    return Mesh(V, F)


class Skeleton(NamedTuple):
    """The hand as line segments: ``segments`` (k, 2, 3) [m]; joint frames (origin, R)."""

    segments: np.ndarray
    joint_origins: np.ndarray
    joint_rotations: np.ndarray
    joint_names: list[str]


def hand_skeleton(hand, q, frames=()) -> Skeleton:
    """Joint origins joined parent → child, plus each frame of ``frames`` joined to its joint."""
    import pinocchio as pin

    model, data = hand.model, hand.data
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    pin.updateFramePlacements(model, data)
    origins = np.array([np.asarray(data.oMi[j].translation) for j in range(model.njoints)])
    rotations = np.array([np.asarray(data.oMi[j].rotation) for j in range(model.njoints)])
    segments = [(origins[model.parents[j]], origins[j]) for j in range(1, model.njoints)]
    for name in frames:
        fid = hand.frame_id(name)
        segments.append((origins[model.frames[fid].parentJoint],
                         np.asarray(data.oMf[fid].translation)))
    return Skeleton(np.array(segments).reshape(-1, 2, 3), origins[1:], rotations[1:],
                    [str(model.names[j]) for j in range(1, model.njoints)])


def force_arrows(positions, rotations, forces, length: float) -> tuple[np.ndarray, np.ndarray]:
    """(tails, heads) (n, 3): the force f_i = R_i [f_l, f_m, f_n] drawn from p_i, scaled.

    The longest arrow has ``length`` [m]; forces (n, ≥3) in contact coordinates [N].
    """
    P = np.asarray(positions, dtype=float)
    F = np.array([R @ np.asarray(f[:3], float) for R, f in zip(rotations, forces, strict=True)])
    top = float(np.max(np.linalg.norm(F, axis=1), initial=0.0))
    scale = length / top if top > 0 else 0.0
    return P, P + scale * F


def scene_size(points) -> float:
    """Half the largest extent of a point cloud (k, 3) [m], at least 1 cm."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    return max(float(np.max(np.ptp(P, axis=0))) / 2.0, 0.01)


__all__ = ["Mesh", "Skeleton", "box_mesh", "cone_mesh", "cylinder_mesh", "force_arrows",
           "hand_skeleton", "object_mesh", "scene_size", "sphere_mesh"]
