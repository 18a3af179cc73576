"""The report figure of one planner run (matplotlib, Agg; imported only when a plot is asked for).

Drawn from a :class:`~grasp_planner.analysis.result.PlanResult` (report + grasp + disturbance
samples), never by planning again. Panels:

- top row, one per contact: its limit curves in physical units at its planned normal
  force f_n — box, exact (integrated over the patch), ellipse and linear, in
  (‖f_t‖ [N], |m_n| [N·m]) with f_max = μ_eff f_n and m_max = f_max / A — the planned
  operating point, a subsample of disturbed operating points f + S δw (each scaled by
  its own f_max and m_max onto the planned curve, so "outside the curve of the model"
  is exactly α ≥ 1) coloured by whether they slip, and the hardest push (first order,
  :func:`~grasp_planner.analysis.disturbances.worst_directions`) as an arrow. A point contact
  (no torsion) is drawn in its friction-cone plane (f_n, ‖f_t‖) instead;
- bottom left: α per contact, planned, and the p95 over the disturbances before and after
  the stiffness redistribution, against the slip line α = 1;
- bottom middle: histogram of the worst α per disturbance sample, before and after;
- bottom right: the grasp in 3-D — object, contact points, normals, friction cones,
  force arrows, and the hand as its joint frames joined by segments.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from grasp_planner.analysis.result import PlanResult
from grasp_planner.errors import InputError, printable
from grasp_planner.mechanics.limit_surface import get_surface
from grasp_planner.report.document import Report

SURFACES = {"box": ("0.25", ":"), "exact": ("C0", "-"), "ellipse": ("C2", "--"),
            "linear": ("C3", "-.")}
#: disturbed points drawn per contact panel (the statistics use every sample)
CLOUD_POINTS = 1500
#: samples used for the per-contact α quantiles of the bar chart
QUANTILE_SAMPLES = 20000
CLOUD_LABELS = ("disturbed: no slip", "disturbed: slips at another contact",
                "disturbed: slips here")


def contact_load_point(force, mu: float, A: float | None) -> tuple[float, float]:
    """Normalised (‖f_t‖/f_max, |m_n|/m_max) of one contact, f_max = μ f_n, m_max = f_max / A."""
    f_n = force[2]
    f_max = mu * f_n
    if f_max <= 0:
        return float("inf"), float("inf")
    x = float(np.hypot(force[0], force[1]) / f_max)
    y = float(abs(force[3]) * A / f_max) if len(force) == 4 and A else 0.0
    return x, y


def plot_format(path: str | os.PathLike) -> str:
    """The figure format of ``path`` from its suffix (png without one); InputError if unknown."""
    from matplotlib.backend_bases import FigureCanvasBase

    fmt = Path(path).suffix[1:].lower() or "png"
    known = FigureCanvasBase.get_supported_filetypes()
    if fmt not in known:
        raise InputError(f"--plot: unsupported format {fmt!r}; use one of "
                         + ", ".join(sorted(known)))
    return fmt


def title(report: Report) -> str:
    """Object, hand, model, objective and verdict in one line."""
    verdict = {"holds": "HOLDS", "slips": "SLIPS", "infeasible": "INFEASIBLE"}.get(
        report.status, report.status.upper())
    alpha = (f", max α = {report.max_alpha:.3f} at {printable(report.worst_contact)}"
             if report.worst_contact else "")
    return (f"{printable(report.object)} held by {printable(report.robot)} — model "
            f"{report.model}, objective {report.objective} — {verdict}{alpha}")


def normalised_points(model, forces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, y, ok) for force blocks (k, d): x = ‖f_t‖/f_max(f_n), y = A(f_n)|m_n|/f_max(f_n).

    ``ok`` is False where f_n ≤ 0 (the contact separates; x, y are then nan).
    """
    forces = np.atleast_2d(np.asarray(forces, dtype=float))
    fn = forces[:, 2]
    ok = fn > 0
    safe = np.where(ok, fn, 1.0)
    fmax = model.max_shear(safe)
    x = np.hypot(forces[:, 0], forces[:, 1]) / fmax
    y = (model.torsion_shear_ratio(safe) * np.abs(forces[:, 3]) / fmax if model.has_torsion
         else np.zeros_like(x))
    return np.where(ok, x, np.nan), np.where(ok, y, np.nan), ok


def _contact_panel(ax, result: PlanResult, i: int, cloud, cloud_alpha, grasp_slips) -> None:
    report, c = result.report, result.report.contacts[i]
    model = result.grasp.contacts[i].model
    f = np.asarray(c.force, dtype=float)
    fn = float(f[2])
    ax.set_title(f"{printable(c.frame)}\nf_n = {fn:.3g} N, α = {c.alpha:.3f}", fontsize=9)
    if not np.isfinite(fn) or fn <= 0:
        ax.text(0.5, 0.5, "no planned force" + (f":\n{report.reason}" if report.reason else ""),
                ha="center", va="center", transform=ax.transAxes, fontsize=8, wrap=True)
        return
    fmax = float(model.max_shear(fn))
    torsion = model.has_torsion
    if torsion:
        mmax = float(model.max_torsion(fn))
        for name, (color, ls) in SURFACES.items():
            x, y = get_surface(name, model.pressure, model.friction).boundary(300)
            if name == "box":
                x, y = np.array([1.0, 1.0, 0.0]), np.array([0.0, 1.0, 1.0])
            lw = 2.2 if name == report.model else 1.2
            ax.plot(fmax * x, mmax * y, color=color, ls=ls, lw=lw,
                    label=name + (" (planned)" if name == report.model else ""))
        sx, sy = fmax, mmax
        point = (float(np.hypot(f[0], f[1])), abs(float(f[3])))
        ax.set_xlabel("‖f_t‖ [N]")
        ax.set_ylabel("|m_n| [N·m]")
    else:  # a point contact's limit is its friction cone ‖f_t‖ ≤ μ f_n
        xs = np.array([0.0, 1.6 * fn])
        ax.plot(xs, c.mu * xs, color="C3", lw=2.0, label=f"cone ‖f_t‖ = {c.mu:.2g} f_n")
        point = (fn, float(np.hypot(f[0], f[1])))
        ax.set_xlabel("f_n [N]")
        ax.set_ylabel("‖f_t‖ [N]")
    if cloud is not None:
        blocks = cloud[:, result.grasp.slices[i]]
        if torsion:  # each disturbed point scaled by its own limits onto the planned curve
            x, y, ok = normalised_points(model, blocks)
            px, py = sx * x, sy * y
        else:
            ok = blocks[:, 2] > 0
            px, py = blocks[:, 2], np.hypot(blocks[:, 0], blocks[:, 1])
        here = cloud_alpha[:, i] >= 1.0
        other = grasp_slips & ~here
        for mask, color, label in ((~grasp_slips, "C0", CLOUD_LABELS[0]),
                                   (other, "C1", CLOUD_LABELS[1]), (here, "C3", CLOUD_LABELS[2])):
            ax.scatter(px[mask & ok], py[mask & ok], s=4, color=color, alpha=0.35, lw=0,
                       label=label, rasterized=True)
        ax.text(0.98, 0.97, f"slips here {here.mean():.1%}\nelsewhere {other.mean():.1%}",
                transform=ax.transAxes, ha="right", va="top", fontsize=7,
                bbox=dict(fc="white", ec="0.7", alpha=0.85))
        _push_arrow(ax, result, i, model, f, (sx, sy) if torsion else None, point)
    ax.plot(*point, "k*", ms=11, label="planned operating point", zorder=5)
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)


def _push_arrow(ax, result: PlanResult, i: int, model, f, scales, start) -> None:
    """The hardest push of contact i: from the planned point to f_i + S_i δw*."""
    worst, S = result.worst, result.sensitivity
    if worst is None or S is None or not np.all(np.isfinite(worst.wrenches[i])):
        return
    sl = result.grasp.slices[i]
    pushed = f + S[sl] @ worst.wrenches[i]
    if scales is not None:
        x, y, ok = normalised_points(model, pushed[None, :])
        if not ok[0]:
            return
        end = (scales[0] * float(x[0]), scales[1] * float(y[0]))
    else:
        end = (float(pushed[2]), float(np.hypot(pushed[0], pushed[1])))
    ax.annotate("", xy=end, xytext=start, zorder=6,
                arrowprops=dict(arrowstyle="-|>", color="k", lw=1.5, mutation_scale=12))
    ax.plot([], [], color="k", lw=1.5, label="hardest push (first order, full radius)")


def _alpha_panel(ax, result: PlanResult) -> None:
    report = result.report
    names = [printable(c.frame) for c in report.contacts]
    k = np.arange(len(names))
    series = [("planned", np.array([c.alpha for c in report.contacts]), "0.55")]
    idx = result.subsample(QUANTILE_SAMPLES, seed=1)
    for after, label, color in ((False, "p95, nominal stiffness", "C0"),
                                (True, "p95, redistributed", "C2")):
        got = result.disturbed(idx, after)
        if got is not None:
            series.append((label, np.quantile(got[1], 0.95, axis=0, method="inverted_cdf"),
                           color))
    width = 0.8 / len(series)
    for j, (label, values, color) in enumerate(series):
        shown = np.where(np.isfinite(values), values, np.nan)
        ax.bar(k + (j - (len(series) - 1) / 2) * width, shown, width, color=color, label=label)
    ax.axhline(1.0, color="C3", lw=1.2, label="slip (α = 1)")
    ax.set_xticks(k, names, rotation=25, ha="right", fontsize=8)
    ax.set_ylabel(f"α ({report.model})")
    finite = np.concatenate([v[np.isfinite(v)] for _, v, _ in series])
    top = max(1.0, float(finite.max(initial=0.0)))
    ax.set_ylim(0, 1.35 * top)
    ax.set_title("α per contact", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", ncol=2)
    ax.grid(axis="y", alpha=0.3)


def _histogram_panel(ax, result: PlanResult) -> None:
    before, after = result.worst_alpha(False), result.worst_alpha(True)
    if before is None:
        ax.text(0.5, 0.5, "disturbances not evaluated", ha="center", va="center",
                transform=ax.transAxes)
        ax.set_axis_off()
        return
    arrays = [a for a in (before, after) if a is not None]
    finite = np.concatenate([a[np.isfinite(a)] for a in arrays])
    # a long tail (near-separating samples) would squeeze the bulk: the last bin gathers it
    hi = max(float(np.quantile(finite, 0.995)) if finite.size else 1.0, 1.0) * 1.05
    lo = min(float(finite.min(initial=0.0)), 1.0) * 0.95
    bins = np.linspace(lo, hi, 60)
    for a, label, color in ((before, "nominal stiffness", "C0"), (after, "redistributed", "C2")):
        if a is None:
            continue
        frac = float(np.mean(a >= 1.0))
        ax.hist(np.clip(a, lo, hi), bins=bins, histtype="step", lw=1.6, color=color,
                density=True, label=f"{label}: {frac:.1%} slip")
    ax.axvline(1.0, color="C3", lw=1.2, label="slip (α = 1)")
    ax.set_xlabel(f"worst α over the contacts, per disturbance (last bin: ≥ {bins[-2]:.3g})")
    ax.set_ylabel("density")
    ax.set_title(f"Monte Carlo, {len(before)} disturbances", fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)


def _grasp_panel(ax, result: PlanResult) -> None:
    from grasp_planner.viz.geometry3d import (
        cone_mesh,
        force_arrows,
        hand_skeleton,
        object_mesh,
        scene_size,
    )

    grasp, report = result.grasp, result.report
    P = np.array([c.position for c in grasp.contacts])
    pts = [P]
    scene = getattr(grasp, "scene", None)
    mesh = object_mesh(scene) if scene is not None else None
    if mesh is not None:
        ax.plot_trisurf(*mesh.vertices.T, triangles=mesh.faces, color="0.75", alpha=0.25,
                        lw=0, shade=True)
        pts.append(mesh.vertices)
    if grasp.hand is not None and grasp.q is not None:
        sk = hand_skeleton(grasp.hand, grasp.q, [c.frame for c in grasp.contacts])
        for a, b in sk.segments:
            ax.plot(*np.stack([a, b]).T, color="0.2", lw=1.6)
        ax.scatter(*sk.joint_origins.T, s=6, color="0.2")
        pts.append(sk.joint_origins)
    size = scene_size(np.vstack(pts))
    if grasp.hand is not None and grasp.q is not None:
        axis_len = 0.12 * size
        for o, R in zip(sk.joint_origins, sk.joint_rotations, strict=True):
            for k, color in enumerate(("r", "g", "b")):
                ax.plot(*np.stack([o, o + axis_len * R[:, k]]).T, color=color, lw=0.7)
    ax.scatter(*P.T, s=25, color="k", depthshade=False)
    for c, rc in zip(grasp.contacts, report.contacts, strict=True):
        n_end = c.position + 0.4 * size * c.normal
        ax.plot(*np.stack([c.position, n_end]).T, color="C0", lw=1)
        cone = cone_mesh(c.position, c.rotation, rc.mu, 0.35 * size, n=16)
        ax.plot_trisurf(*cone.vertices.T, triangles=cone.faces, color="C1", alpha=0.18, lw=0)
    if result.forces is not None:
        tails, heads = force_arrows(P, [c.rotation for c in grasp.contacts],
                                    [rc.force for rc in report.contacts], 0.5 * size)
        for t, h in zip(tails, heads, strict=True):
            ax.quiver(*t, *(h - t), color="C3", lw=2, arrow_length_ratio=0.25)
    centre = np.vstack(pts).mean(axis=0)
    for setter, c0 in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c0 - size, c0 + size)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]", fontsize=7)
    ax.set_ylabel("y [m]", fontsize=7)
    ax.set_zlabel("z [m]", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.set_title("grasp: cones (orange), normals (blue),\nforces (red), hand joints (grey)",
                 fontsize=9)


def figure(result: PlanResult):
    """The report figure (a matplotlib Figure; the caller saves or closes it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    report = result.report
    n = len(report.contacts)
    cols = max(n, 3)
    fig = plt.figure(figsize=(3.6 * cols, 8.4), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=[1.0, 1.05])  # type: ignore[misc]
    axes = np.atleast_1d(top.subplots(1, n))
    cloud = cloud_alpha = grasp_slips = None
    if result.has_disturbances:
        got = result.disturbed(result.subsample(CLOUD_POINTS))
        if got is not None:
            cloud, cloud_alpha = got
            grasp_slips = np.max(cloud_alpha, axis=1) >= 1.0
    for i, ax in enumerate(axes):
        _contact_panel(ax, result, i, cloud, cloud_alpha, grasp_slips)
    legend: dict = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            legend.setdefault(label, handle)
    if legend:
        top.legend(legend.values(), legend.keys(), loc="outside lower center", fontsize=8,
                   ncol=min(len(legend), 5), markerscale=2, frameon=False)
    total = 0 if result.wrenches is None else len(result.wrenches)
    note = ("" if cloud is None else
            f" — {len(cloud)} of {total} disturbed points, each scaled by its "
            f"own f_max, m_max")
    top.suptitle(f"Limit surfaces at the planned normal force{note}", fontsize=10)
    b1, b2 = bottom.subfigures(1, 2, width_ratios=[2.0, 1.25])  # type: ignore[misc]
    _alpha_panel(b1.add_subplot(1, 2, 1), result)
    _histogram_panel(b1.add_subplot(1, 2, 2), result)
    _grasp_panel(b2.add_subplot(projection="3d"), result)
    fig.suptitle(title(report), fontsize=12, weight="bold")
    return fig


def plot_result(result: PlanResult, path: str | os.PathLike, dpi: int = 110) -> None:
    """Write the report figure to ``path`` (format from the suffix) via files.write_output."""
    from io import BytesIO

    import matplotlib.pyplot as plt

    from grasp_planner.files import write_output

    fmt = plot_format(path)
    fig = figure(result)
    buffer = BytesIO()  # rendered first, then written like the JSON report
    try:
        fig.savefig(buffer, dpi=dpi, format=fmt)
    finally:
        plt.close(fig)
    write_output(path, buffer.getvalue(), flag="--plot")


__all__ = ["contact_load_point", "figure", "normalised_points", "plot_format", "plot_result",
           "title"]
