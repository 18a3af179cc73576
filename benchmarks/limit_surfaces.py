"""Exact limit surfaces: speed, ζ, and how far the simple models are from the exact curve.

Prints the median time of a 200-point exact curve (uniform and Hertz pressure), ζ =
m_max / (f_max a) for uniform, Hertz and Xydas–Kao k = 4, the largest distance from the
linear criterion out to the exact curve and the ellipse's largest overestimate; writes a
figure after Howe, Kao & Cutkosky (1988), Figure 1: the box, exact, ellipse and linear
limits of a very-soft (uniform pressure) contact in normalised axes; and a figure in the
spirit of its Figure 2: the exact and linear limit curves of a soft (Hertz) and a very-soft
contact at several normal forces in physical units, with A(f_n) on log-log axes (slope
−1/3 for the soft contact, 0 for the very-soft one).

    python benchmarks/limit_surfaces.py [--figure PATH.png] [--figure2 PATH.png] [--repeat N]
"""

from __future__ import annotations

import argparse
import sys
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from grasp_planner.mechanics.contact import SoftContact, VerySoftContact  # noqa: E402
from grasp_planner.mechanics.friction import Coulomb  # noqa: E402
from grasp_planner.mechanics.limit_surface import (  # noqa: E402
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


#: the contacts of Figure 2: the Allegro example's soft fingertip and a 6 mm flat pad
FIG2_CONTACTS = {
    "soft (Hertz, R = 12 mm, E = 2 MPa)": SoftContact(friction=Coulomb(0.8)),
    "very soft (flat pad, a = 6 mm)": VerySoftContact(friction=Coulomb(0.8), radius=0.006),
}
FIG2_FORCES = (1.0, 2.0, 5.0, 10.0)  # [N]


def a_slope(contact, lo: float = 0.5, hi: float = 20.0) -> float:
    """d log A / d log f_n between lo and hi [N] (−1/3 for Hertz, 0 for a flat pad)."""
    a_lo, a_hi = contact.torsion_shear_ratio(lo), contact.torsion_shear_ratio(hi)
    return float(np.log(a_hi / a_lo) / np.log(hi / lo))


def figure2(path: Path) -> None:
    """Limit curves at several f_n in physical units; A(f_n) log-log (after HKC 1988, Fig. 2)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.6), layout="constrained",
                             gridspec_kw={"width_ratios": [1, 1, 0.8]})
    colors = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, len(FIG2_FORCES)))
    for ax, (label, contact) in zip(axes[:2], FIG2_CONTACTS.items(), strict=True):
        exact = get_surface("exact", contact.pressure, contact.friction)
        ex, ey = exact.boundary(300)
        for fn, color in zip(FIG2_FORCES, colors, strict=True):
            fmax, mmax = float(contact.max_shear(fn)), float(contact.max_torsion(fn))
            ax.plot(fmax * ex, 1e3 * mmax * ey, color=color, lw=1.8,
                    label=f"f_n = {fn:g} N: A = {float(contact.torsion_shear_ratio(fn)):.0f} /m")
            ax.plot([fmax, 0.0], [0.0, 1e3 * mmax], color=color, lw=1.0, ls="--")
        ax.set_xlabel("‖f_t‖ [N]")
        ax.set_ylabel("|m_n| [N·mm]")
        ax.set_xlim(left=0)
        ax.set_ylim(bottom=0)
        ax.set_title(f"{label}\nexact (solid) and linear (dashed), μ = 0.8", fontsize=10)
        ax.legend(fontsize=8, frameon=False)
        ax.grid(alpha=0.3)
    ax = axes[2]
    fn = np.geomspace(0.2, 20.0, 60)
    for (label, contact), color in zip(FIG2_CONTACTS.items(), ("C3", "C0"), strict=True):
        ax.loglog(fn, contact.torsion_shear_ratio(fn), color=color, lw=2,
                  label=f"{label.split(' (')[0]}: slope {a_slope(contact):+.3f}")
    ref = FIG2_CONTACTS["soft (Hertz, R = 12 mm, E = 2 MPa)"].torsion_shear_ratio(1.0)
    ax.loglog(fn, ref * fn ** (-1 / 3), color="k", lw=0.8, ls=":", label="∝ f_n^(−1/3)")
    ax.set_xlabel("f_n [N]")
    ax.set_ylabel("A = f_max / m_max [1/m]")
    ax.set_title("torsion–shear ratio A(f_n)", fontsize=10)
    ax.legend(fontsize=8, frameon=False)
    ax.grid(alpha=0.3, which="both")
    fig.suptitle("Soft (Hertz) contact: A ∝ f_n^(−1/3), so m_max / f_max = 1/A grows with f_n; "
                 "flat pad: A constant (after Howe, Kao & Cutkosky 1988, Fig. 2)", fontsize=11)
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figure", type=Path, help="write the limit-surface figure (PNG)")
    parser.add_argument("--figure2", type=Path,
                        help="write the limit curves at several normal forces (PNG)")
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
    print("A(f_n) log-log slope between 0.5 and 20 N:")
    for label, contact in FIG2_CONTACTS.items():
        print(f"  {label:36s} {a_slope(contact):+.6f}")
    if args.figure:
        figure(args.figure)
        print(f"figure: {args.figure}")
    if args.figure2:
        figure2(args.figure2)
        print(f"figure 2: {args.figure2}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
