"""Candidates of a grasp search and their ranking: what became of each, best first.

A :class:`Candidate` keeps its fate (one of :data:`FATES`) and, when it was placed, its
joint angles, object pose, object file and report; a :class:`SearchResult` holds all of
them and ranks the holding ones by ``survival`` (stable first, then the smallest slip
fraction under the file's disturbances, then the largest margin), ``margin`` (larger
first) or ``squeeze`` (smaller first; grasps that cannot keep the safety factor after those
that can, by α). Both are
picklable (a candidate's Grasp is rebuilt from its object file on first use) and have
``to_dict()`` for JSON.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grasp_planner.errors import GraspPlannerError

#: What became of a candidate: it holds, or the first check it failed, in the order they are
#: made (see :mod:`grasp_planner.search.synthesis`).
FATES = ("holds", "unreachable", "collision", "off_pad", "no_force_closure", "infeasible",
         "slips", "unstable", "not_robust")
RANKS = ("survival", "margin", "squeeze")


@dataclass
class Candidate:
    """One candidate grasp and what became of it.

    ``fate`` is one of :data:`FATES`; ``detail`` says why. For a placed candidate, ``q``
    (nq,), ``position`` (3,) [m] and ``rotation`` (3, 3) give the grasp, ``document`` the
    object file that re-plans it and ``report`` (a :class:`~grasp_planner.report.document.Report`,
    ``min_alpha``) its analysis. ``score`` is the ranking value (survival: the slip
    fraction, smaller is better; margin [N], larger is better; or squeeze Σ f_n [N],
    smaller is better); None when not ranked. ``margin`` [N] is the largest worst-case
    slip margin at the hand's limits (ranks ``survival`` and ``margin``).
    """

    index: int
    fate: str
    detail: str = ""
    q: np.ndarray | None = None
    position: np.ndarray | None = None
    rotation: np.ndarray | None = None
    offsets: np.ndarray | None = None  # (k, 3) contact points in their finger frames [m]
    ik_distance: float | None = None  # largest pad-to-surface distance [m]
    ik_angle: float | None = None  # largest pad-normal misalignment [deg]
    penetration: float | None = None  # deepest checked penetration [m]
    report: Any = None
    score: float | None = None
    margin: float | None = None
    document: dict | None = None
    robot: str = ""
    _grasp: Any = field(default=None, repr=False, compare=False)

    @property
    def holds(self) -> bool:
        return self.fate == "holds"

    @property
    def max_alpha(self) -> float:
        return float(self.report.max_alpha) if self.report is not None else math.nan

    @property
    def slip_fraction(self) -> float:
        dist = self.report.disturbances if self.report is not None else None
        return float(dist.slip_fraction) if dist is not None else math.nan

    @property
    def stable(self) -> bool | None:
        """Whether the analysis found the equilibrium stable (None: not analysed)."""
        stability = self.report.stability if self.report is not None else None
        return None if stability is None else bool(stability.stable)

    @property
    def peak_normal_force(self) -> float:
        if self.report is None or not self.report.contacts:
            return math.nan
        return float(max(c.force[2] for c in self.report.contacts))

    @property
    def peak_joint_torque(self) -> float:
        if self.report is None or not self.report.joint_torques:
            return math.nan
        return float(max(abs(v) for v in self.report.joint_torques.values()))

    @property
    def grasp(self):
        """The :class:`~grasp_planner.mechanics.grasp.Grasp` of this candidate (built on first
        use)."""
        if self._grasp is None:
            if self.document is None:
                raise GraspPlannerError(f"candidate {self.index} ({self.fate}) was not placed")
            from grasp_planner.analysis.kinematics import build_grasp
            from grasp_planner.io.object_file import Scene

            self._grasp = build_grasp(self.robot, Scene.from_dict(self.document,
                                                                  source="<candidate>"))
        return self._grasp

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_grasp"] = None  # rebuilt from the document (a Grasp holds Pinocchio objects)
        return state

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (numbers, lists; the report as its own ``to_dict``)."""
        def arr(a):
            return None if a is None else np.asarray(a).tolist()

        out = {"index": self.index, "fate": self.fate, "detail": self.detail,
               "score": self.score, "margin": self.margin, "q": arr(self.q),
               "position": arr(self.position),
               "rotation": arr(self.rotation), "offsets": arr(self.offsets),
               "ik_distance": self.ik_distance,
               "ik_angle": self.ik_angle, "penetration": self.penetration}
        if self.report is not None:
            out.update(max_alpha=self.max_alpha, min_margin=float(self.report.min_margin),
                       slip_fraction=self.slip_fraction,
                       peak_normal_force=self.peak_normal_force,
                       peak_joint_torque=self.peak_joint_torque,
                       report=self.report.to_dict())
        return _finite(out)


@dataclass
class SearchResult:
    """All candidates of a search: ``ranked`` (holding, best first) and ``candidates`` (all)."""

    candidates: list[Candidate]
    rank: str
    safety: float
    seed: int
    elapsed: float = 0.0

    @property
    def ranked(self) -> list[Candidate]:
        holding = [c for c in self.candidates if c.holds]
        return sorted(holding, key=lambda c: _sort_key(c, self.rank))

    @property
    def best(self) -> Candidate | None:
        ranked = self.ranked
        return ranked[0] if ranked else None

    def counts(self) -> dict[str, int]:
        """Number of candidates per fate (every fate listed, 0 included)."""
        return {fate: sum(c.fate == fate for c in self.candidates) for fate in FATES}

    def __iter__(self):
        return iter(self.ranked)

    def __len__(self) -> int:
        return len(self.ranked)

    def __getitem__(self, i):
        return self.ranked[i]

    def to_dict(self) -> dict[str, Any]:
        ranked = self.ranked
        order = {c.index: k for k, c in enumerate(ranked)}
        return {"rank": self.rank, "safety": self.safety, "seed": self.seed,
                "n": len(self.candidates), "counts": self.counts(),
                "elapsed_s": self.elapsed,
                "best": ranked[0].index if ranked else None,
                "candidates": [{**c.to_dict(), "rank": order.get(c.index)}
                               for c in self.candidates]}


def _sort_key(c: Candidate, rank: str) -> tuple:
    if rank == "survival":
        # what survives first: a stable equilibrium, then the fewest disturbances that make
        # a contact slip (not evaluated: last), then the nominal margin as tie-breaker
        fraction = c.slip_fraction
        return (0 if c.stable else 1, fraction if math.isfinite(fraction) else math.inf,
                -(c.margin if c.margin is not None else -math.inf), c.index)
    if rank == "margin":
        return (-(c.score if c.score is not None else -math.inf), c.index)
    # squeeze: grasps keeping the safety factor first (least squeeze), then the rest by α
    if c.score is not None:
        return (0, c.score, c.index)
    return (1, c.max_alpha, c.index)


def _finite(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value



__all__ = ["FATES", "RANKS", "Candidate", "SearchResult"]
