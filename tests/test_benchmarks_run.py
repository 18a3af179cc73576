"""Smoke tests of benchmark scripts: their counting, and one row against the docs it feeds."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"{name}_benchmark",
                                                  ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_verdict_agreement_counts_each_grasp_in_one_cell():
    """The 2 × 2 tables of benchmarks/verdict_agreement.py: None (not evaluated) is not True."""
    bench = _load("verdict_agreement")
    rows = [{"stable": True, "sim_holds": True}, {"stable": True, "sim_holds": False},
            {"stable": False, "sim_holds": False}, {"stable": None, "sim_holds": True},
            {"stable": False, "sim_holds": False}]
    assert bench.agreement(rows, "stable", "sim_holds") == {
        "both": 1, "planner_only": 1, "simulator_only": 1, "neither": 2}


def test_verdict_agreement_row_is_the_docs_row():
    """One shipped example through the benchmark's re-plan and ``--simulate`` hand-off: its
    levels follow the gates, and its row is docs/report.md's ("Levels of the verdict"), the
    MuJoCo lost fraction within two of the 32 disturbances (it moves by that much when the
    planned forces change in the solver's last digits; the note under the table)."""
    pytest.importorskip("mujoco")
    from grasp_planner.report import ROBUST_SLIP_FRACTION, SIMULATED_LOST_FRACTION
    from grasp_planner.sim.handoff import CLI_SAMPLES
    from grasp_planner.sim.verify import AXES

    bench = _load("verdict_agreement")
    name = "tri_hand_sphere"
    row = bench.evaluate(name, str(ROOT / "robots" / f"{name}.yaml"))
    assert row["sim_disturbances"] == len(AXES) + CLI_SAMPLES
    assert row["robust"] == (row["stable"] is True
                             and row["slip_fraction"] <= ROBUST_SLIP_FRACTION)
    assert row["simulated"] == (row["sim_holds"] and row["sim_lost"] <= SIMULATED_LOST_FRACTION)
    docs = (ROOT / "docs" / "report.md").read_text(encoding="utf-8")
    documented = re.search(rf"^\| {name} \|.*\|$", docs, re.M)
    assert documented is not None
    got = bench.table([row]).splitlines()[-1].split(" | ")
    want = documented.group(0).split(" | ")
    assert got[:-1] == want[:-1]  # grasp, max α, stable (λ_min), slip fraction, hold
    lost = float(want[-1].rstrip(" |"))
    assert abs(row["sim_lost"] - lost) <= 2 / row["sim_disturbances"] + 0.005


def test_standard_set_objects_are_the_issues():
    """benchmarks/synthesis.py --set standard: the eight objects, the three everyday ones
    closed, non-convex meshes of at least 20 000 triangles, every one a search form of the
    Allegro hand's four pads (no configuration: the grasp is searched for)."""
    pytest.importorskip("trimesh")
    bench = _load("synthesis")
    assert set(bench.STANDARD) == {"ball", "cube", "box", "cylinder", "hex_prism", "mug",
                                   "banana", "bottle"}
    for name in ("mug", "banana", "bottle"):
        scene = bench.standard_scene(name)
        shape = scene.object.shape
        assert shape.kind == "mesh" and len(shape.mesh.faces) >= 20_000
        assert not shape.convex and shape.mesh.is_watertight
        assert scene.object.mass == bench.STANDARD[name][1]
        assert len(scene.spec.contacts) == 4 and scene.spec.configuration == "auto"
    cube = bench.standard_scene("cube").object.shape
    assert cube.size == (0.05, 0.05, 0.05)
