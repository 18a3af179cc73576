"""Grasp search: fates, ranking, determinism, the process pool, plan-grasp --search."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from grasp_planner import Grasp, load_hand, load_scene, plan, search_grasps
from grasp_planner.errors import InputError
from grasp_planner.io.object_file import Scene
from grasp_planner.search.synthesis import FATES

ROOT = Path(__file__).resolve().parents[2]
SPHERE = ROOT / "robots" / "allegro_sphere.yaml"
N = 4


@pytest.fixture(scope="module")
def hand():
    return load_hand("allegro_right_hand")


@pytest.fixture(scope="module")
def result(hand):
    return search_grasps(hand, SPHERE, N, seed=1, samples=200)


def run(*args):
    return subprocess.run([sys.executable, "-m", "grasp_planner.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)


def test_every_candidate_has_a_fate_and_holding_ones_are_checked(hand, result):
    assert [c.index for c in result.candidates] == list(range(N))
    assert sum(result.counts().values()) == N and set(result.counts()) == set(FATES)
    assert result.ranked, "no candidate held the ball"
    for c in result.candidates:
        assert c.fate in FATES and (c.fate == "holds" or c.detail)
    for c in result.ranked:
        # the candidate's own object file, re-analysed here, holds with the same alpha
        report = plan(hand, Scene.from_dict(c.document), disturbances=False)
        assert report.status == "holds" and report.max_alpha == pytest.approx(c.max_alpha,
                                                                               abs=1e-9)
        assert c.penetration <= 1e-3 and c.ik_distance <= 1e-4 and c.ik_angle <= 1.0
        assert np.all(c.q >= hand.lower) and np.all(c.q <= hand.upper)
        assert isinstance(c.grasp, Grasp) and c.grasp.scene.object.shape is not None


def test_default_rank_orders_by_what_survives(hand, result):
    """Rank survival (the default): stable first, then the slip fraction under the file's
    disturbances (recomputed here from each grasp's own object file), then the margin at
    the hand's limits (recomputed too) as tie-breaker. On these four ball grasps the
    order is not the margin's (the largest margin is not the least slip fraction)."""
    assert result.rank == "survival"
    keys = []
    for c in result.ranked:
        scene = Scene.from_dict(c.document)
        report = plan(hand, scene, samples=200, redistribute=False)
        fraction = report.disturbances.slip_fraction
        assert c.score == fraction == c.slip_fraction
        margin = plan(hand, scene, objective="max_margin", disturbances=False).min_margin
        assert c.margin == pytest.approx(margin, rel=1e-9)
        keys.append((not report.stability.stable, fraction, -margin))
    assert len(keys) >= 3 and len({k[1] for k in keys}) >= 3  # an order, not a tie
    assert keys == sorted(keys)
    by_margin = sorted(result.ranked, key=lambda c: -c.margin)
    assert [c.index for c in by_margin] != [c.index for c in result.ranked]


def test_margin_ranking_orders_by_the_margin(hand):
    result = search_grasps(hand, SPHERE, N, seed=7, samples=0, rank="margin")
    margins = [c.score for c in result.ranked]
    assert len(margins) >= 2 and None not in margins
    assert margins == sorted(margins, reverse=True)  # the largest first


def test_search_is_deterministic_and_independent_of_the_workers(hand, result, monkeypatch):
    from grasp_planner import resources
    from grasp_planner.search import synthesis

    # two processes whatever the machine, one chunk each in flight: the others are streamed
    monkeypatch.setattr(resources, "cores", lambda: 2)
    monkeypatch.setattr(synthesis, "IN_FLIGHT", 1)
    again = search_grasps(hand, SPHERE, N, seed=1, samples=200, workers=2)
    for a, b in zip(result.candidates, again.candidates, strict=True):
        assert a.fate == b.fate and a.detail == b.detail
        if a.q is not None:
            np.testing.assert_array_equal(a.q, b.q)
            np.testing.assert_array_equal(a.position, b.position)
            np.testing.assert_equal(a.max_alpha, b.max_alpha)  # nan before the forces
    # candidate i does not depend on n either, and another seed gives other starts
    first = search_grasps(hand, SPHERE, 1, seed=1, samples=200).candidates[0]
    assert first.fate == result.candidates[0].fate
    if first.q is not None:
        np.testing.assert_array_equal(first.q, result.candidates[0].q)
    other = search_grasps(hand, SPHERE, 1, seed=8, samples=200).candidates[0]
    assert other.q is None or not np.array_equal(other.q, result.candidates[0].q)


def test_candidates_are_evaluated_with_one_blas_thread(hand, monkeypatch):
    """Each search process evaluates with one BLAS thread (the placement's SVDs of a
    1 900-row Jacobian were 3.8x slower with OpenBLAS's threads waiting on each other),
    whatever the caller's limit, which is restored afterwards."""
    from threadpoolctl import threadpool_info, threadpool_limits

    from grasp_planner.search import synthesis

    def blas_threads():
        return {p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"}

    seen = []
    evaluate = synthesis._Searcher.evaluate
    monkeypatch.setattr(synthesis._Searcher, "evaluate",
                        lambda self, i: (seen.append(blas_threads()), evaluate(self, i))[1])
    with threadpool_limits(limits=2, user_api="blas"):
        outer = blas_threads()
        search_grasps(hand, SPHERE, 2, seed=7, samples=200)
        assert blas_threads() == outer
    assert seen == [{1}, {1}]


def test_candidates_pickle_without_their_grasp(result):
    best = result.best
    _ = best.grasp
    copy = pickle.loads(pickle.dumps(best))
    assert copy._grasp is None and copy.grasp.m == best.grasp.m
    json.dumps(result.to_dict(), allow_nan=False)  # JSON-ready, no NaN


def test_squeeze_ranking_orders_by_the_total_normal_force(hand):
    """Rank squeeze: the least total normal force (recomputed from each grasp's file with
    α ≤ 1/s) first; grasps that cannot keep the safety factor after those that can."""
    result = search_grasps(hand, SPHERE, N, seed=0, samples=0, rank="squeeze", safety=2.0)
    totals, kept = [], []
    for c in result.ranked:
        kept.append(c.score is not None)
        if c.score is None:
            continue
        report = plan(hand, Scene.from_dict(c.document), objective="min_force",
                      alpha_target=0.5, disturbances=False)
        assert report.status == "holds"
        total = sum(k.force[2] for k in report.contacts)
        assert c.score == pytest.approx(total, rel=1e-9)
        assert max(k.alpha for k in report.contacts) <= 0.5 + 1e-6
        totals.append(total)
    assert len(totals) >= 2 and len(set(np.round(totals, 6))) == len(totals)
    assert totals == sorted(totals)
    assert kept == sorted(kept, reverse=True)


def test_write_best_round_trip(tmp_path):
    best, found = tmp_path / "best.yaml", tmp_path / "search.json"
    proc = run(SPHERE, "--search", 3, "--seed", 7, "--workers", 1, "--samples", 100,
               "--write-best", best, "--json", found)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(found.read_text())
    assert summary["n"] == 3 and len(summary["candidates"]) == 3
    assert sum(summary["counts"].values()) == 3
    winner = next(c for c in summary["candidates"] if c["index"] == summary["best"])
    assert winner["rank"] == 0 and winner["fate"] == "holds"
    replan = run(best, "--no-disturbances", "--json", "-")
    assert replan.returncode == 0, replan.stderr
    assert json.loads(replan.stdout)["max_alpha"] == pytest.approx(winner["max_alpha"],
                                                                    abs=1e-6)
    doc = yaml.safe_load(best.read_text())
    assert set(doc["configuration"]) == set(load_hand("allegro_right_hand").joint_names)


def test_auto_file_needs_a_search_and_search_options_are_checked(tmp_path):
    data = yaml.safe_load(SPHERE.read_text())
    data["configuration"] = "auto"
    del data["object"]["pose"]
    data["search"] = {"workspace": {"position": {"min": [0, 0, 0], "max": [0.1, -0.1, 0.1]}}}
    path = tmp_path / "auto.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError, match=r"search\.workspace\.position\.max: must be >= min"):
        load_scene(path)
    data["search"] = {"pose_guess": {"position": [0.1, 0.0, 0.02]},
                      "workspace": {"max_angle": 0.5}}
    path.write_text(yaml.safe_dump(data))
    scene = load_scene(path)
    assert scene.auto and scene.spec.search.workspace.max_angle == 0.5
    proc = run(path, "--no-disturbances")
    assert proc.returncode == 2 and "configuration: auto" in proc.stderr
    assert "--search" in proc.stderr and "Traceback" not in proc.stderr
    proc = run(path, "--search", 0)
    assert proc.returncode == 2 and "must be >= 1" in proc.stderr


def test_find_a_grasp_example_runs():
    """docs/search-and-batch.md's "Find a grasp" snippet runs as written (2 candidates, not 50)."""
    import ast
    import re

    block = re.search(r"### Find a grasp\n.*?```python\n(.*?)```",
                      (ROOT / "docs" / "search-and-batch.md").read_text(), re.S)
    assert block is not None
    code = block.group(1)
    assert code.count(", 50, seed=0)") == 1
    code = code.replace(", 50, seed=0)", ", 2, seed=0)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=300, check=True)
    counts, placed = out.stdout.strip().splitlines()[-2:]
    assert sum(ast.literal_eval(counts).values()) == 2  # the fates of the 2 candidates
    assert placed.startswith("True pad distance ")


def test_the_table_of_best_grasps_keeps_its_units(result):
    """Every unit of the column heads is printed: rich must not read "[mm]" as markup."""
    import io

    from rich.console import Console

    from grasp_planner.cli.search import _print

    assert result.ranked  # a table to print
    buffer = io.StringIO()
    _print(result, Console(file=buffer, width=400), top=5)
    head = buffer.getvalue()
    for unit in ("margin [N]", "min margin [N]", "peak f_n [N]", "peak |τ| [N·m]",
                 "IK residual [mm]", "penetration [mm]"):
        assert unit in head, unit
