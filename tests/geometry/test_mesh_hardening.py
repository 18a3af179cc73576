"""Mesh objects under hostile or awkward files: caps checked before the parse, one-line
messages naming the file and the problem, vertices merged at texture seams, a sane size,
and the distances and edges of the merged mesh in closed form."""

from __future__ import annotations

import math
import os
import re
import struct
import sys
from pathlib import Path

import numpy as np
import pytest

from grasp_planner.errors import InputError, ResourceError
from grasp_planner.geometry.mesh import MAX_MESH_FACES, MAX_MESH_FILE, Mesh
from grasp_planner.geometry.shapes import Box
from grasp_planner.io.object_file import Scene

trimesh = pytest.importorskip("trimesh")
pytest.importorskip("rtree")


def load(folder: Path, path: str, scale=None) -> Mesh:
    """The mesh shape of an object file in ``folder`` (source ``obj.yaml``)."""
    params: dict = {"path": path} if scale is None else {"path": path, "scale": scale}
    scene = Scene.from_dict({"configuration": "auto",
                             "object": {"mass": 0.1, "shape": {"mesh": params}},
                             "contacts": [{"frame": "tip"}]}, source="obj.yaml",
                            base_dir=folder)
    assert isinstance(scene.object.shape, Mesh)
    return scene.object.shape


def split_obj(mesh, uv: bool = True, normals: bool = True) -> str:
    """``mesh`` as an OBJ whose every triangle has its own three vertices (``v`` lines),
    texture coordinates and normal, as exporters write a mesh with texture seams or flat
    shading: merged by position alone, the vertices close the surface again."""
    lines = []
    for k, face in enumerate(mesh.faces):
        lines += ["v {:.12f} {:.12f} {:.12f}".format(*mesh.vertices[i]) for i in face]
        lines += [f"vt {(3 * k + j) * 1e-4 % 1:.6f} {j / 3:.6f}" for j in range(3)] if uv else []
        lines += ["vn {:.9f} {:.9f} {:.9f}".format(*mesh.face_normals[k])] if normals else []
    for k in range(len(mesh.faces)):
        a = 3 * k + 1
        refs = [f"{a + j}/{a + j if uv else ''}/{k + 1}" if normals else
                (f"{a + j}/{a + j}" if uv else f"{a + j}") for j in range(3)]
        lines.append("f " + " ".join(refs))
    return "\n".join(lines) + "\n"


TETRA = "v 0 0 0\nv 0.02 0 0\nv 0 0.02 0\nv 0 0 0.02\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n"


# ------------------------------------------------------------------ bounded resources


def test_a_file_over_the_byte_cap_is_refused_unread(tmp_path):
    """A sparse file one byte over MAX_MESH_FILE (no disk used): refused from its size."""
    with open(tmp_path / "big.stl", "wb") as f:
        f.truncate(MAX_MESH_FILE + 1)
    with pytest.raises(InputError, match=rf"obj\.yaml: object\.shape\.mesh\.path: \S*big\.stl: "
                                         rf"mesh file too large \({MAX_MESH_FILE + 1} bytes; "
                                         rf"at most {MAX_MESH_FILE}\)$"):
        load(tmp_path, "big.stl")


def _refuse_parse(monkeypatch):
    def parse(*args, **kwargs):
        raise AssertionError("the file was parsed")
    monkeypatch.setattr(trimesh, "load", parse)


def test_a_binary_stl_over_the_face_cap_is_refused_from_its_header(tmp_path, monkeypatch):
    """80 header bytes, n = MAX_MESH_FACES + 1, and 50 n bytes of (sparse) triangles: the
    size matches, so it is a binary STL of n faces, refused before trimesh reads it."""
    n = MAX_MESH_FACES + 1
    with open(tmp_path / "big.stl", "wb") as f:
        f.write(bytes(80) + struct.pack("<I", n))
        f.truncate(84 + 50 * n)
    _refuse_parse(monkeypatch)
    with pytest.raises(ResourceError, match=rf"^obj\.yaml: object\.shape\.mesh\.path: \S*big\.stl "
                                            rf"has {n} faces \(at most {MAX_MESH_FACES}\); "
                                            r"simplify it first \(e\.g\. trimesh's "
                                            r"simplify_quadric_decimation\)$"):
        load(tmp_path, "big.stl")


def test_ply_and_obj_face_counts_are_checked_before_the_parse(tmp_path, monkeypatch):
    """PLY: the header's ``element face N``; OBJ: its ``f`` lines (a lower bound)."""
    (tmp_path / "big.ply").write_text(
        "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
        "property float y\nproperty float z\nelement face 1000000000\n"
        "property list uchar int vertex_indices\nend_header\n")
    (tmp_path / "big.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n"
                                      + "f 1 2 3\n" * (MAX_MESH_FACES + 1))
    _refuse_parse(monkeypatch)
    with pytest.raises(ResourceError, match=r"big\.ply has 1000000000 faces \(at most"):
        load(tmp_path, "big.ply")
    with pytest.raises(ResourceError, match=rf"big\.obj has at least {MAX_MESH_FACES + 1} faces"):
        load(tmp_path, "big.obj")


def test_a_binary_stl_header_claiming_more_than_the_file_holds(tmp_path):
    """10⁸ faces claimed by an 84-byte file: 84 + 50·10⁸ bytes expected, so neither a
    binary STL nor an ASCII one (no ``solid``)."""
    (tmp_path / "claim.stl").write_bytes(bytes(80) + struct.pack("<I", 10**8))
    with pytest.raises(InputError, match=r"^obj\.yaml: object\.shape\.mesh\.path: \S*claim\.stl: "
                                         r"not a readable STL file: not binary \(its header's "
                                         r"100000000 triangles would make 5000000084 bytes, not "
                                         r"84\) nor ASCII"):
        load(tmp_path, "claim.stl")


# ------------------------------------------------------------------ the words


@pytest.mark.parametrize(("make", "path", "words"), [
    (None, "/dev/zero", "/dev/zero: not a regular file (a device, FIFO or socket); the mesh "
                        "file must be one"),
    (lambda d: os.mkfifo(d / "m.stl"), "m.stl", "m.stl: not a regular file (a device, FIFO or "
                                                "socket); the mesh file must be one"),
    (lambda d: (d / "m.stl").mkdir(), "m.stl", "m.stl: is a folder, not a mesh file"),
    (None, "none.stl", "none.stl: mesh file not found"),
    (lambda d: (d / "m.zip").write_bytes(b"PK\x03\x04"), "m.zip",
     "m.zip: unknown mesh format '.zip'; known: .stl, .obj, .ply, .off, .glb"),
])
def test_a_path_that_is_not_a_mesh_file_says_what_it_is(tmp_path, make, path, words):
    if make:
        make(tmp_path)
    with pytest.raises(InputError, match=r"^obj\.yaml: object\.shape\.mesh\.path: \S*"
                                         + re.escape(words) + "$"):
        load(tmp_path, path)


def test_junk_is_not_a_readable_stl(tmp_path, monkeypatch):
    """Random bytes; ASCII-looking text that is not UTF-8, where trimesh guesses the
    encoding with charset_normalizer — an ImportError when that is not installed."""
    (tmp_path / "junk.stl").write_bytes(np.random.default_rng(0).bytes(3000))
    (tmp_path / "text.stl").write_bytes(b"solid x\n facet normal 0 0 1 \xff\xfe\nendsolid x\n")
    with pytest.raises(InputError, match=r"junk\.stl: not a readable STL file: not binary"):
        load(tmp_path, "junk.stl")
    monkeypatch.setitem(sys.modules, "charset_normalizer", None)  # import raises ImportError
    with pytest.raises(InputError, match=r"text\.stl: not a readable STL file \(not UTF-8 "
                                         r"text\)$"):
        load(tmp_path, "text.stl")


@pytest.mark.parametrize(("scale", "words"), [
    (1e300, r"scale: \S*t\.obj scaled by 1e\+300 is 3\.46e\+298 m across \(its bounding box's "
            r"diagonal\), not 0\.001 to 10 m; scale converts the file's unit to metres"),
    (1e-3, r"scale: \S*t\.obj scaled by 0\.001 is 3\.46e-05 m across"),
    (600.0, r"scale: \S*t\.obj scaled by 600\.0 is 20\.8 m across"),
    ([1.0, 1.0, 1e-300], r"scale: \S*t\.obj scaled by \[1\.0, 1\.0, 1e-300\] encloses no volume"),
])
def test_a_scale_that_makes_no_sane_object_is_refused(tmp_path, scale, words):
    """The tetrahedron's box is 2 cm on a side: diagonal 2√3 cm = 0.0346 m times scale."""
    (tmp_path / "t.obj").write_text(TETRA)
    with pytest.raises(InputError, match=r"^obj\.yaml: object\.shape\.mesh\." + words):
        load(tmp_path, "t.obj", scale)
    assert load(tmp_path, "t.obj", 10.0).mesh.volume == pytest.approx(0.2**3 / 6, rel=1e-12)


def test_a_non_finite_scale_or_vertex_is_refused(tmp_path):
    (tmp_path / "t.obj").write_text(TETRA)
    (tmp_path / "nan.obj").write_text(TETRA.replace("v 0 0 0.02", "v 0 nan 0.02"))
    for bad in (math.inf, math.nan, [1.0, math.inf, 1.0], 0.0, -1.0):
        with pytest.raises(InputError, match=r"^scale: must be a finite number > 0 or 3 of them"):
            Mesh(str(tmp_path / "t.obj"), bad)
    with pytest.raises(InputError, match=r"nan\.obj: vertices that are not finite numbers "
                                         r"\(NaN or infinity\): 1 of 4$"):
        load(tmp_path, "nan.obj")


# ------------------------------------------------------------------ merged vertices


def test_an_obj_split_at_every_triangle_is_merged_and_closed(tmp_path):
    """A box (5 × 8 × 3 cm) and an icosphere (R = 3 cm), every triangle with its own
    vertices, texture coordinates and normal: merged, the box's volume is a·b·c, the
    sphere's that of its unsplit mesh, and within the chordal error of 4/3 π R³."""
    size, radius = (0.05, 0.08, 0.03), 0.03
    box, ball = trimesh.creation.box(extents=size), trimesh.creation.icosphere(3, radius)
    (tmp_path / "box.obj").write_text(split_obj(box))
    (tmp_path / "ball.obj").write_text(split_obj(ball, normals=False))
    (tmp_path / "flat.obj").write_text(split_obj(box, uv=False))
    for name in ("box.obj", "flat.obj"):
        shape = load(tmp_path, name)
        assert len(shape.mesh.vertices) == 8
        assert shape.mesh.volume == pytest.approx(math.prod(size), rel=1e-9)
    shape = load(tmp_path, "ball.obj")
    assert len(shape.mesh.vertices) == len(ball.vertices)
    assert shape.mesh.volume == pytest.approx(ball.volume, rel=1e-9)
    # the mesh lies between the insphere of its faces (r_in) and the sphere of its vertices
    inner = float(np.min(np.einsum("ij,ij->i", ball.face_normals, ball.triangles[:, 0])))
    assert 4 / 3 * math.pi * inner**3 < shape.mesh.volume < 4 / 3 * math.pi * radius**3


def test_a_mesh_still_open_after_merging_says_so(tmp_path):
    (tmp_path / "open.obj").write_text(TETRA.rsplit("f", 1)[0])  # one triangle removed
    with pytest.raises(InputError, match=r"^obj\.yaml: object\.shape\.mesh\.path: \S*open\.obj "
                                         r"is not closed \(watertight\) even after merging "
                                         r"duplicate vertices \(3 open edges\), so it has no "
                                         r"inside$"):
        load(tmp_path, "open.obj")


def test_signed_distance_and_normal_of_a_merged_sphere(tmp_path):
    """Closed form on the merged icosphere: its surface lies between the radii r_in (the
    faces' planes) and R (the vertices), so a point at radius r has r − R ≤ φ ≤ r − r_in;
    the outward normal is radial within a face's angular size; and φ, ν equal those of
    the mesh built unsplit."""
    radius = 0.03
    ball = trimesh.creation.icosphere(3, radius)
    (tmp_path / "ball.obj").write_text(split_obj(ball))
    shape = load(tmp_path, "ball.obj")
    inner = float(np.min(np.einsum("ij,ij->i", ball.face_normals, ball.triangles[:, 0])))
    rng = np.random.default_rng(3)
    directions = rng.normal(size=(40, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    for r in (0.5 * radius, 0.9 * radius, 1.1 * radius, 1.5 * radius):
        phi = shape.signed_distance(r * directions)
        assert np.all(phi >= r - radius - 1e-12) and np.all(phi <= r - inner + 1e-12), r
    points = 1.2 * radius * directions
    edge = np.max(np.linalg.norm(ball.vertices[ball.edges_unique[:, 0]]
                                 - ball.vertices[ball.edges_unique[:, 1]], axis=1))
    cosine = np.einsum("ij,ij->i", shape.outward_normal(points), directions)
    assert np.all(cosine > math.cos(edge / inner))
    unsplit = trimesh.proximity.signed_distance(ball, points)
    np.testing.assert_allclose(shape.signed_distance(points), -unsplit, atol=1e-12)


def test_a_turned_over_triangle_is_refused(tmp_path):
    """A closed box whose one triangle is wound the wrong way: its normal would point in."""
    box = trimesh.creation.box(extents=(0.05, 0.08, 0.03))
    faces = box.faces.copy()
    faces[0] = faces[0][::-1]
    (tmp_path / "box.stl").write_bytes(trimesh.exchange.stl.export_stl(
        trimesh.Trimesh(box.vertices, faces, process=False)))
    with pytest.raises(InputError, match=r"^obj\.yaml: object\.shape\.mesh\.path: \S*box\.stl: "
                                         r"its triangles are not wound consistently"):
        load(tmp_path, "box.stl")


def test_a_flat_closed_mesh_is_refused(tmp_path):
    """Two triangles back to back: every edge in two triangles, no volume."""
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 0.02 0 0\nv 0 0.02 0\nf 1 2 3\nf 1 3 2\n")
    with pytest.raises(InputError, match=r"^obj\.yaml: object\.shape\.mesh\.path: \S*flat\.obj "
                                         r"encloses no volume \(0 for a diameter of 0\.0283\): "
                                         r"it is flat$"):
        load(tmp_path, "flat.obj")


# ------------------------------------------------------------------ edges


def test_edges_are_where_the_surface_turns_sharply(tmp_path):
    """A box mesh: a face's edges are the box's (its two triangles' shared diagonal is not
    one), so on a face, away from its corners, the edge violation is the Box's,
    (|p_b| − (h_b − margin))₊; a fine sphere (every turn below SHARP_EDGE) has no edges at
    all, although its triangles are smaller than the margin."""
    size, margin = (0.05, 0.08, 0.03), 0.005
    (tmp_path / "box.stl").write_bytes(trimesh.exchange.stl.export_stl(
        trimesh.creation.box(extents=size)))
    ball = trimesh.creation.icosphere(3, 0.03)
    assert np.max(ball.edges_unique_length) < margin
    (tmp_path / "ball.stl").write_bytes(trimesh.exchange.stl.export_stl(ball))
    box, primitive = load(tmp_path, "box.stl"), Box(size)
    rng = np.random.default_rng(4)
    half, n = np.array(size) / 2, 300
    a = rng.integers(3, size=n)  # the face's axis; b may be near an edge, c is not
    b, c, rows = (a + 1) % 3, (a + 2) % 3, np.arange(n)
    points = np.zeros((n, 3))
    points[rows, a] = half[a] * rng.choice([-1.0, 1.0], size=n)
    points[rows, b] = half[b] * rng.uniform(-1, 1, size=n)
    points[rows, c] = (half[c] - margin) * rng.uniform(-1, 1, size=n)
    want = primitive.edge_violation(points, margin)
    assert np.sum(want > 0) > 20  # some near an edge
    np.testing.assert_allclose(box.edge_violation(points, margin), want, atol=1e-8)  # float32
    sphere = load(tmp_path, "ball.stl")
    on = rng.normal(size=(50, 3))
    on *= 0.03 / np.linalg.norm(on, axis=1, keepdims=True)
    assert np.all(sphere.edge_violation(on, margin) == 0.0)
    assert len(sphere._segments) == 0
    assert len(box._segments) == 24  # 12 edges, each in the lists of its two faces


def test_the_documented_bounds_are_the_code_s():
    """docs/object-file.md's Mesh objects table: each row gives its constants' values."""
    from grasp_planner.geometry import mesh

    text = (Path(__file__).resolve().parents[2] / "docs" / "object-file.md").read_text()
    section = text.split("## Mesh objects", 1)[1].split("\n## ", 1)[0]
    rows = {name: line for line in section.splitlines() if line.startswith("|")
            for name in re.findall(r"`([A-Z_]+)`", line.rsplit("|", 2)[1])}
    values = {"MAX_MESH_FILE": [str(mesh.MAX_MESH_FILE)],
              "MESH_FORMATS": [f"`.{k}`" for k in mesh.MESH_FORMATS],
              "MAX_MESH_FACES": [str(mesh.MAX_MESH_FACES)],
              "MAX_MESH_VERTICES": [str(mesh.MAX_MESH_VERTICES)],
              "MIN_MESH_DIAMETER": [f"{mesh.MIN_MESH_DIAMETER:g} to"],
              "MAX_MESH_DIAMETER": [f"to {mesh.MAX_MESH_DIAMETER:g} m"],
              "MIN_MESH_VOLUME_RATIO": [f"{mesh.MIN_MESH_VOLUME_RATIO:g} × diameter³"]}
    assert set(rows) == set(values)
    for name, wanted in values.items():
        for value in wanted:
            assert value in rows[name], (name, value)
    assert f"more than {math.degrees(mesh.SHARP_EDGE):g}° (`SHARP_EDGE`)" in section
