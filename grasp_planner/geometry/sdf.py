"""Signed distance fields of mesh objects: built once per mesh, cached, queried in batch.

A closed triangle mesh's exact signed distance costs a nearest-triangle search per point
(trimesh's ``closest_point``: milliseconds a point on a 20k-triangle mesh) and a ray
parity test for the sign. A grasp search asks for it thousands of times per candidate, so
it asks a :class:`DistanceField` instead:

- **the grid**: nodes x_ijk = origin + h (i, j, k) over the mesh's bounding box grown by
  :data:`MARGIN` on every side, the spacing h the smallest that keeps the node count at
  most :data:`NODES` (and at least :data:`MIN_SPACING`);
- **the node values**, exact: the unsigned distance to the mesh by coal (the nearest
  point on the BVH surface and its triangle, per node), the sign from the angle-weighted
  pseudo-normal of the nearest feature (Bærentzen & Aanæs 2005: for a closed, outward
  mesh, (p − c)·n_c > 0 outside, where c is the nearest point and n_c the normal of the
  face, the summed normals of the two faces of the edge, or the angle-weighted normals
  of the faces about the vertex c lies on) — no ray is cast;
- **smoothing**: the exact distance to a faceted surface has a staircase of normals
  (each facet's own); sampled at nodes a facet or so apart it aliases into a normal that
  wanders by about half a facet's angle (1.2° on a 5 120-triangle ball), which the
  placement's 1° check of the pad normal against the surface's would see. So the node
  values φ are smoothed by a Gaussian G of :data:`SMOOTHING` nodes, *twiced* (Tukey):
  G(2φ − Gφ), which removes G's own shift of a curved surface (about σ² times its mean
  curvature) to second order: on that ball the normal wanders by 0.12°, the surface is
  within 0.03 mm (0.18° and 0.08 mm with G alone). It also spreads the kinks of φ (the
  medial surface under a sharp edge, 3 mm below a hex prism's face 5 mm from its edge)
  up to the surface: so a flat-faced mesh, whose faces have no staircase (no smooth
  edges, ``Mesh.facet_width`` None), is not smoothed;
- **the interpolant**: the cubic B-spline through the smoothed node values (coefficients by
  ``scipy.ndimage.spline_filter``, mirror boundary), φ̃(p) = Σ c_abc B(u−a) B(v−b) B(w−c)
  over the 4 × 4 × 4 nodes about p (u, v, w = (p − origin) / h), and its gradient, the
  same sum with one factor B′ / h: C² smooth, so a placement's normals and their
  derivatives do not jump across the cells (trilinear interpolation's gradient does);
- **outside the grid**: the value at the nearest grid point plus the distance to it (the
  field keeps growing; nothing out there touches the object).

Accuracy: on a smooth surface its error is far below h (tests/geometry/test_sdf.py measures it
against trimesh's exact signed distance); it rounds the kinks of φ over about one cell —
at a sharp edge of the mesh, at the medial surface of a thin wall, at the axis of a hole.

Cache: each field is kept in memory (the last :data:`MEMORY_FIELDS`) and on disk, under
``$GRASP_PLANNER_CACHE`` (default ``~/.cache/grasp_planner``)``/sdf/<key>.npz``, the key
the SHA-256 of the mesh file's bytes, the scale and the grid's parameters: a changed file
gets a new field; a cache file that does not read back as this key's field is rebuilt
(a folder that cannot be written just goes without the disk copy).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections import OrderedDict
from pathlib import Path

import numpy as np

#: Grid margin around the mesh's bounding box [m]: a fingertip sphere's centre (12 mm off
#: the surface at contact) and the hand's links near the object are inside the grid.
MARGIN = 0.025
#: The most nodes of a grid: the spacing is the smallest that keeps to it.
NODES = 250_000
#: The finest spacing [m] (a small object need not have a finer grid than this).
MIN_SPACING = 5e-4
#: The Gaussian's standard deviation over the node values [nodes] (module docstring).
SMOOTHING = 1.0
#: Fields kept in memory per process.
MEMORY_FIELDS = 8
#: The cache format: a field of another version is rebuilt.
VERSION = 3
#: Nodes per batch of the exact build (bounds its memory).
_BATCH = 4096

_memory: OrderedDict[str, DistanceField] = OrderedDict()


def cache_dir() -> Path:
    """The folder of the on-disk fields: ``$GRASP_PLANNER_CACHE/sdf`` or ``~/.cache/...``."""
    root = os.environ.get("GRASP_PLANNER_CACHE")
    return (Path(root) if root else Path.home() / ".cache" / "grasp_planner") / "sdf"


class ExactDistance:
    """Exact signed distance to a closed, outward trimesh mesh, point by point (coal).

    ``query(points (n, 3))`` → (φ (n,) [m], nearest points (n, 3), triangles (n,)).
    """

    def __init__(self, mesh):
        import coal

        self.mesh = mesh
        vertices = np.asarray(mesh.vertices, dtype=float)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(len(faces), len(vertices))
        bvh.addVertices(vertices)
        bvh.addTriangles(faces)
        bvh.endModel()
        self._bvh, self._point = bvh, coal.Sphere(1e-12)
        self._request, self._result = coal.DistanceRequest(), coal.DistanceResult()
        self._request.gjk_tolerance = 1e-10  # (default 1e-6 m: 20 µm off on a 20k mesh)
        self._identity, self._at = coal.Transform3s(), coal.Transform3s()
        self._triangles = np.asarray(mesh.triangles, dtype=float)
        normals = np.asarray(mesh.face_normals, dtype=float)
        self._face_normals = normals
        # pseudo-normals: of each edge the sum of its two faces' normals, of each vertex
        # the faces' normals weighted by the face's angle there
        edges = np.asarray(mesh.faces_unique_edges)  # (F, 3): edges v0v1, v1v2, v2v0
        self._edges = edges
        edge_normal = np.zeros((len(mesh.edges_unique), 3))
        np.add.at(edge_normal, edges.ravel(), np.repeat(normals, 3, axis=0))
        vertex_normal = np.zeros((len(vertices), 3))
        np.add.at(vertex_normal, faces.ravel(),
                  (normals[:, None, :] * np.asarray(mesh.face_angles)[:, :, None]).reshape(-1, 3))
        self._edge_normals, self._vertex_normals = edge_normal, vertex_normal

    def query(self, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        import coal

        p = np.asarray(points, dtype=float).reshape(-1, 3)
        n = len(p)
        distance, nearest = np.empty(n), np.empty((n, 3))
        triangle = np.empty(n, dtype=np.int64)
        bvh, point, request, result = self._bvh, self._point, self._request, self._result
        at, identity = self._at, self._identity
        for i in range(n):
            at.setTranslation(p[i])
            result.clear()
            distance[i] = coal.distance(bvh, identity, point, at, request, result)
            nearest[i] = result.getNearestPoint1()
            triangle[i] = result.b1
        return self._sign(p, nearest, triangle) * np.maximum(distance, 0.0), nearest, triangle

    def _sign(self, p, nearest, triangle) -> np.ndarray:
        """+1 outside, −1 inside: the side of the nearest feature's pseudo-normal."""
        from trimesh.triangles import points_to_barycentric

        tri = self._triangles[triangle]
        w = points_to_barycentric(tri, nearest)
        faces = np.asarray(self.mesh.faces)[triangle]
        normal = self._face_normals[triangle].copy()
        # coal's nearest point is good to ~1e-6 m: a barycentric coordinate within this of
        # 0 is on an edge, two of them on a vertex
        tol = 1e-5
        low = w < tol
        on_edge = low.sum(axis=1) == 1
        on_vertex = low.sum(axis=1) >= 2
        # the edge opposite vertex k: k = 0 → v1v2 (index 1), 1 → v2v0 (2), 2 → v0v1 (0)
        which = (np.argmax(low, axis=1) + 1) % 3
        rows = np.flatnonzero(on_edge)
        normal[rows] = self._edge_normals[self._edges[triangle[rows], which[rows]]]
        rows = np.flatnonzero(on_vertex)
        corner = np.argmax(w[rows], axis=1)
        normal[rows] = self._vertex_normals[faces[rows, corner]]
        side = np.einsum("ij,ij->i", p - nearest, normal)
        return np.where(side < 0.0, -1.0, 1.0)


class DistanceField:
    """A cubic B-spline signed distance field on a regular grid (see the module docstring).

    ``origin`` (3,) [m] is node (0, 0, 0), ``spacing`` h [m], ``coefficients`` the
    spline's (nx, ny, nz); ``values`` the exact node values (kept for the tests).
    """

    def __init__(self, origin, spacing: float, coefficients: np.ndarray):
        self.origin = np.asarray(origin, dtype=float)
        self.spacing = float(spacing)
        self.coefficients = np.ascontiguousarray(coefficients, dtype=float)
        self.shape = np.array(self.coefficients.shape)
        self._flat = self.coefficients.ravel()
        self._strides = np.array([self.shape[1] * self.shape[2], self.shape[2], 1])
        self.values: np.ndarray | None = None  # the exact node values, when just built

    @classmethod
    def build(cls, mesh, margin: float = MARGIN, nodes: int = NODES,
              smooth: bool = True) -> DistanceField:
        """The field of a closed, outward trimesh ``mesh`` (exact values at every node),
        smoothed unless ``smooth`` is False (a flat-faced mesh has no staircase to hide)."""
        from scipy.ndimage import gaussian_filter, spline_filter

        lo, hi = np.asarray(mesh.bounds, dtype=float)
        lo, hi = lo - margin, hi + margin
        extent = hi - lo
        h = max(MIN_SPACING, float(np.prod(extent) / nodes) ** (1.0 / 3.0))
        count = np.ceil(extent / h).astype(int) + 1
        while np.prod(count) > nodes:  # rounding up may have overshot the budget
            h *= 1.01
            count = np.ceil(extent / h).astype(int) + 1
        axes = [lo[k] + h * np.arange(count[k]) for k in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        exact = ExactDistance(mesh)
        values = np.concatenate([exact.query(grid[i:i + _BATCH])[0]
                                 for i in range(0, len(grid), _BATCH)])
        values = values.reshape(count)
        if smooth:
            blur = gaussian_filter(values, SMOOTHING, mode="nearest")
            values_used = gaussian_filter(2.0 * values - blur, SMOOTHING, mode="nearest")
        else:
            values_used = values
        field = cls(lo, h, spline_filter(values_used, order=3, mode="mirror"))
        field.values = values
        return field

    # ------------------------------------------------------------ queries
    def distance(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(φ (...,) [m], ∇φ (..., 3)) at points (..., 3) in the object frame: negative inside."""
        p = np.asarray(points, dtype=float)
        flat = p.reshape(-1, 3)
        u = (flat - self.origin) / self.spacing
        top = self.shape - 1
        clamped = np.clip(u, 0.0, top)
        base = np.minimum(np.floor(clamped).astype(np.int64), top - 1)
        t = clamped - base  # in [0, 1]
        w, dw = _bspline(t)  # (n, 3, 4) each
        # the 4 nodes per axis about the point, mirrored at the ends (scipy's 'mirror')
        index = base[:, :, None] + np.arange(-1, 3)[None, None, :]
        index = np.abs(index)
        index = np.where(index > top[None, :, None], 2 * top[None, :, None] - index, index)
        offsets = (index * self._strides[None, :, None])  # (n, 3, 4)
        taps = (offsets[:, 0, :, None, None] + offsets[:, 1, None, :, None]
                + offsets[:, 2, None, None, :])  # (n, 4, 4, 4)
        c = self._flat[taps]
        wx, wy, wz = w[:, 0], w[:, 1], w[:, 2]
        dx, dy, dz = dw[:, 0], dw[:, 1], dw[:, 2]
        value = np.einsum("nabc,na,nb,nc->n", c, wx, wy, wz)
        grad = np.stack([np.einsum("nabc,na,nb,nc->n", c, dx, wy, wz),
                         np.einsum("nabc,na,nb,nc->n", c, wx, dy, wz),
                         np.einsum("nabc,na,nb,nc->n", c, wx, wy, dz)], axis=-1) / self.spacing
        # outside the grid: + the distance to it; the gradient turns towards the way out
        away = (u - clamped) * self.spacing
        gap = np.linalg.norm(away, axis=1)
        outside = gap > 0.0
        if outside.any():
            value = value + gap
            out = away[outside] / gap[outside, None]
            inside_axes = (u[outside] == clamped[outside])  # axes still within the grid
            grad[outside] = np.where(inside_axes, grad[outside], 0.0) + out
        return value.reshape(p.shape[:-1]), grad.reshape(p.shape)

    def signed_distance(self, points) -> np.ndarray:
        return self.distance(points)[0]

    def edge_field(self, segments: np.ndarray, step: float = 1e-4) -> DistanceField:
        """A field on this one's grid of the distance [m] to the segments (S, 2, 3): a
        mesh's sharp edges. Node values: the distance to points every ``step`` along the
        segments (a KD-tree; at most step / 2 over), not smoothed (a distance to lines has
        no facets), interpolated by the same spline."""
        from scipy.ndimage import spline_filter
        from scipy.spatial import cKDTree

        count = tuple(int(c) for c in self.shape)
        if len(segments) == 0:
            return DistanceField(self.origin, self.spacing, np.full(count, np.inf))
        a, b = segments[:, 0], segments[:, 1]
        pieces = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / step).astype(int))
        owner = np.repeat(np.arange(len(a)), pieces + 1)
        t = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in pieces])
        points = a[owner] + t[:, None] * (b - a)[owner]
        axes = [self.origin[k] + self.spacing * np.arange(count[k]) for k in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        values = cKDTree(points).query(grid)[0].reshape(count)
        return DistanceField(self.origin, self.spacing,
                             spline_filter(values, order=3, mode="mirror"))

    # ------------------------------------------------------------ cache
    def save(self, path: Path, key: str) -> None:
        """Write atomically (a temporary file in the same folder, then renamed)."""
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".sdf-", suffix=".npz")
        try:
            with os.fdopen(fd, "wb") as handle:
                np.savez(handle, key=np.array(key), origin=self.origin,
                         spacing=np.array(self.spacing), coefficients=self.coefficients)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @classmethod
    def load(cls, path: Path, key: str) -> DistanceField | None:
        """The field in ``path`` if it is this ``key``'s and well formed, else None."""
        try:
            with np.load(path, allow_pickle=False) as data:
                if str(data["key"]) != key:
                    return None
                origin, spacing = data["origin"], float(data["spacing"])
                coefficients = data["coefficients"]
        except (OSError, ValueError, KeyError, EOFError):
            return None
        if origin.shape != (3,) or coefficients.ndim != 3 or min(coefficients.shape) < 2 \
                or not (spacing > 0 and np.all(np.isfinite(coefficients))):
            return None
        return cls(origin, spacing, coefficients)


def _bspline(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic B-spline weights (..., 4) of the nodes at −1, 0, 1, 2 from t ∈ [0, 1] and their
    derivatives over t."""
    t2, t3 = t * t, t * t * t
    s = 1.0 - t
    w = np.stack([s * s * s / 6.0, (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
                  (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0, t3 / 6.0], axis=-1)
    dw = np.stack([-0.5 * s * s, 1.5 * t2 - 2.0 * t, -1.5 * t2 + t + 0.5, 0.5 * t2], axis=-1)
    return w, dw


def field_key(digest: str, scale, margin: float, nodes: int, smooth: bool = True) -> str:
    """The cache key of a mesh file's field: its bytes' SHA-256, the scale, the grid."""
    scale = np.broadcast_to(np.asarray(scale, dtype=float), (3,))
    smoothing = SMOOTHING if smooth else 0.0
    text = f"v{VERSION}:{digest}:{scale.tolist()}:{margin!r}:{nodes}:{smoothing!r}"
    return hashlib.sha256(text.encode()).hexdigest()


def distance_field(mesh, digest: str, scale, margin: float | None = None,
                   nodes: int | None = None, smooth: bool = True) -> DistanceField:
    """The field of ``mesh`` (read from a file of SHA-256 ``digest``, scaled by ``scale``):
    from memory, else from the disk cache, else built (and cached). ``margin`` and
    ``nodes`` default to :data:`MARGIN` and :data:`NODES`; ``smooth`` see
    :meth:`DistanceField.build`."""
    margin = MARGIN if margin is None else margin
    nodes = NODES if nodes is None else nodes
    key = field_key(digest, scale, margin, nodes, smooth)
    field = _memory.get(key)
    if field is not None:
        _memory.move_to_end(key)
        return field
    path = cache_dir() / f"{key}.npz"
    field = DistanceField.load(path, key) if path.is_file() else None
    if field is None:
        field = DistanceField.build(mesh, margin, nodes, smooth)
        try:
            field.save(path, key)
        except OSError:
            pass  # no writable cache: the field lives in memory only
    _memory[key] = field
    while len(_memory) > MEMORY_FIELDS:
        _memory.popitem(last=False)
    return field


__all__ = ["MARGIN", "MIN_SPACING", "NODES", "DistanceField", "ExactDistance", "cache_dir",
           "distance_field", "field_key"]
