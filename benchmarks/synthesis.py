"""Grasp-search throughput and quality: candidates/s, verified grasps/s, best α vs N.

Run: ``python benchmarks/synthesis.py [--n 200] [--workers W] [--seed 0] [FILE ...]``
(default: the Allegro ball, box and cylinder of robots/ and the hex-prism mesh of
robots/search/), or ``--set standard`` (below). For each object file it runs one search
of n candidates and prints

- candidates per second and *verified* grasps per second (candidates that hold: placed
  on the surface, collision-free by coal, in force closure, forces optimised and
  checked, disturbances evaluated), and the count per fate;
- best α vs N: candidate i does not depend on n, so the first N candidates are a
  search of N; the n candidates are cut into n // N disjoint blocks of N: the share of
  blocks that found a holding grasp, and the best (smallest) max α of the holding
  grasps of each such block (median, min, max over the blocks), and likewise the best
  margin (the default ranking).

Anchor: BODex (Chen et al., ICRA 2025) reports about 49 synthesised grasps per second on
an RTX 3090 GPU; the figures here are for this machine's CPU cores, with every grasp
verified by the full analysis (BODex's grasps are not collision-checked against the
URDF links and force-optimised in the same way, so the comparison is only indicative).

**The standard set** (``--set standard [--n 200] [--top 10] [--no-sim] [--quick]
[--json PATH]``, issue 22): the Allegro right hand's index, middle, ring and thumb pads
(12 mm fingertip spheres, μ 0.8, the search form of robots/search/allegro_hex_prism.yaml:
its limits, external wrench and default disturbances) on a ball r 35 mm (0.1 kg), a cube
of 50 mm (0.08 kg), a box 40 × 60 × 40 mm (0.06 kg), a cylinder r 25 × 100 mm (0.1 kg),
the shipped hex prism (0.15 kg) and three everyday meshes of more than 20 000 triangles
(benchmarks/objects/, written by benchmarks/make_objects.py): a mug with a handle
(0.12 kg), a bent capsule "banana" (0.12 kg) and a bottle (0.15 kg). Per object: holds
per n, holding grasps/s and candidates/s (wall time, mesh distance fields already
cached: their one-time build is printed apart), the median slip fraction of the top 10
(the default ranking), the rejections by reason, and the machine's load (1-minute
average, before and after) beside every figure. Then the MuJoCo check of the top
``--top``: every collision geometry of the hand active (:class:`SimOptions`
``hand_collisions``; the fingertip links stand as the pad spheres), torsional
coefficient 0.02 m (DexGraspBench) and the matched one; hold 1 s under gravity (and the
file's external wrench), then from the held state a push of 10 m g along each of ±x, ±y,
±z, ramped over 0.5 s and held to 2 s; a grasp passes when after the hold and after every
push the object is within 2 cm and 15° of its planned pose. A mesh collides in MuJoCo as
its convex hull (exact for the hex prism; for the mug, banana and bottle only where the
pads touch the hull). ``--quick``: 6 candidates of the ball and the mug, the top 2.
``--require nominal|stable|robust``: the level a holding grasp must reach (default the
search's, stable).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from grasp_planner import load_hand, load_scene, search_grasps  # noqa: E402

DEFAULT_FILES = [ROOT / "robots" / "allegro_sphere.yaml", ROOT / "robots" / "allegro_box.yaml",
                 ROOT / "robots" / "allegro_cylinder.yaml",
                 ROOT / "robots" / "search" / "allegro_hex_prism.yaml"]
BODEX_GRASPS_PER_S = 49.0
OBJECTS = ROOT / "benchmarks" / "objects"
TEMPLATE = ROOT / "robots" / "search" / "allegro_hex_prism.yaml"
#: name → (object.shape, mass [kg]) of the standard set
STANDARD = {
    "ball": ({"sphere": {"radius": 0.035}}, 0.1),
    "cube": ({"box": {"size": [0.05, 0.05, 0.05]}}, 0.08),
    "box": ({"box": {"size": [0.04, 0.06, 0.04]}}, 0.06),
    "cylinder": ({"cylinder": {"radius": 0.025, "length": 0.1}}, 0.1),
    "hex_prism": ({"mesh": {"path": str(ROOT / "robots" / "meshes" / "hex_prism.stl")}},
                  0.15),
    "mug": ({"mesh": {"path": str(OBJECTS / "mug.stl")}}, 0.12),
    "banana": ({"mesh": {"path": str(OBJECTS / "banana.stl")}}, 0.12),
    "bottle": ({"mesh": {"path": str(OBJECTS / "bottle.stl")}}, 0.15),
}
QUICK = ("ball", "mug")
DRIFT, TURN = 0.02, np.radians(15.0)  # [m], [rad]: the MuJoCo check's tolerances
PUSHES = ("+x", "-x", "+y", "-y", "+z", "-z")


def _blocks(values: list[float | None], size: int,
            best) -> tuple[float, float, float, float] | None:
    """(median, min, max) over disjoint blocks of ``size`` of the best value per block (blocks
    with a holding grasp), and the share of blocks that have one."""
    out = []
    for start in range(0, len(values) - size + 1, size):
        block = [v for v in values[start:start + size] if v is not None]
        out.append(best(block) if block else math.nan)
    if not out:
        return None
    arr = np.array(out)
    found = float(np.mean(np.isfinite(arr)))
    if found == 0.0:
        return math.nan, math.nan, math.nan, 0.0
    return float(np.nanmedian(arr)), float(np.nanmin(arr)), float(np.nanmax(arr)), found


def load() -> float:
    """The machine's 1-minute load average."""
    return os.getloadavg()[0]


def standard_scene(name: str):
    """The standard set's object file ``name`` as a Scene (the template with its shape)."""
    import yaml

    from grasp_planner.io.object_file import Scene

    data = yaml.safe_load(TEMPLATE.read_text())
    shape, mass = STANDARD[name]
    data["object"].update(name=name, mass=mass, shape=shape)
    return Scene.from_dict(data, source=f"standard/{name}")


def pose_error(sim, position, rotation) -> tuple[float, float]:
    """(distance [m], angle [rad]) of the simulated object from the pose (position, rotation)."""
    d = sim.data
    turn = d.xmat[sim.body].reshape(3, 3) @ np.asarray(rotation).T
    angle = float(np.arccos(np.clip((np.trace(turn) - 1.0) / 2.0, -1.0, 1.0)))
    return float(np.linalg.norm(d.xpos[sim.body] - position)), angle


def mujoco_check(candidate, spin) -> dict:
    """The MuJoCo check of one holding candidate (module docstring): passes, and the worst
    (distance [m], angle [rad]) from the planned pose per phase."""
    from grasp_planner.sim import SimOptions
    from grasp_planner.sim.handoff import planned_forces
    from grasp_planner.sim.run import Simulation

    grasp = candidate.grasp
    forces = planned_forces(candidate.report)
    sim = Simulation(grasp, forces, SimOptions(spin=spin, hand_collisions=True))
    # the keyframe is the planned pose (Simulation starts there)
    start = sim.data.xpos[sim.body].copy(), sim.data.xmat[sim.body].reshape(3, 3).copy()
    sim.run(1.0)
    phases = {"hold": pose_error(sim, *start)}
    held_state = sim.save()
    weight = 10.0 * grasp.scene.object.mass * float(np.linalg.norm(grasp.scene.gravity))
    for label in PUSHES:
        push = np.zeros(6)
        push["xyz".index(label[1])] = weight if label[0] == "+" else -weight
        sim.restore(held_state)
        sim.run(2.0, push, ramp=0.5)
        phases[label] = pose_error(sim, *start)
    ok = all(d <= DRIFT and a <= TURN for d, a in phases.values())
    return {"passes": ok, "phases": phases}


def standard(args) -> int:
    """The standard set (module docstring)."""
    import json
    import time

    from grasp_planner.sim import DEXGRASPBENCH_SPIN

    names = QUICK if args.quick else tuple(STANDARD)
    n = 6 if args.quick else args.n
    top = 2 if args.quick else args.top
    hand = load_hand("allegro_right_hand")
    print(f"standard set: {os.cpu_count()} cores, {args.workers} workers, n = {n}, seed "
          f"{args.seed}, holding = reaching {args.require}, MuJoCo check of the top "
          f"{0 if args.no_sim else top}; anchor BODex ~{BODEX_GRASPS_PER_S:g} grasps/s "
          "(RTX 3090)")
    rows = []
    for name in names:
        load0 = load()
        t0 = time.perf_counter()
        scene = standard_scene(name)
        shape = scene.object.shape
        triangles = len(shape.mesh.faces) if shape.kind == "mesh" else None
        if triangles is not None:
            shape.field  # noqa: B018  (built or read once, before the clock of the search)
        prepare = time.perf_counter() - t0
        result = search_grasps(hand, scene, n, seed=args.seed, workers=args.workers,
                               require=args.require)
        load1 = load()
        counts = result.counts()
        holds = counts["holds"]
        ranked = result.ranked
        best = ranked[:10]
        fractions = [c.slip_fraction for c in best]
        row = {"object": name, "triangles": triangles, "n": n, "holds": holds,
               "seconds": result.elapsed, "candidates_per_s": n / result.elapsed,
               "holds_per_s": holds / result.elapsed, "prepare_s": prepare,
               "median_slip_fraction_top10": float(np.median(fractions)) if best else None,
               "rejections": {k: v for k, v in counts.items() if k != "holds" and v},
               "load": [load0, load1]}
        print(f"\n{name}{f' ({triangles} triangles)' if triangles else ''}: {holds}/{n} hold, "
              f"{row['holds_per_s']:.3f} holding grasps/s, {row['candidates_per_s']:.2f} "
              f"candidates/s in {result.elapsed:.0f} s (load {load0:.1f} -> {load1:.1f}); "
              f"prepared in {prepare:.1f} s")
        if best:
            print(f"  top 10 slip fraction median {row['median_slip_fraction_top10']:.3f} "
                  f"(" + ", ".join(f"{f:.2f}" for f in fractions) + ")")
        print("  rejections: " + (", ".join(f"{k} {v}" for k, v in row["rejections"].items())
                                  or "none"))
        if not args.no_sim and ranked:
            for label, spin in (("0.02 m", DEXGRASPBENCH_SPIN), ("matched", None)):
                s0, t0 = load(), time.perf_counter()
                checks = []
                for c in ranked[:top]:
                    try:
                        checks.append(mujoco_check(c, spin))
                    except Exception as exc:  # noqa: BLE001  (one grasp's failure is a row)
                        checks.append({"passes": False, "error": str(exc)[:200]})
                passed = sum(ch["passes"] for ch in checks)
                row[f"mujoco_{label}"] = {"passed": passed, "of": len(checks),
                                          "checks": checks, "load": [s0, load()]}
                worst = [max((d for d, _ in ch["phases"].values()), default=0.0)
                         for ch in checks if "phases" in ch]
                print(f"  MuJoCo, torsion {label}: {passed}/{len(checks)} pass (worst drift "
                      f"per grasp [mm]: " + ", ".join(f"{1e3 * w:.0f}" for w in worst)
                      + f"; {time.perf_counter() - t0:.0f} s, load {s0:.1f} -> {load():.1f})")
        rows.append(row)
    print("\n| object | triangles | holds / n | holding grasps/s | candidates/s | median slip "
          "fraction, top 10 | MuJoCo 0.02 m | MuJoCo matched | main rejections | load |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        rej = ", ".join(f"{k} {v}" for k, v in sorted(r["rejections"].items(),
                                                       key=lambda kv: -kv[1])[:3])
        med = r["median_slip_fraction_top10"]
        sims = [f"{r[k]['passed']}/{r[k]['of']}" if k in r else "-"
                for k in ("mujoco_0.02 m", "mujoco_matched")]
        print(f"| {r['object']} | {r['triangles'] or '-'} | {r['holds']}/{r['n']} | "
              f"{r['holds_per_s']:.3f} | {r['candidates_per_s']:.2f} | "
              f"{'-' if med is None else f'{med:.3f}'} | {sims[0]} | {sims[1]} | {rej} | "
              f"{r['load'][0]:.1f}–{r['load'][1]:.1f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=float))
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="*", type=Path, default=DEFAULT_FILES)
    parser.add_argument("--n", type=int, default=200)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", choices=("standard",), help="the standard set (docstring)")
    parser.add_argument("--top", type=int, default=10, help="grasps checked in MuJoCo")
    parser.add_argument("--no-sim", action="store_true", help="no MuJoCo check")
    parser.add_argument("--quick", action="store_true", help="a smoke run of the set")
    parser.add_argument("--json", help="write the standard set's rows to this file")
    parser.add_argument("--require", choices=("nominal", "stable", "robust"),
                        default="stable", help="the standard set's gate (default stable)")
    args = parser.parse_args(argv)
    if args.set == "standard":
        return standard(args)
    print(f"{os.cpu_count()} cores, {args.workers} workers, n = {args.n}, seed {args.seed}; "
          f"anchor BODex ~{BODEX_GRASPS_PER_S:g} grasps/s (RTX 3090)")
    for path in args.files:
        scene = load_scene(path)
        hand = load_hand(scene.robot)
        result = search_grasps(hand, scene, args.n, seed=args.seed, workers=args.workers)
        counts = result.counts()
        holds = counts["holds"]
        print(f"\n{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: "
              f"{args.n} candidates in {result.elapsed:.1f} s = "
              f"{args.n / result.elapsed:.2f} candidates/s, {holds} verified grasps = "
              f"{holds / result.elapsed:.3f} grasps/s ({holds / args.n:.0%} of candidates)")
        print("  fates: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
        alphas = [c.max_alpha if c.holds else None for c in result.candidates]
        margins = [c.score if c.holds else None for c in result.candidates]
        print("   N   blocks  found   best max α (median [min, max])"
              "   best margin [N] (median [min, max])")
        for size in (s for s in (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000) if s <= args.n):
            a = _blocks(alphas, size, min)
            m = _blocks(margins, size, max)
            if a is not None and m is not None:
                print(f"  {size:4d} {args.n // size:6d}  {a[3]:5.0%}   {a[0]:.4f} [{a[1]:.4f}, "
                      f"{a[2]:.4f}]              {m[0]:.3f} [{m[1]:.3f}, {m[2]:.3f}]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
