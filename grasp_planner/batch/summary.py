"""The batch summary: counts by status, by level of the verdict reached, and max-α
percentiles over the whole results folder.

The counts cover every row in the folder (this run's and earlier runs'), so a resumed
batch ends with the summary of the complete dataset; ``run`` says what this run did.
Percentiles are over the rows that have a max α (not the errors, nor infeasible grasps
without forces), by linear interpolation between order statistics (numpy's default).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from grasp_planner.batch.runner import RunStats
from grasp_planner.errors import printable
from grasp_planner.report.document import LEVELS

#: The statuses counted on the summary's first line, in order; others follow them.
MAIN_STATUSES = ("holds", "slips", "infeasible", "failed", "error")
PERCENTILES = (5, 50, 95)
#: The columns of the results that :func:`summarize` reads.
COLUMNS = ("grasp_id", "status", "level", "max_alpha", "error")


def summarize(table, stats: RunStats, out: str, *, max_errors: int = 5) -> dict[str, Any]:
    """The summary of a results table (Arrow) and of the run that wrote it, as JSON data."""
    statuses = table.column("status").to_pylist()
    counts = {s: 0 for s in MAIN_STATUSES}
    for s in statuses:
        counts[str(s)] = counts.get(str(s), 0) + 1
    # a row reaches its level and every level before it (a batch simulates nothing)
    levels = table.column("level").to_pylist()
    reached = {name: sum(lv is not None and LEVELS.index(lv) >= k for lv in levels)
               for k, name in enumerate(LEVELS) if name != "simulated"}
    alphas = np.array([a for a in table.column("max_alpha").to_pylist() if a is not None],
                      dtype=float)
    alpha: dict[str, float | None] = {f"p{p}": None for p in PERCENTILES}
    alpha["max"] = None
    if alphas.size:
        alpha = {f"p{p}": float(v) for p, v in zip(PERCENTILES,
                                                   np.percentile(alphas, PERCENTILES),
                                                   strict=True)}
        alpha["max"] = float(alphas.max())
    errors = [{"grasp_id": g, "error": e}
              for g, s, e in zip(table.column("grasp_id").to_pylist(), statuses,
                                 table.column("error").to_pylist(), strict=True)
              if s == "error"][:max_errors]
    return {
        "results": out,
        "grasps": table.num_rows,
        "statuses": counts,
        "holds": counts["holds"], "slips": counts["slips"],
        "infeasible": counts["infeasible"], "failed": counts["failed"],
        "errors": counts["error"],
        "reached": reached,
        "max_alpha": alpha,
        "first_errors": errors,
        "run": {
            "units": stats.units, "already_done": stats.skipped,
            "units_planned": stats.units_done, "rows_written": stats.rows_written,
            "tasks": stats.tasks_done, "workers": stats.workers,
            "workers_lost": stats.workers_lost, "tasks_rescheduled": stats.tasks_rescheduled,
            "tasks_given_up": stats.tasks_given_up, "elapsed_s": stats.elapsed_s,
            "grasps_per_s": stats.rate, "interrupted": stats.interrupted,
        },
    }


def print_summary(summary: dict[str, Any], console) -> None:
    """The summary as a few lines of text on a rich console."""
    run = summary["run"]
    head = f"{summary['grasps']} grasps in {summary['results']}"
    if run["rows_written"] or not run["already_done"]:
        head += (f" (this run: {run['rows_written']} in {run['elapsed_s']:.1f} s, "
                 f"{run['grasps_per_s']:.1f} grasps/s on {run['workers']} workers")
        head += f"; {run['already_done']} already there)" if run["already_done"] else ")"
    else:
        head += " (all already there: nothing to do)"
    console.print(head, markup=False, highlight=False, soft_wrap=True)
    counts = ", ".join(f"{'errors' if k == 'error' else k} {v}"
                       for k, v in summary["statuses"].items())
    console.print(f"  {counts}", markup=False, highlight=False)
    reached = ", ".join(f"{k} {v}" for k, v in summary["reached"].items())
    console.print(f"  levels reached: {reached}", markup=False, highlight=False)
    alpha = summary["max_alpha"]
    if alpha["max"] is not None:
        text = "  ".join(f"{k} {v:.4g}" for k, v in alpha.items())
        console.print(f"  max α: {text}", markup=False, highlight=False)
    if run["workers_lost"]:
        console.print(f"  workers lost: {run['workers_lost']} ({run['tasks_rescheduled']} "
                      f"tasks rescheduled, {run['tasks_given_up']} given up)",
                      markup=False, highlight=False)
    for e in summary["first_errors"]:
        console.print(f"  error {printable(str(e['grasp_id']))}: {e['error']}", markup=False,
                      highlight=False, soft_wrap=True)
    if summary["errors"] > len(summary["first_errors"]):
        console.print(f"  ... {summary['errors'] - len(summary['first_errors'])} more errors "
                      "(column 'error' of the results)", markup=False, highlight=False)
    if run["interrupted"]:
        console.print("  interrupted: run the same command again to plan the rest",
                      markup=False, highlight=False)


__all__ = ["COLUMNS", "print_summary", "summarize"]
