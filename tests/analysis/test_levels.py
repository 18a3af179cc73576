"""The levels of the verdict and the exit-code gate ``plan-grasp --require LEVEL``."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
import yaml

import grasp_planner as gp
from grasp_planner.cli import command as cli
from grasp_planner.report.document import DEFAULT_REQUIRE, LEVELS
from grasp_planner.report.sections import SimulationHold, SimulationSection

ROBOTS = Path(__file__).resolve().parents[2] / "robots"


@pytest.fixture()
def offset_pinch(tmp_path, offset_pinch_document) -> Path:
    """The squeezed offset Allegro box pinch (unstable; MuJoCo drops it) as an object file."""
    path = tmp_path / "offset_pinch.yaml"
    path.write_text(yaml.safe_dump(offset_pinch_document))
    return path


def _run(capsys, *args):
    code = cli.main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("require, code", [("nominal", 0), ("stable", 1), (None, 1),
                                           ("robust", 1)])
def test_the_unstable_pinch_fails_every_gate_from_stable_on(capsys, tmp_path, offset_pinch,
                                                            require, code):
    out_json = tmp_path / "r.json"
    args = [offset_pinch, "--samples", "300", "--no-redistribute", "--json", out_json]
    got, out, err = _run(capsys, *args, *(["--require", require] if require else []))
    assert got == code and err == ""
    data = json.loads(out_json.read_text())
    verdict = data["verdict"]
    assert verdict["require"] == (require or DEFAULT_REQUIRE) and verdict["exit_code"] == code
    assert data["status"] == "holds" and data["levels"]["nominal"]["value"] is True
    assert data["levels"]["stable"]["value"] is False and data["stability"]["stable"] is False
    headline = [line for line in out.splitlines() if line.startswith("verdict:")]
    assert len(headline) == 1  # one line, however long
    if code:
        assert verdict["failed"] == "stable" and "FAILS --require" in headline[0]
        assert "unstable" in headline[0] and "link_15.0_tip" in headline[0]
    else:
        assert verdict["failed"] is None and "passes --require nominal" in headline[0]


@pytest.mark.parametrize("name, require, failed", [
    ("allegro_sphere", "robust", None),   # slip fraction 0.0002
    # stable only with the pads just touching; pressed in 0.6 mm by the 20 N squeeze it
    # turns (MuJoCo drops it after 4 s: docs/report.md)
    ("allegro_box", "nominal", None),
    ("allegro_box", "stable", "stable"),
    ("tri_hand_sphere", "stable", None),
    ("tri_hand_sphere", "robust", "robust"),  # slip fraction ~0.87 > 0.5
])
def test_the_shipped_examples_under_the_stable_and_robust_gates(capsys, name, require, failed):
    got, out, _ = _run(capsys, name, "--samples", "400", "--no-redistribute",
                       "--require", require)
    assert got == (0 if failed is None else 1)
    assert ("verdict: passes" in out) == (failed is None)
    if failed == "robust":
        assert "robust fails" in out and "slip fraction" in out
    elif failed == "stable":
        assert "stable fails" in out and "unstable: the object can move" in out


@pytest.mark.parametrize("args, message", [
    (("--require", "simulated"), "--require simulated: needs --simulate"),
    (("--require", "robust", "--no-disturbances"), "--require robust: needs the disturbance"),
    (("--require", "robust", "--samples", "0"), "--require robust: needs the disturbance"),
    (("--require", "wobbly"), "invalid choice"),
    (("--require", "simulated", "--simulate", "--search", "2"),
     "--require simulated: not with --search"),
])
def test_bad_gates_are_one_line_errors(capsys, args, message):
    got, out, err = _run(capsys, "allegro_sphere", *args)
    assert got == 2 and err.startswith("plan-grasp: error:") and message in err
    assert err.count("\n") == 1 and out == ""


def test_levels_in_the_api_and_an_infeasible_grasp():
    path = ROBOTS / "tri_hand_sphere.yaml"
    doc = yaml.safe_load(path.read_text())
    doc["object"]["mass"] = 50.0
    doc["robot"] = str(path.with_name(doc["robot"]))
    heavy = gp.plan(None, gp.Scene.from_dict(doc, source="heavy"), disturbances=False)
    assert heavy.status == "infeasible" and heavy.level is None
    for require in LEVELS:
        assert heavy.judge(require).exit_code == 1 and heavy.verdict.failed == "nominal"
    assert heavy.levels["stable"].value is None  # no planned forces: not evaluated
    ball = gp.plan(None, ROBOTS / "allegro_sphere.yaml", samples=300)
    assert ball.level == "robust" and ball.passes("robust") and ball.exit_code == 0
    assert ball.judge("simulated").failed == "simulated"
    assert ball.levels["simulated"].value is None and ball.exit_code == 1  # last gate kept
    assert ball.judge("robust", robust_gate=0.0).passed is (
        ball.disturbances.slip_fraction == 0.0)
    with pytest.raises(gp.errors.InputError, match="robust gate: must be a fraction"):
        ball.judge("robust", robust_gate=1.5)


def _simulation(holds: bool, held: list[bool]) -> SimulationSection:
    hold = SimulationHold(time=2.0, holds=holds, force_error=[], force_error_N=[],
                          moment_error_Nm=[], moment_tolerance_Nm=5e-3, on_cone=[],
                          contacts={}, drift=0.0 if holds else 0.5, rotation=0.0)
    return SimulationSection(summary="", engine="mujoco", cone="elliptic", impratio=1.0,
                             timestep=0.002, solref=[], solimp=[], joint_damping=0.0,
                             contacts={}, hold=hold, six_direction_success=1.0,
                             force_change_error={}, agreement=None,
                             disturbances=[{"observed": {"held": h}} for h in held],
                             disturbed=holds)


@pytest.mark.parametrize("holds, held, value", [
    (False, [], False),                           # dropped under the nominal load
    (True, [True] * 9 + [False], True),           # lost under 1 of 10 (0.1 <= 0.1)
    (True, [True] * 8 + [False] * 2, False),      # 2 of 10
])
def test_the_simulated_level_reads_the_simulators_verdict(holds, held, value):
    ball = gp.plan(None, ROBOTS / "allegro_sphere.yaml", samples=200, redistribute=False)
    report = dataclasses.replace(ball, simulation=_simulation(holds, held))
    verdict = report.judge("simulated")
    assert report.levels["simulated"].value is value and verdict.passed is value
    assert verdict.exit_code == (0 if value else 1)
    if not holds:
        assert "drops the object" in report.levels["simulated"].reason


def test_every_inf_in_the_table_says_that_a_finger_separates():
    """The cylinder: a finger separates in about a fifth of the samples, so α p95 and max are
    inf; the disturbance line and the redistribution table say what that means."""
    from rich.console import Console

    from grasp_planner.viz.tables import print_report

    report = gp.plan(None, ROBOTS / "allegro_cylinder.yaml", samples=2000)
    d = report.disturbances
    assert d.alpha_max == float("inf") and 0.05 < d.separated_fraction < 1
    console = Console(record=True, width=200)
    print_report(report, console)
    text = console.export_text()
    line = next(x for x in text.splitlines() if x.startswith("disturbances:"))
    assert "max inf (inf: a finger separates (f_n <= 0) in" in line
    assert f"{100 * d.separated_fraction:.3g} % of the samples" in line
    assert "worst alpha" in text and "inf (a finger separates)" in text
    assert all(" inf " not in x or "separates" in x for x in text.splitlines())
    assert report.to_dict()["disturbances"]["alpha_max"] is None  # JSON: null
