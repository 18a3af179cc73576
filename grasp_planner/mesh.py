"""Triangle-mesh objects (OBJ, STL, ... read by trimesh): ``object.shape: {mesh: {path, scale}}``.

The mesh must be closed (watertight) so that it has an inside. In the object frame
(the mesh file's coordinates times ``scale``):

- φ(p): trimesh's signed distance, negated (trimesh counts inside as positive; here
  φ < 0 inside, as for every :class:`~grasp_planner.shapes.Shape`);
- ν(p): the normal of the nearest triangle (``trimesh.proximity.closest_point``); on an
  edge or a vertex, that of one adjacent triangle, as for a box's edges;
- sharp edges: those whose two triangles' normals differ by :data:`SHARP_ANGLE` or more;
  a grasp search keeps contacts away from them only (the others approximate a smooth
  surface, see :meth:`Mesh.edge_violation`);
- ∇φ(p) off the surface: the unit direction from the nearest surface point;
- curvature: the faces are flat, so R_object = ∞ in the Hertz contact (a mesh that
  approximates a curved surface should be fine enough that this does not matter);
- collisions: a ``coal.Convex`` (exact signed distance) when the mesh is convex,
  otherwise a ``coal.BVHModelOBBRSS`` surface (see :mod:`grasp_planner.collision`).

Needs the ``mesh`` extra (``pip install 'grasp-planner[mesh]'``: trimesh and rtree).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .errors import InputError
from .shapes import Shape


def _load(path: Path, scale) -> Any:
    try:
        import trimesh
    except ImportError:  # pragma: no cover - the extra is installed in CI
        raise InputError("mesh objects need trimesh: pip install 'grasp-planner[mesh]'") from None
    if not path.is_file():
        raise InputError(f"path: mesh file not found: {path}")
    try:
        mesh: Any = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many kinds  # noqa: BLE001
        raise InputError(f"path: cannot read {path} as a mesh ({exc})") from None
    if len(mesh.faces) == 0:
        raise InputError(f"path: {path} has no triangles")
    mesh.apply_scale(scale)
    if not mesh.is_watertight:
        raise InputError(f"path: {path} is not closed (watertight), so it has no inside")
    if mesh.volume < 0:
        mesh.invert()  # type: ignore[attr-defined]
    return mesh


#: Dihedral angle (between the normals of two triangles) from which an edge is sharp [rad]:
#: the feature angle of trimesh's smooth shading. Finer edges approximate a smooth surface.
SHARP_ANGLE = np.radians(30.0)


def _smooth_patches(mesh) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """The patch of each face (F,), the sharp edges of each patch (s_k, 2, 3) and all (s, 2, 3).

    A patch is a set of faces connected across smooth edges, whose dihedral angle is
    below :data:`SHARP_ANGLE` (a flat facet, a cylinder's side, a whole ball); its sharp
    edges are those with a face in it: its boundary, and any crease ending inside it.
    """
    import trimesh

    sharp = mesh.face_adjacency_angles >= SHARP_ANGLE
    groups = trimesh.graph.connected_components(mesh.face_adjacency[~sharp],
                                                nodes=np.arange(len(mesh.faces)))
    label = np.empty(len(mesh.faces), dtype=np.int64)
    for k, group in enumerate(groups):
        label[group] = k
    segments = np.asarray(mesh.vertices[mesh.face_adjacency_edges[sharp]])  # (s, 2, 3)
    owner = label[mesh.face_adjacency[sharp]]  # (s, 2): the patches on either side
    patch = np.concatenate([owner[:, 0], owner[:, 1]])
    edge = np.tile(np.arange(len(segments)), 2)
    keep = np.concatenate([np.ones(len(segments), bool), owner[:, 1] != owner[:, 0]])
    patch, edge = patch[keep], edge[keep]
    order = np.argsort(patch, kind="stable")
    cuts = np.searchsorted(patch[order], np.arange(len(groups) + 1))
    return (label, [segments[edge[order[cuts[k]:cuts[k + 1]]]] for k in range(len(groups))],
            segments)


def _facet_width(mesh) -> float | None:
    """Median width [m] of the triangles across the bent smooth edges (None: no such edge).

    The width across an edge is the distance between its two triangles' centres, measured
    perpendicular to it; an edge is bent when its dihedral angle is between 0.1° (above the
    rounding of a float32 STL's flat faces) and :data:`SHARP_ANGLE`.
    """
    angles = mesh.face_adjacency_angles
    bent = (angles > np.radians(0.1)) & (angles < SHARP_ANGLE)
    if not bent.any():
        return None
    ends = np.asarray(mesh.vertices[mesh.face_adjacency_edges[bent]])
    along = ends[:, 1] - ends[:, 0]
    along /= np.linalg.norm(along, axis=1)[:, None]
    centres = np.asarray(mesh.triangles_center[mesh.face_adjacency[bent]])
    apart = centres[:, 1] - centres[:, 0]
    apart -= np.einsum("ij,ij->i", apart, along)[:, None] * along
    return float(np.median(np.linalg.norm(apart, axis=1)))


@dataclass(frozen=True, eq=False)
class Mesh(Shape):
    """A closed triangle mesh read from ``path``, scaled by ``scale`` (a number or 3)."""

    path: str
    scale: float | tuple[float, float, float] = 1.0
    kind: ClassVar[str] = "mesh"
    #: finite-difference step of the placement's derivatives [m]: trimesh's distances
    #: are good to ~1e-8 m, so a smaller step would differentiate noise
    step: ClassVar[float] = 1e-4
    mesh: Any = field(init=False, repr=False)
    convex: bool = field(init=False, repr=False)
    _patch: tuple = field(init=False, repr=False)  # see _smooth_patches
    #: median width [m] of the triangles across the bent smooth edges (None: flat-faced),
    #: see :attr:`curvature_step`
    facet_width: float | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        scale = np.asarray(self.scale, dtype=float)
        if scale.shape not in ((), (3,)) or not np.all(scale > 0):
            raise InputError(f"scale: must be a number > 0 or 3 of them (got {self.scale})")
        mesh = _load(Path(self.path), scale)
        object.__setattr__(self, "mesh", mesh)
        object.__setattr__(self, "convex", bool(mesh.is_convex))
        object.__setattr__(self, "_patch", _smooth_patches(mesh))
        object.__setattr__(self, "facet_width", _facet_width(mesh))

    def __reduce__(self):  # workers re-read the file rather than pickling trimesh caches
        return (Mesh, (self.path, self.scale))

    @property
    def diameter(self) -> float:
        """Diameter of the bounding sphere about the bounding box's centre [m]."""
        return float(np.linalg.norm(self.mesh.extents))

    def _closest(self, points):
        import trimesh

        p = np.asarray(points, dtype=float)
        flat = p.reshape(-1, 3)
        closest, distance, triangle = trimesh.proximity.closest_point(self.mesh, flat)
        return p, flat, closest, distance, triangle

    def signed_distance(self, points) -> np.ndarray:
        import trimesh

        p = np.asarray(points, dtype=float)
        return -trimesh.proximity.signed_distance(self.mesh, p.reshape(-1, 3)).reshape(
            p.shape[:-1])

    def outward_normal(self, points) -> np.ndarray:
        p, _, _, _, triangle = self._closest(points)
        return np.asarray(self.mesh.face_normals[triangle]).reshape(p.shape)

    def gradient(self, points) -> np.ndarray:
        p, flat, closest, distance, triangle = self._closest(points)
        normal = np.asarray(self.mesh.face_normals[triangle])
        inside = self.mesh.contains(flat)
        away = flat - closest
        far = distance > 1e-9
        direction = np.where(far[:, None], away / np.where(far, distance, 1.0)[:, None], normal)
        direction = np.where((inside & far)[:, None], -direction, direction)
        return direction.reshape(p.shape)

    def edge_violation(self, points, margin: float) -> np.ndarray:
        """(margin − distance to the nearest sharp edge of the point's smooth patch)₊ (...,) [m].

        Only sharp edges count (dihedral angle ≥ :data:`SHARP_ANGLE`): across the others
        the surface is smooth, so a contact on a fine mesh of a curved object may sit
        anywhere on it, however small its triangles.
        """
        p, flat, closest, _, triangle = self._closest(points)
        label, boundaries, _ = self._patch
        out = np.zeros(len(flat))
        for i, (x, f) in enumerate(zip(closest, triangle, strict=True)):
            seg = boundaries[label[int(f)]]
            if not len(seg):
                continue  # a closed smooth patch (a ball): no edge anywhere
            a, d = seg[:, 0], seg[:, 1] - seg[:, 0]
            s = np.clip(np.einsum("ij,ij->i", x - a, d) / np.einsum("ij,ij->i", d, d), 0, 1)
            out[i] = max(0.0, margin - float(np.min(np.linalg.norm(a + s[:, None] * d - x,
                                                                    axis=1))))
        return out.reshape(p.shape[:-1])

    @property
    def curvature_step(self) -> float:
        """Finite-difference step [m] of the normal's derivative (the curvature) in a placement.

        The facets' width: over it the normal of a faceted surface turns as that of the
        surface it approximates does (within a triangle it does not turn at all);
        :attr:`step` on a flat-faced mesh.
        """
        return self.step if self.facet_width is None else max(self.step, self.facet_width)

    @property
    def sharp_edges(self) -> np.ndarray:
        """The sharp edges (s, 2, 3) [m], dihedral angle ≥ :data:`SHARP_ANGLE` (none on a ball)."""
        return self._patch[2]

    def principal_axes(self) -> np.ndarray:
        return np.asarray(self.mesh.principal_inertia_vectors, dtype=float).T

    def sample_surface(self, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """n points (n, 3) uniform on the surface and their outward normals (n, 3)."""
        import trimesh

        points, faces = trimesh.sample.sample_surface(self.mesh, n, seed=seed)
        return np.asarray(points), np.asarray(self.mesh.face_normals[faces])

    def params(self) -> dict[str, object]:
        scale = self.scale if np.ndim(self.scale) == 0 else list(self.scale)  # type: ignore
        return {"path": str(self.path), "scale": scale}

    def coal_geometry(self):
        import coal

        vertices = np.asarray(self.mesh.vertices, dtype=float)
        faces = np.asarray(self.mesh.faces, dtype=np.int64)
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(len(faces), len(vertices))
        bvh.addVertices(vertices)
        bvh.addTriangles(faces)
        bvh.endModel()
        if self.convex:
            bvh.buildConvexRepresentation(False)
            return bvh.convex, True
        return bvh, False


__all__ = ["SHARP_ANGLE", "Mesh"]
