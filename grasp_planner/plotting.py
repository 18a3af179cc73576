"""Figures of a report (matplotlib, Agg backend, imported only when a plot is asked for)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import InputError, printable
from .limit_surface import get_surface
from .report import Report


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


def plot_report(report: Report, path: str | os.PathLike) -> None:
    """Left: every contact's load on the normalised limit surfaces; right: α per contact."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bars) = plt.subplots(1, 2, figsize=(11, 4.6))
    for name, style in (("box", ":"), ("ellipse", "--"), ("linear", "-")):
        x, y = get_surface(name).boundary(200)
        ax.plot(x, y, style, color="0.35", label=name)
    for c in report.contacts:
        px, py = contact_load_point(c.force, c.mu, c.A)
        if np.isfinite(px):
            ax.plot(px, py, "o", label=f"{printable(c.frame)} (α={c.alpha:.2f})")
    ax.set_xlabel("‖f_t‖ / f_max")
    ax.set_ylabel("|m_n| / m_max")
    ax.set_xlim(0, 1.15)
    ax.set_ylim(0, 1.15)
    ax.set_aspect("equal")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(f"{report.object}: loads on the limit surfaces")
    names = [c.frame for c in report.contacts]
    bars.bar(names, [c.alpha for c in report.contacts], color="tab:blue")
    bars.axhline(1.0, color="tab:red", lw=1, label="slip (α = 1)")
    bars.set_ylabel(f"α ({report.model})")
    bars.set_title(f"status: {report.status}")
    bars.tick_params(axis="x", labelrotation=30)
    bars.legend(fontsize=8)
    fig.tight_layout()
    from io import BytesIO

    from .files import write_output

    buffer = BytesIO()  # rendered first, then written like the JSON report (files.write_output)
    try:
        fig.savefig(buffer, dpi=120, format=plot_format(path))
    finally:
        plt.close(fig)
    write_output(path, buffer.getvalue(), flag="--plot")
