"""Accuracy over force scales: the optimum of a grasp with every force quantity × s.

Usage: ``python benchmarks/force_scale.py [--grasps N] [--backend clarabel|cvxpy]``

Random grasps of point contacts and very soft pads (``reference_grasps.random_grasp``:
loads 0.3–3 N, f_max 8–20 N, a third with joint-torque limits), each optimised under the
linear, ellipse and box models for min_alpha, max_margin and min_force, and again after
:func:`~grasp_planner.io.reference_grasps.force_scaled`
(load and limits × s). The optimum must be the
same α (min_alpha) or s times the margin / Σ f_n; printed per s: the worst relative
error per objective over the cases with an optimum at s = 1, how many were not
``optimal`` at s, and why. The docs' "Force range" paragraph (docs/conventions.md) quotes
this script.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from grasp_planner.io.reference_grasps import force_scaled, random_grasp  # noqa: E402
from grasp_planner.optimize import optimize_forces  # noqa: E402

SCALES = (1e-3, 1e-2, 1e-1, 1e3, 1e4, 1e5)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grasps", type=int, default=15, help="random grasps (seeds 0..N-1)")
    parser.add_argument("--backend", default="clarabel", help="clarabel (default) or cvxpy")
    args = parser.parse_args(argv)
    objectives = ("min_alpha", "max_margin", "min_force")
    worst = {(s, o): 0.0 for s in SCALES for o in objectives}
    failed: dict[float, list[str]] = {s: [] for s in SCALES}
    cases = 0
    for seed in range(args.grasps):
        rng = np.random.default_rng(seed)
        kinds = [str(k) for k in rng.choice(["point", "very_soft"], int(rng.integers(3, 7)))]
        g = random_grasp(rng, kinds=kinds, torque_limits=seed % 3 == 0)
        for model in ("linear", "ellipse", "box"):
            for objective in objectives:
                ref = optimize_forces(g, model, objective, args.backend, cache=False)
                if ref.status != "optimal":
                    continue
                cases += 1
                for s in SCALES:
                    sol = optimize_forces(force_scaled(g, s), model, objective, args.backend,
                                          cache=False)
                    if sol.status != "optimal":
                        failed[s].append(f"grasp {seed}, {model}, {objective}: {sol.status} "
                                         f"({sol.reason[:70]})")
                        continue
                    expected = ref.objective_value * (1.0 if objective == "min_alpha" else s)
                    error = abs(sol.objective_value - expected) / abs(expected)
                    worst[s, objective] = max(worst[s, objective], error)
    print(f"{args.grasps} grasps, {cases} cases with an optimum at s = 1 ({args.backend}); "
          "worst relative error of the optimum per objective, and the cases not optimal")
    print(f"       s {''.join(f'{o:>12s}' for o in objectives)}   not optimal")
    for s in SCALES:
        print(f"  {s:6.0e} {''.join(f'{worst[s, o]:12.2e}' for o in objectives)}   "
              f"{len(failed[s]):11d}")
    for s in SCALES:
        for line in failed[s]:
            print(f"  s = {s:g}: {line}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
