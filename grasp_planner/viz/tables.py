"""Human-readable tables of a report (rich)."""

from __future__ import annotations

import math

import numpy as np
from rich.console import Console
from rich.table import Table
from rich.text import Text

from grasp_planner.errors import printable
from grasp_planner.report.document import Report
from grasp_planner.report.sections import WorstPush


def _num(value, fmt: str = ".3g", zero: float = 1e-9) -> str:
    """A number for people: solver noise below ``zero`` prints as 0."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return format(0.0 if abs(value) < zero else value, fmt)


def contact_table(report: Report) -> Table:
    """Per contact: frame, model, f_n, ‖f_t‖, m_n, A, α, margin; the worst contact in bold red."""
    table = Table(title=printable(f"{report.object} held by {report.robot} — model "
                                  f"{report.model}, objective {report.objective}"))
    for name, justify in (("contact", "left"), ("model", "left"), ("f_n [N]", "right"),
                          ("|f_t| [N]", "right"), ("m_n [N·m]", "right"), ("A [1/m]", "right"),
                          ("alpha", "right"), ("margin [N]", "right")):
        table.add_column(name, justify=justify)  # type: ignore[arg-type]
    for c in report.contacts:
        f = c.force
        m_n = f[3] if len(f) == 4 else None
        style = "bold red" if c.frame == report.worst_contact else None
        table.add_row(printable(c.frame) + (" ◀ worst" if style else ""), c.model, _num(f[2]),
                      _num(float(np.hypot(f[0], f[1]))), _num(m_n), _num(c.A, ".4g"),
                      _num(c.alpha, ".3f"), _num(c.margin), style=style)
    return table


def pad_table(report: Report) -> Table | None:
    """Per contact the pad stiffness the stiffness model used (at the planned forces)."""
    if not any(c.pad_stiffness for c in report.contacts):
        return None
    table = Table(title="pad stiffness at the planned forces")
    for name in ("contact", "source", "k_n [kN/m]", "k_t [kN/m]", "k_θ [N·m/rad]"):
        # Text: "[kN/m]" would otherwise be read as console markup
        table.add_column(Text(name), justify="left" if name in ("contact", "source") else "right")
    for c in report.contacts:
        k = c.pad_stiffness
        if k:
            table.add_row(printable(c.frame), k.source, _num(k.normal / 1e3),
                          _num(k.tangential / 1e3),
                          _num(k.torsional) if c.model != "point" else "—")
    return table


#: what an infinite α means wherever one is printed
SEPARATES = "inf: a finger separates (f_n <= 0)"


def _alpha(value, fmt: str = ".3f") -> str:
    """An α for people: inf says that a finger separates."""
    text = _num(value, fmt)
    return "inf (a finger separates)" if text == "inf" else text


def stiffness_table(report: Report) -> Table | None:
    """Before/after the stiffness redistribution: scale per finger, slip fraction, worst α,
    and which stiffness the report recommends (:func:`print_report` prints why under it)."""
    if report.stiffness is None:
        return None
    st = report.stiffness
    before, after = st.before, st.after
    table = Table(title="stiffness redistribution")
    table.add_column("", justify="left")
    table.add_column("before", justify="right")
    table.add_column("after", justify="right")
    for key in before.scale:
        table.add_row(f"scale {printable(key)}", _num(before.scale[key]), _num(after.scale[key]))
    table.add_row("slip fraction", _num(before.slip_fraction, ".4f"),
                  _num(after.slip_fraction, ".4f"))
    table.add_row("worst alpha", _alpha(before.alpha_max), _alpha(after.alpha_max))
    table.add_row("stiffness used", "nominal", "redistributed" if st.improved else
                  "nominal (kept: see below)")
    return table


def levels_table(report: Report) -> Table:
    """The levels of the verdict (:data:`~grasp_planner.report.document.LEVELS`): true, false or not
    evaluated, and why; the gate's levels are marked."""
    verdict = report.verdict or report.judge()
    from grasp_planner.report.document import LEVELS

    gate = LEVELS[:LEVELS.index(verdict.require) + 1]
    table = Table(title=f"levels of the verdict (gate --require {verdict.require})")
    for name in ("level", "value", "why"):
        table.add_column(name, justify="left")
    for name in LEVELS:
        lv = report.levels[name]
        value = {True: "[green]yes[/]", False: "[red]no[/]", None: "—"}[lv.value]
        table.add_row(name + (" *" if name in gate else ""), value, Text(printable(lv.reason)))
    return table


def verdict_line(report: Report) -> str:
    """The headline: whether the gate passes and, if not, which level failed and why."""
    v = report.verdict or report.judge()
    if v.passed or v.failed is None:
        return f"[green]verdict: passes --require {v.require}[/]"
    level = report.levels[v.failed]
    return (f"[red]verdict: FAILS --require {v.require}: {v.failed} "
            f"{'not evaluated' if level.value is None else 'fails'}[/] — "
            + _markup_safe(level.reason))


def gripper_line(g) -> str:
    """One line for a two-pad pinch (the report's ``gripper`` section)."""
    grip = (f"{g.grip_force:.3g} N" if g.grip_force is not None and g.grip_force < float("inf")
            else "none found")
    line = (f"gripper: pinch {g.width * 1e3:.3g} mm wide; grip force for safety factor "
            f"{g.safety_factor:g}: {grip} (max {g.squeeze:g} N, alpha {_num(g.alpha, '.3f')} "
            f"there); COM {g.offset * 1e3:.3g} mm from the pinch")
    if g.max_offset is None or g.max_offset != g.max_offset:
        line += ", slips at any offset"
    elif g.max_offset == float("inf"):
        line += ", any offset holds"
    else:
        line += (f", at most {g.max_offset * 1e3:.3g} mm before it turns between the pads "
                 f"(alpha 1){'' if g.exact else ' (estimate)'}")
    return line


def _markup_safe(text: str) -> str:
    from rich.markup import escape

    return escape(printable(text))


def worst_push_table(worst: dict[str, WorstPush]) -> Table:
    """Per contact the disturbance (within the radii) that raises its V fastest, and the rate."""
    table = Table(title="hardest push per contact (first order)")
    for name in ("contact", "force [N]", "torque [N·m]", "δV [N]"):
        table.add_column(name, justify="left" if name == "contact" else "right")
    for frame, push in worst.items():
        w = push.wrench
        table.add_row(printable(frame), " ".join(_num(v, "+.2f") for v in w[:3]),
                      " ".join(_num(v, "+.3f") for v in w[3:]), _num(push.rate, ".3g"))
    return table


def print_report(report: Report, console: Console) -> None:
    """Print the contact table, status, solver line, disturbances and stiffness sections."""
    console.print(contact_table(report))
    colour = {"holds": "green", "slips": "red", "infeasible": "red", "failed": "yellow"}
    line = f"[{colour[report.status]}]status: {report.status}[/]"
    if report.worst_contact is not None:
        line += (f"   max alpha {_num(report.max_alpha, '.3f')} at "
                 f"{printable(report.worst_contact)}   min margin {_num(report.min_margin)} N")
    if report.status == "slips" and report.best_max_alpha is not None:
        line += f"   best achievable max alpha {_num(report.best_max_alpha, '.4g')}"
    console.print(line)
    console.print(verdict_line(report), soft_wrap=True)  # one line, however long
    if report.reason:
        console.print(f"reason: {printable(report.reason)}", markup=False)
    s = report.solver
    console.print(f"solver: {s.backend} {s.status}, {s.iterations} iterations, "
                  f"{s.solve_time_s * 1e3:.2f} ms", markup=False)
    console.print(levels_table(report))
    if report.gripper is not None:
        console.print(gripper_line(report.gripper), markup=False, soft_wrap=True)
    pads = pad_table(report)
    d = report.disturbances
    if pads is not None and d is not None:
        console.print(pads)
    if d is not None:
        line = (f"disturbances: {d.samples} samples, slip fraction {d.slip_fraction:.4f}, "
                f"alpha p50 {_num(d.alpha_p50, '.3f')}, p95 {_num(d.alpha_p95, '.3f')}, "
                f"max {_num(d.alpha_max, '.3f')}")
        if "inf" in (_num(d.alpha_p50), _num(d.alpha_p95), _num(d.alpha_max)):
            line += (f" ({SEPARATES} in {100 * d.separated_fraction:.3g} % of the samples)")
        console.print(line, markup=False)
        if d.worst_directions:
            console.print(worst_push_table(d.worst_directions))
    table = stiffness_table(report)
    if table is not None:
        console.print(table)
        if report.stiffness is not None and report.stiffness.note:
            console.print(f"stiffness redistribution: {printable(report.stiffness.note)}",
                          markup=False)
    if report.simulation:
        console.print(report.simulation.summary, markup=False)
    for note in report.notes:
        console.print(f"note: {printable(note)}", markup=False)
