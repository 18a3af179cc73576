"""Issue 24's case: the 10 best searched ball grasps pushed with 10 m g along ±x/±y/±z.

The Allegro right hand on a 35 mm ball of 0.08 kg (benchmarks/data/ball35_search.yaml):
``search_grasps`` (N candidates, seed 0) ranks the holding grasps; the best K are planned
with the file's disturbances (the planner's robust level: slip fraction of its samples)
and simulated under the six pushes ±10 m g e_i at the COM (ramped in over 0.5 s, held to
0.8 s, :func:`grasp_planner.sim.simulate`'s protocol) in MuJoCo with the matched μ_spin,
in MuJoCo with DexGraspBench's 0.02 m and in Drake (hydroelastic pads, pads only and
the whole hand colliding). Printed per grasp: held / gross slip / onset counts of 6 per
simulator, and the linear criterion's predicted slip on the pushes (α ≥ 1 under f + S δw,
and under f + δf with the pads followed along the push,
:func:`grasp_planner.mechanics.pad.loaded_force_change`); at the end, per simulator, on how many
pushes each prediction agrees with the simulator's gross slip.

    python benchmarks/ball_pushes.py [--search N] [--top K] [--cache DIR] [--json PATH]
        [--no-whole-hand] [--mujoco-pad-solref]

``--cache DIR`` keeps the K best grasps' object files (the search takes minutes);
``--mujoco-pad-solref`` adds MuJoCo with each contact's normal stiffness from its pad
(:class:`grasp_planner.sim.SimOptions` ``pad_solref``) beside the matched column.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import grasp_planner as gp  # noqa: E402
from grasp_planner.sim import DEXGRASPBENCH_SPIN, SimOptions, held, simulate  # noqa: E402

FILE = ROOT / "benchmarks" / "data" / "ball35_search.yaml"
PUSHES = ("+Fx", "-Fx", "+Fy", "-Fy", "+Fz", "-Fz")


def best_files(n: int, k: int, cache: Path) -> list[Path]:
    """The ``k`` best of ``n`` searched grasps as object files in ``cache``."""
    from grasp_planner.search.synthesis import search_grasps, write_document

    files = sorted(cache.glob("best*.yaml"))
    if len(files) >= k:
        return files[:k]
    cache.mkdir(parents=True, exist_ok=True)
    result = search_grasps(None, FILE, n, seed=0)
    out = []
    for rank, cand in enumerate(list(result)[:k]):
        path = cache / f"best{rank:02d}.yaml"
        write_document(cand.document, str(path), f"# candidate {cand.index} of {n} (seed 0)\n")
        out.append(path)
    return out


def _cell(result, loaded=None) -> dict:
    if not result.disturbed:
        return {"hold": False, "lost": [f for f, c in zip(result.frames, result.hold.in_contact,
                                                          strict=True) if not c],
                "drift_mm": result.hold.drift * 1e3}
    d = result.disturbances
    return {"hold": True, "held": sum(held(x.result) for x in d),
            "gross": sum(bool(x.result.slipping().any()) for x in d),
            "onset": sum(bool(result.onset(x).any()) for x in d),
            "per_push": {x.label: {"held": held(x.result),
                                   "gross": bool(x.result.slipping().any()),
                                   "onset": bool(result.onset(x).any()),
                                   "drift_mm": x.result.drift * 1e3,
                                   "rotation_rad": x.result.rotation,
                                   "alpha_linear": float(np.max(x.alpha["linear"])),
                                   "alpha_loaded": None if loaded is None
                                   else float(loaded[k])}
                         for k, x in enumerate(d)}}


def _text(cell: dict) -> str:
    if not cell["hold"]:
        return f"fails the hold ({', '.join(cell['lost']) or 'none'} lost)"
    return f"{cell['held']}/6 held, {cell['gross']} gross, {cell['onset']} onset"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--search", type=int, default=200)
    parser.add_argument("--top", type=int, default=10)
    parser.add_argument("--cache", type=Path, default=Path("/tmp/ball35_best"))
    parser.add_argument("--json", type=Path)
    parser.add_argument("--no-whole-hand", action="store_true")
    parser.add_argument("--no-drake", action="store_true")
    parser.add_argument("--mujoco-pad-solref", action="store_true")
    args = parser.parse_args(argv)
    from grasp_planner.mechanics import slip
    from grasp_planner.mechanics.pad import loaded_force_change
    from grasp_planner.sim.drake import DrakeOptions
    from grasp_planner.sim.drake import simulate as drake_simulate

    variants = [("MuJoCo matched", lambda g, f, w: simulate(
                    g, f, wrenches=w, labels=PUSHES, options=SimOptions()))]
    if args.mujoco_pad_solref:
        variants.append(("MuJoCo matched + pad solref", lambda g, f, w: simulate(
            g, f, wrenches=w, labels=PUSHES, options=SimOptions(pad_solref=True))))
    variants.append(("MuJoCo 0.02 m", lambda g, f, w: simulate(
        g, f, wrenches=w, labels=PUSHES, options=SimOptions(spin=DEXGRASPBENCH_SPIN))))
    if not args.no_drake:
        variants.append(("Drake pads", lambda g, f, w: drake_simulate(
            g, f, wrenches=w, labels=PUSHES, options=DrakeOptions(hand_collision=False))))
        if not args.no_whole_hand:
            variants.append(("Drake whole hand", lambda g, f, w: drake_simulate(
                g, f, wrenches=w, labels=PUSHES, options=DrakeOptions(hand_collision=True))))
    rows = []
    for path in best_files(args.search, args.top, args.cache):
        planned = gp.plan(None, path)
        robust = planned.level_values()["robust"]
        scene = gp.load_scene(path)
        grasp = gp.build_grasp(None, scene)
        forces = np.concatenate([np.asarray(c.force) for c in planned.contacts])
        push = 10.0 * scene.object.mass * 9.81
        wrenches = np.zeros((6, 6))
        for i in range(3):
            wrenches[2 * i, i], wrenches[2 * i + 1, i] = push, -push
        loaded = slip.alpha(forces + loaded_force_change(grasp, forces, wrenches),
                            grasp.contacts, model="linear").max(axis=1)
        row = {"file": path.name, "predicted_loaded": int(np.sum(loaded >= 1.0)),
               "robust": robust.value, "reason": robust.reason,
               "max_alpha": planned.max_alpha}
        print(f"\n== {path.name}: planner robust={robust.value} ({robust.reason}), "
              f"max α {planned.max_alpha:.3f}", flush=True)
        for name, run in variants:
            t0 = time.perf_counter()
            r = run(grasp, forces, wrenches)
            row[name] = _cell(r, loaded)
            if r.disturbed:
                row["predicted"] = sum(bool(np.any(x.alpha["linear"] >= 1.0))
                                       for x in r.disturbances)
            print(f"   {name:28s} {_text(row[name])}  ({time.perf_counter() - t0:.0f} s)",
                  flush=True)
        rows.append(row)
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
    names = [n for n, _ in variants]
    print("\n| grasp | planner: robust level | predicted slip (linear; loaded pads) | "
          + " | ".join(names) + " |")
    print("|---|---|---|" + "---|" * len(names))
    for row in rows:
        print(f"| {row['file']} | {row['robust']} ({row['reason']}) | "
              f"{row.get('predicted', 'n/a')}/6; {row['predicted_loaded']}/6 | "
              + " | ".join(_text(row[n]) for n in names) + " |")
    print("\nper push, prediction (α ≥ 1) against gross slip: first-order S δw; loaded pads")
    for name in names:
        pushes = [x for row in rows if row[name]["hold"]
                  for x in row[name]["per_push"].values()]
        agree = [sum((x[key] >= 1.0) == x["gross"] for x in pushes)
                 for key in ("alpha_linear", "alpha_loaded")]
        print(f"   {name:28s} {agree[0]}/{len(pushes)}; {agree[1]}/{len(pushes)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
