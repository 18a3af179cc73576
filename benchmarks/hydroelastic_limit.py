"""Howe, Kao & Cutkosky's Figure 2 in simulation: slip onsets of Drake hydroelastic pads.

Two pads as the examples' fingertips, each on a rigid plate at three normal forces:

- soft: a compliant-hydroelastic sphere, R = 12 mm, E = 2 MPa, ν = 0.5, μ = 0.8
  (robots/allegro_sphere.yaml), its hydroelastic modulus matched to the Hertz patch at
  the middle force (``grasp_planner.sim.hydroelastic.matched_modulus``) and kept at the
  other two (as one pad is: Drake's patch then grows as f^(1/4), Hertz's as f^(1/3));
- very soft: a flat disc (cylinder, R = 6 mm, length 12 mm), μ = 0.6
  (robots/allegro_box.yaml), its modulus giving the planner's flat-punch stiffness 2E*R.

Each pad is pressed with a constant normal force, its tilt held (a carriage: prismatic
z, prismatic x, revolute about the normal; a free sphere rolls under shear), and loaded
along rays (f_t, m_n) = s (cos φ f_max, sin φ m_max) in the planner's normalised plane
(f_max = μ f_n; m_max = ζ μ f_n a with the planner's patch: Hertz a_H and ζ = 3π/16, or
the disc's R and ζ = 2/3), s rising linearly from 0 to 1.6 in 1 s (force control: the load
at onset is the applied one, no contact force to read, where a spring drive would need
the contact force; the ramp lasts ~300 periods of the pad's normal oscillation). Slip
onset: the first time a point of the patch has moved ``THRESHOLD`` = 20 µm (about 1 % of
a) relative to the plate, |Δx| + a |Δθ| (a: Drake's patch radius); the pre-slip creep of
Drake's regularised friction (stiction speed 1e-6 m/s) stays below 3 µm, and the load
added while the pad slides the threshold after the true limit is ~1 % (pure-shear and
pure-torsion rays with a 3 µm threshold slip 0.2–1.2 % earlier).

Prints the patch radius Drake produces against Hertz, the onsets, the A fitted to them
against ``linear_A`` and the paper's A ≈ 2/a, and each model's gauge α at the onsets
(α = 1: the model predicts the onset; α < 1: slip before the model's limit, i.e. the model
is not conservative there); writes a figure with the exact, ellipse and linear curves.

    python benchmarks/hydroelastic_limit.py [--quick] [--figure PATH.png] [--json PATH]

``--quick``: one force per pad, 4 rays, a coarser sphere mesh (a smoke run, ~20 s).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from grasp_planner.mechanics.contact import SoftContact, VerySoftContact  # noqa: E402
from grasp_planner.mechanics.friction import Coulomb  # noqa: E402
from grasp_planner.mechanics.limit_surface import get_surface, linear_A, paper_A  # noqa: E402
from grasp_planner.mechanics.pad import contact_moduli  # noqa: E402
from grasp_planner.sim.hydroelastic import (  # noqa: E402
    PARABOLOID,
    PARABOLOID_ZETA,
    flat_pad_modulus,
    matched_modulus,
    pad_scene,
)

FORCES = (1.0, 3.0, 9.0)  # [N]; the sphere's modulus is matched at the middle one
RAYS = 12                 # φ = 0 … 90° in the normalised plane, both ends included
THRESHOLD = 2e-5          # [m] slip of a patch point that marks the onset
DURATION = 1.0            # [s] of the ramp from s = 0 to LIMIT
LIMIT = 1.6               # largest ray scale s (the exact curve is within 1.35 at 45°)
STICTION = 1e-6           # [m/s] Drake's friction regularisation

PADS = {
    "soft": SoftContact(friction=Coulomb(0.8), fingertip_radius=0.012, modulus=2.0e6,
                        poisson=0.5),
    "very_soft": VerySoftContact(friction=Coulomb(0.6), radius=0.006, modulus=2.0e6,
                                 poisson=0.5),
}


def drake_pad(name: str, contact, quick: bool):
    """The Drake scene of one pad (module docstring), and its hydroelastic modulus [Pa]."""
    mu = contact.friction.coefficient
    if name == "soft":
        e_star = contact.effective_modulus
        modulus = matched_modulus(contact.fingertip_radius, e_star, FORCES[1])
        resolution = 0.002 if quick else 0.001
        return pad_scene("sphere", contact.fingertip_radius, modulus, mu,
                         resolution=resolution, stiction=STICTION), modulus
    e_star, _, _ = contact_moduli(contact.modulus, contact.poisson)
    modulus = flat_pad_modulus(contact.radius, 2.0 * e_star * contact.radius)
    return pad_scene("disc", contact.radius, modulus, mu, resolution=0.001,
                     stiction=STICTION), modulus


def measure(name: str, contact, forces, rays: int, quick: bool) -> list[dict]:
    """One row per (force, ray): the onset and the planner's and Drake's patch at that force."""
    scene, modulus = drake_pad(name, contact, quick)
    mu = contact.friction.coefficient
    rows = []
    for f_n in forces:
        patch = scene.press(f_n, duration=0.1)
        a = float(contact.patch_radius(f_n))
        f_max, m_max = float(contact.max_shear(f_n)), float(contact.max_torsion(f_n))
        for phi in np.linspace(0.0, 0.5 * math.pi, rays):
            c, s = math.cos(phi), math.sin(phi)
            c, s = (0.0 if abs(c) < 1e-12 else c), (0.0 if abs(s) < 1e-12 else s)
            t = time.process_time()
            onset = scene.ramp(c * f_max, s * m_max, duration=DURATION, limit=LIMIT,
                               threshold=THRESHOLD, reach=patch.radius)
            rows.append({
                "pad": name, "f_n": f_n, "mu": mu, "modulus_h": modulus,
                "a_planner": a, "a_drake": patch.radius, "depth": patch.depth,
                "faces": patch.faces, "f_max": f_max, "m_max": m_max,
                "shear_limit_faces": patch.shear_limit, "torque_limit_faces": patch.torque_limit,
                "phi_deg": math.degrees(phi),
                "f_t": None if onset is None else onset.shear,
                "m_n": None if onset is None else onset.torque,
                "cpu_s": time.process_time() - t})
    return rows


def gauges(row: dict) -> dict:
    """Each model's α at a measured onset: planner models in the planner's normalised plane,
    and the exact curve of Drake's own field (paraboloid pressure, Drake's patch radius)."""
    x, y = row["f_t"] / row["f_max"], row["m_n"] / row["m_max"]
    pressure = "hertz" if row["pad"] == "soft" else "uniform"
    out = {m: float(get_surface(m, pressure).gauge(x, y)) for m in ("linear", "ellipse", "exact")}
    if row["pad"] == "soft":  # Drake's field: m_max = (8/15) μ f_n a_drake
        y_d = row["m_n"] / (PARABOLOID_ZETA * row["f_max"] * row["a_drake"])
        out["exact_drake"] = float(get_surface("exact", PARABOLOID).gauge(x, y_d))
    else:
        out["exact_drake"] = float(get_surface("exact", "uniform").gauge(
            x, row["m_n"] / (2.0 / 3.0 * row["f_max"] * row["a_drake"])))
    return out


def fit(rows: list[dict]) -> dict:
    """A of the line f_t + A m_n = f_s through the measured shear onset f_s, least squares over
    the rays with torsion; and A from the two measured intercepts, f_s / m_s."""
    held = [r for r in rows if r["f_t"] is not None]
    shear = [r["f_t"] for r in held if r["m_n"] == 0.0]
    torsion = [r["m_n"] for r in held if r["f_t"] == 0.0]
    f_s = shear[0] if shear else held[0]["f_max"]
    m = np.array([r["m_n"] for r in held if r["m_n"] > 0])
    f = np.array([r["f_t"] for r in held if r["m_n"] > 0])
    a_fit = float(np.sum(m * (f_s - f)) / np.sum(m * m)) if m.size else math.nan
    a_int = f_s / torsion[0] if torsion else math.nan
    return {"f_shear": f_s, "m_torsion": torsion[0] if torsion else math.nan,
            "A_fit": a_fit, "A_intercepts": a_int}


def summary(rows: list[dict]) -> list[dict]:
    out = []
    for key in dict.fromkeys((r["pad"], r["f_n"]) for r in rows):
        group = [r for r in rows if (r["pad"], r["f_n"]) == key]
        r0 = group[0]
        pressure = "hertz" if r0["pad"] == "soft" else "uniform"
        g = [gauges(r) for r in group if r["f_t"] is not None]
        out.append({"pad": key[0], "f_n": key[1], "a_planner": r0["a_planner"],
                    "a_drake": r0["a_drake"], "faces": r0["faces"], "depth": r0["depth"],
                    "modulus_h": r0["modulus_h"], "f_max": r0["f_max"], "m_max": r0["m_max"],
                    "linear_A": float(linear_A(pressure, r0["a_planner"])),
                    "paper_A": float(paper_A(r0["a_planner"])),
                    "held": sum(r["f_t"] is None for r in group), "rays": len(group),
                    **fit(group),
                    **{f"alpha_{m}": [min(x[m] for x in g), max(x[m] for x in g)]
                       for m in ("linear", "ellipse", "exact", "exact_drake")}})
    return out


def tables(rows: list[dict], summ: list[dict]) -> str:
    lines = ["Patch (Drake's contact surface: radius of the disc of its area) against Hertz:",
             "| pad | f_n [N] | E_h [MPa] | a Drake [mm] | a planner [mm] | Drake / planner "
             "| depth [µm] | faces |", "|---|---|---|---|---|---|---|---|"]
    for s in summ:
        lines.append(f"| {s['pad']} | {s['f_n']:g} | {s['modulus_h'] / 1e6:.2f} | "
                     f"{1e3 * s['a_drake']:.3f} | {1e3 * s['a_planner']:.3f} | "
                     f"{s['a_drake'] / s['a_planner']:.3f} | {1e6 * s['depth']:.0f} | "
                     f"{s['faces']} |")
    lines += ["", "Onsets (ray angle φ in the planner's normalised plane; x = f_t / f_max, "
              "y = m_n / m_max):",
              "| pad | f_n [N] | φ [°] | f_t [N] | m_n [N·mm] | x | y | α linear | "
              "α exact | α exact (Drake field) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["f_t"] is None:
            lines.append(f"| {r['pad']} | {r['f_n']:g} | {r['phi_deg']:.1f} | held to "
                         f"s = {LIMIT} | | | | | | |")
            continue
        g = gauges(r)
        lines.append(f"| {r['pad']} | {r['f_n']:g} | {r['phi_deg']:.1f} | {r['f_t']:.3f} | "
                     f"{1e3 * r['m_n']:.3f} | {r['f_t'] / r['f_max']:.3f} | "
                     f"{r['m_n'] / r['m_max']:.3f} | {g['linear']:.3f} | {g['exact']:.3f} | "
                     f"{g['exact_drake']:.3f} |")
    lines += ["", "Fitted A (line through the measured shear onset) against the planner's "
              "linear_A = 1/(ζ a) and the paper's 2/a; each model's α over the onsets:",
              "| pad | f_n [N] | shear onset / μf_n | A fit [1/m] | A intercepts | linear_A | "
              "fit / linear_A | paper 2/a | fit / paper | α linear | α ellipse | α exact | "
              "α exact (Drake field) |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    def rng(s: dict, key: str) -> str:
        lo, hi = s[key]
        return f"{lo:.2f}–{hi:.2f}"

    for s in summ:
        lines.append(f"| {s['pad']} | {s['f_n']:g} | {s['f_shear'] / s['f_max']:.3f} | "
                     f"{s['A_fit']:.0f} | {s['A_intercepts']:.0f} | {s['linear_A']:.0f} | "
                     f"{s['A_fit'] / s['linear_A']:.2f} | {s['paper_A']:.0f} | "
                     f"{s['A_fit'] / s['paper_A']:.2f} | {rng(s, 'alpha_linear')} | "
                     f"{rng(s, 'alpha_ellipse')} | {rng(s, 'alpha_exact')} | "
                     f"{rng(s, 'alpha_exact_drake')} |")
    return "\n".join(lines)


def figure(rows: list[dict], summ: list[dict], path: Path) -> None:
    """Per pad: the planner's exact (solid), ellipse (dotted) and linear (dashed) curves at each
    force in physical units, Drake's onsets as points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pads = list(dict.fromkeys(s["pad"] for s in summ))
    fig, axes = plt.subplots(1, len(pads) + 1, figsize=(5.6 * len(pads) + 4.6, 5.0),
                             layout="constrained", squeeze=False,
                             gridspec_kw={"width_ratios": [1.2] * len(pads) + [1.0]})
    titles = {"soft": "soft: Drake sphere R = 12 mm, E_h matched to Hertz at 3 N, μ = 0.8",
              "very_soft": "very soft: Drake flat disc R = 6 mm, μ = 0.6"}
    for ax, pad in zip(axes[0][:-1], pads, strict=True):
        group = [s for s in summ if s["pad"] == pad]
        pressure = "hertz" if pad == "soft" else "uniform"
        colors = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, len(group)))
        curves = {m: get_surface(m, pressure).boundary(300) for m in ("exact", "ellipse")}
        for s, color in zip(group, colors, strict=True):
            fm, mm = s["f_max"], 1e3 * s["m_max"]
            ex, ey = curves["exact"]
            ax.plot(fm * ex, mm * ey, color=color, lw=1.8,
                    label=f"f_n = {s['f_n']:g} N (a_H = {1e3 * s['a_planner']:.2f} mm)")
            lx, ly = curves["ellipse"]
            ax.plot(fm * lx, mm * ly, color=color, lw=1.0, ls=":")
            ax.plot([fm, 0.0], [0.0, mm], color=color, lw=1.0, ls="--")
            pts = [r for r in rows if r["pad"] == pad and r["f_n"] == s["f_n"]
                   and r["f_t"] is not None]
            ax.plot([r["f_t"] for r in pts], [1e3 * r["m_n"] for r in pts], "o", ms=4.5,
                    mfc="none", mec=color, mew=1.3)
        ax.plot([], [], "k-", lw=1.8, label=f"exact ({pressure})")
        ax.plot([], [], "k:", lw=1.0, label="ellipse")
        ax.plot([], [], "k--", lw=1.0, label="linear (linear_A)")
        ax.plot([], [], "ko", mfc="none", label="Drake slip onset")
        ax.set_xlabel("‖f_t‖ [N]")
        ax.set_ylabel("|m_n| [N·mm]")
        ax.set_xlim(left=0)
        ax.set_ylim(bottom=0)
        ax.set_title(titles.get(pad, pad), fontsize=10)
        ax.legend(fontsize=7.5, frameon=False)
        ax.grid(alpha=0.3)
    own_plane(axes[0][-1], rows)
    fig.suptitle("Slip onsets of Drake hydroelastic pads against the planner's limit curves "
                 "(after Howe, Kao & Cutkosky 1988, Fig. 2)", fontsize=11)
    fig.savefig(path, dpi=150)
    plt.close(fig)


def own_plane(ax, rows: list[dict]) -> None:
    """Every onset normalised by Drake's own patch: x = f_t / (μ f_n), y = m_n / (ζ μ f_n a)
    with Drake's a and ζ of its field (8/15 sphere, 2/3 disc), against the exact curves of
    those pressures and the line x + y = 1 (the linear criterion with A = 1/(ζ a))."""
    for pressure, label, ls in ((PARABOLOID, "exact, paraboloid (sphere)", "-"),
                                ("uniform", "exact, uniform (disc)", "-.")):
        x, y = get_surface("exact", pressure).boundary(300)
        ax.plot(x, y, color="k", lw=1.4, ls=ls, label=label)
    x, y = get_surface("ellipse").boundary(300)
    ax.plot(x, y, color="0.5", lw=1.0, ls=":", label="ellipse")
    ax.plot([1.0, 0.0], [0.0, 1.0], color="C3", lw=1.0, ls="--", label="linear")
    for pad, marker, zeta in (("soft", "o", PARABOLOID_ZETA), ("very_soft", "s", 2.0 / 3.0)):
        pts = [r for r in rows if r["pad"] == pad and r["f_t"] is not None]
        if pts:
            ax.plot([r["f_t"] / r["f_max"] for r in pts],
                    [r["m_n"] / (zeta * r["f_max"] * r["a_drake"]) for r in pts], marker,
                    ms=4, mfc="none", label=f"{pad} onsets (all forces)")
    ax.set_xlim(0, 1.1)
    ax.set_ylim(0, 1.1)
    ax.set_aspect("equal")
    ax.set_xlabel("‖f_t‖ / (μ f_n)")
    ax.set_ylabel("|m_n| / (ζ μ f_n a), Drake's a and ζ")
    ax.set_title("normalised by Drake's own patch", fontsize=10)
    ax.legend(fontsize=7.5, frameon=False, loc="lower left")
    ax.grid(alpha=0.3)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="one force per pad, 4 rays, coarser sphere mesh (smoke run)")
    parser.add_argument("--figure", type=Path, help="write the figure (PNG)")
    parser.add_argument("--json", type=Path, help="write the rows and the summary (JSON)")
    args = parser.parse_args(argv)
    forces, rays = ((FORCES[1],), 4) if args.quick else (FORCES, RAYS)
    wall, cpu = time.perf_counter(), time.process_time()
    rows = []
    for name, contact in PADS.items():
        rows += measure(name, contact, forces, rays, args.quick)
    summ = summary(rows)
    print(tables(rows, summ))
    with open("/proc/loadavg", encoding="ascii") as fh:
        load = fh.read().split()[:3]
    print(f"\n{len(rows)} rays: {time.perf_counter() - wall:.0f} s wall, "
          f"{time.process_time() - cpu:.0f} s CPU (load average {' '.join(load)})")
    if args.figure:
        figure(rows, summ, args.figure)
        print(f"figure: {args.figure}")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "summary": summ}, indent=1) + "\n",
                             encoding="utf-8")
        print(f"json: {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
