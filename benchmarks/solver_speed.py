"""Force-optimiser speed: the Clarabel backend against cvxpy, and time against contact count.

Usage: ``python benchmarks/solver_speed.py [--repeats N] [--quick]``

For the Allegro example (robots/allegro_sphere.yaml; a synthetic 4-contact sphere grasp
if it cannot be loaded) and the objectives max_margin and min_alpha, the median
wall-clock time of one call (the whole answer: every Dinkelbach step and soft-contact
refinement round) with a random load each time, for

- clarabel fresh:  ``optimize_forces`` (build the matrices and the solver, then solve);
- clarabel warm:   ``ForceOptimizer.solve(w_ext)`` (data update of b, solver kept);
- cvxpy DPP:       the cvxpy backend with w_ext and the parameters as ``cp.Parameter``,
                   canonicalised once, re-solved;
- cvxpy rebuild:   the cvxpy backend building the problem on every call;

each with soft="conservative" (max_margin: one convex program per call) and the default
soft="refine"; then the ratios per convex solve side by side, and the clarabel times
for synthetic sphere grasps with 2 to 20 soft contacts. Prints figures only: nothing
here asserts a speed.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from grasp_planner.grasp import Grasp  # noqa: E402
from grasp_planner.optimize import ForceOptimizer, optimize_forces  # noqa: E402
from grasp_planner.problems import sphere_grasp  # noqa: E402


def load_example() -> tuple[Grasp, str]:
    """The Allegro sphere grasp, or a synthetic stand-in if it cannot be built."""
    path = ROOT / "robots" / "allegro_sphere.yaml"
    try:
        from grasp_planner.kinematics import build_grasp

        return build_grasp(None, path), f"Allegro example ({path.relative_to(ROOT)})"
    except Exception as exc:  # any failure: say so and fall back
        return sphere_grasp(4, radius=0.045, mass=0.12), (
            f"synthetic 4-contact sphere grasp (Allegro example unavailable: {exc})")


def loads(grasp: Grasp, n: int, seed: int = 0) -> np.ndarray:
    """n loads (n, 6): the grasp's w_ext plus a random 0.2 N / 0.005 N·m disturbance."""
    rng = np.random.default_rng(seed)
    return grasp.w_ext + np.hstack([rng.normal(scale=0.2, size=(n, 3)),
                                    rng.normal(scale=0.005, size=(n, 3))])


def with_load(grasp: Grasp, w) -> Grasp:
    return Grasp.from_contacts([c.position for c in grasp.contacts],
                               [c.normal for c in grasp.contacts], grasp.models, grasp.com, w,
                               J=grasp.J, limits=grasp.limits, frames=[c.frame for c in
                                                                       grasp.contacts])


def median_time(calls) -> tuple[float, float, int]:
    """(median seconds per call, median convex solves per call, feasible count)."""
    times, solves, ok = [], [], 0
    for call in calls:
        start = time.perf_counter()
        sol = call()
        times.append(time.perf_counter() - start)
        solves.append(sol.outer_iterations)
        ok += sol.feasible
    return statistics.median(times), statistics.median(solves), ok


def compare(grasp: Grasp, objective: str, soft: str, repeats: int,
            cvxpy_repeats: int) -> dict[str, tuple]:
    W = loads(grasp, repeats)
    grasps = [with_load(grasp, w) for w in W]  # built before timing: not part of a solve
    options = {"soft": soft}
    out = {}
    out["clarabel fresh"] = median_time(
        (lambda g=g: optimize_forces(g, "linear", objective, **options)) for g in grasps)
    opt = ForceOptimizer(grasp, "linear", objective, **options)
    opt.solve()  # the first call builds the solver
    out["clarabel warm"] = median_time((lambda w=w: opt.solve(w)) for w in W)
    dpp = ForceOptimizer(grasp, "linear", objective, "cvxpy", parametrize=True, **options)
    dpp.solve()  # canonicalisation happens once, here
    out["cvxpy DPP"] = median_time((lambda w=w: dpp.solve(w)) for w in W[:cvxpy_repeats])
    out["cvxpy rebuild"] = median_time(
        (lambda g=g: optimize_forces(g, "linear", objective, "cvxpy", parametrize=False,
                                     **options)) for g in grasps[:cvxpy_repeats])
    return out


def print_comparison(title: str, result: dict[str, tuple]) -> None:
    print(f"\n{title}, median per call:")
    per_solve = {k: t / max(s, 1) for k, (t, s, _) in result.items()}
    for name, (t, solves, ok) in result.items():
        print(f"  {name:15s} {t * 1e3:9.3f} ms/call  {solves:4.0f} solves/call  "
              f"{per_solve[name] * 1e3:7.3f} ms/solve   (holds {ok})")
    fresh, warm = per_solve["clarabel fresh"], per_solve["clarabel warm"]
    dpp, rebuild = per_solve["cvxpy DPP"], per_solve["cvxpy rebuild"]
    print(f"  per solve: cvxpy rebuild / clarabel fresh = {rebuild / fresh:6.1f}x, "
          f"/ clarabel warm = {rebuild / warm:6.1f}x (target >= 50x)")
    print(f"             cvxpy DPP / clarabel warm = {dpp / warm:6.1f}x (target >= 8x), "
          f"/ clarabel fresh = {dpp / fresh:6.1f}x")


def scaling(counts, repeats: int) -> None:
    print("\ntime vs number of contacts (synthetic sphere, soft Hertz contacts, linear model, "
          "clarabel, soft=refine):")
    print("   n   m  objective   fresh [ms]  warm [ms]  solves/call  warm ms/solve  holds")
    for n in counts:
        grasp = sphere_grasp(n, radius=0.04, mass=0.1)
        W = loads(grasp, repeats, seed=n)
        grasps = [with_load(grasp, w) for w in W]
        for objective in ("max_margin", "min_alpha"):
            fresh = median_time(partial(optimize_forces, g, "linear", objective) for g in grasps)
            opt = ForceOptimizer(grasp, "linear", objective)
            opt.solve()
            warm = median_time(partial(opt.solve, w) for w in W)
            print(f"  {n:2d}  {grasp.m:2d}  {objective:10s} {fresh[0] * 1e3:10.3f} "
                  f"{warm[0] * 1e3:10.3f}  {warm[1]:11.0f}  {warm[0] / warm[1] * 1e3:13.3f}  "
                  f"{warm[2]:3d}/{repeats}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=60, help="calls per clarabel figure")
    parser.add_argument("--cvxpy-repeats", type=int, default=20, help="calls per cvxpy figure")
    parser.add_argument("--quick", action="store_true", help="fewer calls and contact counts")
    args = parser.parse_args(argv)
    repeats, cvxpy_repeats = (10, 5) if args.quick else (args.repeats, args.cvxpy_repeats)
    grasp, label = load_example()
    print(f"grasp: {label}: {len(grasp.contacts)} contacts "
          f"({', '.join(sorted({c.model.name for c in grasp.contacts}))}), m = {grasp.m}, "
          f"joint torque limits: {'yes' if grasp.limits.joint_torque is not None else 'no'}")
    optimize_forces(grasp)  # import and first-call costs stay out of the figures
    optimize_forces(grasp, backend="cvxpy")
    print("optimum at the example's own load (linear model, soft=refine), both backends:")
    for objective in ("min_alpha", "max_margin", "min_force"):
        a, b = (optimize_forces(grasp, "linear", objective, backend)
                for backend in ("clarabel", "cvxpy"))
        va, vb = a.objective_value, b.objective_value
        print(f"  {objective:10s} objective {va:.9g} (cvxpy {vb:.9g}, rel. diff "
              f"{abs(va - vb) / max(1.0, abs(vb)):.1e})   max alpha {a.max_alpha:.6f}   "
              f"min margin {np.min(a.margin):.6f} N")
    # soft="conservative": max_margin is one convex program per call (the backends' own
    # speed); soft="refine" (the default) adds the refinement rounds a planner pays for
    for soft in ("conservative", "refine"):
        for objective in ("max_margin", "min_alpha"):
            title = f"{objective}, soft={soft} (linear model)"
            print_comparison(title, compare(grasp, objective, soft, repeats, cvxpy_repeats))
    counts = (2, 3, 4, 6, 8, 12, 16, 20) if not args.quick else (2, 4, 8, 20)
    scaling(counts, max(5, repeats // 4))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
