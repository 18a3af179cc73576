"""Report figure, 3-D geometry and HTML page: drawn from the run, for every bundled example."""

from __future__ import annotations

import io
import os

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

from grasp_planner.analysis.planner import analyse  # noqa: E402
from grasp_planner.io.catalog import bundled_examples  # noqa: E402
from grasp_planner.mechanics import slip  # noqa: E402
from grasp_planner.viz import geometry3d
from grasp_planner.viz.plotting import normalised_points, plot_result  # noqa: E402

EXAMPLES = sorted(bundled_examples())


@pytest.fixture(scope="module")
def results():
    """One short run per bundled example (400 disturbances, with the redistribution)."""
    return {name: analyse(None, path, samples=400) for name, path in bundled_examples().items()}


def _image(path):
    import matplotlib.image

    return matplotlib.image.imread(path)


def _assert_not_blank(img) -> None:
    rgb = img[..., :3]
    assert rgb.std() > 0.05  # a blank or one-colour image has ~0
    assert np.mean(rgb.min(axis=-1) < 0.9) > 0.03  # some ink, not only white


@pytest.mark.slow
@pytest.mark.parametrize("name", EXAMPLES)
def test_report_figure_for_every_example(results, name, tmp_path):
    out = tmp_path / f"{name}.png"
    plot_result(results[name], out)
    img = _image(out)
    assert img.shape[0] > 600 and img.shape[1] > 900
    _assert_not_blank(img)


@pytest.mark.slow
def test_figure_formats_and_a_run_without_disturbances(tmp_path):
    result = analyse(None, bundled_examples()["tri_hand_sphere"], disturbances=False)
    assert not result.has_disturbances and result.worst_alpha() is None
    for suffix, magic in ((".pdf", b"%PDF"), (".svg", b"<?xml")):
        plot_result(result, tmp_path / f"f{suffix}")
        assert (tmp_path / f"f{suffix}").read_bytes().startswith(magic)
    plot_result(result, tmp_path / "f.png")
    _assert_not_blank(_image(tmp_path / "f.png"))


@pytest.mark.slow
def test_infeasible_run_still_draws(tmp_path):
    import yaml

    path = bundled_examples()["tri_hand_sphere"]
    data = yaml.safe_load(path.read_text())
    data["object"]["mass"] = 50.0  # far beyond what three fingers can hold
    data["robot"] = str(path.with_name(data["robot"]))
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text(yaml.safe_dump(data))
    result = analyse(None, heavy)
    assert result.report.status == "infeasible" and result.forces is None
    plot_result(result, tmp_path / "f.png")
    _assert_not_blank(_image(tmp_path / "f.png"))


def test_cloud_scaling_puts_slip_outside_the_model_curve(results):
    """Disturbed points scaled by their own f_max, m_max: α = x + y (linear), hypot (ellipse)."""
    result = results["allegro_sphere"]
    forces, _ = result.disturbed(result.subsample(300))
    for model_name, combine in (("linear", np.add), ("ellipse", np.hypot)):
        a = slip.alpha(forces, result.grasp.contacts, model_name)
        for i, c in enumerate(result.grasp.contacts):
            x, y, ok = normalised_points(c.model, forces[:, result.grasp.slices[i]])
            assert ok.all()
            np.testing.assert_allclose(combine(x, y), a[:, i], rtol=1e-10)


@pytest.mark.parametrize("name", ["allegro_sphere", "tri_hand_sphere"])
def test_result_disturbed_matches_the_monte_carlo(results, name):
    """PlanResult.disturbed (unchunked) reproduces the planner's worst α, before and after."""
    result = results[name]
    _, a = result.disturbed()
    np.testing.assert_allclose(a.max(axis=1), result.worst_alpha(), rtol=1e-12)
    _, a_after = result.disturbed(after=True)
    np.testing.assert_allclose(a_after.max(axis=1), result.worst_alpha(after=True), rtol=1e-9)
    assert result.report.stiffness.after.slip_fraction == pytest.approx(
        np.mean(a_after.max(axis=1) >= 1.0))


def test_object_meshes_lie_on_their_shapes(results):
    seen = set()
    for result in results.values():
        scene = result.grasp.scene
        mesh = geometry3d.object_mesh(scene)
        seen.add(scene.object.shape.kind)
        d = scene.object.signed_distance(mesh.vertices)
        np.testing.assert_allclose(d, 0.0, atol=1e-12)
        assert mesh.faces.min() == 0 and mesh.faces.max() == len(mesh.vertices) - 1
    assert seen == {"sphere", "box", "cylinder"}


def test_cone_half_angle_and_force_arrows():
    rng = np.random.default_rng(3)
    R = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    p = rng.standard_normal(3)
    cone = geometry3d.cone_mesh(p, R, 0.6, 0.05, n=20)
    rim = cone.vertices[1:] - p
    np.testing.assert_allclose(rim @ R[:, 2], 0.05)  # height along +n
    np.testing.assert_allclose(np.arccos(rim @ R[:, 2] / np.linalg.norm(rim, axis=1)),
                               np.arctan(0.6))
    forces = [np.array([0.3, -0.1, 2.0, 0.0]), np.array([0.0, 0.0, 1.0])]
    tails, heads = geometry3d.force_arrows([p, -p], [R, R], forces, 0.1)
    np.testing.assert_allclose(tails, [p, -p])
    d = heads - tails
    assert np.linalg.norm(d[0]) == pytest.approx(0.1)  # the longest arrow
    np.testing.assert_allclose(d[1], 0.1 / np.linalg.norm(forces[0][:3]) * R[:, 2])
    np.testing.assert_allclose(np.cross(d[0], R @ forces[0][:3]), 0.0, atol=1e-12)


def test_skeleton_ends_at_the_finger_frames(results):
    from grasp_planner.analysis.kinematics import contact_kinematics

    grasp = results["allegro_sphere"].grasp
    frames = [c.frame for c in grasp.contacts]
    sk = geometry3d.hand_skeleton(grasp.hand, grasp.q, frames)
    origins, _, _ = contact_kinematics(grasp.hand, grasp.q, frames, np.zeros((len(frames), 3)))
    np.testing.assert_allclose(sk.segments[-len(frames):, 1], origins, atol=1e-12)
    assert len(sk.segments) == grasp.hand.model.njoints - 1 + len(frames)


@pytest.mark.slow
def test_hand_meshes_touch_the_contact_points(results):
    """At the planned q every contact point is on the URDF's fingertip mesh; not at q0."""
    trimesh = pytest.importorskip("trimesh")
    from grasp_planner.viz.html_view import hand_meshes

    grasp = results["allegro_sphere"].grasp
    P = np.array([c.position for c in grasp.contacts])

    def distance(q):
        meshes = hand_meshes(grasp.hand, q)
        V = np.vstack([m.vertices for _, m, _ in meshes])
        offsets = np.cumsum([0] + [len(m.vertices) for _, m, _ in meshes])[:-1]
        F = np.vstack([m.faces + o for (_, m, _), o in zip(meshes, offsets, strict=True)])
        return trimesh.Trimesh(V, F, process=False).nearest.on_surface(P)[1]

    assert distance(grasp.q).max() < 1e-3
    assert distance(grasp.hand.neutral()).min() > 0.02


@pytest.mark.slow
@pytest.mark.parametrize("name", EXAMPLES)
def test_html_page_for_every_example(results, name, tmp_path):
    """Offline page; its hover text gives each contact's α and f_n (checked against slip.alpha)."""
    pytest.importorskip("plotly")
    pytest.importorskip("trimesh")
    import re

    from grasp_planner.viz.html_view import figure, write_html

    result = results[name]
    out = tmp_path / f"{name}.html"
    write_html(result, out)
    html = out.read_text()
    assert "<script src=" not in html and "plotly.js v" in html  # plotly.js inlined
    (contacts,) = [t for t in figure(result).data if t.name == "contacts"]
    alpha = slip.alpha(result.forces, result.grasp.contacts, result.report.model)
    fn = result.forces[result.grasp.normal_index]
    for i, text in enumerate(contacts.hovertext):
        assert text.startswith(f"<b>{result.grasp.contacts[i].frame}</b>")
        assert float(re.search(r"α = ([-\d.e]+)", text).group(1)) == pytest.approx(
            alpha[i], abs=6e-4)
        assert float(re.search(r"f_n = ([-\d.e]+) N", text).group(1)) == pytest.approx(
            fn[i], abs=6e-4)
    if result.grasp.hand.name.startswith("allegro"):  # URDF meshes, not the skeleton
        assert sum(t.type == "mesh3d" and t.legendgroup == "hand" for t in figure(result).data) > 10


def test_html_without_the_extra_says_how_to_install(monkeypatch):
    import importlib.util

    from grasp_planner.errors import InputError
    from grasp_planner.viz.html_view import require_viz

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "plotly" else real(name, *a))
    with pytest.raises(InputError, match=r"pip install '\.\[viz\]'"):
        require_viz()


@pytest.mark.slow
def test_html_renders_in_headless_chromium(results, tmp_path):
    """Open the page in a real browser: it draws (non-blank WebGL scene) without console errors."""
    pytest.importorskip("plotly")
    pytest.importorskip("websockets")
    from grasp_planner.viz import browser as _browser

    if _browser.chromium() is None:
        pytest.skip("no chromium (CI installs it)")
    from grasp_planner.viz.html_view import write_html

    out = tmp_path / "grasp.html"
    write_html(results["allegro_sphere"], out)
    png, errors = _browser.render(out.as_uri(), ready=_browser.PLOTLY_READY, width=1200,
                                  height=800)
    assert errors == []
    img = _image(io.BytesIO(png))
    assert img.shape[:2] == (800, 1200)
    h, w = img.shape[:2]
    _assert_not_blank(img[h // 4: 3 * h // 4, w // 4: 3 * w // 4])  # the 3-D scene itself


def test_physics_figures_of_the_benchmark(tmp_path):
    """Figures 1 and 2 of benchmarks/limit_surfaces.py draw; A's log-log slope is −1/3 and 0."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "limit_surfaces.py"
    spec = importlib.util.spec_from_file_location("limit_surfaces_benchmark", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    soft, flat = bench.FIG2_CONTACTS.values()
    assert bench.a_slope(soft) == pytest.approx(-1 / 3, abs=1e-12)
    assert bench.a_slope(flat) == pytest.approx(0.0, abs=1e-12)
    for draw in (bench.figure, bench.figure2):
        out = tmp_path / f"{draw.__name__}.png"
        draw(out)
        _assert_not_blank(_image(out))
