"""Start-up cost: importing the package and running the CLI, against ``import pinocchio``.

Usage: ``python benchmarks/startup.py [--repeats N]``

Each command runs in a fresh interpreter (``sys.executable``), the variants interleaved run
by run; the figures are medians of the child's CPU time (user + system, from
``resource.getrusage(RUSAGE_CHILDREN)``; the machine is shared, so CPU time rather than
wall-clock) and, for reference, of the wall-clock time. Targets (printed, not asserted):
``import grasp_planner`` ≤ 2×, the ``--no-disturbances`` run ≤ 3× and the default run
(10⁴ disturbances and the stiffness redistribution) ≤ 4× ``import pinocchio``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ["allegro_right_hand", str(ROOT / "robots" / "allegro_sphere.yaml")]
COMMANDS = {
    "import pinocchio": ["-c", "import pinocchio"],
    "import grasp_planner": ["-c", "import grasp_planner"],
    "plan-grasp --no-disturbances": ["-m", "grasp_planner.cli", *EXAMPLE, "--no-disturbances"],
    "plan-grasp (default)": ["-m", "grasp_planner.cli", *EXAMPLE],
}
TARGETS = {"import grasp_planner": 2.0, "plan-grasp --no-disturbances": 3.0,
           "plan-grasp (default)": 4.0}


def run(args: list[str], env: dict) -> tuple[float, float]:
    """(CPU seconds, wall seconds) of one child run."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, *args], env=env, cwd=ROOT, capture_output=True,
                          text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed ({done.returncode}): {done.stderr[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9, help="runs per command")
    args = parser.parse_args(argv)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cpu: dict[str, list[float]] = {k: [] for k in COMMANDS}
    wall: dict[str, list[float]] = {k: [] for k in COMMANDS}
    load = os.getloadavg()
    for command in COMMANDS.values():  # warm the file cache and the bytecode
        run(command, env)
    for _ in range(args.repeats):
        for name, command in COMMANDS.items():
            c, w = run(command, env)
            cpu[name].append(c)
            wall[name].append(w)
    end = os.getloadavg()
    print(f"{os.cpu_count()} cores, load average {load[0]:.1f} at the start, {end[0]:.1f} at "
          f"the end; medians of {args.repeats} interleaved runs")
    base = statistics.median(cpu["import pinocchio"])
    print(f"  {'command':30s} {'CPU [s]':>8s} {'wall [s]':>9s} {'CPU / pinocchio':>16s}  target")
    for name in COMMANDS:
        c, w = statistics.median(cpu[name]), statistics.median(wall[name])
        target = f"<= {TARGETS[name]:.0f}x" if name in TARGETS else ""
        print(f"  {name:30s} {c:8.3f} {w:9.3f} {c / base:15.2f}x  {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
