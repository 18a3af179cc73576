"""Batch planning on Dask (``plan-grasp batch``): rows equal plain plans, nothing lost.

One LocalCluster of 2 worker processes serves the in-process runs; the driver-kill test
runs the CLI in subprocesses (each with its own cluster) and SIGKILLs the first one.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

distributed = pytest.importorskip("dask.distributed")
pq = pytest.importorskip("pyarrow.parquet")

from grasp_planner import plan  # noqa: E402
from grasp_planner.batch import load_manifest, replan_row, run_batch  # noqa: E402
from grasp_planner.batch.hands import hand_loads  # noqa: E402
from grasp_planner.batch.runner import chunks, default_chunk, pending_units  # noqa: E402
from grasp_planner.batch.store import ResultStore  # noqa: E402
from grasp_planner.batch.summary import summarize  # noqa: E402
from grasp_planner.errors import GraspPlannerError, InputError  # noqa: E402
from grasp_planner.search.candidates import FATES  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "robots"
FIGURES = ("status", "max_alpha", "worst_contact", "min_margin", "slip_fraction", "hand",
           "object", "samples", "object_file", "error")
N_TRI, N_BOX = 40, 20


def perturbed_files(folder: Path, n_tri: int, n_box: int, seed: int = 0) -> None:
    """Object files from the bundled examples with random mass and external force.

    The force is about 12 times the nominal weight in a random direction, so some grasps
    cannot balance the load within the force limits.
    """
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    for base, n, prefix in ((ROBOTS / "tri_hand_sphere.yaml", n_tri, "tri"),
                            (ROBOTS / "allegro_box.yaml", n_box, "box")):
        data = yaml.safe_load(base.read_text())
        if data["robot"].endswith(".urdf"):
            data["robot"] = str(ROBOTS / data["robot"])
        weight = data["object"]["mass"] * 9.81
        for k in range(n):
            d = yaml.safe_load(yaml.safe_dump(data))
            d["object"]["mass"] = float(data["object"]["mass"] * rng.uniform(0.5, 2.0))
            force = rng.normal(size=3) * 12 * weight / np.sqrt(3)
            d["external_wrench"] = [*map(float, force), 0.0, 0.0, 0.0]
            (folder / f"{prefix}_{k:03d}.yaml").write_text(yaml.safe_dump(d, sort_keys=False))


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    folder = tmp_path_factory.mktemp("batch")
    perturbed_files(folder / "grasps", N_TRI, N_BOX)
    manifest = folder / "batch.yaml"
    manifest.write_text(yaml.safe_dump({
        "defaults": {"samples": 300},
        "jobs": [
            {"id": "tri", "object": "grasps/tri_*.yaml"},
            {"id": "box", "object": "grasps/box_*.yaml", "model": "ellipse", "samples": 200,
             "seed": 7},
        ],
    }))
    return folder, manifest


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def reference(work, client):
    """An uninterrupted run of the manifest: its rows by grasp id, and its stats."""
    folder, manifest = work
    out = folder / "reference.parquet"
    stats = run_batch(load_manifest(manifest), out, client=client, chunk=3)
    return rows_by_id(out), stats


def rows_by_id(out: Path) -> dict[str, dict]:
    with ResultStore(out) as store:
        rows = store.read().to_pylist()
    ids = [r["grasp_id"] for r in rows]
    assert len(ids) == len(set(ids)), "a grasp was written twice"
    return {r["grasp_id"]: r for r in rows}


def same(a, b) -> bool:
    """Equal, or both floats equal to 1e-9 (the solver is deterministic; BLAS may not be)."""
    if isinstance(a, float) and isinstance(b, float):
        return a == pytest.approx(b, rel=1e-9, abs=1e-12)
    return a == b


def assert_same_figures(rows: dict[str, dict], ref: dict[str, dict]) -> None:
    assert rows.keys() == ref.keys()
    for gid, row in rows.items():
        for key in FIGURES:
            assert same(row[key], ref[gid][key]), (gid, key, row[key], ref[gid][key])


def test_rows_equal_plain_plans_in_this_process(work, reference, client):
    """Each row equals plan() of its file here; each worker parsed each hand once."""
    folder, _ = work
    rows, stats = reference
    assert stats.units == len(rows) == N_TRI + N_BOX and stats.rows_written == len(rows)
    assert stats.tasks_done == -(-(N_TRI + N_BOX) // 3)
    for gid, row in rows.items():
        job, path = gid.split(":", 1)
        model, samples, seed = ("ellipse", 200, 7) if job == "box" else ("linear", 300, None)
        planned = plan(None, folder / path, model=model, samples=samples, seed=seed,
                       redistribute=False)
        report = planned.to_dict()
        assert row["status"] == report["status"] and row["level"] == planned.level
        assert same(row["max_alpha"], report["max_alpha"])
        assert same(row["min_margin"], report["min_margin"])
        assert row["worst_contact"] == report["worst_contact"]
        assert row["slip_fraction"] == (report["disturbances"] or {}).get("slip_fraction")
        assert row["solve_time_s"] > 0 and row["error"] is None
    statuses = {r["status"] for r in rows.values()}
    assert "holds" in statuses and len(statuses) > 1, statuses  # the data set is not trivial
    assert len({r["level"] for r in rows.values()}) > 1
    loads = client.run(hand_loads)
    assert loads and all(max(v.values()) == 1 for v in loads.values() if v), loads


def test_a_row_replans_alone(reference, tmp_path, monkeypatch):
    """The object_file column, planned in another folder, gives the row's figures."""
    rows, _ = reference
    monkeypatch.chdir(tmp_path)
    for gid in ("tri:grasps/tri_005.yaml", "box:grasps/box_003.yaml"):
        report = replan_row(rows[gid]).to_dict()
        assert report["max_alpha"] == pytest.approx(rows[gid]["max_alpha"], rel=1e-9)
        assert report["disturbances"]["slip_fraction"] == rows[gid]["slip_fraction"]


def test_summary_counts_and_percentiles(work, reference):
    folder, _ = work
    rows, stats = reference
    with ResultStore(folder / "reference.parquet") as store:
        summary = summarize(store.read(), stats, "x")
    statuses = [r["status"] for r in rows.values()]
    assert summary["holds"] == statuses.count("holds")
    assert sum(summary["statuses"].values()) == len(rows) == summary["grasps"]
    levels = [r["level"] for r in rows.values()]
    assert summary["reached"]["nominal"] == sum(lv is not None for lv in levels)
    assert summary["reached"]["stable"] == sum(lv in ("stable", "robust") for lv in levels)
    assert summary["reached"]["robust"] == levels.count("robust")
    alphas = sorted(r["max_alpha"] for r in rows.values() if r["max_alpha"] is not None)
    mid = (len(alphas) - 1) / 2  # the median by hand, not by numpy
    median = (alphas[int(np.floor(mid))] + alphas[int(np.ceil(mid))]) / 2
    assert summary["max_alpha"]["p50"] == pytest.approx(median)
    assert summary["max_alpha"]["max"] == alphas[-1]


def test_resume_skips_what_is_written(work, reference, client):
    """A second run over a complete folder plans nothing and adds no part."""
    folder, manifest = work
    out = folder / "reference.parquet"
    before = sorted(out.iterdir())
    stats = run_batch(load_manifest(manifest), out, client=client)
    assert stats.skipped == N_TRI + N_BOX and stats.rows_written == 0
    assert sorted(out.iterdir()) == before


def test_driver_killed_then_resumed(work, reference, client, tmp_path):
    """kill -9 of the driver mid-run, then the same command: the rows of an uninterrupted run.

    The killed run is ``plan-grasp batch --workers 2`` (its own LocalCluster) in a
    subprocess; the resumed one is ``main()`` here on the shared cluster (``--scheduler``).
    """
    from grasp_planner.cli.command import main

    folder, manifest = work
    out = folder / "killed.parquet"
    proc = subprocess.Popen(
        [sys.executable, "-m", "grasp_planner.cli", "batch", str(manifest), "--out", str(out),
         "--workers", "2", "--chunk", "1"], cwd=folder, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if out.is_dir() and len(list(out.glob("part-*.parquet"))) >= 3:
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    written = len(rows_by_id(out))
    assert 3 <= written < N_TRI + N_BOX

    summary_path = tmp_path / "summary.json"
    assert main(["batch", str(manifest), "--out", str(out), "--scheduler",
                 client.scheduler.address, "--json", str(summary_path)]) == 0
    summary = json.loads(summary_path.read_text())
    assert summary["run"]["already_done"] == written
    assert summary["run"]["rows_written"] == N_TRI + N_BOX - written
    assert summary["grasps"] == N_TRI + N_BOX
    assert_same_figures(rows_by_id(out), reference[0])
    assert not list(out.glob(".part-*")), "a temporary part was left"


def test_broken_entries_become_error_rows(work, client, tmp_path):
    folder, _ = work
    bad = tmp_path / "bad_field.yaml"
    data = yaml.safe_load((folder / "grasps" / "tri_000.yaml").read_text())
    data["contacts"][1]["friction"]["mu"] = -0.3
    bad.write_text(yaml.safe_dump(data))
    manifest = tmp_path / "broken.yaml"
    manifest.write_text(yaml.safe_dump({"jobs": [
        {"id": "missing", "object": "nothere.yaml"},
        {"id": "field", "object": str(bad), "samples": 0},
        {"id": "robot", "object": str(folder / "grasps" / "box_000.yaml"),
         "hand": "allegro_lefty_hand"},
        {"id": "empty", "object": "none_*.yaml"},
        {"id": "good", "object": str(folder / "grasps" / "tri_001.yaml"), "samples": 0},
        {"id": "search", "object": str(folder / "grasps" / "box_001.yaml"), "search": 1,
         "hand": "allegro_right_hand", "samples": 50},
    ]}))
    out = tmp_path / "broken.parquet"
    run_batch(load_manifest(manifest), out, client=client)
    rows = {r["job_id"]: r for r in rows_by_id(out).values()}
    expected = {
        "missing": "nothere.yaml: object file not found",
        "field": "contacts[1].friction.mu: must be > 0 (got -0.3)",
        "robot": "jobs[2].hand: unknown robot 'allegro_lefty_hand'",
        "empty": "none_*.yaml: no file matches this pattern",
    }
    for job, text in expected.items():
        assert rows[job]["status"] == "error" and text in rows[job]["error"], rows[job]
        assert "\n" not in rows[job]["error"]
    assert rows["good"]["status"] == "holds" and rows["good"]["slip_fraction"] is None
    # the search job ran among the broken ones: its one candidate's row, with its fate
    assert rows["search"]["grasp_id"] == "search#0", rows["search"]
    assert rows["search"]["status"] in FATES, rows["search"]


def test_synthesis_job_rows(client, tmp_path):
    """A search job: one row per candidate, ids by index; placed ones re-plan alone."""
    target = next(iter(sorted((ROBOTS / "search").glob("*.yaml"))))
    manifest = tmp_path / "search.yaml"
    manifest.write_text(yaml.safe_dump({"jobs": [
        {"id": "s", "object": str(target), "search": 3, "seed": 1, "samples": 50}]}))
    stats = run_batch(load_manifest(manifest), tmp_path / "s.parquet", client=client)
    rows = rows_by_id(tmp_path / "s.parquet")
    assert sorted(rows) == ["s#0", "s#1", "s#2"] and stats.rows_written == 3
    for row in rows.values():
        assert row["status"] in FATES and row["kind"] == "synthesis"
        if row["max_alpha"] is not None and row["object_file"]:
            report = replan_row(row).to_dict()
            assert same(report["max_alpha"], row["max_alpha"])


def test_manifest_errors_are_one_line(tmp_path):
    cases = {
        "jobs: []": "bad.yaml: jobs: must list at least one job",
        "jobs: [{object: a.yaml, modle: linear}]": "jobs[0].modle: unknown key; did you mean",
        "jobs: [{object: a.yaml, model: elipse}]": "jobs[0].model: unknown model 'elipse'",
        "defaults: {samples: -1}\njobs: [{object: a}]": "defaults.samples: must be >= 0",
        "jobs: [{id: a, object: x}, {id: a, object: y}]": "jobs[1].id: 'a' is also the id",
        "jobs: [{search: 3}]": "jobs[0].object: missing (required)",
        "jobs: [3]": "jobs[0]: must be a mapping of job fields",
    }
    for text, message in cases.items():
        path = tmp_path / "bad.yaml"
        path.write_text(text)
        with pytest.raises(InputError) as info:
            load_manifest(path)
        assert message in str(info.value) and "\n" not in str(info.value), str(info.value)


def test_unreadable_yaml_values_in_a_manifest_exit_2_in_one_line(tmp_path, capsys):
    """A 5000-digit integer (beyond Python's 4300-digit limit) or an alias bomb: exit 2."""
    from grasp_planner.cli.command import main

    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
        for p, c in zip("abcde", "bcdef", strict=True)) + "jobs: [{object: x.yaml}]\n"
    cases = {"defaults: {samples: " + "9" * 5000 + "}\njobs: [{object: a.yaml}]\n":
             "huge.yaml: a value cannot be read",
             bomb: "huge.yaml: too many YAML nodes"}
    for text, message in cases.items():
        path = tmp_path / "huge.yaml"
        path.write_text(text)
        code = main(["batch", str(path), "--out", str(tmp_path / "out.parquet")])
        captured = capsys.readouterr()
        err = captured.err.strip()
        assert code == 2 and message in err and "\n" not in err, (code, captured)
        assert "internal error" not in err and not (tmp_path / "out.parquet").exists()


def test_a_folder_of_other_settings_is_refused(work, tmp_path):
    folder, manifest = work
    data = yaml.safe_load(manifest.read_text())
    data["jobs"][1]["model"] = "linear"
    other = folder / "other.yaml"
    other.write_text(yaml.safe_dump(data))
    with ResultStore(folder / "reference.parquet") as store, \
            pytest.raises(InputError, match="job 'box' planned with other settings"):
        pending_units(load_manifest(other), store)
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="holds the file notes.txt, which is not a results part"):
        ResultStore(tmp_path)


def test_chunks():
    assert default_chunk(10, 2) == 1 and default_chunk(160, 2) == 10  # 8 tasks per thread
    assert default_chunk(800, 2) == 32  # 50 capped
    units = list(range(7))
    assert [len(c) for c in chunks(units, 3)] == [3, 3, 1]  # type: ignore[arg-type]


def test_missing_extra_says_how_to_install(monkeypatch, capsys):
    from grasp_planner.cli.command import main

    monkeypatch.setitem(sys.modules, "pyarrow", None)
    assert main(["batch", "m.yaml", "--out", "r.parquet"]) == 2
    err = capsys.readouterr().err
    assert "pip install '.[batch]'" in err and len(err.strip().splitlines()) == 1


def test_readme_example_manifest(client, tmp_path):
    """examples/batch.yaml (docs/search-and-batch.md's command): the bundled grasps hold."""
    manifest = load_manifest(ROOT / "examples" / "batch.yaml")
    stats = run_batch(manifest, tmp_path / "results.parquet", client=client)
    rows = {r["job_id"]: r for r in rows_by_id(tmp_path / "results.parquet").values()}
    assert stats.rows_written == len(rows) == len(manifest.jobs) == 5
    assert {r["status"] for r in rows.values()} == {"holds"}
    assert rows["sphere-ellipse"]["model"] == "ellipse"
    # Ellipse g ≤ linear g at any forces, and max_margin maximises the smallest margin:
    assert rows["sphere-ellipse"]["min_margin"] > rows["sphere"]["min_margin"]


def test_the_progress_bar_counts_grasps_not_jobs(client, tmp_path, monkeypatch):
    """A synthesis job is its ``search`` candidates on the bar (here a failing search: one
    error row, its 5 grasps done all the same), an object file one grasp; a resumed run
    starts at the grasps already written (error rows are planned again)."""
    from grasp_planner.cli import batch as batch_cli
    from grasp_planner.cli.command import main

    calls: list[tuple[int, int]] = []

    class Recorder(batch_cli.ProgressBar):
        def update(self, done: int, total: int, **values) -> None:
            calls.append((done, total))

    monkeypatch.setattr(batch_cli, "ProgressBar", Recorder)
    manifest = tmp_path / "batch.yaml"
    manifest.write_text(yaml.safe_dump({"defaults": {"samples": 0}, "jobs": [
        {"id": "tri", "object": str(ROBOTS / "tri_hand_sphere.yaml")},
        {"id": "box", "object": str(ROBOTS / "allegro_box.yaml")},
        {"id": "find", "object": "missing.yaml", "hand": "allegro_right_hand", "search": 5},
    ]}))
    out = tmp_path / "results.parquet"
    argv = ["batch", str(manifest), "--out", str(out), "--scheduler", client.scheduler.address]
    assert main(argv) == 0
    assert calls[0] == (0, 7) and calls[-1] == (7, 7)
    assert all(total == 7 for _, total in calls)
    assert [done for done, _ in calls] == sorted(done for done, _ in calls)
    assert len(rows_by_id(out)) == 3  # the failed search's one error row
    calls.clear()  # again: the two object files are done, the error row is planned again
    stats = run_batch(load_manifest(manifest), out, client=client,
                      progress=lambda st: calls.append((st.grasps_done, st.grasps)))
    assert calls[0] == (2, 7) and calls[-1] == (7, 7)
    assert (stats.grasps, stats.units, stats.skipped) == (7, 3, 2)


def test_quiet_and_verbose(client, tmp_path, capsys):
    """-q: nothing printed, the results written; -v: the run's log lines on stderr."""
    from grasp_planner.cli.command import main

    manifest = tmp_path / "batch.yaml"
    manifest.write_text(yaml.safe_dump({"defaults": {"samples": 0}, "jobs": [
        {"id": "tri", "object": str(ROBOTS / "tri_hand_sphere.yaml")}]}))
    argv = ["batch", str(manifest), "--scheduler", client.scheduler.address]
    assert main([*argv, "--out", str(tmp_path / "quiet.parquet"), "-q"]) == 0
    assert capsys.readouterr() == ("", "")
    assert len(rows_by_id(tmp_path / "quiet.parquet")) == 1
    assert main([*argv, "--out", str(tmp_path / "loud.parquet"), "-v"]) == 0
    out, err = capsys.readouterr()
    assert "1 grasps in" in out
    assert "plan-grasp batch: info: grasp_planner.batch.runner: cluster tcp://" in err
    assert main([*argv, "--out", str(tmp_path / "x.parquet"), "-q", "--chunk", "0"]) == 2
    assert capsys.readouterr().err.startswith("plan-grasp batch: error: --chunk")


def _dies_everywhere():
    from types import SimpleNamespace

    from dask.distributed import KilledWorker

    raise KilledWorker(task="t", last_worker=SimpleNamespace(address="tcp://gone:1"),
                       allowed_failures=3)


def test_a_task_given_up_becomes_error_rows(work, client):
    """A task whose workers died too often: one error row per grasp; a task that raised: stop."""
    from grasp_planner.batch.manifest import expand
    from grasp_planner.batch.runner import RunStats, _rows

    _, manifest = work
    units = expand(load_manifest(manifest))[:3]
    future = client.submit(_dies_everywhere, pure=False)
    distributed.wait(future)
    stats = RunStats()
    rows = _rows(future, units, stats)
    assert [r["grasp_id"] for r in rows] == [u.grasp_id for u in units]
    assert all(r["status"] == "error" and r["error"].startswith("task given up") for r in rows)
    assert stats.tasks_given_up == 1
    broken = client.submit(_cannot_run, pure=False)
    distributed.wait(broken)
    with pytest.raises(GraspPlannerError, match="the workers cannot run the tasks"):
        _rows(broken, units, stats)


def _cannot_run():
    raise ModuleNotFoundError("No module named 'grasp_planner'")


def test_worker_killed_mid_run(work, reference, client, tmp_path):
    """SIGKILL one worker process after the first part: Dask reruns its tasks elsewhere."""
    _, manifest = work
    killed: list[int] = []

    pids = client.run(os.getpid)

    def kill_one(stats) -> None:
        if not killed and stats.tasks_done >= 1:
            # A worker that is running (or holds) one of our tasks right now: work to lose.
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                busy = [w for w, keys in client.processing().items() if keys and w in pids]
                if busy:
                    killed.append(pids[busy[0]])
                    os.kill(killed[0], signal.SIGKILL)
                    return
                time.sleep(0.005)

    out = tmp_path / "worker_killed.parquet"
    stats = run_batch(load_manifest(manifest), out, client=client, chunk=2, progress=kill_one)
    assert killed and stats.workers_lost == 1 and stats.tasks_rescheduled >= 1
    assert_same_figures(rows_by_id(out), reference[0])

