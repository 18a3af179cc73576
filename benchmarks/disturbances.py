"""Monte Carlo over random disturbance wrenches on the bundled examples.

For each example (robots/*.yaml that load, plus a synthetic four-finger grasp) and each
force objective: nominal forces from grasp_planner.optimize.optimize_forces (or, if that
is not importable, a least-squares squeeze: f = f₀ − G⁺(G f₀ + w_ext)), then

- per limit-surface model (box / ellipse / linear / exact): slip fraction and the
  distribution of the per-sample worst α, with the forces optimised under that model
  and with the linear-model forces judged by every model;
- rigid (δf = −G⁺ δw) against compliant (δf = −K Gᵀ K_g⁻¹ δw) force changes, the pads'
  stiffness evaluated at each set of nominal forces (grasp_planner.mechanics.pad.at_forces);
- before/after the stiffness redistribution (per finger and per joint);
- timings, including 10⁶ disturbances × 4 contacts.

    python benchmarks/disturbances.py [--samples N] [--figure PATH] [--objective a,b]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from grasp_planner.analysis.disturbances import (  # noqa: E402
    evaluate_disturbances,
    rigid_sensitivity,
    sample_wrenches,
)
from grasp_planner.analysis.redistribute import redistribute  # noqa: E402
from grasp_planner.errors import GraspPlannerError  # noqa: E402
from grasp_planner.mechanics.contact import SoftContact  # noqa: E402
from grasp_planner.mechanics.friction import Coulomb  # noqa: E402
from grasp_planner.mechanics.grasp import Grasp, PadStiffness  # noqa: E402
from grasp_planner.mechanics.limit_surface import MODELS  # noqa: E402
from grasp_planner.mechanics.pad import at_forces  # noqa: E402
from grasp_planner.mechanics.slip import alpha  # noqa: E402
from grasp_planner.mechanics.stiffness import force_sensitivity  # noqa: E402

ORDER = ("box", "ellipse", "linear", "exact")


def synthetic_grasp():
    """A thumb opposing three fingers on a 70 mm ball (soft tips, μ 0.5 on the thumb, 0.9
    on the others), a random 4-joint Jacobian per finger, 2 N·m/rad joints, Hertz pads."""
    rng = np.random.default_rng(0)
    az = np.array([np.pi, 0.45, 0.0, -0.45])
    el = np.array([0.0, 0.35, 0.0, -0.35])
    V = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    J = np.zeros((16, 16))
    for i in range(4):
        block = rng.normal(size=(4, 4)) * np.array([0.05, 0.05, 0.05, 0.5])[:, None]
        J[4 * i:4 * i + 4, 4 * i:4 * i + 4] = block
    models = [SoftContact(Coulomb(mu)) for mu in (0.5, 0.9, 0.9, 0.9)]
    g = Grasp.from_contacts(0.035 * V, -V, models, [0, 0, 0], w_ext=[0, 0, -0.12 * 9.81, 0, 0, 0],
                            J=J, joint_stiffness=np.full(16, 2.0), name="synthetic",
                            pads=[PadStiffness(None, None, None, "model")] * 4)
    return g, (1.0, 0.03)


def load_examples(paths):
    from grasp_planner.analysis.kinematics import build_grasp
    from grasp_planner.io.object_file import load_scene

    out = []
    for p in paths:
        try:
            scene = load_scene(p)
            grasp = build_grasp(scene.robot or "allegro_right_hand", scene)
            d = scene.disturbances
            out.append((Path(p).stem, grasp, (d.force, d.torque)))
        except (GraspPlannerError, ImportError, NotImplementedError) as exc:
            print(f"# skipped {Path(p).name}: {exc}")
    return out


def nominal_forces(grasp, model, objective):
    """(forces or None, how they were obtained)."""
    try:
        from grasp_planner.optimize import optimize_forces
    except ImportError:
        f0 = np.zeros(grasp.m)
        f0[grasp.normal_index] = 3.0
        f = f0 - np.linalg.pinv(grasp.G) @ grasp.equilibrium_residual(f0)
        return f, "least-squares squeeze (optimize_forces not available)"
    sol = optimize_forces(grasp, model=model, objective=objective)
    if not sol.feasible:
        return None, f"optimize_forces({model}, {objective}): {sol.status} {sol.reason}"
    return sol.forces, f"optimize_forces({model}, {objective})"


def fmt_stats(st):
    return (f"{st.slip_fraction:8.4f} {st.alpha_p50:8.3g} {st.alpha_p95:8.3g} "
            f"{st.alpha_max:8.3g}  {st.worst_contact}")


HEAD = f"{'slip':>8} {'α p50':>8} {'α p95':>8} {'α max':>8}  worst contact"


def run_example(name, grasp, radii, objective, n, seed, histograms):
    F, T = radii
    W = sample_wrenches(F, T, n, seed)
    S_rigid = rigid_sensitivity(grasp)
    print(f"\n== {name} / {objective}: {len(grasp.contacts)} contacts, m={grasp.m}, "
          f"nv={grasp.J.shape[1] if grasp.J is not None else 0}; "
          f"disturbances |δF| ≤ {F:g} N, |δT| ≤ {T:g} N·m, N = {n}")

    forces_by_model = {}
    print(f"  forces optimised under each model, judged by that model (compliant δf)\n"
          f"  {'model':8} {'nom. α':>7} {HEAD}")
    for model in ORDER:
        f, how = nominal_forces(grasp, model, objective)
        if f is None:
            print(f"  {model:8} {how}")
            continue
        forces_by_model[model] = f
        held = at_forces(grasp, f)  # pad stiffness at these forces
        S = force_sensitivity(held)
        t = time.perf_counter()
        st = evaluate_disturbances(held, f, S, W, model)
        dt = time.perf_counter() - t
        nominal = float(np.max(alpha(f, grasp.contacts, model)))
        print(f"  {model:8} {nominal:7.3f} {fmt_stats(st)}   ({dt * 1e3:.0f} ms)")
    if "linear" not in forces_by_model:
        print("  no linear-model forces: skipping the rest")
        return
    f = forces_by_model["linear"]
    grasp = at_forces(grasp, f)
    S = force_sensitivity(grasp)
    print(f"  linear-model forces judged by every model (compliant δf)\n  {'model':8} {HEAD}")
    hist = {}
    for model in ORDER:
        st = evaluate_disturbances(grasp, f, S, W, model)
        hist[model] = st.worst_alpha
        print(f"  {model:8} {fmt_stats(st)}")
    histograms[(name, objective)] = hist
    print(f"  rigid (−G⁺δw) vs compliant (−K Gᵀ K_g⁻¹ δw), linear model\n  {'':9}{HEAD}")
    for label, sens in (("rigid", S_rigid), ("compliant", S)):
        print(f"  {label:9}{fmt_stats(evaluate_disturbances(grasp, f, sens, W))}")
    if grasp.J is None:
        return
    print("  stiffness redistribution (linear, band ±20 %, bounds 0.25–4, subsample 2000)")
    for per in ("finger", "joint"):
        for objective_r in ("max_alpha", "slip_fraction"):
            t = time.perf_counter()
            r = redistribute(grasp, f, W, per=per, objective=objective_r)
            dt = time.perf_counter() - t
            scale = ", ".join(f"{s:.2f}" for s in r.scale)
            print(f"  {per:6} {objective_r:13} slip {r.before.slip_fraction:.4f} → "
                  f"{r.after.slip_fraction:.4f}, α max {r.before.alpha_max:.3g} → "
                  f"{r.after.alpha_max:.3g}, α p95 {r.before.alpha_p95:.3g} → "
                  f"{r.after.alpha_p95:.3g}; K_g λ ∈ [{r.min_ratio:.3f}, {r.max_ratio:.3f}], "
                  f"log det {r.logdet_ratio:+.3f}; {dt:.2f} s")
            print(f"  {'':6} heuristic c = {r.optimizer['heuristic_factor']:.3f} "
                  f"(worst {r.worst_finger}), chosen {r.optimizer['chosen']}; scale [{scale}]"
                  + (f"\n  {'':6} note: {r.note}" if r.note else ""))


def numpy_worst_alpha(grasp, forces, S, W, model, chunk=8192):
    """The contact-major numpy formulation of the per-sample worst α (the baseline).

    Per chunk and contact the rows F = S_i δwᵀ + f_i (d_i, k), u = √(f_l² + f_m²),
    v = A(f_n)|m_n| and the library's gauge g(u, v) / f_max(f_n): no checks, no generality.
    """
    from grasp_planner.mechanics.slip import surface_of

    n, nc = len(W), len(grasp.contacts)
    worst = np.empty(n)
    surfaces = [surface_of(c.model, model) for c in grasp.contacts]
    for start in range(0, n, chunk):
        Wt = np.ascontiguousarray(W[start:start + chunk].T)
        a = np.empty((nc, Wt.shape[1]))
        for i, (c, sl) in enumerate(zip(grasp.contacts, grasp.slices, strict=True)):
            F = S[sl] @ Wt
            F += forces[sl, None]
            u, fn = np.sqrt(F[0] * F[0] + F[1] * F[1]), F[2]
            positive = fn > 0
            safe = np.where(positive, fn, 1.0)
            g = u if surfaces[i] is None else surfaces[i].gauge(
                u, c.model.torsion_shear_ratio(safe) * np.abs(F[3]))
            a[i] = np.where(positive, g / c.model.max_shear(safe), np.inf)
        worst[start:start + a.shape[1]] = a.max(axis=0)
    return worst


def timing(grasp, forces, radii, n=10**6, repeats=3):
    W = sample_wrenches(*radii, n, seed=1)
    grasp = at_forces(grasp, forces)
    S = force_sensitivity(grasp)
    nc = len(grasp.contacts)
    print(f"\n== timing: {n} disturbances × {nc} contacts ({grasp.name}), median CPU time "
          f"of {repeats}, library and the contact-major numpy baseline interleaved")
    for model in ORDER:
        lib, ref = [], []
        for _ in range(repeats):
            t = time.process_time()
            stats = evaluate_disturbances(grasp, forces, S, W, model)
            lib.append(time.process_time() - t)
            t = time.process_time()
            worst = numpy_worst_alpha(grasp, forces, S, W, model)
            ref.append(time.process_time() - t)
        assert np.allclose(stats.worst_alpha, worst, rtol=1e-12, atol=0.0)
        a, b = float(np.median(lib)), float(np.median(ref))
        print(f"  {model:8} {a:6.3f} s   {a / (n * nc) * 1e9:6.1f} ns per sample·contact; "
              f"numpy baseline {b:6.3f} s: {a / b:4.2f}x (target <= 1.5x)")
    times = []
    for k in range(repeats):
        t = time.process_time()
        sample_wrenches(*radii, n, seed=2 + k)
        times.append(time.process_time() - t)
    print(f"  sampling {n} wrenches: {float(np.median(times)):.3f} s")


def figure(histograms, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    keys = list(histograms)
    fig, axes = plt.subplots(len(keys), 1, figsize=(7, 2.6 * len(keys)), squeeze=False)
    for ax, key in zip(axes[:, 0], keys, strict=True):
        data = histograms[key]
        finite = np.concatenate([a[np.isfinite(a)] for a in data.values()])
        lo, hi = max(finite.min(), 1e-3), finite.max()
        bins = np.geomspace(lo, hi * 1.001, 80)
        for model, a in data.items():
            ax.hist(np.clip(a, lo, hi), bins=bins, histtype="step", label=model)
        ax.axvline(1.0, color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.xaxis.set_minor_locator(matplotlib.ticker.LogLocator(subs=(2.0, 5.0)))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        ax.set_title(f"{key[0]} ({key[1]} forces, linear-optimised): worst α per disturbance",
                     fontsize=9)
        ax.set_ylabel("samples")
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("max_i α_i (α ≥ 1 slips)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"\nfigure written to {path}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--objective", default="min_alpha,max_margin",
                        help="comma-separated force objectives")
    parser.add_argument("--examples", nargs="*",
                        default=[str(ROOT / "robots" / "allegro_sphere.yaml"),
                                 str(ROOT / "robots" / "allegro_box.yaml")])
    parser.add_argument("--figure", type=Path)
    parser.add_argument("--no-timing", action="store_true")
    parser.add_argument("--timing-only", action="store_true",
                        help="only the 10^6 x 4 timing against the numpy baseline")
    args = parser.parse_args(argv)
    assert set(ORDER) == set(MODELS)

    examples = load_examples(args.examples)
    g, radii = synthetic_grasp()
    examples.append(("synthetic", g, radii))
    histograms: dict = {}
    for name, grasp, radii in examples if not args.timing_only else []:
        for objective in args.objective.split(","):
            run_example(name, grasp, radii, objective, args.samples, args.seed, histograms)
    if not args.no_timing:
        name, grasp, radii = examples[0]
        f, how = nominal_forces(grasp, "linear", "max_margin")
        if f is not None:
            timing(grasp, f, radii)
    if args.figure:
        figure(histograms, args.figure)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
