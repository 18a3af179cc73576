"""Batch planning throughput: Dask with 1 and 2 workers against a plain loop, and 1,000 grasps
interrupted and resumed.

Usage: ``python benchmarks/batch.py [--grasps N] [--big N] [--samples S]``

Jobs: object files made from the bundled examples (the tri-hand ball, the Allegro box,
ball and cylinder, in turn) with a random mass (×0.5 to ×2) and a random external force
(up to about 3 times the weight), written to a temporary folder; every grasp is planned
with ``S`` disturbance samples (default 1000), no stiffness redistribution.

1. Throughput over the same ``N`` grasps (default 400), in one run:
   - plain loop: ``plan()`` over the files in this process, the hands loaded once;
   - ``run_batch`` on a LocalCluster of 1 and of 2 worker processes, each warmed up first
     (``client.run`` imports the planner and loads the hands on every worker), timed from
     the first submission to the last part written (``RunStats.rate``), and end to end
     from the cluster start.
2. ``plan-grasp batch`` on ``--big`` grasps (default 1000) with 2 workers, killed with
   SIGKILL when about 40 % of the rows are written, then run again: the rows are checked
   to be each grasp exactly once, and equal to the uninterrupted plain loop's figures on
   the grasps the two share.

Prints figures and the machine's load average (2 cores are shared with other jobs here:
compare the ratios, not the absolute rates). Nothing here asserts a speed.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

EXAMPLES = ("tri_hand_sphere.yaml", "allegro_box.yaml", "allegro_sphere.yaml",
            "allegro_cylinder.yaml")


def make_files(folder: Path, n: int, seed: int = 0) -> list[Path]:
    """n perturbed object files, the examples in turn; absolute robot paths."""
    rng = np.random.default_rng(seed)
    bases = []
    for name in EXAMPLES:
        data = yaml.safe_load((ROOT / "robots" / name).read_text())
        if str(data["robot"]).endswith(".urdf"):
            data["robot"] = str(ROOT / "robots" / data["robot"])
        bases.append(data)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(n):
        d = yaml.safe_load(yaml.safe_dump(bases[k % len(bases)]))
        d["object"]["mass"] = float(d["object"]["mass"] * rng.uniform(0.5, 2.0))
        weight = d["object"]["mass"] * 9.81
        d["external_wrench"] = [*map(float, rng.normal(size=3) * 3 * weight / np.sqrt(3)),
                                0.0, 0.0, 0.0]
        path = folder / f"g{k:05d}.yaml"
        path.write_text(yaml.safe_dump(d, sort_keys=False))
        paths.append(path)
    return paths


def write_manifest(path: Path, pattern: str, samples: int) -> Path:
    path.write_text(yaml.safe_dump({"defaults": {"samples": samples},
                                    "jobs": [{"id": "g", "object": pattern}]}))
    return path


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def plain_loop(paths: list[Path], samples: int) -> tuple[float, float, dict[str, float | None]]:
    """(grasps per second, CPU ms per grasp, max α by file name) of plan() in this process."""
    from grasp_planner import load_hand, load_scene, plan

    hands: dict[str, object] = {}
    alphas = {}
    start, cpu = time.perf_counter(), time.process_time()
    for path in paths:
        scene = load_scene(path)
        key = str(scene.robot)
        hand = hands.get(key) or hands.setdefault(key, load_hand(scene.robot))
        report = plan(hand, scene, samples=samples, redistribute=False)
        alphas[path.name] = report.to_dict()["max_alpha"]
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return len(paths) / wall, 1e3 * cpu / len(paths), alphas


def _warm_worker(robots: list[str]) -> None:
    from grasp_planner.batch.worker import hand_for

    for robot in robots:
        hand_for(robot)


def _cpu_seconds() -> float:
    import resource

    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def dask_rate(manifest: Path, robots: list[str], out: Path,
              workers: int) -> tuple[float, float, float, float]:
    """(steady grasps/s, end-to-end grasps/s incl. cluster start, worker CPU ms per grasp,
    driver CPU ms per grasp) on a fresh LocalCluster; the driver process also runs the
    scheduler and the nannies."""
    import logging

    import dask
    from dask.distributed import Client, LocalCluster

    from grasp_planner.batch import load_manifest, run_batch

    start = time.perf_counter()
    # The cluster run_batch would make (grasp_planner.batch.runner._client), kept open here
    # to warm it up and read its CPU times.
    with dask.config.set({"distributed.worker.profile.enabled": False}), \
            LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                         host="127.0.0.1", dashboard_address=":0",
                         silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        client.run(_warm_worker, robots)  # imports done and hands loaded on every worker
        before, driver = client.run(_cpu_seconds), time.process_time()
        stats = run_batch(load_manifest(manifest), out, client=client)
        driver = time.process_time() - driver
        after = client.run(_cpu_seconds)
    end_to_end = stats.rows_written / (time.perf_counter() - start)
    worker = sum(after[w] - before[w] for w in after if w in before)
    n = stats.rows_written
    return stats.rate, end_to_end, 1e3 * worker / n, 1e3 * driver / n


def interrupted_and_resumed(manifest: Path, out: Path, n: int) -> dict:
    """Run the CLI, SIGKILL it at about 40 % of the rows, run it again; the figures."""
    import pyarrow.parquet as pq

    cmd = [sys.executable, "-m", "grasp_planner.cli", "batch", str(manifest), "--out", str(out),
           "--workers", "2"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    rows = 0
    while proc.poll() is None and rows < 0.4 * n:
        time.sleep(0.05)
        rows = sum(pq.read_metadata(p).num_rows for p in out.glob("part-*.parquet"))
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    first = time.perf_counter() - start
    written = pq.read_table(out).num_rows
    start = time.perf_counter()
    done = subprocess.run([*cmd, "--json", "-"], env=env, capture_output=True, text=True,
                          check=True)
    second = time.perf_counter() - start
    summary = json.loads(done.stdout)
    table = pq.read_table(out)
    ids = table.column("grasp_id").to_pylist()
    return {"killed_after_s": first, "rows_when_killed": written, "resume_s": second,
            "resumed_rows": summary["run"]["rows_written"], "rows": table.num_rows,
            "unique": len(set(ids)), "summary": summary,
            "alphas": dict(zip((Path(i.split(":", 1)[1]).name for i in ids),
                               table.column("max_alpha").to_pylist(), strict=True))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grasps", type=int, default=400, help="grasps for the rates")
    parser.add_argument("--big", type=int, default=1000, help="grasps of the resumed run")
    parser.add_argument("--samples", type=int, default=1000, help="disturbance samples")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="batch-bench-"))
    try:
        print(f"{os.cpu_count()} cores, {load()}")
        # Same seed: the first files of big/ are those of rate/.
        rate_paths = make_files(tmp / "rate", args.grasps)
        make_files(tmp / "big", args.big)
        small = write_manifest(tmp / "rate.yaml", "rate/*.yaml", args.samples)
        robots = sorted({str(yaml.safe_load(p.read_text())["robot"]) for p in rate_paths})

        loop_rate, loop_cpu, loop_alphas = plain_loop(rate_paths, args.samples)
        print(f"plain loop, 1 process: {loop_rate:7.1f} grasps/s; CPU {loop_cpu:.1f} ms/grasp "
              f"({args.grasps} grasps, {args.samples} samples each)")
        rates = {}
        for workers in (1, 2):
            steady, e2e, wcpu, dcpu = dask_rate(small, robots, tmp / f"rate{workers}.parquet",
                                                workers)
            rates[workers] = steady
            print(f"dask, {workers} worker{'s' if workers > 1 else ' '}:       {steady:7.1f} "
                  f"grasps/s steady, {e2e:6.1f} end to end incl. cluster start; CPU "
                  f"{wcpu:.1f} ms/grasp in workers, {dcpu:.1f} in the driver")
        print(f"2 workers / 1 worker: {rates[2] / rates[1]:.2f}; 1 worker / plain loop: "
              f"{rates[1] / loop_rate:.2f}; 2 workers / plain loop: {rates[2] / loop_rate:.2f}"
              f"  ({load()})")

        big = write_manifest(tmp / "big.yaml", "big/*.yaml", args.samples)
        run = interrupted_and_resumed(big, tmp / "big.parquet", args.big)
        same = [k for k in loop_alphas if k in run["alphas"]]
        equal = sum(run["alphas"][k] == loop_alphas[k] or (
            run["alphas"][k] is not None and loop_alphas[k] is not None
            and abs(run["alphas"][k] - loop_alphas[k]) <= 1e-9 * abs(loop_alphas[k]))
            for k in same)
        s = run["summary"]
        print(f"{args.big} grasps, plan-grasp batch --workers 2: killed (SIGKILL) after "
              f"{run['killed_after_s']:.1f} s with {run['rows_when_killed']} rows written; "
              f"resumed in {run['resume_s']:.1f} s planning {run['resumed_rows']} more")
        print(f"  rows {run['rows']}, distinct grasps {run['unique']}; max α equal to the "
              f"plain loop's on {equal} of {len(same)} shared grasps")
        print(f"  holds {s['holds']}, slips {s['slips']}, infeasible {s['infeasible']}, "
              f"errors {s['errors']}; max α p5 {s['max_alpha']['p5']:.3g}, p50 "
              f"{s['max_alpha']['p50']:.3g}, p95 {s['max_alpha']['p95']:.3g}  ({load()})")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
