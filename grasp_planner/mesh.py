"""Triangle-mesh objects (OBJ, STL, ... read by trimesh): ``object.shape: {mesh: {path, scale}}``.

The mesh must be closed (watertight) so that it has an inside. In the object frame
(the mesh file's coordinates times ``scale``):

- φ(p): trimesh's signed distance, negated (trimesh counts inside as positive; here
  φ < 0 inside, as for every :class:`~grasp_planner.shapes.Shape`);
- ν(p): the normal of the nearest triangle (``trimesh.proximity.closest_point``); on an
  edge or a vertex, that of one adjacent triangle, as for a box's edges;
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
    _edges: dict = field(init=False, repr=False)

    def __post_init__(self) -> None:
        scale = np.asarray(self.scale, dtype=float)
        if scale.shape not in ((), (3,)) or not np.all(scale > 0):
            raise InputError(f"scale: must be a number > 0 or 3 of them (got {self.scale})")
        mesh = _load(Path(self.path), scale)
        object.__setattr__(self, "mesh", mesh)
        object.__setattr__(self, "convex", bool(mesh.is_convex))
        # the edges around each face: a flat facet's boundary (coplanar triangles merged)
        edges = {f: np.asarray(mesh.vertices[mesh.faces[f][[0, 1, 1, 2, 2, 0]]]).reshape(3, 2, 3)
                 for f in range(len(mesh.faces))}
        for facet, boundary in zip(mesh.facets, mesh.facets_boundary, strict=True):
            segments = np.asarray(mesh.vertices[boundary])
            for f in facet:
                edges[int(f)] = segments
        object.__setattr__(self, "_edges", edges)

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
        """(margin − distance to the nearest edge of the point's flat facet)₊ (...,) [m]."""
        p, flat, closest, _, triangle = self._closest(points)
        out = np.empty(len(flat))
        for i, (x, f) in enumerate(zip(closest, triangle, strict=True)):
            seg = self._edges[int(f)]
            a, d = seg[:, 0], seg[:, 1] - seg[:, 0]
            s = np.clip(np.einsum("ij,ij->i", x - a, d) / np.einsum("ij,ij->i", d, d), 0, 1)
            out[i] = max(0.0, margin - float(np.min(np.linalg.norm(a + s[:, None] * d - x,
                                                                    axis=1))))
        return out.reshape(p.shape[:-1])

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


__all__ = ["Mesh"]
