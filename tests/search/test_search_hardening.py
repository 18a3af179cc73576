"""Grasp search hardening: fine meshes, the pose guess, bounded n and workers, arguments, fates."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from grasp_planner import load_hand, search_grasps
from grasp_planner.io.object_file import Scene

ROOT = Path(__file__).resolve().parents[2]
SPHERE = ROOT / "robots" / "allegro_sphere.yaml"


@pytest.fixture(scope="module")
def hand():
    return load_hand("allegro_right_hand")


def _ball_file(shape: dict, source: Path) -> Scene:
    """The Allegro ball file with ``shape`` and the grasp to be searched for."""
    data = yaml.safe_load(SPHERE.read_text())
    data["configuration"] = "auto"
    data["object"]["shape"] = shape
    return Scene.from_dict(copy.deepcopy(data), source=str(source))


def _placed(result) -> list[int]:
    return [c.index for c in result.candidates if c.fate != "unreachable"]


def test_a_fine_mesh_ball_is_placed_as_the_analytic_ball(hand, tmp_path):
    """A 30 mm ball as 5120 triangles of ~2 mm (facets ~3° apart): before, a 5 mm margin
    from every triangle edge made every candidate unreachable; now only sharp edges count
    and a contact may sit anywhere on the smooth surface."""
    trimesh = pytest.importorskip("trimesh")
    from grasp_planner.geometry.mesh import Mesh

    path = tmp_path / "ball.stl"
    path.write_bytes(trimesh.exchange.stl.export_stl(
        trimesh.creation.icosphere(subdivisions=4, radius=0.03)))
    n = 5
    exact = search_grasps(hand, _ball_file({"sphere": {"radius": 0.03}}, tmp_path / "a.yaml"),
                          n, seed=0, samples=20)
    scene = _ball_file({"mesh": {"path": str(path)}}, tmp_path / "m.yaml")
    assert isinstance(scene.object.shape, Mesh)
    mesh = search_grasps(hand, scene, n, seed=0, samples=20)
    assert len(_placed(exact)) >= 0.8 * n  # (a solver may miss one start)
    assert len(_placed(mesh)) >= 0.8 * n, [c.detail for c in mesh.candidates]
    for c in mesh.candidates:
        if c.fate == "unreachable":
            continue
        assert c.ik_distance <= 1e-4 and c.ik_angle <= 1.0
        if c.document is None:  # a collision: not analysed
            continue
        # every contact lies on the ball the mesh approximates (its sagitta is 0.02 mm)
        grasp = c.grasp
        local = grasp.scene.object.pose.transform_hand_to_object(
            np.array([k.position for k in grasp.contacts]))
        np.testing.assert_allclose(np.linalg.norm(local, axis=1), 0.03, atol=1e-4)


def test_mesh_sharp_edges_are_the_creases_only(tmp_path):
    """A box mesh keeps its 12 edges (not the faces' diagonals) and the primitive's margin;
    a fine cylinder's sides are smooth, its rims sharp."""
    trimesh = pytest.importorskip("trimesh")
    from grasp_planner.geometry.mesh import Mesh
    from grasp_planner.geometry.shapes import Box

    path = tmp_path / "box.stl"
    path.write_bytes(trimesh.exchange.stl.export_stl(trimesh.creation.box(
        extents=(0.06, 0.04, 0.02))))
    mesh, box = Mesh(str(path)), Box((0.06, 0.04, 0.02))
    assert len(mesh.sharp_edges) == 12 and mesh.facet_width is None
    points = np.array([[0.0, 0.0, 0.01], [0.028, 0.0, 0.01], [0.01, 0.018, 0.01],
                       [0.01, 0.02, 0.005], [0.0, 0.001, -0.01]])
    np.testing.assert_allclose(mesh.edge_violation(points, 0.005),
                               box.edge_violation(points, 0.005), atol=1e-9)
    path = tmp_path / "cylinder.stl"
    path.write_bytes(trimesh.exchange.stl.export_stl(trimesh.creation.cylinder(
        radius=0.02, height=0.1, sections=64)))
    cylinder = Mesh(str(path))
    assert len(cylinder.sharp_edges) == 2 * 64  # the two rims
    assert cylinder.facet_width == pytest.approx(2 * np.pi * 0.02 / 64 * 2 / 3, rel=0.1)
    side = np.array([[0.02, 0.0, 0.0], [0.0, -0.02, 0.03]])
    np.testing.assert_array_equal(cylinder.edge_violation(side, 0.005), 0.0)
    np.testing.assert_allclose(cylinder.edge_violation(np.array([[0.02, 0.0, 0.047]]), 0.005),
                               0.002, atol=1e-4)


def _guess_file(guess: dict, **search) -> Scene:
    """The Allegro ball file (which has an object.pose) with a search.pose_guess."""
    data = yaml.safe_load(SPHERE.read_text())
    data["configuration"] = "auto"
    data["search"] = {"pose_guess": guess, **search}
    return Scene.from_dict(data, source="guess.yaml")


def test_the_pose_guess_wins_over_the_object_pose(hand):
    """Before, the starts were drawn about object.pose whenever the file had one, so a
    guess 100 m away gave the very same candidates (the search's starts are these)."""
    from grasp_planner.search.placement import Placer, fingertips
    from grasp_planner.search.sampling import StartSampler

    far = [100.0, 0.0, 0.0]
    scene = _guess_file({"position": far, "rpy": [0.0, 0.0, 1.0]},
                        workspace={"max_angle": 0.2})
    sampler = StartSampler(hand, scene, Placer(hand, scene.object.shape,
                                               fingertips(hand, scene)))
    turn = np.array([[np.cos(1.0), -np.sin(1.0), 0.0], [np.sin(1.0), np.cos(1.0), 0.0],
                     [0.0, 0.0, 1.0]])
    for i in range(10):
        _, t, R = sampler.sample(np.random.default_rng(i))
        assert np.linalg.norm(t - far) < 0.05  # the guess ± 1 cm of noise
        assert np.arccos(np.clip((np.trace(R @ turn.T) - 1) / 2, -1, 1)) <= 0.2 + 1e-9
    assert sampler.within(turn) and not sampler.within(np.eye(3))


def test_place_fingertips_starts_from_the_pose_guess(hand, monkeypatch):
    from grasp_planner.search import placement

    starts = []
    solve = placement.Placer.solve

    def spy(self, q0, position0, rotation0, *args, **kwargs):
        starts.append((np.array(position0), np.array(rotation0)))
        return solve(self, q0, position0, rotation0, *args, **kwargs)

    monkeypatch.setattr(placement.Placer, "solve", spy)
    scene = _guess_file({"position": [0.2, 0.0, 0.0], "rpy": [0.0, 0.0, 1.0]})
    try:
        placement.place_fingertips(hand, scene)
    except placement.UnreachableError:
        pass
    np.testing.assert_array_equal(starts[0][0], [0.2, 0.0, 0.0])
    assert starts[0][1][1, 0] == pytest.approx(np.sin(1.0))


# ------------------------------------------------------------ arguments, n and the workers
BAD_ARGUMENTS = [
    ({"n": True}, r"^--search: the number of candidates must be an integer \(got True\)$"),
    ({"n": 3.0}, r"^--search: the number of candidates must be an integer \(got 3\.0\)$"),
    ({"n": "3"}, r"^--search: the number of candidates must be an integer"),
    ({"n": 0}, r"^--search: the number of candidates must be >= 1 \(got 0\)$"),
    ({"seed": 1.5}, r"^seed: must be a whole number \(got 1\.5\)$"),
    ({"seed": -1}, r"^seed: must be >= 0 \(got -1\)$"),
    ({"seed": True}, r"^seed: must be a whole number \(got True\)$"),
    ({"workers": 0}, r"^workers: must be an integer >= 1 \(got 0\)$"),
    ({"workers": "2"}, r"^workers: must be an integer >= 1 \(got '2'\)$"),
    ({"workers": 2.0}, r"^workers: must be an integer >= 1 \(got 2\.0\)$"),
    ({"safety": float("inf")}, r"^safety: must be a finite number >= 1 \(got inf\)$"),
    ({"safety": float("nan")}, r"^safety: must be a finite number >= 1 \(got nan\)$"),
    ({"safety": 0.5}, r"^safety: must be a finite number >= 1 \(got 0\.5\)$"),
    ({"safety": "2"}, r"^safety: must be a finite number >= 1 \(got '2'\)$"),
    ({"safety": True}, r"^safety: must be a finite number >= 1 \(got True\)$"),
    ({"samples": -1}, r"^samples: must be >= 0 \(got -1\)$"),
    ({"samples": 1e9}, r"^samples: must be an integer or None \(got 1000000000\.0\)$"),
    ({"samples": True}, r"^samples: must be an integer or None \(got True\)$"),
    ({"model": "bogus"}, r"^unknown limit-surface model 'bogus'"),
    ({"rank": "x"}, r"^unknown rank 'x'; known: 'survival', 'margin', 'squeeze'$"),
    ({"progress": 3}, r"^progress: must be a function progress\(done, n\) or None \(got 3\)$"),
]


@pytest.mark.parametrize(("bad", "message"), BAD_ARGUMENTS,
                         ids=[f"{k}={v!r}" for (b, _) in BAD_ARGUMENTS for k, v in b.items()])
def test_bad_arguments_are_refused_before_any_work(bad, message):
    """Before: seed 1.5 was truncated, -1 raised numpy's ValueError, n=3.0 and the rest
    were taken or failed late. The scene does not exist: the argument is checked first."""
    from grasp_planner.errors import InputError

    args = {"n": 2, **bad}
    n = args.pop("n")
    with pytest.raises(InputError, match=message) as info:
        search_grasps("allegro_right_hand", "/nonexistent/object.yaml", n, **args)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("n", [10**6 + 1, 10**20, 10**5000], ids=["max+1", "1e20", "1e5000"])
def test_more_than_max_candidates_is_refused(n):
    """Before, n = 10**20 ran forever (and built every future up front with workers)."""
    from grasp_planner.errors import ResourceError
    from grasp_planner.search.synthesis import MAX_CANDIDATES

    assert MAX_CANDIDATES == 10**6
    with pytest.raises(ResourceError, match=r"^--search: at most 1000000 candidates \(got "
                       r"(1000001|about 10\*\*20|about 10\*\*5000)\)$"):
        search_grasps("allegro_right_hand", "/nonexistent/object.yaml", n, workers=2)


class _Pool:
    """A stand-in for ProcessPoolExecutor that runs each chunk at once, in this process, and
    counts the futures handed out whose result has not been taken yet (the ones held)."""

    made: list[_Pool] = []

    def __init__(self, max_workers, initializer=None, initargs=()):
        self.max_workers, self.held, self.peak, self.submitted = max_workers, 0, 0, 0
        _Pool.made.append(self)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def submit(self, fn, *args):
        from concurrent.futures import Future

        pool = self

        class Held(Future):
            def result(self, timeout=None):
                pool.held -= 1
                return super().result(timeout)

        future = Held()
        future.set_result(fn(*args))
        self.held += 1
        self.submitted += 1
        self.peak = max(self.peak, self.held)
        return future


@pytest.fixture
def fake_pool(monkeypatch):
    from grasp_planner.search import synthesis
    from grasp_planner.search.candidates import Candidate

    _Pool.made.clear()
    monkeypatch.setattr(synthesis, "ProcessPoolExecutor", _Pool)
    monkeypatch.setattr(synthesis, "_evaluate_chunk", lambda indices, searcher=None: [
        Candidate(index=i, fate="unreachable", detail="stand-in") for i in indices])
    return monkeypatch


def test_chunks_stream_through_the_pool(hand, fake_pool):
    """Before, every chunk was submitted up front (n = 10**12: 2.6 GB of futures in 60 s);
    now IN_FLIGHT per worker are, the next as one completes."""
    from grasp_planner import resources
    from grasp_planner.search import synthesis

    fake_pool.setattr(resources, "cores", lambda: 4)
    calls = []
    result = search_grasps(hand, SPHERE, 3000, workers=2, progress=lambda *a: calls.append(a))
    pool, = _Pool.made
    assert pool.max_workers == 2 and pool.submitted == 3000 // 16 + 1
    assert pool.peak <= synthesis.IN_FLIGHT * 2 < pool.submitted
    assert [c.index for c in result.candidates] == list(range(3000))
    assert calls[-1] == (3000, 3000) and len(calls) == pool.submitted


@pytest.mark.parametrize(("n", "workers", "cores", "expected"),
                         [(100, 40, 3, 3), (2, 4, 8, 2), (100, 2, 1, None), (1, 4, 4, None)])
def test_workers_are_capped_at_the_cores_and_the_chunks(hand, fake_pool, n, workers, cores,
                                                        expected):
    """Before, workers=40 forked 40 processes whatever the machine or n. None: no pool."""
    from grasp_planner import resources
    from grasp_planner.search import synthesis

    fake_pool.setattr(resources, "cores", lambda: cores)
    if expected is None:  # in this process: the stand-in evaluator is not used, so stop early
        fake_pool.setattr(synthesis._Searcher, "evaluate", lambda self, i: synthesis.Candidate(
            index=i, fate="unreachable", detail="here"))
    result = search_grasps(hand, SPHERE, n, workers=workers)
    assert len(result.candidates) == n
    assert [p.max_workers for p in _Pool.made] == ([] if expected is None else [expected])


def test_a_contact_off_the_fingertip_has_its_own_fate(hand):
    """Offsets of 20 mm on 12 mm fingertip spheres: the placement puts a 20 mm sphere on
    the ball, but the contact point is 8 mm off the real fingertip. Before, such a placed
    candidate was counted as unreachable."""
    from grasp_planner.search.synthesis import FATES

    data = yaml.safe_load(SPHERE.read_text())
    data["configuration"] = "auto"
    for c in data["contacts"]:
        c["offset"] = [0.02, 0.0, 0.0]
    result = search_grasps(hand, Scene.from_dict(data, source="far.yaml"), 2, seed=0,
                           samples=20)
    assert "off_pad" in FATES and result.counts()["off_pad"] == 2
    for c in result.candidates:
        assert c.fate == "off_pad" and c.q is not None and c.ik_distance <= 1e-4
        assert "mm outside the fingertip's surface" in c.detail
        assert float(c.detail.split(" is ")[1].split(" mm")[0]) > 1.0  # beyond the tolerance
