"""The planner's levels against MuJoCo: do ``stable`` and ``robust`` agree with the simulator?

Reproduces the table of docs/report.md, "Levels of the verdict: the evidence behind the
gates" (issue 23, "checked against a simulator, both ways"). The test set:

- the four shipped examples (robots/allegro_sphere, allegro_box, allegro_cylinder,
  tri_hand_sphere);
- the best ``top`` holding candidates, by the search's default rank (``margin``), of
  ``search_grasps(<example>, N, seed=1, require="nominal")`` — what
  ``plan-grasp robots/<example>.yaml --search N --seed 1 --require nominal`` ranks, so
  unstable grasps are included: 6 of the box (N = 200), 9 of the ball, 9 of the cylinder
  and 6 of the tri-hand ball (N = 150). The search runs without disturbance samples:
  with ``require="nominal"`` and the ``margin`` rank neither the fates nor the ranking
  depend on them, so the candidates are the same and the search is faster.

Each grasp (a candidate's object file, ``Scene.from_dict(c.document)``) is re-planned
as plain ``plan-grasp`` does (``min_alpha``, redistribution on) with 2000 disturbance
samples, then simulated by the very code of ``plan-grasp --simulate``
(:func:`grasp_planner.sim.handoff.hand_off`: hold 2 s under the file's load, then the 12
axis pushes and 20 Monte Carlo disturbances at the file's radii and seed). Printed:

- per grasp: max α, ``stable`` (λ_min of the stability analysis, N/m for an object mode),
  the disturbance slip fraction, MuJoCo's hold under gravity alone (the protocol's 2 s,
  and a separate hold of :data:`LONG_HOLD` s: a slowly diverging grasp drops only after
  the protocol's hold) and the fraction of the 32 disturbances after which MuJoCo no
  longer holds the object (``—``: the hold failed, so no disturbance was run);
- ``stable`` against MuJoCo's holds (2 × 2 each), and ``robust`` (the planner's gate
  :data:`~grasp_planner.report.document.ROBUST_SLIP_FRACTION`, with every level before it)
  against ``simulated`` (MuJoCo holds and loses the object under at most
  :data:`~grasp_planner.report.document.SIMULATED_LOST_FRACTION` of the disturbances) (2 × 2);
- every grasp on which planner and simulator disagree; the machine load and wall time.

    python benchmarks/verdict_agreement.py [--quick] [--only NAMES] [--workers W] [--json PATH]

``--quick``: searches of 30 candidates and the best 2 of each (a smoke run; not the
table's grasps). ``--only box_r6_c139,allegro_box``: simulate those rows only (the
searches still run, to find the candidates). The full run simulates 34 grasps: about half
an hour on two busy cores.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from grasp_planner import analyse, load_scene, search_grasps  # noqa: E402
from grasp_planner.errors import InputError  # noqa: E402
from grasp_planner.files import check_outputs, write_output  # noqa: E402
from grasp_planner.io.object_file import Scene  # noqa: E402
from grasp_planner.report.document import ROBUST_SLIP_FRACTION, SIMULATED_LOST_FRACTION  # noqa: E402
from grasp_planner.sim.handoff import hand_off  # noqa: E402

SHIPPED = ("allegro_sphere", "allegro_box", "allegro_cylinder", "tri_hand_sphere")
#: (row prefix, example searched, candidates N, best holding candidates kept)
SEARCHES = (("box", "allegro_box", 200, 6), ("sph", "allegro_sphere", 150, 9),
            ("cyl", "allegro_cylinder", 150, 9), ("tri", "tri_hand_sphere", 150, 6))
SEED = 1
#: disturbance samples of the re-plan (the docs table's)
SAMPLES = 2000
QUICK_N, QUICK_TOP = 30, 2
#: [s] the long hold under gravity alone (after the protocol's 0.3 s settle)
LONG_HOLD = 8.0


def evaluate(name: str, source: dict | str) -> dict[str, Any]:
    """Re-plan one grasp (an object file's path, or a candidate's object file as a mapping)
    and simulate it as ``plan-grasp --simulate`` does; the row of the table."""
    scene = (load_scene(source) if isinstance(source, str) else
             Scene.from_dict(source, source=name))
    start = time.perf_counter()
    report = analyse(None, scene, samples=SAMPLES).report
    hand_off(report, None, scene, simulate=True)
    long_hold = report.simulation is not None and report.simulation.hold.holds and \
        _holds_long(scene, report)
    levels = report.level_values()
    st, dist, sim = report.stability, report.disturbances, report.simulation
    runs = sim.disturbances if sim is not None and sim.disturbed else []
    lost = sum(not d["observed"]["held"] for d in runs) / len(runs) if runs else None
    return {"grasp": name, "status": report.status, "max_alpha": report.max_alpha,
            "stable": levels["stable"].value,
            "min_eigenvalue": st.min_eigenvalue if st is not None else None,
            "stability_kind": st.kind if st is not None else None,
            "slip_fraction": dist.slip_fraction if dist is not None else None,
            "robust": report.passes("robust"), "level": report.level,
            "sim_holds": bool(sim is not None and sim.hold.holds),
            "sim_holds_long": bool(long_hold),
            "sim_lost": lost, "sim_disturbances": len(runs),
            "simulated": levels["simulated"].value is True,
            "seconds": time.perf_counter() - start}


def _holds_long(scene, report) -> bool:
    """Whether MuJoCo still holds the object after :data:`LONG_HOLD` s under the file's load
    alone (the protocol's scene and settle; held: every contact kept, drift ≤ 10 mm and
    turn ≤ 15°, :func:`grasp_planner.sim.verify.held`). A slowly diverging grasp (e-folding
    time of a second or so) passes the protocol's 2 s hold and drops later."""
    from grasp_planner.analysis.kinematics import build_grasp
    from grasp_planner.sim.handoff import planned_forces
    from grasp_planner.sim.run import Simulation
    from grasp_planner.sim.verify import held

    sim = Simulation(build_grasp(None, scene), planned_forces(report))
    sim.run(0.3)
    return held(sim.run(LONG_HOLD))


def grasp_set(n: int | None, top: int | None, workers: int) -> list[tuple[str, dict | str]]:
    """(name, object-file path or mapping) of the shipped examples and the searched
    candidates (their documents name the robot and any mesh by absolute path);
    ``n``/``top`` None: each search's own."""
    out: list[tuple[str, dict | str]] = [(stem, str(ROOT / "robots" / f"{stem}.yaml"))
                                         for stem in SHIPPED]
    for prefix, stem, size, keep in SEARCHES:
        path = ROOT / "robots" / f"{stem}.yaml"
        scene = load_scene(path)
        count = size if n is None else n
        t0 = time.perf_counter()
        result = search_grasps(None, scene, count, seed=SEED, require="nominal",
                               workers=workers, samples=0)
        ranked = result.ranked[:keep if top is None else top]
        print(f"search {stem} N={count} seed={SEED}: {len(result.ranked)} hold nominally, "
              f"{time.perf_counter() - t0:.0f} s; kept ranks 1-{len(ranked)}: "
              + ", ".join(f"c{c.index}" for c in ranked), flush=True)
        out += [(f"{prefix}_r{k}_c{c.index}", c.document)
                for k, c in enumerate(ranked, 1) if c.document is not None]
    return out


def _finite(value):
    """JSON-safe: a non-finite float becomes None (an inf α: a contact separates)."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _g(value: float | None, digits: int = 3) -> str:
    return "—" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def table(rows: list[dict]) -> str:
    """The docs table (markdown)."""
    lines = ["| grasp | max α | stable (λ_min N/m) | slip fraction | MuJoCo hold | "
             f"MuJoCo hold {LONG_HOLD:g} s | MuJoCo lost (of 32) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        stable = {True: "yes", False: "no", None: "n/a"}[r["stable"]]
        sf = "—" if r["slip_fraction"] is None else f"{r['slip_fraction']:.3f}"
        lost = "—" if r["sim_lost"] is None else f"{r['sim_lost']:.2f}"
        lines.append(f"| {r['grasp']} | {r['max_alpha']:.3f} | {stable} "
                     f"({_g(r['min_eigenvalue'])}) | {sf} | "
                     f"{'holds' if r['sim_holds'] else 'drops'} | "
                     f"{'holds' if r['sim_holds_long'] else 'drops'} | {lost} |")
    return "\n".join(lines)


def agreement(rows: list[dict], planner: str, simulator: str) -> dict[str, int]:
    """2 × 2 counts of ``planner`` (a row's bool) against ``simulator`` (a row's bool):
    keys ``both``, ``planner_only``, ``simulator_only``, ``neither``."""
    counts = {"both": 0, "planner_only": 0, "simulator_only": 0, "neither": 0}
    for r in rows:
        p, s = r[planner] is True, r[simulator] is True
        counts["both" if p and s else "planner_only" if p else
               "simulator_only" if s else "neither"] += 1
    return counts


def _two_by_two(title: str, planner: str, simulator: str, c: dict[str, int]) -> str:
    w = max(len(planner), len(f"not {planner}"))
    return "\n".join([
        title,
        f"  {'':{w}}  {simulator:>14}  {'not':>5}",
        f"  {planner:{w}}  {c['both']:14d}  {c['planner_only']:5d}",
        f"  {'not ' + planner:{w}}  {c['simulator_only']:14d}  {c['neither']:5d}",
        f"  agree on {c['both'] + c['neither']} of {sum(c.values())}"])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"searches of {QUICK_N} candidates, the best {QUICK_TOP} of each")
    parser.add_argument("--only", metavar="NAMES",
                        help="comma-separated row names (e.g. box_r6_c139): only those")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", metavar="PATH", help="write the rows as JSON")
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error(f"--workers: must be at least 1 (got {args.workers})")
    if args.json:
        try:
            check_outputs([("--json", args.json)])
        except InputError as exc:
            parser.error(str(exc))
    start = time.perf_counter()
    print(f"{os.cpu_count()} cores, {args.workers} workers; load average at start "
          + ", ".join(f"{v:.2f}" for v in os.getloadavg()), flush=True)
    grasps = grasp_set(QUICK_N if args.quick else None, QUICK_TOP if args.quick else None,
                       args.workers)
    if args.only:
        wanted = {w.strip() for w in args.only.split(",") if w.strip()}
        unknown = sorted(wanted - {name for name, _ in grasps})
        if unknown:
            parser.error(f"--only: no such row: {', '.join(unknown)} (rows: "
                         + ", ".join(name for name, _ in grasps) + ")")
        grasps = [g for g in grasps if g[0] in wanted]
    t_sim = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for r in pool.map(evaluate, *zip(*grasps, strict=True)):
            rows.append(r)  # in order; one line each, so a long run shows its progress
            print(f"  [{len(rows)}/{len(grasps)}] {r['grasp']}: stable {r['stable']}, slip "
                  f"fraction {_g(r['slip_fraction'])}, MuJoCo "
                  f"{'holds' if r['sim_holds'] else 'drops'}, lost {_g(r['sim_lost'])} "
                  f"({r['seconds']:.0f} s)", flush=True)
    t_end = time.perf_counter()
    print(f"\n{len(rows)} grasps re-planned ({SAMPLES} samples) and simulated in "
          f"{t_end - t_sim:.0f} s ({sum(r['seconds'] for r in rows) / len(rows):.0f} s each)\n")
    print(table(rows))
    stable = agreement(rows, "stable", "sim_holds")
    stable_long = agreement(rows, "stable", "sim_holds_long")
    robust = agreement(rows, "robust", "simulated")
    print()
    print(_two_by_two("stable vs MuJoCo holds under gravity alone (the protocol's 2 s):",
                      "stable", "MuJoCo holds", stable))
    print(_two_by_two(f"stable vs MuJoCo holds under gravity alone for {LONG_HOLD:g} s:",
                      "stable", "MuJoCo holds", stable_long))
    print(_two_by_two(f"robust (slip fraction <= {ROBUST_SLIP_FRACTION:g}) vs MuJoCo holds and "
                      f"loses the object under <= {100 * SIMULATED_LOST_FRACTION:g} % of the "
                      "disturbances:", "robust", "MuJoCo <=10 %", robust))
    print("\ndisagreements:")
    lines = []
    for r in rows:
        if (r["stable"] is True) != r["sim_holds"] or r["sim_holds"] != r["sim_holds_long"]:
            lines.append(f"  {r['grasp']}: stable {r['stable']}, MuJoCo "
                         f"{'holds' if r['sim_holds'] else 'drops'} under gravity alone for "
                         f"2 s, {'holds' if r['sim_holds_long'] else 'drops'} for "
                         f"{LONG_HOLD:g} s")
        if r["robust"] != r["simulated"]:
            lost = "dropped" if r["sim_lost"] is None else f"lost {r['sim_lost']:.2f}"
            lines.append(f"  {r['grasp']}: robust {r['robust']} (slip fraction "
                         f"{_g(r['slip_fraction'])}), MuJoCo {lost}")
    print("\n".join(lines) if lines else "  none")
    bad = [r["grasp"] for r in rows if r["stable"] is True and not r["sim_holds_long"]]
    print(f"\nstable in the planner but dropped by MuJoCo under gravity alone (within "
          f"{LONG_HOLD:g} s): {', '.join(bad) if bad else 'none'}")
    print(f"wall time {time.perf_counter() - start:.0f} s; load average at the end "
          + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    if args.json:
        data = {"rows": [{k: _finite(v) for k, v in r.items()} for r in rows],
                "stable": stable, "stable_long": stable_long, "robust": robust,
                "wall_s": time.perf_counter() - start}
        write_output(args.json, json.dumps(data, indent=2, allow_nan=False) + "\n",
                     flag="--json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
