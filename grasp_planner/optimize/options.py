"""The options of the force problem: one frozen, validated object.

:class:`ForceOptions` is what :func:`~grasp_planner.optimize.optimize_forces`,
:class:`~grasp_planner.optimize.ForceOptimizer`, the planner
(:func:`~grasp_planner.analysis.planner.analyse_grasp`), the batch jobs and the grasp search share:
the limit-surface model, the objective, the backend and the soft-contact method, the α
target and the refinement's switches. The problem's data (the grasp, its load, the robust
objective's disturbances and sensitivity) are not options: they are arguments of the solve.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass
from typing import Any

from grasp_planner.errors import InputError, check_bool, check_choice, check_int, check_real, quote
from grasp_planner.mechanics.limit_surface import MAX_FACETS, MODELS
from grasp_planner.optimize.spec import NORMS, OBJECTIVES, SOFT_METHODS

BACKENDS = ("clarabel", "cvxpy")


@dataclass(frozen=True)
class ForceOptions:
    """How the contact forces are optimised (validated on construction: a bad field is an
    :class:`~grasp_planner.errors.InputError` naming it).

    Attributes:
        model: limit surface, ``linear`` | ``ellipse`` | ``exact`` | ``box`` (point
            contacts always use the Coulomb cone).
        objective: ``min_alpha`` | ``max_margin`` | ``min_force`` | ``robust``.
        backend: ``clarabel`` (direct, default) or ``cvxpy`` (readable reference).
        soft: ``refine`` (default) or ``conservative``: how Hertz soft contacts' A(f_n) is
            handled.
        alpha_target: the α bound of ``min_force`` (> 0); 1.0 = just not slipping, 1/s for a
            safety factor s on the friction capacity.
        norm: ``sum`` or ``max``: the norm of the normal forces ``min_force`` minimises.
        n_facets: facets of the ``exact`` surface's inner polygon.
        tol: Clarabel's tolerances (gap and feasibility), in (0, 1).
        parametrize: cvxpy backend only: DPP parameters (True) or a rebuild per solve.
        model_steps: refinement tries first-order model steps before majorisation rounds
            (False: majorisation rounds only, the slower method the model steps are checked
            against).
        dual_certificate: the start, and an accepted model step's answer that kept its
            promise, are first offered to the dual certificate
            (:mod:`~grasp_planner.optimize.certificate`) before the model program there is
            solved (False: always solved).
        optimistic_start: max_margin refinement (linear model, a normal-force limit) first
            solves the relaxation at f_n = f_max, m_n = 0, whose answer is returned if it is
            optimal for the true criterion (False: the conservative start only).
    """

    model: str = "linear"
    objective: str = "min_alpha"
    backend: str = "clarabel"
    soft: str = "refine"
    alpha_target: float = 1.0
    norm: str = "sum"
    n_facets: int = 16
    tol: float = 1e-9
    parametrize: bool = True
    model_steps: bool = True
    dual_certificate: bool = True
    optimistic_start: bool = True

    def __post_init__(self) -> None:
        check_choice("limit-surface model", self.model, MODELS)
        check_choice("objective", self.objective, OBJECTIVES)
        check_choice("backend", self.backend, BACKENDS)
        check_choice("soft-contact method", self.soft, SOFT_METHODS)
        check_choice("norm", self.norm, NORMS)
        fields = {
            "alpha_target": check_real("alpha_target", self.alpha_target, 0, lo_open=True),
            "n_facets": check_int("n_facets", self.n_facets, 1, MAX_FACETS),
            "tol": check_real("tol", self.tol, 0.0, 1.0, lo_open=True, hi_open=True),
        }
        for name in ("parametrize", "model_steps", "dual_certificate", "optimistic_start"):
            fields[name] = check_bool(name, getattr(self, name))
        for name, value in fields.items():  # (normalised: numpy scalars become Python's)
            object.__setattr__(self, name, value)

    def replace(self, **changes: Any) -> ForceOptions:
        """A copy with ``changes`` (field names) applied, validated again."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise InputError(f"ForceOptions: no field {quote(sorted(unknown)[0])}")
        return dataclasses.replace(self, **changes)

    @property
    def solver_key(self) -> tuple:
        """What besides the layout decides a kept Clarabel optimiser's answers."""
        return (self.soft, self.tol, self.model_steps, self.dual_certificate,
                self.optimistic_start)


class Unset(enum.Enum):
    """The value of a keyword left out: the field then comes from ``options``."""

    UNSET = "unset"

    def __repr__(self) -> str:
        return "UNSET"


UNSET = Unset.UNSET


def check_options(options: Any) -> ForceOptions:
    """``options`` as a :class:`ForceOptions` (None: the defaults), else InputError."""
    if options is None:
        return DEFAULT
    if not isinstance(options, ForceOptions):
        raise InputError(f"options: must be a ForceOptions or None (got {quote(options)})")
    return options


def merge(options: Any, given: dict[str, Any]) -> ForceOptions:
    """``options`` (None: the defaults) with the keywords of ``given`` that were passed
    (not :data:`UNSET`) applied: how the functions that take both route their keywords."""
    base = check_options(options)
    changes = {name: value for name, value in given.items() if value is not UNSET}
    return base.replace(**changes) if changes else base


DEFAULT = ForceOptions()

__all__ = ["BACKENDS", "DEFAULT", "UNSET", "ForceOptions", "Unset", "check_options", "merge"]
