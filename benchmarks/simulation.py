"""The planned grasps of the bundled examples in MuJoCo: predicted vs observed slip.

For each example (robots/*.yaml; linear model, min_alpha forces): the hold (2 s, the
file's load), then the twelve axis pushes (±F e_i, ±T e_i at the file's magnitudes; the
six forces are DexGraspBench's six directions) and N Monte Carlo disturbances (the
file's radii and seed), each ramped in over 0.5 s and held to 0.8 s
(:func:`grasp_planner.sim.simulate`). Printed per example:

- the hold: largest contact-force error relative to f_n, drift;
- the 2 × 2 agreement per limit-surface model, predicted slip (some α ≥ 1 with the
  compliant force change) against observed slip, for both observations: *onset* (the
  disturbance brought a contact onto MuJoCo's friction cone; contacts already on it
  without disturbance are listed and not counted) and *gross* (net slip > 1 mm or spin > 0.1 rad,
  or separation). Columns: both / predicted only / observed only / neither;
- how well the compliant force change S δw predicts MuJoCo's where MuJoCo stays elastic;
- the six-direction success rate (object held: drift ≤ 1 cm, rotation ≤ 15°) and the
  fraction of all disturbances held, with μ_spin matched to the patch (ζ μ a) and with
  DexGraspBench's μ_spin = 0.02 m.

    python benchmarks/simulation.py [--samples N] [--cone elliptic|pyramidal]

``--three-way`` instead prints the table planner vs MuJoCo vs Drake (docs/drake.md): for
the ball, cylinder and box examples and a searched grasp of a mesh object
(benchmarks/data/hex_prism_grasp.yaml), the planner's robust level (its own Monte Carlo
disturbances), and over the same simulated disturbances (the twelve axis pushes and N
Monte Carlo ones) the held / gross-slip / onset counts in MuJoCo with the matched μ_spin,
in MuJoCo with 0.02 m and in Drake (hydroelastic pads, :mod:`grasp_planner.sim.drake`),
with how often the linear criterion's predicted slip (α ≥ 1 under f + S δw) agrees with
each simulator's gross slip, and the seconds per simulated disturbance.

    python benchmarks/simulation.py --three-way [--samples N] [--drake both|pads|hand]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import grasp_planner as gp  # noqa: E402
from grasp_planner.mechanics.limit_surface import MODELS  # noqa: E402
from grasp_planner.sim import DEXGRASPBENCH_SPIN, SimOptions, held, simulate  # noqa: E402


def _row(counts: dict[str, int]) -> str:
    return (f"{counts['both']:4d} {counts['predicted_only']:4d} {counts['observed_only']:4d} "
            f"{counts['neither']:4d}")


def run_example(path: Path, samples: int, cone: str) -> dict:
    report = gp.plan(None, path, disturbances=False)
    scene = gp.load_scene(path)
    grasp = gp.build_grasp(None, scene)
    forces = np.concatenate([np.asarray(c.force) for c in report.contacts])
    out = {}
    for name, spin in (("matched", None), ("0.02", DEXGRASPBENCH_SPIN)):
        t0 = time.perf_counter()
        result = simulate(grasp, forces, samples=samples,
                          options=SimOptions(cone=cone, spin=spin))
        out[name] = (result, time.perf_counter() - t0)
    return {"report": report, **out}


#: the three-way table's grasps: (label, object file)
THREE_WAY = (("ball", ROOT / "robots" / "allegro_sphere.yaml"),
             ("cylinder", ROOT / "robots" / "allegro_cylinder.yaml"),
             ("box", ROOT / "robots" / "allegro_box.yaml"),
             ("mesh (hex prism)", ROOT / "benchmarks" / "data" / "hex_prism_grasp.yaml"))


def _counts(result, n: int) -> str:
    """held / gross slip / onset counts and the linear model's gross-slip agreement (``n``
    disturbances; none run when the hold failed)."""
    d = result.disturbances
    if not result.disturbed:
        lost = [f for f, c in zip(result.frames, result.hold.in_contact, strict=True) if not c]
        return (f"fails the hold (contacts lost: {', '.join(lost) or 'none'}; drift "
                f"{result.hold.drift * 1e3:.1f} mm): 0/{n} run")
    agree = result.agreement("slip")["linear"]
    return (f"{sum(held(x.result) for x in d)}/{n} held, "
            f"{sum(bool(x.result.slipping().any()) for x in d)} gross, "
            f"{sum(bool(result.onset(x).any()) for x in d)} onset; "
            f"linear agrees {agree['both'] + agree['neither']}/{n}")


def three_way(samples: int, drake: str = "both") -> int:
    """The planner vs MuJoCo (matched, 0.02 m) vs Drake table (module docstring);
    ``drake``: Drake's columns to run, ``pads`` (pads only), ``hand`` (the whole hand
    colliding) or ``both``."""
    from grasp_planner.mechanics import slip
    from grasp_planner.mechanics.pad import at_forces
    from grasp_planner.mechanics.stiffness import force_sensitivity
    from grasp_planner.sim import disturbance_set
    from grasp_planner.sim.drake import DrakeOptions
    from grasp_planner.sim.drake import simulate as drake_simulate
    from grasp_planner.sim.scene import GEOM_SHAPES

    rows = []
    for label, path in THREE_WAY:
        planned = gp.plan(None, path)  # with the file's disturbances: the robust level
        robust = planned.level_values()["robust"]
        scene = gp.load_scene(path)
        grasp = gp.build_grasp(None, scene)
        forces = np.concatenate([np.asarray(c.force) for c in planned.contacts])
        cells, times = [], []
        for spin in (None, DEXGRASPBENCH_SPIN):  # matched, DexGraspBench
            if scene.object.shape.kind not in GEOM_SHAPES:
                cells.append("n/a (no MuJoCo geom for a mesh)")
                times.append(float("nan"))
                continue
            t0 = time.perf_counter()
            r = simulate(grasp, forces, samples=samples, options=SimOptions(spin=spin))
            times.append((time.perf_counter() - t0) / (len(r.disturbances) + 3))
            cells.append(_counts(r, len(r.disturbances)))
        labels, wrenches = disturbance_set(grasp, samples)
        for hand in (False, True):  # pads only (as MuJoCo), and the whole hand colliding
            if drake != "both" and hand != (drake == "hand"):
                cells.append(f"not run (--drake {drake})")
                times.append(float("nan"))
                continue
            t0 = time.perf_counter()
            r = drake_simulate(grasp, forces, samples=samples,
                               options=DrakeOptions(hand_collision=hand))
            # a hold that fails runs no disturbance: the hold counts as 3
            times.append((time.perf_counter() - t0) / (len(r.disturbances) + 3))
            cells.append(_counts(r, len(wrenches)))
        # the prediction, α ≥ 1 under f + S δw with the linear model, on the same wrenches
        S = force_sensitivity(at_forces(grasp, forces))
        alpha = slip.alpha(forces[None, :] + wrenches @ S.T, grasp.contacts, model="linear")
        predicted = int(np.sum(np.any(alpha >= 1.0, axis=1)))
        level = {True: "robust", False: "not robust", None: "not evaluated"}[robust.value] \
            + f" ({robust.reason})"
        rows.append((label, len(wrenches), level, predicted, *cells, times))
        print(f"\n== {label} ({path.name}): {len(wrenches)} disturbances; planner: "
              f"{level}; linear α ≥ 1 predicted on {predicted}")
        for name, cell in zip(("MuJoCo matched", "MuJoCo 0.02 m", "Drake pads",
                               "Drake whole hand"), cells, strict=True):
            print(f"   {name:15s} {cell}")
        print("   s per disturbance (the hold counts as 3): "
              + ", ".join(f"{t:.2f}" for t in times), flush=True)
    print("\n| object | trials | planner (robust level) | predicted slip (linear) | MuJoCo "
          "matched μ_spin | MuJoCo 0.02 m | Drake, pads only | Drake, whole hand collides | "
          "s/trial (MuJoCo ×2, Drake ×2) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, n, level, predicted, *cells, times in rows:
        print(f"| {label} | {n} | {level} | {predicted}/{n} | " + " | ".join(cells)
              + f" | {', '.join(f'{t:.2f}' for t in times)} |")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--cone", choices=("elliptic", "pyramidal"), default="elliptic")
    parser.add_argument("--three-way", action="store_true",
                        help="planner vs MuJoCo vs Drake (needs pip install drake)")
    parser.add_argument("--drake", choices=("both", "pads", "hand"), default="both",
                        help="with --three-way: Drake's columns, pads only, the whole hand "
                             "colliding, or both")
    args = parser.parse_args(argv)
    if args.three_way:
        return three_way(args.samples, drake=args.drake)
    totals: dict[str, dict[str, dict[str, int]]] = {}
    for path in sorted((ROOT / "robots").glob("*.yaml")):
        data = run_example(path, args.samples, args.cone)
        report = data["report"]
        result, seconds = data["matched"]
        fixed, _ = data["0.02"]
        n = len(result.disturbances)
        print(f"\n== {path.name}: {report.object} held by {report.robot} (plan: "
              f"{report.status}, max alpha {report.max_alpha:.3f}); {n} disturbances, "
              f"{seconds:.1f} s simulated+measured")
        err, err_n = np.max(result.force_error()), np.max(result.force_error(False))
        fn = ", ".join(f"{v:.3g}" for v in result.planned[:, 2])
        print(f"hold 2 s: {'holds' if result.holds else 'DROPS'}, force error <= {err_n:.3f} N"
              f" (<= {100 * err:.1f} % of the contact's f_n; planned f_n {fn} N), drift "
              f"{result.hold.drift * 1e3:.3f} mm, rotation {result.hold.rotation:.4f} rad")
        if result.on_cone():
            print(f"on MuJoCo's cone without disturbance: {', '.join(result.on_cone())}")
        mus = ", ".join(f"{p.mu_spin * 1e3:.2f}" for p in result.params)
        print(f"mu_spin matched [mm]: {mus}")
        print(f"{'':8s} {'onset: both pred obs none':>26s}   {'gross: both pred obs none':>26s}")
        onset, gross = result.agreement("onset"), result.agreement("slip")
        for model in MODELS:
            print(f"{model:8s} {_row(onset[model]):>26s}   {_row(gross[model]):>26s}")
            for kind, table in (("onset", onset), ("gross", gross)):
                acc = totals.setdefault(kind, {}).setdefault(
                    model, {"both": 0, "predicted_only": 0, "observed_only": 0, "neither": 0})
                for key, value in table[model].items():
                    acc[key] += value
        fc = result.force_change_error()
        if fc["disturbances"]:
            print(f"force change S δw vs MuJoCo over the {fc['disturbances']} disturbances "
                  "without slip onset, relative error: "
                  + ", ".join(f"{k} {fc[k]:.2f}" for k in ("f_l", "f_m", "f_n", "m_n")))
        for label, r in (("matched", result), ("0.02 m", fixed)):
            held_all = np.mean([held(d.result) for d in r.disturbances])
            gross_all = np.mean([d.result.slipping().any() for d in r.disturbances])
            print(f"mu_spin {label:8s}: six-direction success {r.six_direction_success():.2f}, "
                  f"held {held_all:.2f} of all, gross slip in {gross_all:.2f}")
    print("\n== all examples")
    for kind, table in totals.items():
        for model, c in table.items():
            total = sum(c.values())
            print(f"{kind:5s} {model:8s} {_row(c)}  agree {(c['both'] + c['neither']) / total:.2f}"
                  f"  (predicted safe, observed slip: {c['observed_only']})")
    try:
        from grasp_planner import search_grasps  # type: ignore[attr-defined]  # noqa: F401
    except ImportError:
        print("\nsynthesised grasps: grasp_planner.search_grasps is not available; not included")
    return 0


if __name__ == "__main__":
    sys.exit(main())
