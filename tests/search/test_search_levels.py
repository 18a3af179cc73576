"""The search judges a candidate by the verdict's levels, as plain plans do (the batch's
level column: tests/batch/test_batch.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from grasp_planner import load_hand, plan, search_grasps
from grasp_planner.cli import command as cli
from grasp_planner.errors import InputError
from grasp_planner.io.object_file import Scene

ROOT = Path(__file__).resolve().parents[2]
TRI = ROOT / "robots" / "tri_hand_sphere.yaml"


@pytest.fixture(scope="module")
def soft_tri(tmp_path_factory):
    """The tri_hand ball with small soft pads: of its first 8 candidates some hold nominally
    without a stable equilibrium."""
    folder = tmp_path_factory.mktemp("soft")
    data = yaml.safe_load(TRI.read_text())
    data["robot"] = str(ROOT / "robots" / "tri_hand.urdf")
    for c in data["contacts"]:
        c.update(model="soft", patch={"fingertip_radius": 0.005})
        del c["normal"]
    path = folder / "soft.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_candidates_that_are_not_stable_do_not_hold(soft_tri):
    hand = load_hand(ROOT / "robots" / "tri_hand.urdf")
    nominal = search_grasps(hand, soft_tri, 8, seed=0, samples=20, require="nominal")
    stable = search_grasps(hand, soft_tri, 8, seed=0, samples=20)  # the default gate
    assert stable.counts()["unstable"] >= 1  # the case this test is about
    for a, b in zip(nominal.candidates, stable.candidates, strict=True):
        if a.fate != "holds":
            assert b.fate == a.fate
            continue
        # the same grasp, judged once more by the plain planner from its own object file
        report = plan(hand, Scene.from_dict(a.document), samples=20)
        assert b.fate == ("holds" if report.stability.stable else "unstable")
        assert report.judge("stable").passed == (b.fate == "holds")
    assert stable.counts()["holds"] + stable.counts()["unstable"] == nominal.counts()["holds"]


def test_the_search_gate_is_checked():
    hand = load_hand(ROOT / "robots" / "tri_hand.urdf")
    with pytest.raises(InputError, match="require level"):
        search_grasps(hand, TRI, 1, require="simulated")
    with pytest.raises(InputError, match="robust needs the disturbance analysis"):
        search_grasps(hand, TRI, 1, require="robust", samples=0)


def test_the_best_grasp_is_replanned_under_the_search_gate(soft_tri, capsys):
    """Before, the re-plan of the best grasp was judged under the default gate."""
    code = cli.main([str(soft_tri), "--search", "8", "--workers", "1", "--samples", "20",
                     "--require", "nominal", "--objective", "min_alpha", "--json", "-"])
    out = capsys.readouterr().out
    assert code == 0
    verdict = json.loads(out)["best_replan"]["verdict"]
    assert verdict["require"] == "nominal" and verdict["passed"]
