"""End-to-end tests of ``plan-grasp`` (subprocess) and of the report it writes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
SPHERE = ROOT / "robots" / "allegro_sphere.yaml"
TRI = ROOT / "robots" / "tri_hand_sphere.yaml"


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "grasp_planner.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def rebuild_G(report) -> np.ndarray:
    """The grasp matrix from the report alone: its contact frames and its ``com``.

    Written from the convention (columns t1, t2, n and, for a soft contact, the moment n
    about the normal; moments about the COM), independent of the package's G.
    """
    blocks = []
    com = np.asarray(report["com"])
    for c in report["contacts"]:
        t1, t2 = map(np.asarray, c["tangents"])
        n = np.asarray(c["normal"])
        r = np.asarray(c["position"]) - com
        cols = [t1, t2, n]
        block = [np.concatenate([v, np.cross(r, v)]) for v in cols]
        if len(c["force"]) == 4:
            block.append(np.concatenate([np.zeros(3), n]))
        blocks.append(np.column_stack(block))
    return np.hstack(blocks)


def _scene_load(path: Path):
    data = yaml.safe_load(path.read_text())
    mass = data["object"]["mass"]
    g = np.asarray(data.get("gravity", [0, 0, -9.81]), float)
    w = np.concatenate([mass * g, np.zeros(3)]) + np.asarray(
        data.get("external_wrench", [0] * 6), float)
    return data, w


def balance_residual(report) -> np.ndarray:
    """G f + w_ext from the report alone (G rebuilt, f and w_ext as reported)."""
    f = np.concatenate([c["force"] for c in report["contacts"]])
    return rebuild_G(report) @ f + np.asarray(report["w_ext"])


@pytest.fixture(scope="module")
def sphere_json():
    proc = run("allegro_right_hand", SPHERE, "--json", "-", "--samples", "2000")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_json_stdout_is_the_report_alone(sphere_json):
    for key in ("robot", "object", "model", "objective", "status", "max_alpha", "worst_contact",
                "min_margin", "contacts", "joint_torques", "internal_forces", "solver",
                "disturbances", "stiffness"):
        assert key in sphere_json
    assert sphere_json["status"] == "holds"
    assert set(sphere_json["disturbances"]["worst_directions"]) == {
        c["frame"] for c in sphere_json["contacts"]}
    assert {c["frame"] for c in sphere_json["contacts"]} >= {"link_15.0_tip"}


def test_report_forces_balance_the_load_rebuilt_from_frames(sphere_json):
    """G rebuilt from the report's contact frames and COM, f and w_ext from the report alone:
    G f + w_ext = 0; the reported COM and load are the object file's (checked independently)."""
    from scipy.spatial.transform import Rotation

    assert np.allclose(balance_residual(sphere_json), 0.0, atol=1e-6)
    data, w = _scene_load(SPHERE)
    pose = data["object"]["pose"]
    rot = Rotation.from_euler("xyz", pose["rpy"])  # URDF rpy: fixed axes X, Y, Z
    com = np.asarray(pose["position"], float) + rot.apply(data["object"].get("com", [0, 0, 0]))
    np.testing.assert_allclose(sphere_json["com"], com, atol=1e-12)
    np.testing.assert_allclose(sphere_json["w_ext"], w, atol=1e-12)
    assert sphere_json["contact_check"] == "surface"
    assert sphere_json["best_max_alpha"] == pytest.approx(sphere_json["max_alpha"])


def test_report_alpha_and_margin_follow_from_its_forces(sphere_json):
    """α = (‖f_t‖ + A|m_n|)/(μ f_n), margin = μ f_n − ‖f_t‖ − A|m_n|, from the report alone."""
    for c in sphere_json["contacts"]:
        f = np.asarray(c["force"])
        num = np.hypot(f[0], f[1]) + (c["A"] * abs(f[3]) if len(f) == 4 else 0.0)
        assert c["alpha"] == pytest.approx(num / (c["mu"] * f[2]), rel=1e-6)
        assert c["margin"] == pytest.approx(c["mu"] * f[2] - num, rel=1e-6, abs=1e-9)
    worst = max(sphere_json["contacts"], key=lambda c: c["alpha"])
    assert sphere_json["worst_contact"] == worst["frame"]
    assert sphere_json["max_alpha"] == pytest.approx(worst["alpha"])


def test_table_and_json_file(tmp_path):
    out = tmp_path / "report.json"
    plot = tmp_path / "report.png"
    proc = run(SPHERE, "--json", out, "--plot", plot, "--no-redistribute", "--samples", "500")
    assert proc.returncode == 0, proc.stderr
    assert "link_15.0_tip" in proc.stdout and "alpha" in proc.stdout
    assert "worst" in proc.stdout
    report = json.loads(out.read_text())
    assert report["stiffness"] is None
    assert plot.stat().st_size > 10_000
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_tri_hand_both_backends(backend):
    proc = run(TRI, "--backend", backend, "--json", "-", "--no-disturbances")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["solver"]["backend"] == backend


def _bad(tmp_path, text: str) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


def _sphere_with(tmp_path, edit) -> Path:
    data = yaml.safe_load(SPHERE.read_text())
    edit(data)
    path = tmp_path / "edited.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    "edit, expected",
    [
        (lambda d: d["contacts"][0]["friction"].update(mu=-0.3), "contacts[0].friction.mu"),
        (lambda d: d["object"].update(colour="red"), "object.colour"),
        (lambda d: d["object"].pop("mass"), "object.mass"),
        (lambda d: d["contacts"][1].update(frame="link_3_tip"), "link_3.0_tip"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, edit, expected):
    out = tmp_path / "out.json"
    proc = run("allegro_right_hand", _sphere_with(tmp_path, edit), "--json", out)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_missing_file_unknown_robot_bad_yaml(tmp_path):
    proc = run("allegro_right_hand", tmp_path / "nope.yaml")
    assert proc.returncode == 2 and "nope.yaml" in proc.stderr
    proc = run("allegro_rigth_hand", SPHERE)
    assert proc.returncode == 2 and "allegro_right_hand" in proc.stderr
    proc = run(_bad(tmp_path, "object: [unclosed\n"))
    assert proc.returncode == 2 and "bad.yaml" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_a_load_beyond_friction_slips_with_its_best_forces(tmp_path):
    """500 N down: the normal-force limits allow a balance, friction does not. The report
    says ``slips`` (exit 1) with forces that balance the load and the best max α."""
    path = _sphere_with(tmp_path, lambda d: d.update(external_wrench=[0, 0, -500.0, 0, 0, 0]))
    proc = run(path, "--json", "-", "--no-disturbances")
    assert proc.returncode == 1, proc.stderr
    report = json.loads(proc.stdout)
    assert report["status"] == "slips" and report["reason"]
    assert np.allclose(balance_residual(report), 0.0, atol=1e-5)
    alphas = [c["alpha"] for c in report["contacts"]]
    assert report["max_alpha"] == pytest.approx(max(alphas)) and max(alphas) > 1.0
    assert report["best_max_alpha"] == pytest.approx(report["max_alpha"])
    assert max(c["force"][2] for c in report["contacts"]) <= 15.0 + 1e-6


def test_no_balance_within_the_limits_is_infeasible(tmp_path):
    """Joint torques capped at 1 mN·m cannot carry the ball's weight: ``infeasible``."""
    path = _sphere_with(tmp_path, lambda d: d["limits"].update(joint_torque=0.001))
    proc = run(path, "--json", "-", "--no-disturbances")
    assert proc.returncode == 1, proc.stderr
    report = json.loads(proc.stdout)
    assert report["status"] == "infeasible" and "joint torque" in report["reason"]
    assert report["max_alpha"] is None and report["best_max_alpha"] is None


def test_robust_objective_cross_vertices_hold():
    """Robust forces over the 12 cross-polytope vertices; the note says which set was used.

    (On the ball the Hertz patch against the object's own curvature is too small for the
    twists of the cross; the 25 mm cylinder holds.)"""
    proc = run(ROOT / "robots" / "allegro_cylinder.yaml", "--objective", "robust",
               "--robust-set", "cross", "--json", "-", "--no-redistribute", "--samples", "500")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["objective"] == "robust" and report["status"] == "holds"
    assert any("12 disturbance vertices" in n for n in report["notes"])


def test_negative_samples_is_bad_input():
    proc = run(SPHERE, "--samples", "-3")
    assert proc.returncode == 2 and "samples" in proc.stderr


@pytest.mark.parametrize("flag, name, expected", [
    ("--plot", "a_folder", "is a folder"),
    ("--plot", "figure.xyz", "unsupported format 'xyz'"),
    ("--json", "a_folder", "is a folder"),
    ("--json", "missing/report.json", "does not exist"),
])
def test_bad_output_path_fails_before_the_analysis(tmp_path, flag, name, expected):
    (tmp_path / "a_folder").mkdir()
    proc = run(TRI, flag, tmp_path / name)
    assert proc.returncode == 2 and expected in proc.stderr, proc.stderr
    assert proc.stdout == ""  # nothing was analysed or printed


def test_plot_without_suffix_is_png(tmp_path):
    proc = run(TRI, "--plot", tmp_path / "figure", "--no-disturbances")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "figure").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figure"]
