"""The result of a force optimisation: forces, slip measures, status, and self-checks.

Every slip measure here is recomputed from the forces by :mod:`grasp_planner.mechanics.slip`
with each contact's own A(f_n) (not the A the solver froze), so a solution checks
itself independently of the solver: :meth:`ForceSolution.equilibrium_residual`
(G f + w_ext) and :meth:`ForceSolution.cone_residuals` (by how much each contact
violates α_i ≤ α_limit or its normal-force bounds, in newtons).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from grasp_planner.mechanics import slip
from grasp_planner.mechanics.grasp import Grasp
from grasp_planner.report.sections import to_jsonable


@dataclass
class ForceSolution:
    """Contact forces that hold the object, with their slip ratios and how they were found.

    Attributes:
        forces: stacked contact forces (m,) [N, N·m]: the optimum (``optimal``), the best
            forces found (``slips``), or None (``infeasible``, ``failed``).
        status: ``optimal``; ``slips`` (the forces balance the load within the normal-force
            and torque bounds but some α_i exceeds the limit); ``infeasible`` (no forces
            balance the load within the bounds); ``failed`` (a numerical failure).
            ``feasible``: the forces hold the object (``optimal``).
        reason: why not (``slips`` / ``infeasible`` / ``failed``), else "".
        alpha, margin (n,): slip ratio α_i and margin f_max − g [N] (slip.alpha / slip.margin);
            NaN when there are no forces.
        A (n,): each contact's torsion–shear ratio A(f_n) [1/m] (inf for point contacts);
            patch_radius (n,) [m].
        max_alpha, worst_contact, worst_frame: max_i α_i, its index i and the frame name
            of contact i (None without forces): the report's ``worst_contact`` is that
            frame name, ``worst_frame`` here (the index keeps its name, so existing code
            such as ``alpha[sol.worst_contact]`` stays right). For a slipping
            ``min_alpha`` problem ``best_max_alpha`` is the smallest max α the limits
            allow (> 1).
        objective_value: the achieved objective, recomputed from the forces: max α
            (min_alpha), min margin [N] (max_margin), Σ f_n or max f_n [N] (min_force),
            worst-case margin over the disturbances [N] (robust).
        w_ext: the load (6,) [N, N·m] the forces balance (the grasp's unless given to solve).
        particular: minimum-norm solution −G⁺ w_ext (m,); internal = forces − particular ∈ null(G).
        joint_torques: Jᵀ f (nv,) [N·m] or None.
        iterations: interior-point iterations, all solves (retries included); cone_solves:
            convex solves (Dinkelbach steps and soft-contact refinements);
            refine_iterations: soft-contact refinement rounds.
        solve_time: wall-clock time [s]; soft_method: ``constant`` | ``conservative`` |
            ``refine`` (a proven stationary point, or the relaxation's optimal answer) |
            ``refine-fallback`` (the conservative start, unproven) | ``refine-unproven``
            (another refined iterate than the proven one, or the refinement ended at its
            round limit or on a solver failure); see :mod:`grasp_planner.optimize`.
    """

    grasp: Grasp = field(repr=False)
    forces: np.ndarray | None
    status: str
    reason: str
    model: str
    objective: str
    backend: str
    w_ext: np.ndarray | None = None
    alpha_limit: float = 1.0
    n_facets: int = 16
    objective_value: float = float("nan")
    best_max_alpha: float | None = None
    solver_status: str = ""
    iterations: int = 0
    cone_solves: int = 0
    refine_iterations: int = 0
    solve_time: float = 0.0
    soft_method: str = "constant"

    def __post_init__(self) -> None:
        self.w_ext = np.array(self.grasp.w_ext if self.w_ext is None else self.w_ext, dtype=float)

    # the derived arrays are computed on first use (a planner re-solving thousands of
    # times may only read .forces), then kept; reset() forgets them
    def _per_contact(self, value) -> np.ndarray:
        if self.forces is None or value is None:
            return np.full(len(self.grasp.contacts), np.nan)
        fn = self.forces[self.grasp.normal_index]
        return np.array([float(value(c.model, x)) for c, x in zip(self.grasp.contacts, fn,
                                                                  strict=True)])

    @cached_property
    def alpha(self) -> np.ndarray:
        """Slip ratio α_i (n,) by :func:`~grasp_planner.mechanics.slip.alpha`, own A(f_n); NaN if
        no forces."""
        if self.forces is None:
            return self._per_contact(None)
        return slip.alpha(self.forces, self.grasp.contacts, self.model, self.n_facets)

    @cached_property
    def margin(self) -> np.ndarray:
        """Slip margin f_max − g (n,) [N] by :func:`~grasp_planner.mechanics.slip.margin`; NaN if
        no forces."""
        if self.forces is None:
            return self._per_contact(None)
        return slip.margin(self.forces, self.grasp.contacts, self.model, self.n_facets)

    @cached_property
    def A(self) -> np.ndarray:
        """Torsion–shear ratio A(f_n) (n,) [1/m]; inf for point contacts."""
        return self._per_contact(lambda model, fn: model.torsion_shear_ratio(fn))

    @cached_property
    def patch_radius(self) -> np.ndarray:
        """Contact patch radius a(f_n) (n,) [m]; 0 for point contacts."""
        return self._per_contact(lambda model, fn: model.patch_radius(fn))

    @cached_property
    def particular(self) -> np.ndarray:
        """Minimum-norm forces −G⁺ w_ext (m,) that balance the load."""
        return -np.linalg.pinv(self.grasp.G) @ self.w_ext

    @cached_property
    def internal(self) -> np.ndarray | None:
        """forces − particular (m,), in null(G); None without forces."""
        return None if self.forces is None else self.forces - self.particular

    @cached_property
    def joint_torques(self) -> np.ndarray | None:
        """τ = Jᵀ f (nv,) [N·m], or None without forces or a hand Jacobian."""
        if self.forces is None or self.grasp.J is None:
            return None
        return self.grasp.J.T @ self.forces

    def reset(self) -> None:
        """Forget the derived arrays (after changing ``forces`` by hand)."""
        for name in ("alpha", "margin", "A", "patch_radius", "particular", "internal",
                     "joint_torques"):
            self.__dict__.pop(name, None)

    @property
    def feasible(self) -> bool:
        """Whether the forces hold the object (status ``optimal``)."""
        return self.status == "optimal" and self.forces is not None

    @property
    def max_alpha(self) -> float:
        """max_i α_i (the best achievable value when infeasible, if known, else NaN)."""
        if self.forces is None:
            return float(self.best_max_alpha) if self.best_max_alpha is not None else float("nan")
        return float(np.max(self.alpha))

    @property
    def worst_contact(self) -> int | None:
        """Index of the contact closest to slipping (largest α), None without forces."""
        return None if self.forces is None else int(np.argmax(self.alpha))

    @property
    def worst_frame(self) -> str | None:
        """Frame of the contact closest to slipping (the report's ``worst_contact``), None
        without forces."""
        i = self.worst_contact
        return None if i is None else self.grasp.contacts[i].frame

    def is_optimal(self) -> bool:
        """Whether the optimiser reached its optimum (and the forces passed the checks)."""
        return self.feasible

    def equilibrium_residual(self) -> np.ndarray:
        """G f + w_ext (6,) [N, N·m]; NaN without forces."""
        if self.forces is None:
            return np.full(6, np.nan)
        return self.grasp.G @ self.forces + self.w_ext

    def cone_residuals(self) -> np.ndarray:
        """Per-contact violation (n,) [N]: max(0, (α_i − α_lim) f_max,i, f_min − f_n, f_n − f_max).

        Recomputed from the forces with each contact's own A(f_n); 0 for a contact that
        satisfies its criterion and bounds.
        """
        g = self.grasp
        if self.forces is None:
            return np.full(len(g.contacts), np.nan)
        fn = self.forces[g.normal_index]
        fmax = np.array([float(c.model.max_shear(x)) for c, x in zip(g.contacts, fn, strict=True)])
        with np.errstate(invalid="ignore"):
            friction = np.where(np.isfinite(self.alpha), (self.alpha - self.alpha_limit) * fmax,
                                np.inf)
        lim = g.limits
        return np.maximum.reduce([np.zeros_like(fn), friction, lim.min_normal - fn,
                                  fn - lim.max_normal])

    def torque_residual(self) -> np.ndarray | None:
        """max(0, |Jᵀf| − τ_max) (nv,) [N·m], or None without a Jacobian or torque limits."""
        g = self.grasp
        if self.joint_torques is None or g.limits.joint_torque is None:
            return None
        return np.maximum(0.0, np.abs(self.joint_torques) - np.asarray(g.limits.joint_torque))

    def to_dict(self) -> dict:
        """A JSON-ready dict (inf and NaN become None)."""
        keys = ("status", "feasible", "reason", "model", "objective", "backend", "objective_value",
                "max_alpha", "worst_contact", "worst_frame", "best_max_alpha", "forces", "alpha",
                "margin", "A", "patch_radius", "w_ext", "particular", "internal", "joint_torques",
                "solver_status", "iterations", "cone_solves",
                "refine_iterations", "solve_time", "soft_method")
        return {k: to_jsonable(getattr(self, k)) for k in keys}

    def __repr__(self) -> str:
        return (f"<ForceSolution {self.status} {self.objective}/{self.model}: max α = "
                f"{self.max_alpha:.4g}, {self.backend}, {self.cone_solves} solves, "
                f"{self.solve_time * 1e3:.2f} ms>")
