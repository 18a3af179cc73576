"""Force-optimiser speed: one-shot calls on fresh grasps, warm re-solves, and their baselines.

Usage: ``python benchmarks/solver_speed.py [--repeats N] [--cvxpy-repeats N] [--block N]
[--quick] [--example robots/NAME.yaml] [--model linear|ellipse|exact|box]``

On the Allegro example (robots/allegro_sphere.yaml: 4 soft Hertz contacts, m = 16, joint
torque limits; a synthetic 4-contact sphere grasp if it cannot be loaded; or the object
file of ``--example``), under the linear model (or ``--model``), every call gets
a *fresh grasp*: the example with its contacts moved by a few millimetres, its normals
tilted, its Jacobian and load perturbed — same contact layout, new G, J and w_ext. Rows,
each the median CPU time of one call (``time.process_time``; the machine is shared, so
CPU time, medians, and the variants interleaved: ``--block`` calls of each in turn, 5 by
default, on consecutive fresh grasps as a planner's loop makes them, the fewer cvxpy calls
spread evenly over the rounds; ``--block 1`` alternates call by call, which charges each
call with the caches the previous variant left, a cvxpy build's (15–190 ms) among them):

- one-shot, layout seen:  ``optimize_forces(grasp)`` (the program kept for the layout; only
  the new grasp's numbers are written into it and, as a data update, into its kept
  Clarabel solver);
- one-shot, new layout:   ``optimize_forces(grasp, cache=False)`` (matrices and solver
  built from nothing, as for a layout never seen);
- warm, same grasp:       ``ForceOptimizer.solve(w_ext)`` (a new load only);
- cvxpy rebuild:          the cvxpy backend building its problem on every call (and, in the
  default max_margin section, the constant-A program's rebuild, that target's baseline);
- bare Clarabel:          the Clarabel calls alone on the prebuilt matrices of the
  conservative program of the same grasp (solver construction, data updates and solves;
  no checks, no Python between solves beyond the Dinkelbach λ and D): the floor any
  wrapper can reach, measured in every section;

for max_margin and min_alpha, soft="conservative" (A frozen at f_min: constant-A
programs) and the default soft="refine". The targets (not asserted anywhere) are printed
beside the measured ratios. Then the clarabel times for synthetic sphere grasps with 2 to
20 soft contacts.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
import zlib
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from grasp_planner.io.reference_grasps import sphere_grasp  # noqa: E402
from grasp_planner.mechanics.grasp import Grasp  # noqa: E402
from grasp_planner.optimize import ForceOptimizer, optimize_forces  # noqa: E402


def load_example(path: Path = ROOT / "robots" / "allegro_sphere.yaml") -> tuple[Grasp, str]:
    """The grasp of an object file (the Allegro ball), or a synthetic stand-in if it cannot
    be built."""
    path = path.resolve()
    try:
        from grasp_planner.analysis.kinematics import build_grasp

        return build_grasp(None, path), f"Allegro example ({path.relative_to(ROOT)})"
    except Exception as exc:  # any failure: say so and fall back
        return sphere_grasp(4, radius=0.045, mass=0.12), (
            f"synthetic 4-contact sphere grasp (Allegro example unavailable: {exc})")


def fresh_grasps(grasp: Grasp, n: int, seed: int = 0) -> list[Grasp]:
    """n grasps of ``grasp``'s layout: contacts moved ~3 mm, normals tilted, J and load changed."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        normals = np.array([c.normal for c in grasp.contacts])
        normals = normals + 0.1 * rng.normal(size=normals.shape)
        positions = np.array([c.position for c in grasp.contacts])
        positions = positions + 0.003 * rng.normal(size=positions.shape)
        w = grasp.w_ext + np.concatenate([rng.normal(scale=0.2, size=3),
                                          rng.normal(scale=0.005, size=3)])
        J = None if grasp.J is None else grasp.J * (1.0 + 0.05 * rng.normal(size=grasp.J.shape))
        out.append(Grasp.from_contacts(positions, normals, grasp.models, grasp.com, w, J=J,
                                       limits=grasp.limits,
                                       frames=[c.frame for c in grasp.contacts]))
    return out


def bare_clarabel(grasp: Grasp, objective: str, model: str = "linear"):
    """A call doing only the Clarabel work of the conservative program(s) of ``grasp``.

    max_margin: construct the solver, solve once. min_alpha: the normalised Dinkelbach
    loop (the optimiser's rule: stop at −t ≤ 10 tol max(1, λ) or when λ improves by less
    than that), each step a partial data update of the a, b entries, its τ column in the
    optimiser's unit. The optimiser's settings for these programs; the matrices are built
    beforehand (not timed). A call returns its cone solves and IPM iterations.
    """
    import clarabel

    from grasp_planner.numerics.conic import CscMatrix
    from grasp_planner.optimize.clarabel_backend import ClarabelStep, clarabel_cones
    from grasp_planner.optimize.dinkelbach import tau_column  # the optimiser's τ unit
    from grasp_planner.optimize.entries import KINDS
    from grasp_planner.optimize.problem import assemble
    from grasp_planner.optimize.spec import initial_parameters, make_spec

    spec = make_spec(grasp, model, objective)
    first = initial_parameters(spec)
    problem = assemble(spec, first, grasp.w_ext)
    # as lists, as the optimiser hands them over (Clarabel reads arrays element by element)
    n, csc = problem.layout.n, problem.csc
    P = CscMatrix([], [], [0] * (n + 1), (n, n))
    A = CscMatrix(csc.data.tolist(), csc.indices.tolist(), csc.indptr.tolist(), csc.shape)
    q, b, cones = problem.q.tolist(), problem.b.tolist(), clarabel_cones(problem.cones)
    settings = ClarabelStep(problem).settings
    # a Dinkelbach step rewrites the entries that hold a or b, and the b rows with a term
    # in a or b (each row's constant part plus all its terms), from the program's slots
    s = problem.slots
    stack = np.zeros((len(KINDS),) + first.A.shape)  # parameter kinds, as the slots number them
    for key in ("A", "theta", "finv", "ybar"):
        stack[KINDS[key]] = getattr(first, key)
    ab = s.entry_kind <= KINDS["b"]
    pos, kind, j, i, coef = (x[ab] for x in (s.entry_pos, s.entry_kind, s.entry_j, s.entry_i,
                                             s.entry_coef))
    rows = np.unique(s.term_row[s.term_kind <= KINDS["b"]])
    in_rows = np.isin(s.term_row, rows)
    local = np.searchsorted(rows, s.term_row[in_rows])
    bkind, bj, bi, bcoef = (x[in_rows] for x in (s.term_kind, s.term_j, s.term_i,
                                                 s.term_coef))
    const = s.b_const[rows]
    pos_list, rows_list = pos.tolist(), rows.tolist()
    fslice, tau = problem.layout.forces, problem.layout.tau

    def call():
        solver = clarabel.DefaultSolver(P, q, A, b, cones, settings)
        sol = solver.solve()
        solves, iterations = 1, sol.iterations
        if objective == "max_margin":
            return SimpleNamespace(cone_solves=solves, iterations=iterations)
        f = np.asarray(sol.x)[fslice]
        lam = float(np.max(spec.model_alpha(f, first)))
        for _ in range(50):
            column, unit = tau_column(np.maximum(spec.capacity(f), 1e-12), spec.force_unit)
            stack[KINDS["a"]], stack[KINDS["b"]] = lam, column
            solver.update(A=(pos_list, (coef * stack[kind, j, i]).tolist()),
                          b=(rows_list, (const + np.bincount(local, bcoef * stack[bkind, bj, bi],
                                                             minlength=len(rows))).tolist()))
            sol = solver.solve()
            solves, iterations = solves + 1, iterations + sol.iterations
            f_new, t = np.asarray(sol.x)[fslice], float(sol.x[tau]) / unit
            lam_new = float(np.max(spec.model_alpha(f_new, first)))
            progress = lam - lam_new
            if lam_new < lam:
                f, lam = f_new, lam_new
            if -t <= 1e-8 * max(1.0, lam) or progress <= 1e-8 * max(1.0, lam):
                break
        return SimpleNamespace(cone_solves=solves, iterations=iterations)
    return call


def measure(variants: dict, n: int, block: int = 5) -> dict[str, tuple[float, float, float]]:
    """Interleaved in blocks: n calls in ⌈n / block⌉ rounds, in each round every variant's
    share of its calls in turn (``block`` calls, or about n / rounds when ``block`` does not
    divide n); a variant with fewer calls (cvxpy) has them spread evenly over the rounds, so
    that every figure samples the same stretch of time on a shared machine (median ms,
    solves, IPM iterations per variant)."""
    times: dict[str, list] = {k: [] for k in variants}
    solves: dict[str, list] = {k: [] for k in variants}
    iters: dict[str, list] = {k: [] for k in variants}
    rounds = -(-n // block)
    for r in range(rounds):
        for name, (calls, limit) in variants.items():
            limit = min(limit, n)
            for k in range(r * limit // rounds, (r + 1) * limit // rounds):
                start = time.process_time()
                out = calls(k)
                times[name].append(time.process_time() - start)
                solves[name].append(out.cone_solves)
                iters[name].append(out.iterations)
    return {k: (statistics.median(times[k]) * 1e3, statistics.median(solves[k]),
                statistics.median(iters[k])) for k in variants if times[k]}


def compare(grasp: Grasp, objective: str, soft: str, repeats: int, cvxpy_repeats: int,
            model: str = "linear", block: int = 5):
    # (a seed that is the same in every run: str hashes are salted per process)
    grasps = fresh_grasps(grasp, repeats, seed=zlib.crc32(f"{objective}/{soft}".encode()) % 1000)
    loads = [g.w_ext for g in grasps]
    optimize_forces(grasp, model, objective, soft=soft)  # the layout is now "seen"
    opt = ForceOptimizer(grasp, model, objective, soft=soft)
    opt.solve()
    variants = {
        "one-shot, layout seen": (
            lambda k: optimize_forces(grasps[k], model, objective, soft=soft), repeats),
        "one-shot, new layout": (
            lambda k: optimize_forces(grasps[k], model, objective, soft=soft, cache=False),
            repeats),
        "warm, same grasp": (lambda k: opt.solve(loads[k]), repeats),
        "cvxpy rebuild": (
            lambda k: optimize_forces(grasps[k], model, objective, "cvxpy", soft=soft,
                                      parametrize=False), cvxpy_repeats),
    }
    if soft == "refine" and objective == "max_margin":  # the default call's target baseline
        variants["cvxpy rebuild, const A"] = (
            lambda k: optimize_forces(grasps[k], model, objective, "cvxpy",
                                      soft="conservative", parametrize=False), cvxpy_repeats)
    # the conservative program's Clarabel work, in every section: a target's ratio is then
    # of two figures measured in the same loop
    bare = [bare_clarabel(g, objective, model) for g in grasps]
    variants["bare Clarabel"] = (lambda k: bare[k](), repeats)
    return measure(variants, repeats, block)


def print_rows(title: str, rows: dict) -> None:
    print(f"\n{title} (median CPU time per call)")
    for name, (ms, solves, iters) in rows.items():
        extra = f"  {iters:5.0f} IPM iterations" if iters else ""
        print(f"  {name:23s} {ms:8.3f} ms  {solves:4.0f} solves{extra}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=60, help="calls per clarabel figure")
    parser.add_argument("--cvxpy-repeats", type=int, default=24, help="calls per cvxpy figure")
    parser.add_argument("--block", type=int, default=5,
                        help="calls of each variant in turn (1: alternate call by call)")
    parser.add_argument("--quick", action="store_true", help="fewer calls and contact counts")
    parser.add_argument("--example", type=Path, default=ROOT / "robots" / "allegro_sphere.yaml",
                        help="object file of the grasp (default: the Allegro ball)")
    parser.add_argument("--model", default="linear", help="limit-surface model (default linear)")
    args = parser.parse_args(argv)
    repeats, cvxpy_repeats = (12, 4) if args.quick else (args.repeats, args.cvxpy_repeats)
    if args.block < 1:
        parser.error("--block: must be >= 1")
    grasp, label = load_example(args.example)
    model = args.model
    load = os.getloadavg()
    print(f"grasp: {label}: {len(grasp.contacts)} contacts "
          f"({', '.join(sorted({c.model.name for c in grasp.contacts}))}), m = {grasp.m}, "
          f"joint torque limits: {'yes' if grasp.limits.joint_torque is not None else 'no'}")
    print(f"machine: {os.cpu_count()} cores, load average {load[0]:.1f} / {load[1]:.1f} / "
          f"{load[2]:.1f} (1 / 5 / 15 min) at the start")
    optimize_forces(grasp, backend="cvxpy")  # import and first-call costs stay out
    results = {}
    for soft in ("conservative", "refine"):
        for objective in ("max_margin", "min_alpha"):
            rows = compare(grasp, objective, soft, repeats, cvxpy_repeats, model, args.block)
            results[objective, soft] = rows
            print_rows(f"{objective}, soft={soft}, {model} model, a fresh grasp per call", rows)

    mm_c = results["max_margin", "conservative"]
    mm_r, ma_r = results["max_margin", "refine"], results["min_alpha", "refine"]
    rebuild = mm_c["cvxpy rebuild"][0]  # the constant-A max_margin program, rebuilt by cvxpy
    print(f"\ntargets (measured in this run, variants in blocks of {args.block} calls; "
          "not asserted):")
    print(f"  max_margin constant-A, layout seen: cvxpy rebuild / one-shot = "
          f"{rebuild / mm_c['one-shot, layout seen'][0]:6.1f}x   (target >= 50x)")
    print(f"  max_margin default (refine), layout seen: cvxpy rebuild (constant-A) / one-shot = "
          f"{mm_r['cvxpy rebuild, const A'][0] / mm_r['one-shot, layout seen'][0]:6.1f}x   "
          f"(target >= 20x)")
    print(f"  min_alpha default (refine), layout seen: one-shot / bare Clarabel conservative "
          f"Dinkelbach = {ma_r['one-shot, layout seen'][0] / ma_r['bare Clarabel'][0]:5.2f}x"
          f"   (target <= 2x)")
    print(f"  max_margin constant-A, new layout: cvxpy rebuild / one-shot = "
          f"{rebuild / mm_c['one-shot, new layout'][0]:6.1f}x   (target >= 15x; bare Clarabel "
          f"{rebuild / mm_c['bare Clarabel'][0]:.1f}x)")
    load = os.getloadavg()
    print(f"load average at the end {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}")

    counts = (2, 3, 4, 6, 8, 12, 16, 20) if not args.quick else (2, 4, 8, 20)
    print("\ntime vs number of contacts (synthetic sphere, soft Hertz contacts, linear model, "
          "soft=refine, median CPU ms per call):")
    print("   n   m  objective   one-shot seen  one-shot new  warm   solves")
    for n in counts:
        base = sphere_grasp(n, radius=0.04, mass=0.1)
        grasps = fresh_grasps(base, max(5, repeats // 4), seed=n)
        for objective in ("max_margin", "min_alpha"):
            optimize_forces(base, "linear", objective)
            opt = ForceOptimizer(base, "linear", objective)
            opt.solve()
            rows = measure({
                "seen": (lambda k, o=objective, gs=grasps: optimize_forces(gs[k], "linear", o),
                         99),
                "new": (lambda k, o=objective, gs=grasps: optimize_forces(gs[k], "linear", o,
                                                                          cache=False), 99),
                "warm": (lambda k, opt=opt, gs=grasps: opt.solve(gs[k].w_ext), 99)},
                len(grasps), args.block)
            print(f"  {n:2d}  {base.m:2d}  {objective:10s} {rows['seen'][0]:12.3f} "
                  f"{rows['new'][0]:13.3f} {rows['warm'][0]:6.3f}  {rows['seen'][1]:5.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
