"""Exact limit surfaces: speed, ζ, and how far the simple models are from the exact curve.

Prints the median time of a 200-point exact curve (uniform and Hertz pressure), ζ =
m_max / (f_max a) for uniform, Hertz and Xydas–Kao k = 4, the largest distance from the
linear criterion out to the exact curve and the ellipse's largest overestimate; writes a
figure after Howe, Kao & Cutkosky (1988), Figure 1: the box, exact, ellipse and linear
limits of a very-soft (uniform pressure) contact in normalised axes.

    python benchmarks/limit_surfaces.py [--figure PATH.png] [--repeat N]
"""

from __future__ import annotations

import argparse
import sys
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from grasp_planner.limit_surface import (  # noqa: E402
    ellipse_overestimate,
    exact_curve,
    get_surface,
    linear_gap,
    max_torsion_ratio,
)


def time_curve(pressure, n: int = 200, repeat: int = 50) -> float:
    """Median seconds for one call of exact_curve on n COR distances (0 … ∞)."""
    d = np.concatenate([[0.0], np.geomspace(1e-3, 1e3, n - 2), [np.inf]])
    exact_curve(pressure, d)  # warm caches (moments, ζ)
    runs = timeit.repeat(lambda: exact_curve(pressure, d), number=5, repeat=repeat)
    return float(np.median(runs)) / 5


def figure(path: Path) -> None:
    """Box, exact, ellipse and linear limits of a uniform-pressure patch, normalised axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 5.0))
    styles = {"box": ("k", ":", "box (independent)"),
              "exact": ("C0", "-", "exact (uniform pressure)"),
              "ellipse": ("C2", "--", "ellipse"),
              "linear": ("C3", "-.", "linear (eq. 1)")}
    for name, (color, ls, label) in styles.items():
        x, y = get_surface(name, "uniform").boundary(400)
        if name == "box":  # equal-angle rays miss the corner
            x, y = np.array([1.0, 1.0, 0.0]), np.array([0.0, 1.0, 1.0])
        ax.plot(x, y, color=color, ls=ls, lw=1.8, label=label)
    gap, worst = linear_gap("uniform"), ellipse_overestimate("uniform")
    # the ellipse's worst excess, along its ray; the linear model's largest gap, at d = ζ
    c, s = np.cos(worst.angle), np.sin(worst.angle)
    ax.plot([c / (1 + worst.value), c], [s / (1 + worst.value), s], color="0.3", lw=2.5)
    ax.annotate(f"ellipse: up to\n{100 * worst.value:.1f} % beyond exact", xy=(c, s),
                xytext=(0.72, 0.84), arrowprops=dict(arrowstyle="->", lw=0.8), fontsize=8)
    zeta = max_torsion_ratio("uniform")
    x, y = exact_curve("uniform", zeta)
    x, y = float(x), float(y) / zeta
    foot = (x - (x + y - 1) / 2, y - (x + y - 1) / 2)
    ax.plot([foot[0], x], [foot[1], y], color="0.3", lw=2.5)
    ax.annotate(f"linear: up to {gap.value:.3f} inside exact", xy=((foot[0] + x) / 2,
                (foot[1] + y) / 2), xytext=(0.1, 0.25),
                arrowprops=dict(arrowstyle="->", lw=0.8), fontsize=8)
    ax.set_xlim(0, 1.08)
    ax.set_ylim(0, 1.08)
    ax.set_aspect("equal")
    ax.set_xlabel(r"$\|f_t\| / f_{max}$")
    ax.set_ylabel(r"$|m_n| / m_{max}$")
    ax.set_title("Limit surfaces of a very-soft contact\n(after Howe, Kao & Cutkosky 1988, Fig. 1)",
                 fontsize=10)
    ax.legend(loc="lower left", fontsize=8, frameon=False)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figure", type=Path, help="write the limit-surface figure (PNG)")
    parser.add_argument("--repeat", type=int, default=50, help="timing repeats (default 50)")
    args = parser.parse_args(argv)

    print("exact_curve, 200 points (median of timeit repeats):")
    for p in ("uniform", "hertz"):
        print(f"  {p:8s} {1e3 * time_curve(p, repeat=args.repeat):7.3f} ms")
    print("zeta = m_max / (f_max a):")
    for label, p, closed in [("uniform", "uniform", 2 / 3), ("hertz", "hertz", 3 * np.pi / 16),
                             ("k=4", 4, None)]:
        z = max_torsion_ratio(p)
        note = f"  (closed form {closed:.12f})" if closed is not None else ""
        print(f"  {label:8s} {z:.12f}{note}")
    print("normalised plane (x = |f_t|/f_max, y = |m_n|/m_max):")
    for p in ("uniform", "hertz"):
        gap, worst = linear_gap(p), ellipse_overestimate(p)
        print(f"  {p:8s} linear gap {gap.value:.6f} at {np.degrees(gap.angle):5.2f} deg;"
              f" ellipse overestimate {100 * worst.value:.4f} % at"
              f" {np.degrees(worst.angle):5.2f} deg")
    if args.figure:
        figure(args.figure)
        print(f"figure: {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
