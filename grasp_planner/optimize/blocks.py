"""One contact as the force optimiser sees it, and the numbers that change between solves.

A :class:`ContactBlock` holds a contact's kind (Coulomb cone, polyhedral limit surface,
ellipse), its capacity law D = κ f_n^γ and its torsion–shear ratio A(f_n); the
:class:`Parameters` (capacity_scale, tau_coef, A, θ, f̄) are what a
:class:`~grasp_planner.optimize.spec.ProblemSpec` leaves free, rewritten in place between solves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from grasp_planner.errors import InputError
from grasp_planner.mechanics.contact import ContactModel, SoftContact
from grasp_planner.mechanics.limit_surface import EllipseSurface
from grasp_planner.mechanics.slip import surface_of

#: the largest capacity coefficient κ [N^(1−γ)] the program uses (μ for Coulomb friction).
#: Beyond it friction is "infinite" for any grasp force: with μ = 1e12 the friction rows'
#: coefficients were 12 orders of magnitude above the others and Clarabel declared the
#: bounded program unbounded. The program then uses this κ; the verifier judges the forces
#: with the true κ (their α is only smaller), so a verdict never rests on the clamp.
KAPPA_PROGRAM_MAX = 1e3


@dataclass(frozen=True)
class ContactBlock:
    """One contact as the optimiser sees it.

    ``kind``: ``point`` (Coulomb cone), ``polyhedral`` (``facets`` (K, 2) rows (c, d)) or
    ``ellipse``; ``kappa``, ``gamma``: capacity D = κ f_n^γ [N] as the program uses it (κ
    at most :data:`KAPPA_PROGRAM_MAX`); ``true_kappa``: the model's own κ (what the
    verifier judges with); ``variable_A``: A depends on f_n (a Hertz
    :class:`~grasp_planner.mechanics.contact.SoftContact` without an explicit A).
    """

    index: int
    sl: slice
    model: ContactModel
    kind: str
    kappa: float
    gamma: float
    facets: np.ndarray  # (K, 2); empty for point contacts and the ellipse
    variable_A: bool
    A_unit: float = 0.0  # A at f_n = 1 N (Hertz: A = A_unit f_n^(−1/3)), or the constant A
    true_kappa: float = 0.0  # 0: the same as kappa (not clamped)

    def __post_init__(self) -> None:
        if self.true_kappa == 0.0:
            object.__setattr__(self, "true_kappa", self.kappa)

    def A_of(self, fn) -> np.ndarray:
        """This contact's own A(f_n) [1/m] (0 for a point contact), any shape."""
        fn = np.asarray(fn, dtype=float)
        if self.variable_A:
            return self.A_unit * np.cbrt(1.0 / fn)
        return np.full_like(fn, self.A_unit)

    @property
    def fn(self) -> int:
        """Index of f_n in the stacked force vector."""
        return self.sl.start + 2

    @property
    def has_torsion(self) -> bool:
        return self.kind != "point"


def contact_block(index: int, sl: slice, model: ContactModel, surface_name: str,
                  n_facets: int) -> ContactBlock:
    """The :class:`ContactBlock` of ``model`` under limit surface ``surface_name``."""
    kappa, gamma = model.capacity_law()
    if not (kappa > 0 and math.isfinite(kappa) and 0.0 <= gamma <= 1.0):
        raise InputError(f"contacts[{index}]: capacity law f_max = {kappa} f_n^{gamma} "
                         "must have κ > 0 and 0 ≤ γ ≤ 1 to be a convex constraint")
    surface = surface_of(model, surface_name, n_facets)
    facets = np.zeros((0, 2))
    if surface is None:
        kind = "point"
    elif isinstance(surface, EllipseSurface):
        kind = "ellipse"
    else:
        facets = np.asarray(surface.facets(), dtype=float)
        if facets.ndim != 2 or facets.shape[1] != 2 or np.any(facets < 0):
            # c, d ≥ 0 is what lets u ≥ ‖f_t‖ and v ≥ |m_n| be relaxed as cones
            raise InputError(f"limit surface {surface_name!r}: facets must be rows (c, d) ≥ 0")
        kind = "polyhedral"
    variable = isinstance(model, SoftContact) and model.A is None
    if variable:
        ratio = float(model.torsion_shear_ratio(2.0) / model.torsion_shear_ratio(1.0))
        if abs(ratio - 2.0 ** (-1.0 / 3.0)) > 1e-9:  # the majorisation assumes Hertz scaling
            raise InputError(f"contacts[{index}]: A(f_n) must scale as f_n^(-1/3) (Hertz)")
    A_unit = float(model.torsion_shear_ratio(1.0)) if model.has_torsion else 0.0
    return ContactBlock(index, sl, model, kind, min(float(kappa), KAPPA_PROGRAM_MAX),
                        float(gamma), facets, variable, A_unit, true_kappa=float(kappa))


@dataclass
class Parameters:
    """The numbers of a spec that change between solves, each shape (n_scenarios, n_contacts).

    ``capacity_scale`` a: multiplier of the capacity D (the λ of a Dinkelbach step);
    ``tau_coef`` b: coefficient of τ in the friction rows (N ≤ a D + b τ); ``A``:
    torsion–shear ratio [1/m] (ignored for point contacts; Ā = A(f̄_n) at the anchor
    when majorising or linearising). The anchor of a majorised or linearised block (see
    :mod:`~grasp_planner.optimize.spec`): ``finv`` = 1 / f̄_n [1/N] and ``ybar`` = Ā |m̄_n|
    [N], the anchor's torsion term (both forms); ``theta`` θ [N] (the bound's curvature
    balance) and ``mbar`` = m̄_n [N·m], the anchor's moment (majorised only).
    """

    capacity_scale: np.ndarray
    tau_coef: np.ndarray
    A: np.ndarray
    theta: np.ndarray = field(default_factory=lambda: np.empty(0))  # empty: all ones
    finv: np.ndarray = field(default_factory=lambda: np.empty(0))  # empty: all ones
    ybar: np.ndarray = field(default_factory=lambda: np.empty(0))  # empty: all zeros
    mbar: np.ndarray = field(default_factory=lambda: np.empty(0))  # empty: all zeros

    def __post_init__(self) -> None:
        if self.theta.size == 0:
            self.theta = np.ones_like(self.A)
        if self.finv.size == 0:
            self.finv = np.ones_like(self.A)
        if self.ybar.size == 0:
            self.ybar = np.zeros_like(self.A)
        if self.mbar.size == 0:
            self.mbar = np.zeros_like(self.A)

    KEYS = ("capacity_scale", "tau_coef", "A", "theta", "finv", "ybar", "mbar")

    def copy(self) -> Parameters:
        return Parameters(*(getattr(self, k).copy() for k in self.KEYS))

    def with_scales(self, capacity_scale, tau_coef) -> Parameters:
        """The same A and anchor with a new capacity_scale and tau_coef (broadcast to the
        parameter shape)."""
        new_a, new_b = np.empty(self.A.shape), np.empty(self.A.shape)
        new_a[...], new_b[...] = capacity_scale, tau_coef
        return Parameters(new_a, new_b, self.A, self.theta, self.finv, self.ybar, self.mbar)

    def same_as(self, other: Parameters) -> bool:
        """Whether every array equals ``other``'s (then a solver needs no update)."""
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in self.KEYS)
