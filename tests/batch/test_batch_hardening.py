"""``plan-grasp batch`` against bad input, bad folders, bad schedulers and stops.

Most cases are refused before any cluster starts, so they cost no Dask time; the
ones that plan share one LocalCluster of 1 worker process (``client``); the few that
test what ``run_batch`` itself starts or a stop of the CLI make their own.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

distributed = pytest.importorskip("dask.distributed")
pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

from grasp_planner.batch import load_manifest, run_batch  # noqa: E402
from grasp_planner.batch import runner as batch_runner  # noqa: E402
from grasp_planner.batch.manifest import MAX_SEARCH, GraspUnit, expand  # noqa: E402
from grasp_planner.batch.rows import base_row  # noqa: E402
from grasp_planner.batch.runner import local_workers, pending_units  # noqa: E402
from grasp_planner.batch.store import ResultStore  # noqa: E402
from grasp_planner.batch.worker import run_task  # noqa: E402
from grasp_planner.cli.command import main  # noqa: E402
from grasp_planner.errors import InputError  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "robots"


def grasps(folder: Path, names=("a", "b")) -> Path:
    """The tri-hand ball grasp as object files ``<name>.yaml`` beside its URDF."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROBOTS / "tri_hand.urdf", folder / "tri_hand.urdf")
    for name in names:
        shutil.copy(ROBOTS / "tri_hand_sphere.yaml", folder / f"{name}.yaml")
    return folder


def manifest(path: Path, *jobs: dict, samples: int = 0) -> Path:
    path.write_text(yaml.safe_dump({"defaults": {"samples": samples}, "jobs": list(jobs)}))
    return path


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["batch", *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def a_part(out: Path, job_id: str = "j", grasp: str = "j:a.yaml", status: str = "holds",
           **fields) -> Path:
    """A results folder with one part of one row, written as a run writes it."""
    job = load_manifest(manifest(out.parent / "one.yaml", {"id": job_id, "object": "a.yaml"})
                        ).jobs[0]
    row = base_row(job, grasp, source="a.yaml")
    row.update(status=status, **fields)
    with ResultStore(out) as store:
        return store.write([row])


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as c:
        yield c


# --- 1. no output overwrites an input, and every output is checked before any work -----


def _mesh_job(folder: Path) -> tuple[dict, Path]:
    (folder / "prism.stl").write_text("solid prism\nendsolid prism\n")
    data = yaml.safe_load((ROBOTS / "search" / "allegro_hex_prism.yaml").read_text())
    data["object"]["shape"]["mesh"]["path"] = "prism.stl"
    (folder / "prism.yaml").write_text(yaml.safe_dump(data))
    return {"id": "m", "object": "prism.yaml"}, folder / "prism.stl"


@pytest.mark.parametrize("victim", ["object file", "its URDF", "the job's hand", "mesh",
                                    "manifest", "a part", "a globbed file"])
def test_json_never_overwrites_what_the_run_reads(tmp_path, capsys, victim):
    """--json naming any file the run reads: exit 2 before anything runs, the file intact."""
    folder = grasps(tmp_path)
    jobs = [{"id": "t", "object": "a.yaml"}, {"id": "g", "object": "g*.yaml"}]
    shutil.copy(folder / "a.yaml", folder / "g1.yaml")
    shutil.copy(ROBOTS / "tri_hand.urdf", folder / "hand.urdf")
    jobs.append({"id": "h", "object": "b.yaml", "hand": "hand.urdf"})
    mesh_job, mesh = _mesh_job(folder)
    jobs.append(mesh_job)
    man = manifest(folder / "man.yaml", *jobs)
    out = folder / "r.parquet"
    part = a_part(out, "t", "t:a.yaml") if victim == "a part" else None
    target = {"object file": folder / "a.yaml", "its URDF": folder / "tri_hand.urdf",
              "the job's hand": folder / "hand.urdf", "mesh": mesh, "manifest": man,
              "a part": part, "a globbed file": folder / "g1.yaml"}[victim]
    assert target is not None
    before = sorted(p.name for p in folder.iterdir())
    text = target.read_bytes()
    code, _, err = run_cli(capsys, man, "--out", out, "--json", target, "--workers", "1")
    line = one_line(err)
    assert code == 2 and "--json" in line and ("is an input" in line or "inside the --out" in line)
    assert target.read_bytes() == text
    assert sorted(p.name for p in folder.iterdir()) == before  # no results folder made


def test_json_as_the_results_folder_is_refused_before_planning(tmp_path, capsys):
    folder = grasps(tmp_path)
    man = manifest(folder / "man.yaml", {"id": "t", "object": "a.yaml"})
    out = folder / "r.parquet"
    for target in (out, out / "summary.json"):
        code, _, err = run_cli(capsys, man, "--out", out, "--json", target, "--workers", "1")
        assert code == 2 and "--out results folder" in one_line(err)
        assert not out.exists(), "the batch ran before the output was refused"


@pytest.mark.parametrize("kind", ["dangling symlink", "under /proc"])
def test_an_unusable_out_is_one_line_exit_2(tmp_path, capsys, kind):
    folder = grasps(tmp_path)
    man = manifest(folder / "man.yaml", {"id": "t", "object": "a.yaml"})
    if kind == "dangling symlink":
        out = folder / "link.parquet"
        out.symlink_to(folder / "missing" / "r.parquet")
        message = "is a symbolic link to"
    else:
        out = Path("/proc/r.parquet")
        message = "cannot create the results folder /proc/r.parquet"
    code, _, err = run_cli(capsys, man, "--out", out)
    assert code == 2 and message in one_line(err)
    assert not (folder / "missing").exists()


def test_an_out_with_a_nul_byte_is_an_input_error(tmp_path):
    """Through the API (a command line cannot hold one)."""
    with pytest.raises(InputError, match="cannot create the results folder .*a\\\\x00b"):
        ResultStore(tmp_path / "a\0b.parquet")


# --- 2. one bad job never stops a batch; error rows are retried ---------------------------


def test_every_failure_of_a_unit_is_its_error_row(tmp_path, monkeypatch):
    """A NUL byte in the path (whose error handler used to raise too), a control character,
    a bug in the planner: error rows in one line, and the next unit is planned."""
    folder = grasps(tmp_path)
    man = load_manifest(manifest(folder / "man.yaml", {"id": "nul", "object": "a\0.yaml"},
                                 {"id": "esc", "object": "a\x1b.yaml"},
                                 {"id": "ok", "object": "a.yaml"}))
    rows = run_task(expand(man))
    assert [r["job_id"] for r in rows] == ["nul", "esc", "ok"]
    assert [r["status"] for r in rows[:2]] == ["error", "error"]
    assert rows[0]["error"].startswith("a\\x00.yaml: ") and "null byte" in rows[0]["error"]
    assert "a\\x1b.yaml: object file not found" in rows[1]["error"]
    for row in rows[:2]:
        assert row["error"].isprintable() and row["grasp_id"] == f"{row['job_id']}:" \
            f"{man.jobs[rows.index(row)].object}"
    assert rows[2]["status"] == "holds"

    import grasp_planner.analysis.planner

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug\nover two lines")

    monkeypatch.setattr(grasp_planner.analysis.planner, "plan", broken)
    (row,) = run_task(expand(man)[2:])
    assert row["status"] == "error" and row["error"] == \
        "a.yaml: ZeroDivisionError: a bug over two lines"


def test_error_rows_are_planned_again_after_a_fix(tmp_path, client, capsys):
    """A re-run retries error rows (a broken file, a wrong hand); each new row replaces its
    error row, so any Parquet reader sees each grasp once."""
    folder = grasps(tmp_path / "g")
    (folder / "b.yaml").write_text("robot: tri_hand.urdf\n")  # broken
    jobs = [{"id": "files", "object": "g/*.yaml"},
            {"id": "hand", "object": "g/a.yaml", "hand": "no_such_hand"}]
    man = manifest(tmp_path / "man.yaml", *jobs)
    out = tmp_path / "r.parquet"
    run_batch(load_manifest(man), out, client=client)
    first = {r["grasp_id"]: r["status"] for r in pq.read_table(out).to_pylist()}
    assert first == {"files:g/a.yaml": "holds", "files:g/b.yaml": "error",
                     "hand:g/a.yaml": "error"}

    again = run_batch(load_manifest(man), out, client=client)  # nothing fixed: retried
    assert again.skipped == 1 and again.rows_written == 2
    assert len(pq.read_table(out)) == 3

    shutil.copy(folder / "a.yaml", folder / "b.yaml")
    jobs[1]["hand"] = "g/tri_hand.urdf"  # the job's settings may change: it had errors only
    manifest(man, *jobs)
    summary = tmp_path / "summary.json"
    code, _, _ = run_cli(capsys, man, "--out", out, "--scheduler", client.scheduler.address,
                         "--json", summary)
    assert code == 0
    rows = pq.read_table(out).to_pylist()
    assert sorted(r["grasp_id"] for r in rows) == sorted(first)
    assert {r["status"] for r in rows} == {"holds"}
    result = json.loads(summary.read_text())
    assert result["errors"] == 0 and result["run"]["already_done"] == 1
    assert result["run"]["rows_written"] == 2


def test_a_killed_retry_leaves_the_error_row_hidden_then_removed(tmp_path):
    """Between the new row's part and the old part's rewrite: readers of the store see one
    row per grasp, and the next opening removes the superseded error row."""
    grasps(tmp_path)
    out = tmp_path / "r.parquet"
    old = a_part(out, grasp="j:a.yaml", status="error", error="old")
    a_part(out, grasp="j:b.yaml", status="holds")
    newer = a_part(out, grasp="j:a.yaml", status="holds")
    assert pq.read_table(out).num_rows == 3  # what a killed run leaves
    with ResultStore(out) as store:
        table = store.read()
        assert sorted(table.column("grasp_id").to_pylist()) == ["j:a.yaml", "j:b.yaml"]
        assert store.done().ids == {"j:a.yaml", "j:b.yaml"}
        assert store.supersede() == 1
    assert not old.exists() and newer.exists()
    rows = pq.read_table(out).to_pylist()
    assert sorted((r["grasp_id"], r["status"]) for r in rows) == [("j:a.yaml", "holds"),
                                                                  ("j:b.yaml", "holds")]


# --- 3. the results folder holds this tool's parts only ------------------------------------


def _damage(part: Path, how: str) -> Path:
    data = part.read_bytes()
    if how == "empty":
        part.write_bytes(b"")
    elif how == "truncated":
        part.write_bytes(data[: len(data) // 2])
    elif how == "corrupted":
        part.write_bytes(data[:4] + bytes(b ^ 0x5A for b in data[4:400]) + data[400:])
    elif how == "foreign schema":
        pq.write_table(pa.table({"a": [1]}), part)
    elif how == "other types":
        table = pq.read_table(part)
        i = table.schema.get_field_index("samples")
        pq.write_table(table.set_column(i, "samples", pa.array(["x"])), part)
    elif how == "another version":
        pq.write_table(pq.read_table(part).drop_columns(["best_max_alpha"]), part)
    elif how == "foreign.parquet":
        pq.write_table(pa.table({"a": [1]}), part.parent / "foreign.parquet")
        return part.parent / "foreign.parquet"
    elif how == "a folder":
        (part.parent / "sub").mkdir()
        return part.parent / "sub"
    return part


@pytest.mark.parametrize("how", ["empty", "truncated", "corrupted", "foreign schema",
                                 "other types", "another version", "foreign.parquet",
                                 "a folder"])
def test_a_bad_results_folder_is_named_and_refused(tmp_path, capsys, how):
    folder = grasps(tmp_path)
    man = manifest(folder / "man.yaml", {"id": "j", "object": "a.yaml"})
    out = folder / "r.parquet"
    culprit = _damage(a_part(out), how)
    code, _, err = run_cli(capsys, man, "--out", out, "--workers", "1")
    line = one_line(err)
    assert code == 2 and culprit.name in line and "internal error" not in line, line
    assert any(text in line for text in ("not a results part", "cannot be read as a results part",
                                         "a results part of another version")), line


def test_globs_never_list_the_runs_own_outputs(tmp_path, client, capsys):
    """``**/*`` beside the results, another results folder and the summary: the same rows
    however often it runs (not 11 → 23 → 36)."""
    folder = grasps(tmp_path / "g")
    man = manifest(folder / "man.yaml", {"id": "all", "object": "**/*"})
    out, summary = folder / "r.parquet", folder / "summary.json"
    other = folder / "old" / "r2.parquet"
    other.parent.mkdir()
    a_part(other)
    counts = []
    for _ in range(3):
        code, _, _ = run_cli(capsys, man, "--out", out, "--json", summary, "--scheduler",
                             client.scheduler.address)
        assert code == 0
        counts.append(pq.read_table(out).num_rows)
    listed = sorted(r["grasp_id"] for r in pq.read_table(out).to_pylist())
    assert listed == ["all:a.yaml", "all:b.yaml", "all:man.yaml", "all:old/one.yaml",
                      "all:tri_hand.urdf"], listed
    assert counts == [5, 5, 5]
    with ResultStore(out) as store:
        units = pending_units(load_manifest(man), store, exclude=[summary])[0]
    # to plan again: the error rows (files that are no object files), no output of a run
    assert sorted(u.path for u in units if isinstance(u, GraspUnit)) == \
        ["man.yaml", "old/one.yaml", "tri_hand.urdf"]


# --- 4. schedulers: fail fast, say why, leave nothing behind --------------------------------


@pytest.fixture
def fast_timeouts(monkeypatch):
    monkeypatch.setattr(batch_runner, "CONNECT_TIMEOUT_S", 1.0, raising=False)
    monkeypatch.setattr(batch_runner, "WORKERS_TIMEOUT_S", 1.0, raising=False)


@pytest.fixture
def listener():
    """A loopback socket that accepts connections and then does ``reply`` (or nothing)."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held: list[socket.socket] = []
    state = {"reply": b""}

    def serve() -> None:
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            held.append(conn)
            if state["reply"]:
                conn.sendall(state["reply"])

    threading.Thread(target=serve, daemon=True).start()
    yield server.getsockname()[1], state
    server.close()
    for conn in held:
        conn.close()


def _refused_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_scheduler_that_never_answers_fails_within_the_timeout(tmp_path, listener):
    """In a subprocess: before the fix this run never ended (the test's timeout says so)."""
    port, _ = listener
    folder = grasps(tmp_path)
    man = manifest(folder / "man.yaml", {"id": "t", "object": "a.yaml"})
    out = folder / "r.parquet"
    code = ("import sys; import grasp_planner.batch.runner as r; r.CONNECT_TIMEOUT_S = 1.0; "
            "from grasp_planner.cli.command import main; sys.exit(main(sys.argv[1:]))")
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", code, "batch", str(man), "--out", str(out),
                           "--scheduler", f"tcp://127.0.0.1:{port}"], capture_output=True,
                          text=True, timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT)})
    line = one_line(proc.stderr)
    assert proc.returncode == 2 and "did not answer Dask's handshake within 1 s" in line
    assert time.monotonic() - start < 30 and not out.exists()


@pytest.mark.parametrize("case", ["refused", "junk", "tls", "ucx", "no port"])
def test_a_bad_scheduler_is_one_line_exit_2(tmp_path, capsys, fast_timeouts, listener, case):
    port, state = listener
    address = {"refused": f"tcp://127.0.0.1:{_refused_port()}",
               "junk": f"tcp://127.0.0.1:{port}", "tls": f"tls://127.0.0.1:{port}",
               "ucx": f"ucx://127.0.0.1:{port}", "no port": "tcp://127.0.0.1"}[case]
    state["reply"] = b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n"
    message = {"refused": "cannot connect to", "junk": "does not speak Dask's protocol",
               "tls": "protocol tls:// is not supported (only tcp://)",
               "ucx": "protocol ucx:// is not supported", "no port": "missing port"}[case]
    folder = grasps(tmp_path)
    man = manifest(folder / "man.yaml", {"id": "t", "object": "a.yaml"})
    out = folder / "r.parquet"
    start = time.monotonic()
    code, _, err = run_cli(capsys, man, "--out", out, "--scheduler", address)
    line = one_line(err)
    assert code == 2 and message in line and "memory" not in line, line
    assert time.monotonic() - start < 5 and not out.exists()


def test_a_worker_address_is_not_a_scheduler(tmp_path, capsys, fast_timeouts, client):
    worker = next(iter(client.scheduler_info()["workers"]))
    folder = grasps(tmp_path)
    man = manifest(folder / "man.yaml", {"id": "t", "object": "a.yaml"})
    code, _, err = run_cli(capsys, man, "--out", folder / "r.parquet", "--scheduler", worker)
    assert code == 2 and "is a Dask Worker, not a scheduler" in one_line(err)


def test_a_scheduler_without_workers_says_so(tmp_path):
    """A real scheduler with no worker: exit 3 after the wait, no folder left (it used to wait
    forever: a subprocess, with a timeout)."""
    folder = grasps(tmp_path)
    man = manifest(folder / "man.yaml", {"id": "t", "object": "a.yaml"})
    out = folder / "r.parquet"
    code = ("import sys; import grasp_planner.batch.runner as r; r.WORKERS_TIMEOUT_S = 1.0; "
            "from grasp_planner.cli.command import main; sys.exit(main(sys.argv[1:]))")
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        proc = subprocess.run([sys.executable, "-c", code, "batch", str(man), "--out",
                               str(out), "--scheduler", cluster.scheduler_address],
                              capture_output=True, text=True, timeout=60,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    line = one_line(proc.stderr)
    assert proc.returncode == 3 and "has no workers after 1 s" in line, line
    assert not out.exists()


# --- 5. bounded resources -------------------------------------------------------------------


def test_local_workers_are_capped(monkeypatch):
    from grasp_planner import resources

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3}, raising=False)
    free = {"bytes": 64 * batch_runner.WORKER_MEMORY}
    monkeypatch.setattr(resources, "memory_available", lambda: free["bytes"])
    assert local_workers(16, 2) == (2, ["2 tasks to run"])
    assert local_workers(16, 100) == (4, ["4 cores"])
    assert local_workers(3, 100) == (3, [])
    assert local_workers(None, 1) == (1, [])  # the default is not a request: no message
    free["bytes"] = 3 * batch_runner.WORKER_MEMORY + 1
    assert local_workers(16, 100) == (3, ["free memory for 3 at 512 MiB each"])
    free["bytes"] = 0
    assert local_workers(2, 100)[0] == 1


def test_a_search_job_is_bounded(tmp_path):
    path = tmp_path / "man.yaml"
    path.write_text("jobs: [{object: a.yaml, search: 1000000000000}]\n")
    with pytest.raises(InputError) as info:
        load_manifest(path)
    assert str(info.value) == \
        f"{path}: jobs[0].search: at most 1000000 candidates (got 1000000000000)"
    path.write_text(f"jobs: [{{object: a.yaml, search: {MAX_SEARCH}}}]\n")
    assert load_manifest(path).jobs[0].search == MAX_SEARCH


# --- 6. stopping and closing print no traceback ------------------------------------------


def test_a_capped_local_cluster_closes_quietly(tmp_path, monkeypatch, capfd):
    """The CLI's own cluster: 16 workers asked for 1 grasp start 1 (one line says why); the
    scheduler gone before its client and worker close (as under load, when the close
    outlasts its timeout): no traceback on standard error."""
    monkeypatch.setattr(batch_runner, "CLOSE_TIMEOUT_S", 1.0, raising=False)
    folder = grasps(tmp_path)
    man = manifest(folder / "man.yaml", {"id": "t", "object": "a.yaml"})
    drive = batch_runner._drive

    def then_scheduler_gone(client, *args) -> None:
        drive(client, *args)
        client.sync(client.cluster.scheduler.close)

    monkeypatch.setattr(batch_runner, "_drive", then_scheduler_gone)
    code = main(["batch", str(man), "--out", str(folder / "r.parquet"), "--workers", "16",
                 "--json", "-"])
    time.sleep(1.0)  # a worker's heartbeat to the scheduler gone would come by now
    out, err = capfd.readouterr()
    summary = json.loads(out)
    assert code == 0 and summary["grasps"] == 1 and summary["run"]["workers"] == 1
    notes = [line for line in err.splitlines() if "--workers 16" in line]
    assert len(notes) == 1, err
    assert notes[0].startswith("plan-grasp batch: --workers 16: starting 1 worker process (")
    assert notes[0].endswith("1 task to run)")  # (and "1 core; " on a machine of one)
    assert "Traceback" not in err and " - ERROR - " not in err, err


def test_ctrl_c_again_and_again_while_closing_prints_no_traceback(tmp_path):
    """The CLI on a 1-worker cluster, Ctrl-C to its process group (as a terminal sends it)
    after the first part and every 50 ms after that: exit 130, the summary, no traceback."""
    folder = grasps(tmp_path, names=[f"g{i}" for i in range(8)])
    man = manifest(folder / "man.yaml", {"id": "t", "object": "g*.yaml"}, samples=300)
    out = folder / "r.parquet"
    proc = subprocess.Popen(
        [sys.executable, "-m", "grasp_planner.cli", "batch", str(man), "--out", str(out),
         "--workers", "1", "--chunk", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None \
            and not list(out.glob("part-*.parquet")):
        time.sleep(0.01)
    while proc.poll() is None and time.monotonic() < deadline:
        os.killpg(proc.pid, signal.SIGINT)
        time.sleep(0.05)
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 130, (proc.returncode, stderr)
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert "interrupted: run the same command again" in stdout
    assert 1 <= pq.read_table(out).num_rows < 8


@pytest.mark.parametrize("field", ["samples", "seed"])
def test_counts_beyond_the_int64_columns_are_refused(tmp_path, field):
    """Before, samples: 2**70 passed the manifest and ended in OverflowError, exit 3."""
    path = tmp_path / "man.yaml"
    path.write_text(f"jobs: [{{object: a.yaml, {field}: {2**70}}}]\n")
    with pytest.raises(InputError, match=rf"jobs\[0\]\.{field}: must be at most {2**63 - 1}"):
        load_manifest(path)
    path.write_text(f"jobs: [{{object: a.yaml, {field}: {2**63 - 1}}}]\n")
    assert getattr(load_manifest(path).jobs[0], field) == 2**63 - 1


def test_a_refused_results_folder_is_left_as_it_was(tmp_path, capsys):
    """Before, refusing a folder of a junk part left a new ``.lock`` in it."""
    folder = grasps(tmp_path)
    man = manifest(folder / "man.yaml", {"id": "j", "object": "a.yaml"})
    out = folder / "r.parquet"
    out.mkdir()
    (out / "part-000.parquet").write_bytes(b"PAR1junk")
    code, _, err = run_cli(capsys, man, "--out", out, "--workers", "1")
    assert code == 2 and "part-000.parquet" in one_line(err)
    assert sorted(p.name for p in out.iterdir()) == ["part-000.parquet"]
