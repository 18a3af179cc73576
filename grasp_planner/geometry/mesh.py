"""Triangle-mesh objects (STL, OBJ, PLY, OFF, GLB via trimesh): ``object.shape: {mesh: ...}``.

The mesh must be closed (watertight) so that it has an inside. In the object frame
(the mesh file's coordinates times ``scale``):

- φ(p): ± the distance to the nearest surface point (``trimesh.proximity.closest_point``),
  negative inside (a ray's crossings are odd), as for every
  :class:`~grasp_planner.geometry.shapes.Shape`;
- ν(p): the normal of the nearest triangle (``trimesh.proximity.closest_point``); on an
  edge or a vertex, that of one adjacent triangle, as for a box's edges;
- ∇φ(p) off the surface: the unit direction from the nearest surface point;
- edges (kept a margin from contacts): where the surface turns by more than
  :data:`SHARP_EDGE` — the triangles between them form smooth regions, so neither the
  diagonal of a box's face nor the seams of a finely tessellated curve are edges;
- curvature: the faces are flat, so R_object = ∞ in the Hertz contact (a mesh that
  approximates a curved surface should be fine enough that this does not matter);
- collisions: a ``coal.Convex`` (exact signed distance) when the mesh is convex,
  otherwise a ``coal.BVHModelOBBRSS`` surface (see :mod:`grasp_planner.robot.collision`).

Reading is bounded (docs/object-file.md): only a regular file of at most
:data:`MAX_MESH_FILE` bytes, in one of :data:`MESH_FORMATS` (by its extension), is read;
a mesh of more than :data:`MAX_MESH_FACES` triangles is refused — from the header
before the parse where the format gives the count (binary STL, PLY), else from the
text (OBJ ``f`` lines, ASCII STL ``endfacet``: a lower bound) or after the parse.
Its vertices must be finite. Vertices that share a position are merged whatever their
texture coordinates or normals (an exported OBJ splits them at texture seams, which
would open the surface); then the mesh must be closed, its scaled size between
:data:`MIN_MESH_DIAMETER` and :data:`MAX_MESH_DIAMETER` and not flat
(:data:`MIN_MESH_VOLUME_RATIO`), its triangles wound consistently (then it is made to face
outward).

Needs the ``mesh`` extra (trimesh and rtree: :func:`~grasp_planner.errors.install_hint`).
"""

from __future__ import annotations

import hashlib
import io
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from grasp_planner.errors import InputError, ResourceError, printable, quote, with_context
from grasp_planner.files import check_regular, read_bytes
from grasp_planner.geometry.shapes import Shape

#: The largest mesh file read [bytes]: an ASCII STL of :data:`MAX_MESH_FACES` triangles
#: is about 155 MB, a binary one 25 MB; parsing text of this size peaks at about 1.2 GB.
MAX_MESH_FILE = 256 * 2**20
#: The most triangles a mesh may have. Scanned objects (YCB's 16k meshes) have 16k–50k;
#: 490k triangles take about 9 s and 0.65 GB to read and prepare, 6 s more for the first
#: distance query (which builds the search trees), 0.9 GB with the collision model.
MAX_MESH_FACES = 500_000
#: The most vertices a mesh file may have: three per triangle (each its own).
MAX_MESH_VERTICES = 3 * MAX_MESH_FACES
#: The smallest and largest diameter of the scaled mesh (its bounding box's diagonal)
#: [m]: outside, ``scale`` is most likely not the file's unit in metres.
MIN_MESH_DIAMETER, MAX_MESH_DIAMETER = 1e-3, 10.0
#: The smallest volume of the scaled mesh, as a fraction of its diameter cubed: a 1 mm by
#: 1 mm rod 10 m long has 1e-8; less is a flat mesh (or a scale of 0 along an axis).
MIN_MESH_VOLUME_RATIO = 1e-9
#: A mesh's edge (kept :data:`~grasp_planner.search.placement.FACE_MARGIN` from contacts, as a
#: box's) is where its surface turns by more than this [rad]: a box's 90°, a hexagonal
#: prism's 60°; a finely tessellated curve (a 32-sided cylinder turns 11°) has none.
SHARP_EDGE = np.radians(20.0)
#: The file formats read, by file-name extension (no archives: a zip could hold anything).
MESH_FORMATS = ("stl", "obj", "ply", "off", "glb")

#: The direction of the inside test's rays: generic (no edge of a box mesh along it) and
#: nearly axial (see Mesh._inside).
_RAY = np.array([0.0123, 0.0321, 1.0]) / np.linalg.norm([0.0123, 0.0321, 1.0])
_SIMPLIFY = "simplify it first (e.g. trimesh's simplify_quadric_decimation)"
_STL_HEADER, _STL_FACE = 84, 50  # binary STL: 80-byte header + uint32 count; 50 per triangle
_PLY_COUNT = re.compile(rb"^element[ \t]+(vertex|face)[ \t]+(\d+)", re.MULTILINE)


def _facet_width(mesh) -> float | None:
    """Median width [m] of the triangles across the bent smooth edges (None: no such edge).

    The width across an edge is the distance between its two triangles' centres, measured
    perpendicular to it; an edge is bent when the surface turns there by more than 0.1°
    (above the rounding of a float32 STL's flat faces) and at most :data:`SHARP_EDGE`.
    """
    angles = mesh.face_adjacency_angles
    bent = (angles > np.radians(0.1)) & (angles <= SHARP_EDGE)
    if not bent.any():
        return None
    ends = np.asarray(mesh.vertices[mesh.face_adjacency_edges[bent]])
    along = ends[:, 1] - ends[:, 0]
    along /= np.linalg.norm(along, axis=1)[:, None]
    centres = np.asarray(mesh.triangles_center[mesh.face_adjacency[bent]])
    apart = centres[:, 1] - centres[:, 0]
    apart -= np.einsum("ij,ij->i", apart, along)[:, None] * along
    return float(np.median(np.linalg.norm(apart, axis=1)))


def _check_count(name: str, faces: int, vertices: int, at_least: bool = False) -> None:
    """ResourceError if ``faces`` or ``vertices`` is over its cap (lower bounds: ``at_least``)."""
    some = "at least " if at_least else ""
    if faces > MAX_MESH_FACES:
        raise ResourceError(f"path: {name} has {some}{faces} faces (at most {MAX_MESH_FACES}); "
                            f"{_SIMPLIFY}")
    if vertices > MAX_MESH_VERTICES:
        raise ResourceError(f"path: {name} has {some}{vertices} vertices (at most "
                            f"{MAX_MESH_VERTICES}, three per triangle); {_SIMPLIFY}")


def _check_header(data: bytes, kind: str, name: str) -> None:
    """Refuse a mesh too large, or an STL that is neither binary nor ASCII, before the parse.

    Binary STL: 80 header bytes, the triangle count n (uint32), 50 bytes per triangle, so
    the file is 84 + 50 n bytes; a file of another size is ASCII (it starts with
    ``solid``) or not an STL. PLY: the header's ``element face N`` and ``element vertex N``.
    OBJ and ASCII STL: the ``f`` and ``v`` lines, the ``endfacet`` keywords: lower bounds
    (a polygon is several triangles).
    """
    if kind == "stl":
        n = int(np.frombuffer(data, "<u4", 1, 80)[0]) if len(data) >= _STL_HEADER else -1
        if len(data) == _STL_HEADER + _STL_FACE * n:
            _check_count(name, n, 0)
        elif data.lstrip()[:5].lower() == b"solid":
            _check_count(name, data.count(b"endfacet"), 0, at_least=True)
        else:
            binary = (f"its header's {n} triangles would make {_STL_HEADER + _STL_FACE * n} "
                      f"bytes, not {len(data)}" if n >= 0
                      else f"shorter than the {_STL_HEADER}-byte header")
            raise InputError(f"path: {name}: not a readable STL file: not binary ({binary}) "
                             "nor ASCII (which starts with 'solid')")
    elif kind == "ply":
        end = data.find(b"end_header", 0, 2**16)
        counts = dict(_PLY_COUNT.findall(data[:end])) if end >= 0 else {}
        _check_count(name, int(counts.get(b"face", 0)), int(counts.get(b"vertex", 0)))
    elif kind == "obj":
        _check_count(name, data.count(b"\nf "), data.count(b"\nv "), at_least=True)


def _parse(data: bytes, kind: str, name: str) -> Any:
    """trimesh's mesh of ``data`` (no processing); one InputError line if it is not one."""
    import trimesh

    what = f"path: {name}: not a readable {kind.upper()} file"
    try:
        # garbage makes numpy warn (overflow, invalid casts); the checks below judge it
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            mesh = trimesh.load(io.BytesIO(data), file_type=kind, force="mesh", process=False)
    except MemoryError:
        raise ResourceError(f"path: {name}: not enough memory to read it ({len(data)} bytes); "
                            f"{_SIMPLIFY}") from None
    except ImportError as exc:
        # trimesh guesses the encoding of a text that is not UTF-8 with charset_normalizer
        reason = ("not UTF-8 text" if exc.name == "charset_normalizer"
                  else f"reading it needs the Python package {exc.name}, not installed")
        raise InputError(f"{what} ({reason})") from None
    except Exception as exc:  # trimesh's parsers raise many kinds  # noqa: BLE001
        raise InputError(f"{what} ({quote(str(exc) or type(exc).__name__, 100)})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"{what} (no triangles)")
    return mesh


def _open_edges(mesh: Any) -> str:
    """How the surface is open: edges in one triangle, edges in more than two."""
    _, count = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
    parts = [f"{n} {what}" for n, what in ((int(np.sum(count == 1)), "open edges"),
                                           (int(np.sum(count > 2)), "edges shared by more "
                                                                   "than two triangles")) if n]
    return ", ".join(parts) or "inconsistent edges"


def _check_volume(mesh: Any, what: str) -> None:
    """InputError ``what encloses no volume`` if V ≤ MIN_MESH_VOLUME_RATIO d³ (d: diameter)."""
    with np.errstate(all="ignore"):  # no volume: trimesh divides by it for the centroid
        volume, across = abs(float(mesh.volume)), float(np.linalg.norm(mesh.extents))
    if not volume > MIN_MESH_VOLUME_RATIO * across**3:
        raise InputError(f"{what} encloses no volume ({volume:.3g} for a diameter of "
                         f"{across:.3g}): it is flat")


def _load(path: Path, scale: np.ndarray) -> tuple[Any, str]:
    """The closed mesh of ``path`` scaled by ``scale``, outward (see the module docstring),
    and the SHA-256 of the file's bytes (the key of its distance field)."""
    from grasp_planner.errors import require_modules

    # rtree: trimesh's distance queries need it
    require_modules("mesh objects", "mesh", ("trimesh", "rtree"))
    name = printable(str(path))
    try:
        check_regular(path, "mesh file", MAX_MESH_FILE)  # a device or a folder has no suffix
        kind = path.suffix.lower().lstrip(".")
        if kind not in MESH_FORMATS:
            raise InputError(f"{name}: unknown mesh format {quote(path.suffix or '(none)')}; "
                             f"known: {', '.join('.' + k for k in MESH_FORMATS)}")
        data = read_bytes(path, "mesh file", MAX_MESH_FILE)
    except InputError as exc:
        raise with_context("path: ", exc) from None
    _check_header(data, kind, name)
    mesh = _parse(data, kind, name)
    digest = hashlib.sha256(data).hexdigest()
    del data
    _check_count(name, len(mesh.faces), len(mesh.vertices))
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    bad = int(np.sum(~np.all(np.isfinite(vertices), axis=1)))
    if bad:
        raise InputError(f"path: {name}: vertices that are not finite numbers (NaN or "
                         f"infinity): {bad} of {len(vertices)}")
    if faces.min() < 0 or faces.max() >= len(vertices):
        index = int(faces.min() if faces.min() < 0 else faces.max())
        raise InputError(f"path: {name}: a triangle refers to vertex {index}, which does not "
                         f"exist ({len(vertices)} vertices)")
    # merge by position only: texture seams and per-face normals split vertices
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    if not mesh.is_watertight:
        raise InputError(f"path: {name} is not closed (watertight) even after merging "
                         f"duplicate vertices ({_open_edges(mesh)}), so it has no inside")
    with np.errstate(over="ignore"):
        size = np.asarray(mesh.extents, dtype=float) * scale
    top = float(size.max())  # ‖size‖ = top ‖size / top‖ does not overflow for 1e300
    diameter = top * float(np.linalg.norm(size / top)) if 0.0 < top < np.inf else top
    if not MIN_MESH_DIAMETER <= diameter <= MAX_MESH_DIAMETER:
        raise InputError(f"scale: {name} scaled by {quote(scale.tolist())} is {diameter:.3g} m "
                         f"across (its bounding box's diagonal), not {MIN_MESH_DIAMETER:g} to "
                         f"{MAX_MESH_DIAMETER:g} m; scale converts the file's unit to metres "
                         "(0.001 for millimetres)")
    if not mesh.is_winding_consistent:  # the normals of some triangles would point inward
        raise InputError(f"path: {name}: its triangles are not wound consistently (some are "
                         "turned over against their neighbours); fix it first (e.g. trimesh's "
                         "repair.fix_winding)")
    _check_volume(mesh, f"path: {name}")
    mesh.apply_scale(scale)
    _check_volume(mesh, f"scale: {name} scaled by {quote(scale.tolist())}")
    if mesh.volume < 0:
        mesh.invert()  # type: ignore[attr-defined]
    return mesh, digest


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
    digest: str = field(init=False, repr=False)  # SHA-256 of the file's bytes
    #: the faces' regions (F,), the sharp edges (S, 2, 3) grouped by region, where each
    #: region's start (R + 1,): region k's edges are _segments[_start[k]:_start[k + 1]]
    _region: np.ndarray = field(init=False, repr=False)
    _segments: np.ndarray = field(init=False, repr=False)
    _start: np.ndarray = field(init=False, repr=False)
    _sharp: np.ndarray = field(init=False, repr=False)  # each sharp edge once (S, 2, 3)
    #: median width [m] of the triangles across the bent smooth edges (None: flat-faced),
    #: see :attr:`curvature_step`
    facet_width: float | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        scale = np.asarray(self.scale, dtype=float)
        if scale.shape not in ((), (3,)) or not np.all(np.isfinite(scale) & (scale > 0)):
            raise InputError(f"scale: must be a finite number > 0 or 3 of them "
                             f"(got {quote(self.scale)})")
        mesh, digest = _load(Path(self.path), scale)
        object.__setattr__(self, "mesh", mesh)
        object.__setattr__(self, "digest", digest)
        object.__setattr__(self, "convex", bool(mesh.is_convex))
        self._find_edges()

    def _find_edges(self) -> None:
        """The sharp edges (turn > :data:`SHARP_EDGE`) and the smooth regions they bound.

        Two triangles sharing an edge are in one region when the surface turns by less than
        SHARP_EDGE there (coplanar triangles of a flat face, or the facets of a finely
        tessellated curve); a region's edges are the sharp edges of its triangles.
        """
        import trimesh

        mesh = self.mesh
        pairs = np.asarray(mesh.face_adjacency)  # (E, 2): the two triangles of each edge
        sharp = np.asarray(mesh.face_adjacency_angles) > SHARP_EDGE
        region = trimesh.graph.connected_component_labels(pairs[~sharp],
                                                          node_count=len(mesh.faces))
        segments = np.asarray(mesh.vertices)[np.asarray(mesh.face_adjacency_edges)[sharp]]
        a, b = region[pairs[sharp]].T
        apart = a != b  # an edge between two regions is an edge of both
        owner = np.concatenate([a, b[apart]])
        order = np.argsort(owner, kind="stable")
        which = np.concatenate([np.arange(len(a)), np.flatnonzero(apart)])[order]
        object.__setattr__(self, "_sharp", segments)
        object.__setattr__(self, "facet_width", _facet_width(mesh))
        object.__setattr__(self, "_region", region)
        object.__setattr__(self, "_segments", segments[which])
        object.__setattr__(self, "_start", np.searchsorted(owner[order],
                                                           np.arange(region.max() + 2)))

    @property
    def sharp_edges(self) -> np.ndarray:
        """The sharp edges (S, 2, 3) [m], each once: turn > :data:`SHARP_EDGE` (none on a ball)."""
        return self._sharp

    @property
    def curvature_step(self) -> float:
        """Finite-difference step [m] of the normal's derivative (the curvature) in a placement.

        The facets' width: over it the normal of a faceted surface turns as that of the
        surface it approximates does (within a triangle it does not turn at all);
        :attr:`step` on a flat-faced mesh.
        """
        return self.step if self.facet_width is None else max(self.step, self.facet_width)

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

    def _inside(self, flat: np.ndarray) -> np.ndarray:
        """Whether points (n, 3) are inside: the parity of a ray's crossings (trimesh).

        The ray is nearly along z (:data:`_RAY`) rather than trimesh's diagonal default: the
        triangles tested are those whose boxes meet the ray's box, a thin column rather
        than an eighth of the mesh, so a query costs far less time and memory.
        """
        from trimesh.ray.ray_util import contains_points

        return contains_points(self.mesh.ray, flat, check_direction=_RAY)

    def signed_distance(self, points) -> np.ndarray:
        p, flat, _, distance, _ = self._closest(points)
        return np.where(self._inside(flat), -distance, distance).reshape(p.shape[:-1])

    def outward_normal(self, points) -> np.ndarray:
        p, _, _, _, triangle = self._closest(points)
        return np.asarray(self.mesh.face_normals[triangle]).reshape(p.shape)

    def gradient(self, points) -> np.ndarray:
        p, flat, closest, distance, triangle = self._closest(points)
        normal = np.asarray(self.mesh.face_normals[triangle])
        inside = self._inside(flat)
        away = flat - closest
        far = distance > 1e-9
        direction = np.where(far[:, None], away / np.where(far, distance, 1.0)[:, None], normal)
        direction = np.where((inside & far)[:, None], -direction, direction)
        return direction.reshape(p.shape)

    def edge_violation(self, points, margin: float) -> np.ndarray:
        """(margin − distance to the nearest sharp edge of the point's region)₊ (...,) [m].

        A region is smooth (see :meth:`_find_edges`): a triangle's own edges count only
        where the surface turns sharply there; a region without sharp edges (a sphere) has
        no violation.
        """
        p, flat, closest, _, triangle = self._closest(points)
        out = np.zeros(len(flat))
        for i, (x, f) in enumerate(zip(closest, triangle, strict=True)):
            k = self._region[f]
            seg = self._segments[self._start[k]:self._start[k + 1]]
            if len(seg) == 0:
                continue
            a, d = seg[:, 0], seg[:, 1] - seg[:, 0]
            s = np.clip(np.einsum("ij,ij->i", x - a, d) / np.einsum("ij,ij->i", d, d), 0, 1)
            out[i] = max(0.0, margin - float(np.min(np.linalg.norm(a + s[:, None] * d - x,
                                                                    axis=1))))
        return out.reshape(p.shape[:-1])

    def principal_axes(self) -> np.ndarray:
        return np.asarray(self.mesh.principal_inertia_vectors, dtype=float).T

    @property
    def field(self):
        """The mesh's :class:`~grasp_planner.geometry.sdf.DistanceField` (built on first use, cached
        in memory and on disk by the file's hash)."""
        from grasp_planner.geometry.sdf import distance_field

        if "_field" not in self.__dict__:  # (a frozen dataclass: kept beside its fields)
            # a flat-faced mesh has no facets' staircase to smooth (grasp_planner.geometry.sdf)
            self.__dict__["_field"] = distance_field(self.mesh, self.digest, self.scale,
                                                     smooth=self.facet_width is not None)
        return self.__dict__["_field"]

    def distance(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(φ (...,) [m], ∇φ (..., 3)) at points (..., 3) from the distance field: the
        cubic spline through exact node values (:mod:`grasp_planner.geometry.sdf`)."""
        return self.field.distance(points)

    def for_search(self) -> FieldMesh:
        """This mesh answering φ, ∇φ and ν from its distance field (:class:`FieldMesh`)."""
        view = object.__new__(FieldMesh)
        view.__dict__.update(self.__dict__)
        view.__dict__.pop("_edges", None)
        self.field  # noqa: B018  (built here, once, not inside the first placement)
        return view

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


class FieldMesh(Mesh):
    """A :class:`Mesh` whose φ, ∇φ and ν come from its distance field (the grasp search's).

    φ̃ is the field's spline, ∇φ̃ its gradient normalised, ν(p) = ∇φ̃(p) (the smooth
    surface the triangles approximate, rather than the nearest triangle's normal); the
    edge violation (margin − d_e(p))₊ from a second field on the same grid, d_e the
    distance to the nearest sharp edge of *any* region (the exact mesh takes those of
    the point's own region: near a thin wall's far rim this is the stricter). Made by
    :meth:`Mesh.for_search`; it shares the mesh's state.
    """

    def __reduce__(self):
        return (_field_mesh, (self.path, self.scale))

    def signed_distance(self, points) -> np.ndarray:
        return self.field.distance(points)[0]

    def gradient(self, points) -> np.ndarray:
        grad = self.field.distance(points)[1]
        norm = np.linalg.norm(grad, axis=-1, keepdims=True)
        return grad / np.where(norm > 0.0, norm, 1.0)

    def outward_normal(self, points) -> np.ndarray:
        return self.gradient(points)

    def edge_violation(self, points, margin: float) -> np.ndarray:
        if len(self._sharp) == 0:
            return np.zeros(np.shape(points)[:-1])
        if "_edges" not in self.__dict__:
            self.__dict__["_edges"] = self.field.edge_field(self._sharp)
        return np.clip(margin - self.__dict__["_edges"].signed_distance(points), 0.0, None)


def _field_mesh(path: str, scale) -> FieldMesh:
    return Mesh(path, scale).for_search()


__all__ = ["MAX_MESH_DIAMETER", "MAX_MESH_FACES", "MAX_MESH_FILE", "MAX_MESH_VERTICES",
           "MESH_FORMATS", "MIN_MESH_DIAMETER", "MIN_MESH_VOLUME_RATIO", "SHARP_EDGE", "FieldMesh",
           "Mesh"]
