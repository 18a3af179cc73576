"""``plan-grasp``'s plain and search modes, second round: every file a run reads is an
input that no output may replace, outputs on standard output, search-mode options that
were ignored, the ``--write-best`` header, the search summary's rate, the worker cap.

Most run ``plan-grasp`` in-process (``cli.main``); those about standard output run it in
a subprocess.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from test_hardening import plan_grasp  # (exit code, stdout, stderr) of plan-grasp in-process

from grasp_planner import resources
from grasp_planner.io.object_file import load_scene
from grasp_planner.search.candidates import Candidate, SearchResult

ROOT = Path(__file__).resolve().parents[2]
TRI = ROOT / "robots" / "tri_hand_sphere.yaml"
URDF = ROOT / "robots" / "tri_hand.urdf"


def run(*args, cwd=None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("GRASP_PLANNER_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "grasp_planner.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, env=env, timeout=120)


def one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("plan-grasp: error: ") and "Traceback" not in err
    return lines[0]


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """A folder with tri_hand.urdf, tri.yaml (its ball, robot relative), a 30 mm ball mesh
    ball.stl and mesh.yaml (tri.yaml with the ball as that mesh); the working directory."""
    import trimesh

    (tmp_path / "tri_hand.urdf").write_text(URDF.read_text())
    data = yaml.safe_load(TRI.read_text())
    data["robot"] = "tri_hand.urdf"
    (tmp_path / "tri.yaml").write_text(yaml.safe_dump(data))
    trimesh.creation.icosphere(subdivisions=2, radius=0.03).export(tmp_path / "ball.stl")
    data["object"]["shape"] = {"mesh": {"path": "ball.stl"}}
    (tmp_path / "mesh.yaml").write_text(yaml.safe_dump(data))
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def no_analysis(monkeypatch):
    """Any analysis or search is a failure: the checks must come first."""
    def boom(*args, **kwargs):
        raise AssertionError("the run started before its outputs were checked")

    monkeypatch.setattr("grasp_planner.analysis.planner.analyse", boom)
    monkeypatch.setattr("grasp_planner.search.synthesis.search_grasps", boom)


# ---------------------------------------------------------------- 1. every input is an input


def test_run_inputs_are_the_object_file_urdf_mesh_and_urdf_meshes(folder):
    from grasp_planner.io.object_file import run_inputs

    (folder / "pkg" / "meshes").mkdir(parents=True)
    (folder / "pkg" / "meshes" / "palm.stl").write_bytes(b"solid\n")
    (folder / "hand").mkdir()
    (folder / "hand" / "finger.stl").write_bytes(b"solid\n")
    visuals = ('<link name="palm"><visual><geometry><mesh filename="package://pkg/meshes/'
               'palm.stl"/></geometry></visual><visual><geometry><mesh filename="finger.stl" '
               'scale="1 1 1"/></geometry></visual><visual><geometry><mesh filename='
               '"missing.stl"/></geometry></visual>')
    urdf = folder / "hand" / "hand.urdf"
    urdf.write_text(URDF.read_text().replace('<link name="palm">', visuals, 1))
    assert '<link name="palm">' in URDF.read_text()
    scene = load_scene("mesh.yaml")
    assert run_inputs(scene) == [folder / "mesh.yaml", folder / "ball.stl",
                                 folder / "tri_hand.urdf"]
    # the command line's robot (from the working directory) replaces the file's
    assert run_inputs(scene, "hand/hand.urdf") == [
        folder / "mesh.yaml", folder / "ball.stl", urdf,
        folder / "pkg" / "meshes" / "palm.stl", folder / "hand" / "finger.stl"]
    # an unknown robot is left to the loader's message
    assert run_inputs(load_scene("tri.yaml"), "no_such_robot") == [folder / "tri.yaml"]


@pytest.mark.parametrize("args, flag, name", [
    (["tri.yaml", "--search", 3, "--write-best", "tri_hand.urdf"], "--write-best",
     "tri_hand.urdf"),
    (["tri.yaml", "--search", 3, "--json", "tri_hand.urdf"], "--json", "tri_hand.urdf"),
    (["tri_hand.urdf", "tri.yaml", "--search", 3, "--json", "tri_hand.urdf"], "--json",
     "tri_hand.urdf"),
    (["mesh.yaml", "--search", 3, "--json", "ball.stl"], "--json", "ball.stl"),
    (["mesh.yaml", "--search", 3, "--write-best", "ball.stl"], "--write-best", "ball.stl"),
    (["mesh.yaml", "--json", "ball.stl"], "--json", "ball.stl"),
    (["mesh.yaml", "--html", "ball.stl"], "--html", "ball.stl"),
    (["mesh.yaml", "--plot", "ball.stl"], "--plot", "ball.stl"),
    (["mesh.yaml", "--export-mujoco", "ball.stl"], "--export-mujoco", "ball.stl"),
    (["mesh.yaml", "--json", "link.json"], "--json", "link.json"),  # a symlink to the mesh
    (["mesh.yaml", "--search", 2, "--json", "hard.json"], "--json", "hard.json"),  # hard link
])
def test_no_output_replaces_an_input(capsys, folder, no_analysis, args, flag, name):
    (folder / "link.json").symlink_to("ball.stl")
    os.link(folder / "ball.stl", folder / "hard.json")
    before = {p.name: digest(p) for p in folder.iterdir() if p.is_file()}
    code, out, err = plan_grasp(capsys, *args)
    line = one_line_error(err)
    assert code == 2 and f"{flag}: {name} is an input" in line
    assert "it would be overwritten" in line and out == ""
    assert {p.name: digest(p) for p in folder.iterdir() if p.is_file()} == before


@pytest.mark.parametrize("flag", ["--export-mujoco", "--simulate"])
def test_a_mesh_object_is_refused_for_mujoco_before_the_analysis(capsys, folder, no_analysis,
                                                                  flag):
    args = [flag, "scene.xml"] if flag == "--export-mujoco" else [flag]
    for mode in ([], ["--search", 2]):
        code, _, err = plan_grasp(capsys, "mesh.yaml", *args, *mode)
        line = one_line_error(err)
        assert code == 2 and f"{flag}: mesh.yaml: object.shape: a mesh has no MuJoCo geom" in line
    assert not (folder / "scene.xml").exists()


# ---------------------------------------------------------------- 2. standard output


def test_plot_on_standard_output_is_refused(capsys, folder, no_analysis):
    for mode in ([], ["--search", 2]):
        code, out, err = plan_grasp(capsys, "tri.yaml", "--plot", "-", *mode)
        assert code == 2 and "--plot: the figure is binary" in one_line_error(err)
        assert out == ""


@pytest.mark.parametrize("args", [
    ["--json", "-", "--html", "-"],
    ["--search", 2, "--json", "-", "--write-best", "-"],
    ["--search", 2, "--export-mujoco", "-", "--write-best", "-"],
])
def test_at_most_one_output_on_standard_output(capsys, folder, no_analysis, args):
    code, _, err = plan_grasp(capsys, "tri.yaml", *args)
    assert code == 2 and re.search(r"--[a-z-]+: - is also the --[a-z-]+ output",
                                   one_line_error(err))


def test_an_output_on_standard_output_moves_the_table_to_stderr(folder):
    pytest.importorskip("mujoco")
    mjcf = run("tri.yaml", "--no-disturbances", "--export-mujoco", "-", cwd=folder)
    assert mjcf.returncode == 0, mjcf.stderr
    assert mjcf.stdout.lstrip().startswith("<mujoco") and mjcf.stdout.rstrip().endswith(
        "</mujoco>")
    assert "status: holds" in mjcf.stderr and "status" not in mjcf.stdout
    best = run("tri.yaml", "--search", 3, "--workers", 1, "--samples", 50, "--pad-cap", 30,
               "--write-best", "-", cwd=folder)
    assert best.returncode == 0, best.stderr
    doc = yaml.safe_load(best.stdout)  # the object file alone
    assert set(doc["configuration"]) >= {"f1_abd", "f2_mcp", "f3_pip"}
    assert "candidates in" in best.stderr and "best grasp written to -" in best.stderr


# ---------------------------------------------------------------- 3. search-mode options


def test_search_applies_the_analysis_options_to_the_best_grasp(capsys, folder):
    pytest.importorskip("mujoco")
    pytest.importorskip("plotly")
    # (--pad-cap 30: the tri_hand's tip geometry is not its pad sphere, and the pad check
    # allows 30° of tilt; the default cap, 90°, is the Allegro tip sphere's pad half)
    code, out, err = plan_grasp(capsys, "tri.yaml", "--search", 3, "--workers", 1,
                                "--pad-cap", 30,
                                "--samples", 50, "--objective", "max_margin",
                                "--no-disturbances", "--plot", "best.png", "--html", "best.html",
                                "--export-mujoco", "best.xml", "--json", "search.json",
                                "--write-best", "best.yaml")
    assert code == 0, err
    assert (folder / "best.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "plotly" in (folder / "best.html").read_text()[:100000].lower()
    assert (folder / "best.xml").read_text().lstrip().startswith("<mujoco")
    found = json.loads((folder / "search.json").read_text())
    replan = found["best_replan"]
    assert replan["objective"] == "max_margin" and replan.get("disturbances") is None
    assert "re-planned with --objective max_margin --no-disturbances" in out
    # the re-plan is plain plan-grasp of the written file with the same options
    code, plain, _ = plan_grasp(capsys, "best.yaml", "--objective", "max_margin",
                                "--no-disturbances", "--json", "-")
    assert json.loads(plain)["min_margin"] == pytest.approx(replan["min_margin"], rel=1e-9)


@pytest.mark.parametrize("args, expected", [
    (["--search", 3, "--seed", "-1"], "--seed: must be >= 0 (got -1)"),
    (["--search", 3, "--safety", "inf"], "--safety: must be a finite number >= 1 (got inf)"),
    (["--search", 3, "--safety", "0.5"], "--safety: must be a finite number >= 1 (got 0.5)"),
    (["--search", 3, "--objective", "min_force", "--alpha-target", "0"],
     "--alpha-target: must be a finite number > 0 (got 0)"),
    (["--search", 3, "--alpha-target", "0.5"], "--alpha-target: only with --objective min_force"),
    (["--search", 3, "--samples", "-5"], "--samples: must be >= 0"),
    (["--search", 0], "--search: the number of candidates must be >= 1 (got 0)"),
    (["--search", 3, "--workers", 0], "--workers: must be >= 1 (got 0)"),
    (["--write-best", "best.yaml"], "--write-best: only with --search N"),
    (["--workers", 2], "--workers: only with --search N"),
    (["--rank", "squeeze"], "--rank: only with --search N"),
    (["--workers", 0], "--workers: only with --search N"),  # a 0 is given (0 == False)
    (["--top", 0], "--top: only with --search N"),
    (["--pad-cap", 0], "--pad-cap: only with --search N"),
    (["--robust-set", "cross"], "--robust-set: only with --objective robust"),
])
def test_search_and_plain_options_are_checked_not_ignored(capsys, folder, no_analysis, args,
                                                          expected):
    code, out, err = plan_grasp(capsys, "tri.yaml", *args)
    assert code == 2 and expected in one_line_error(err) and out == ""


def test_bundled_example_names_work_with_search(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = plan_grasp(capsys, "tri_hand_sphere", "--search", 2, "--workers", 1,
                                "--samples", 20)
    assert code in (0, 1), err
    assert "2 candidates in" in out


# ---------------------------------------------------------------- 4. the --write-best header


def test_write_best_header_states_the_model_and_the_command_that_reproduces_it(capsys, folder):
    data = yaml.safe_load((folder / "tri.yaml").read_text())
    for c in data["contacts"]:  # soft contacts: the limit-surface model matters
        c.update(model="soft", patch={"fingertip_radius": 0.005})
        del c["normal"]
    (folder / "soft.yaml").write_text(yaml.safe_dump(data))
    code, _, err = plan_grasp(capsys, "soft.yaml", "--search", 2, "--workers", 1, "--samples",
                              20, "--model", "ellipse", "--require", "nominal", "--write-best",
                              "best.yaml")
    assert code == 0, err
    header = (folder / "best.yaml").read_text().split("\n")[:2]
    figure = float(re.search(r"max alpha ([0-9.e+-]+) with the ellipse model", header[0])[1])
    command = re.search(r"re-plan it with: (.*)$", header[1])[1]
    assert command == "plan-grasp best.yaml --model ellipse --require nominal"
    args = shlex.split(command)[1:]
    code, out, _ = plan_grasp(capsys, *args)
    assert code == 0 and f"max alpha {figure:.3f}" in out
    code, report, _ = plan_grasp(capsys, *args, "--json", "-")
    assert json.loads(report)["max_alpha"] == pytest.approx(figure, rel=1e-5)
    # without the model the figure is another one: the header must say which
    code, linear, _ = plan_grasp(capsys, "best.yaml", "--json", "-")
    assert json.loads(linear)["max_alpha"] != pytest.approx(figure, rel=1e-5)


# ---------------------------------------------------------------- 5. the summary's rate


@pytest.mark.parametrize("n, elapsed, expected", [
    (1, 27.8, "1 candidates in 28 s (0.036/s)"),
    (3, 0.7, "3 candidates in 0.70 s (4.3/s)"),
    (500, 2.0, "500 candidates in 2.0 s (250/s)"),
])
def test_search_summary_rate_keeps_two_significant_figures(n, elapsed, expected):
    from rich.console import Console

    from grasp_planner.cli.search import _print

    result = SearchResult([Candidate(index=i, fate="unreachable") for i in range(n)],
                          "margin", 2.0, 0, elapsed=elapsed)
    buffer = io.StringIO()
    _print(result, Console(file=buffer, width=200), top=5)
    assert buffer.getvalue().startswith(expected + ": ")


# ---------------------------------------------------------------- 6. worker cap


def test_cap_workers_by_cores_and_memory(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.setattr(resources, "memory_available", lambda: 2**40)
    assert resources.cap_workers(40, 2**20) == (2, "cores")
    assert resources.cap_workers(2, 2**20) == (2, None)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(64)))
    monkeypatch.setattr(resources, "memory_available", lambda: 3 * 2**30 + 5)
    n, why = resources.cap_workers(40, 2**30)
    assert n == 3 and why.startswith("memory: 3.0 GiB available, 1024 MiB per worker")
    monkeypatch.setattr(resources, "memory_available", lambda: 10)
    assert resources.cap_workers(4, 2**30)[0] == 1  # always one


def test_search_workers_are_capped_with_one_line(capsys, folder, monkeypatch):
    import grasp_planner.search.synthesis as synthesis

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    real, asked = synthesis.search_grasps, []

    def recording(*args, workers, **kwargs):
        asked.append(workers)
        return real(*args, workers=1, **kwargs)

    monkeypatch.setattr(synthesis, "search_grasps", recording)
    code, out, err = plan_grasp(capsys, "tri.yaml", "--search", 3, "--workers", 40,
                                "--samples", 20, "--pad-cap", 30)  # (see above)
    assert code == 0 and asked == [2]
    assert err.strip().splitlines() == ["plan-grasp: --workers 40 capped at 2 (cores)"]
    code, out, err = plan_grasp(capsys, "tri.yaml", "--search", 3, "--samples", 20)
    assert asked == [2, 2] and err == ""  # the default is the cores: nothing to say
