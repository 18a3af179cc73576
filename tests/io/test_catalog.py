"""Bundled examples by name, the hands plan-grasp knows, --version, --plot and --html together."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
import yaml

import grasp_planner
from grasp_planner.cli import command as cli
from grasp_planner.errors import UnknownNameError
from grasp_planner.io import catalog
from grasp_planner.robot.hand import load_hand

ROOT = Path(__file__).resolve().parents[2]


def test_bundled_examples_are_the_object_files_of_robots():
    found = catalog.bundled_examples()
    assert set(found) == {p.stem for p in (ROOT / "robots").glob("*.yaml")}
    searched = catalog.search_examples()
    assert set(searched) == {p.stem for p in (ROOT / "robots" / "search").glob("*.yaml")}
    assert catalog.find_example("allegro_hex_prism") == (ROOT / "robots" / "search"
                                                         / "allegro_hex_prism.yaml")
    assert catalog.find_example("allegro_sphere") == found["allegro_sphere"]
    with pytest.raises(UnknownNameError, match="did you mean 'allegro_sphere'"):
        catalog.find_example("allegro_sphre")


def test_the_package_ships_every_example_file():
    """pyproject maps grasp_planner.examples onto robots/ and ships each YAML and URDF there,
    the search examples of robots/search/ and the meshes they read."""
    import fnmatch

    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert tool["package-dir"]["grasp_planner.examples"] == "robots"
    assert "grasp_planner.examples" in tool["packages"]
    patterns = tool["package-data"]["grasp_planner.examples"]
    robots = ROOT / "robots"
    shipped = [*robots.glob("*.yaml"), *robots.glob("*.urdf"), *robots.glob("search/*.yaml")]
    for example in robots.glob("search/*.yaml"):
        shape = yaml.safe_load(example.read_text())["object"]["shape"]
        if "mesh" in shape:
            shipped.append((example.parent / shape["mesh"]["path"]).resolve())
    assert len(shipped) >= 7
    for f in shipped:
        name = f.relative_to(robots).as_posix()
        assert any(fnmatch.fnmatch(name, p) and name.count("/") == p.count("/")
                   for p in patterns), f
    assert "report.schema.json" in tool["package-data"]["grasp_planner.report"]


def test_fingertips_are_the_frames_the_examples_grasp_with():
    for path in [*catalog.bundled_examples().values(), *catalog.search_examples().values()]:
        data = yaml.safe_load(path.read_text())
        robot = data["robot"]
        hand = load_hand(path.with_name(robot) if robot.endswith(".urdf") else robot)
        tips = catalog.finger_tips(hand)
        assert {c["frame"] for c in data["contacts"]} <= set(tips)
    assert sorted(catalog.finger_tips(load_hand(ROOT / "robots" / "tri_hand.urdf"))) == [
        "f1_tip", "f2_tip", "f3_tip"]


def test_arms_and_legged_robots_are_not_hands_and_grippers_are():
    hands = catalog.known_hands()
    assert {"allegro_right_hand", "allegro_left_hand", "tri_hand.urdf"} <= set(hands)
    # the Franka hand's two prismatic jaws (the second a mimic), on the arm's last link
    assert hands["panda"] == ["panda_leftfinger", "panda_rightfinger"]
    for robot in ("ur5_robot", "solo12", "go1", "anymal_b_simple", "talos_reduced",
                  "iris"):
        assert robot not in hands
        if robot in grasp_planner.known_robots():
            assert catalog.finger_tips(load_hand(robot)) == []


def test_list_hands_and_examples(capsys):
    assert cli.main(["--list-hands", "--list-examples"]) == 0
    out = capsys.readouterr().out
    assert "allegro_right_hand: link_3.0_tip, link_15.0_tip, link_7.0_tip, link_11.0_tip" in out
    assert "  allegro_sphere\n" in out and "  panda: panda_leftfinger, panda_rightfinger\n" in out
    assert "  allegro_hex_prism (with --search N)\n" in out


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"plan-grasp {grasp_planner.__version__}"


def test_example_by_name_equals_the_path_form(tmp_path):
    import json

    by_name, by_path = tmp_path / "a.json", tmp_path / "b.json"
    assert cli.main(["tri_hand_sphere", "--no-disturbances", "--json", str(by_name)]) == 0
    assert cli.main([str(ROOT / "robots" / "tri_hand_sphere.yaml"), "--no-disturbances",
                     "--json", str(by_path)]) == 0
    a, b = json.loads(by_name.read_text()), json.loads(by_path.read_text())
    a["solver"].pop("solve_time_s")
    b["solver"].pop("solve_time_s")
    assert a == b


def test_unknown_example_is_bad_input(capsys):
    assert cli.main(["allegro_right_hand", "allegro_sphre"]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "allegro_sphre: no such file" in err and "allegro_sphere" in err


def test_plot_and_html_from_one_run(tmp_path):
    """plan-grasp allegro_right_hand robots/allegro_sphere.yaml --plot out.png --html out.html."""
    pytest.importorskip("plotly")
    png, html = tmp_path / "out.png", tmp_path / "out.html"
    code = cli.main(["allegro_right_hand", str(ROOT / "robots" / "allegro_sphere.yaml"),
                     "--plot", str(png), "--html", str(html), "--samples", "300"])
    assert code == 0
    assert png.read_bytes().startswith(b"\x89PNG") and png.stat().st_size > 50_000
    assert html.read_text().rstrip().endswith("</html>") and html.stat().st_size > 1_000_000


def test_html_missing_extra_is_reported_before_the_run(tmp_path, monkeypatch, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "trimesh" else real(name, *a))
    code = cli.main(["tri_hand_sphere", "--html", str(tmp_path / "x.html")])
    assert code == cli.EXIT_BAD_INPUT
    assert "pip install '.[viz]'" in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()
