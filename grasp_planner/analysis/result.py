"""Everything one planner run produced: the report plus the arrays behind it.

The JSON report (:class:`~grasp_planner.report.document.Report`) holds numbers a person or a
script reads; figures need more — the grasp (contact frames, hand, object, q), the
planned force vector, the force sensitivity S and the disturbance wrenches that were
sampled. :class:`PlanResult` keeps them together so that pictures are drawn from the
run itself, never by planning again. Nothing here is written to the JSON report.

Disturbed forces (Kao & Cutkosky's compliant model): f' = f + S δw, with S (m × 6)
at nominal joint stiffness (``after=False``) or at the redistributed stiffness
(``after=True``, joint stiffness k_θ ⊙ s with s the report's ``joint_scale``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from grasp_planner.report.document import Report


@dataclass
class PlanResult:
    """One run of :func:`grasp_planner.analysis.planner.analyse`.

    Attributes:
        report: the JSON report.
        grasp: the :class:`~grasp_planner.mechanics.grasp.Grasp` (contacts, G, J, hand, scene, q).
        forces: planned contact forces (m,) [N, N·m], or None when infeasible.
        sensitivity: S (m × 6) at nominal stiffness, or None (singular grasp stiffness).
        wrenches: the sampled disturbance wrenches (N × 6) [N, N·m], or None.
        before: :class:`~grasp_planner.analysis.disturbances.DisturbanceStats` at nominal stiffness.
        redistribution: :class:`~grasp_planner.analysis.redistribute.Redistribution`, or None.
        worst: :class:`~grasp_planner.analysis.disturbances.WorstDirections`, or None.
    """

    report: Report
    grasp: Any
    forces: np.ndarray | None = None
    sensitivity: np.ndarray | None = None
    wrenches: np.ndarray | None = None
    before: Any = None
    redistribution: Any = None
    worst: Any = None

    @property
    def has_disturbances(self) -> bool:
        """True when disturbances were evaluated (a feasible grasp with a compliant model)."""
        return self.wrenches is not None and self.sensitivity is not None

    def sensitivity_after(self) -> np.ndarray | None:
        """S (m × 6) at the redistributed joint stiffness; None without a redistribution."""
        if self.redistribution is None:
            return None
        from grasp_planner.mechanics.stiffness import contact_stiffness, force_sensitivity

        K = contact_stiffness(self.grasp, self.redistribution.joint_scale)
        return force_sensitivity(self.grasp, K)

    def subsample(self, n: int = 1500, seed: int = 0) -> np.ndarray:
        """Indices of at most ``n`` of the disturbance samples (sorted, reproducible)."""
        if self.wrenches is None:
            return np.zeros(0, dtype=int)
        total = len(self.wrenches)
        if total <= n:
            return np.arange(total)
        return np.sort(np.random.default_rng(seed).choice(total, n, replace=False))

    def disturbed(self, index: Any = None, after: bool = False
                  ) -> tuple[np.ndarray, np.ndarray] | None:
        """(forces f + S δw_k (k × m), α (k × n_contacts)) of the samples ``index`` (default all).

        S at nominal stiffness, or redistributed with ``after``; None when that was not
        evaluated in this run.
        """
        from grasp_planner.analysis.disturbances import disturbed_alpha

        S = self.sensitivity_after() if after else self.sensitivity
        if self.wrenches is None or self.forces is None or S is None:
            return None
        W = self.wrenches if index is None else self.wrenches[index]
        return (self.forces + W @ S.T,
                disturbed_alpha(self.grasp, self.forces, S, W, model=self.report.model))

    def worst_alpha(self, after: bool = False) -> np.ndarray | None:
        """Per disturbance sample, the largest α over the contacts (N,); None if not evaluated."""
        stats = self.before
        if after:
            stats = None if self.redistribution is None else self.redistribution.after
        return None if stats is None else stats.worst_alpha


__all__ = ["PlanResult"]
