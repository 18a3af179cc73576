"""The distance field of mesh objects (grasp_planner.geometry.sdf): accuracy, gradient, cache."""

from __future__ import annotations

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")

from grasp_planner.geometry import sdf  # noqa: E402
from grasp_planner.geometry.mesh import FieldMesh, Mesh  # noqa: E402

NODES = 30_000  # a coarse grid (h = 2.6 mm) keeps the builds of these tests short


def _write(path, mesh) -> str:
    path.write_bytes(trimesh.exchange.stl.export_stl(mesh))
    return str(path)


def _torus():
    """A ring (non-convex: its hole is outside), 60 mm across, 10 mm tube radius."""
    return trimesh.creation.torus(major_radius=0.02, minor_radius=0.01, major_sections=48,
                                  minor_sections=24)


def _points_near(mesh, n, band, seed=0):
    """n points within ``band`` [m] of the surface, on both sides (surface samples pushed
    along ± their normal), and their exact signed distance by trimesh (negative inside)."""
    rng = np.random.default_rng(seed)
    points, faces = trimesh.sample.sample_surface(mesh, n, seed=seed)
    points = points + rng.uniform(-band, band, (n, 1)) * mesh.face_normals[faces]
    return points, -trimesh.proximity.signed_distance(mesh, points)


@pytest.fixture(scope="module")
def torus_field():
    mesh = _torus()
    return mesh, sdf.DistanceField.build(mesh, nodes=NODES, margin=0.016)


def test_field_matches_trimesh_exact_signed_distance_on_a_non_convex_mesh(torus_field):
    """Within 15 mm of the torus (a fingertip's centre is 12 mm off the surface), also in
    its hole, against trimesh's exact φ (h the spacing, here 2.6 mm): within 4 mm of the
    surface |φ̃ − φ| ≤ h / 20; outside the ring, where φ has no kink, ≤ h / 8; anywhere,
    the kinks of φ included (the tube's axis, the hole's), which the smoothing and the
    spline round over about a cell, ≤ h; the sign always right."""
    mesh, field = torus_field
    points, exact = _points_near(mesh, 400, 0.015)
    got = field.signed_distance(points)
    error = np.abs(got - exact)
    assert field.spacing > 2e-3  # the test is about interpolation, not a fine grid
    near = np.abs(exact) < 0.004
    assert near.sum() > 50
    assert np.max(error[near]) <= field.spacing / 20
    outer = (exact > 0) & (np.hypot(points[:, 0], points[:, 1]) > 0.02)
    assert outer.sum() > 50
    assert np.max(error[outer]) <= field.spacing / 8
    assert np.max(error) <= field.spacing
    far = np.abs(exact) > field.spacing / 20
    assert np.all(np.sign(got[far]) == np.sign(exact[far]))
    # the centre of the ring: outside, 10 mm from the tube all round, on the kink
    hole = np.zeros((1, 3))
    assert field.signed_distance(hole)[0] == pytest.approx(0.01, abs=field.spacing)


def test_field_on_a_mesh_with_sharp_edges_is_within_half_a_cell():
    """An annulus (a thick ring: sharp rims, a concave inner wall): the field is within h
    of trimesh's exact φ (the rims rounded over about a cell), within h / 10 outside the
    outer wall away from the rims, and the build's node values are exact."""
    mesh = trimesh.creation.annulus(r_min=0.012, r_max=0.025, height=0.02, sections=64)
    field = sdf.DistanceField.build(mesh, nodes=NODES // 2)
    points, exact = _points_near(mesh, 300, 0.01, seed=1)
    error = np.abs(field.signed_distance(points) - exact)
    assert np.max(error) <= field.spacing
    z = np.abs(points[:, 2])
    rho = np.hypot(points[:, 0], points[:, 1])
    rims = np.minimum(np.hypot(z - 0.01, rho - 0.012), np.hypot(z - 0.01, rho - 0.025))
    # the outer wall, off the rims (the hole's axis and the wall's middle are kinks)
    away = (rims > 2 * field.spacing) & (rho > 0.0255)
    assert away.sum() > 20 and np.max(error[away]) <= field.spacing / 10
    index = np.array([[5, 7, 9], [10, 12, 3], [2, 2, 2]])
    nodes = field.origin + field.spacing * index
    assert np.allclose(field.values[tuple(index.T)],
                       -trimesh.proximity.signed_distance(mesh, nodes), atol=1e-7)


def test_gradient_is_the_derivative_of_the_value(torus_field):
    """∇φ̃ against central differences of φ̃ (step 1e-6 m), inside, outside and beyond the
    grid; near the surface it is a unit vector along the exact outward normal."""
    mesh, field = torus_field
    rng = np.random.default_rng(2)
    points = np.vstack([rng.uniform(-0.04, 0.04, (200, 3)), rng.uniform(-0.2, 0.2, (20, 3))])
    _, grad = field.distance(points)
    h = 1e-6
    numeric = np.stack([(field.signed_distance(points + h * e)
                         - field.signed_distance(points - h * e)) / (2 * h)
                        for e in np.eye(3)], axis=-1)
    assert np.max(np.abs(grad - numeric)) < 1e-5
    surface, faces = trimesh.sample.sample_surface(mesh, 100, seed=3)
    _, grad = field.distance(surface)
    assert np.allclose(np.linalg.norm(grad, axis=1), 1.0, atol=0.05)
    cosine = np.einsum("ij,ij->i", grad / np.linalg.norm(grad, axis=1)[:, None],
                       mesh.face_normals[faces])
    # a facet turns 7.5° from the next (24-sided tube): half of that, plus the coarse grid
    assert np.degrees(np.arccos(np.min(cosine))) < 10.0


def test_exact_query_agrees_with_brute_force(torus_field):
    """The build's exact node values (coal's nearest triangle, the pseudo-normal's sign)
    against the distance to every triangle and trimesh's inside test."""
    mesh, _ = torus_field
    rng = np.random.default_rng(4)
    points = rng.uniform(-0.035, 0.035, (60, 3))
    phi, _, _ = sdf.ExactDistance(mesh).query(points)
    for p, d in zip(points, phi, strict=True):
        closest = trimesh.triangles.closest_point(mesh.triangles, np.repeat(p[None], len(
            mesh.triangles), axis=0))
        assert abs(d) == pytest.approx(np.min(np.linalg.norm(closest - p, axis=1)), abs=1e-9)
    assert np.array_equal(phi < 0, mesh.contains(points))


def test_the_cache_is_keyed_by_the_file_and_rebuilt_when_it_changes(tmp_path, monkeypatch):
    """A mesh's field is written once and read back; a changed file gets its own; a cache
    file that is not the key's field (corrupt) is rebuilt, not trusted."""
    monkeypatch.setenv("GRASP_PLANNER_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(sdf, "NODES", 3000)
    sdf._memory.clear()
    path = _write(tmp_path / "ring.stl", _torus())
    first = Mesh(path).field
    files = list((tmp_path / "cache" / "sdf").glob("*.npz"))
    assert len(files) == 1
    sdf._memory.clear()
    again = Mesh(path).field  # from disk
    assert np.array_equal(again.coefficients, first.coefficients)
    _write(tmp_path / "ring.stl", _torus().apply_scale(1.5))  # the file changes
    sdf._memory.clear()
    bigger = Mesh(path).field
    assert len(list((tmp_path / "cache" / "sdf").glob("*.npz"))) == 2
    # 3 mm inside the 1.5× ring's outer equator (x = 45 mm); outside the old ring's
    point = np.array([[0.042, 0.0, 0.0]])
    assert bigger.signed_distance(point)[0] == pytest.approx(-0.003, abs=1e-3)
    assert first.signed_distance(point)[0] == pytest.approx(0.012, abs=1e-3)
    files[0].write_bytes(b"not a field")
    _write(tmp_path / "ring.stl", _torus())
    sdf._memory.clear()
    rebuilt = Mesh(path).field
    assert np.allclose(rebuilt.coefficients, first.coefficients)


def test_search_view_answers_from_the_field(tmp_path, monkeypatch):
    """Mesh.for_search: φ, ν from the field (a FieldMesh), pickled as one; primitives are
    their own search shape."""
    import pickle

    from grasp_planner.geometry.shapes import Sphere

    monkeypatch.setenv("GRASP_PLANNER_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(sdf, "NODES", 3000)
    mesh = Mesh(_write(tmp_path / "ring.stl", _torus()))
    view = mesh.for_search()
    assert isinstance(view, FieldMesh)
    p = np.array([[0.045, 0.0, 0.0], [0.031, 0.0, 0.0]])  # 5 mm out, 1 mm in
    assert np.allclose(view.signed_distance(p), mesh.field.signed_distance(p))
    assert np.allclose(np.linalg.norm(view.outward_normal(p), axis=1), 1.0)
    assert np.allclose(view.signed_distance(p), mesh.signed_distance(p), atol=1e-3)
    assert isinstance(pickle.loads(pickle.dumps(view)), FieldMesh)
    ball = Sphere(0.03)
    assert ball.for_search() is ball
    d, g = ball.distance(p)
    assert np.allclose(d, [0.015, 0.001]) and np.allclose(g[1], [1.0, 0.0, 0.0])


def test_search_view_keeps_contacts_off_the_sharp_edges(tmp_path, monkeypatch):
    """The view's edge violation (margin − distance to the nearest sharp edge)₊, from its
    edge field, against the exact mesh's on a box's faces (where every nearest edge is one
    of the face's own), away from the edges' own kink (a cell)."""
    monkeypatch.setenv("GRASP_PLANNER_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(sdf, "NODES", 20_000)
    mesh = Mesh(_write(tmp_path / "box.stl", trimesh.creation.box(extents=(0.05, 0.04,
                                                                           0.03))))
    view = mesh.for_search()
    points, _ = trimesh.sample.sample_surface(mesh.mesh, 300, seed=5)
    exact = mesh.edge_violation(points, 0.005)
    got = view.edge_violation(points, 0.005)
    assert np.sum(exact > 0) > 50 and np.sum(exact == 0) > 20
    off = exact < 0.005 - view.field.spacing
    assert np.max(np.abs(got - exact)[off]) < 5e-4  # a tenth of the margin (corners: kinks)
    assert np.all(got[~off] > 0.0015)  # at the edges (rounded by the spline): pushed away


def test_a_flat_faced_mesh_keeps_its_faces(tmp_path, monkeypatch):
    """The shipped hex prism (flat faces, sharp edges only): its field is not smoothed, so
    on the faces 8 mm or more from an edge φ̃ is within 0.1 mm of 0 and ν̃ within 3° of the
    face's normal (smoothed, the medial kinks under the edges reach the faces: 0.8 mm)."""
    from pathlib import Path

    monkeypatch.setenv("GRASP_PLANNER_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(sdf, "NODES", 40_000)
    path = Path(__file__).resolve().parents[2] / "robots" / "meshes" / "hex_prism.stl"
    mesh = Mesh(str(path))
    assert mesh.facet_width is None
    view = mesh.for_search()
    points, faces = trimesh.sample.sample_surface(mesh.mesh, 600, seed=6)
    inner = mesh.edge_violation(points, 0.008) == 0
    assert inner.sum() > 100
    assert np.max(np.abs(view.signed_distance(points[inner]))) < 1e-4
    cosine = np.einsum("ij,ij->i", view.outward_normal(points[inner]),
                       mesh.mesh.face_normals[faces[inner]])
    assert np.degrees(np.arccos(np.min(cosine))) < 3.0  # the spline's ringing at the kinks
