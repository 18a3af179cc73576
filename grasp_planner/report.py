"""The planner's report: a typed object whose ``to_dict()`` is the JSON of DESIGN.md §4.3."""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

STATUSES = ("holds", "slips", "infeasible")


@dataclass
class ContactReport:
    """One contact: its frame in the hand frame, its force and how close it is to slipping.

    ``force`` is [f_l, f_m, f_n, m_n] ([f_l, f_m, f_n] for a point contact) [N, N·m];
    ``mu`` the effective friction coefficient f_max / f_n (μ itself for Coulomb friction);
    ``A`` [1/m]; ``patch_radius`` [m]; ``alpha`` eq. 3; ``margin`` = −V [N].
    """

    frame: str
    model: str
    position: list[float]
    normal: list[float]
    tangents: list[list[float]]
    force: list[float]
    mu: float
    A: float | None
    patch_radius: float
    alpha: float
    margin: float


@dataclass
class Report:
    """Everything :func:`grasp_planner.plan` found about one grasp."""

    robot: str
    object: str
    model: str
    objective: str
    status: str
    max_alpha: float
    worst_contact: str | None
    min_margin: float
    contacts: list[ContactReport]
    joint_torques: dict[str, float]
    internal_forces: list[float]
    solver: dict[str, Any]
    disturbances: dict[str, Any] | None = None
    stiffness: dict[str, Any] | None = None
    simulation: dict[str, Any] | None = None  # MuJoCo verification (grasp_planner.sim)
    reason: str | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def holds(self) -> bool:
        """True when the grasp holds the object under the nominal load."""
        return self.status == "holds"

    @property
    def exit_code(self) -> int:
        """The CLI's exit code: 0 the grasp holds, 1 it cannot hold the object."""
        return 0 if self.holds else 1

    def to_dict(self) -> dict[str, Any]:
        """The JSON report (DESIGN.md §4.3); non-finite numbers become null."""
        data = asdict(self)
        for key in ("reason", "notes", "simulation"):
            if not data[key]:
                del data[key]
        return _finite(data)

    def to_json(self, indent: int | None = 2) -> str:
        """The report as JSON text (strict: no NaN/Infinity)."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    def write_json(self, path: str | os.PathLike) -> None:
        """Write the JSON report atomically (a temporary file renamed into place)."""
        write_atomic(Path(path), self.to_json() + "\n")


def _finite(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers never see a half-written file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
