"""Contact models: what one fingertip contact can transmit.

A contact force is what the finger applies to the object, in contact
coordinates (z along the inward normal): ``[f_l, f_m, f_n]`` for a point
contact, ``[f_l, f_m, f_n, m_n]`` for soft and very-soft contacts.

Every model gives, at normal force f_n [N], the shear capacity
f_max(f_n) = κ f_n^γ [N] (the friction law integrated over the patch, see
:mod:`grasp_planner.mechanics.friction`), the patch radius a(f_n) [m] and the
torsion–shear ratio A(f_n) = f_max / m_max [1/m], so that the linear criterion
reads ‖f_t‖ + A |m_n| ≤ f_max (= μ f_n for Coulomb friction).

- :class:`PointContact`: no patch, Coulomb only, no torsion;
- :class:`SoftContact`: an elastic spherical pad of radius R on a rigid object;
  Hertz gives a = (3 f_n R* / (4 E*))^(1/3), E* = E / (1 − ν²), so A ∝ f_n^(−1/3),
  with R* the effective radius of the pad against the object's surface. With the
  object's principal curvatures κ₁, κ₂ at the contact (``object_curvatures``; a
  grasp built on a shape sets them), the relative curvatures are 1/R + κ₁ and 1/R + κ₂
  and R* = ((1/R + κ₁)(1/R + κ₂))^(−1/2) (Johnson, *Contact Mechanics*, §4.2, the
  equivalent radius of the elliptical contact): 1/R* = 1/R + 1/R_obj on a sphere, R on a
  flat face (κ = 0);
- :class:`VerySoftContact`: a flat pad with constant patch radius a, so A is constant
  (its modulus, Poisson ratio and optional thickness only set the pad stiffness,
  :mod:`grasp_planner.mechanics.pad`).

A = 1 / (ζ a) with ζ = :func:`grasp_planner.mechanics.limit_surface.max_torsion_ratio` of the
patch's shear-limit profile, unless an explicit A is given.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from grasp_planner.errors import (
    InputError,
    UnknownNameError,
    check_array,
    check_choice,
    check_real,
    quote,
)
from grasp_planner.mechanics.friction import Coulomb, FrictionLaw
from grasp_planner.mechanics.limit_surface import max_torsion_ratio
from grasp_planner.mechanics.pressure import PressureProfile, PressureSpec, as_profile


class ContactModel(ABC):
    """Interface of a contact type; arrays of normal forces broadcast everywhere."""

    name: str
    dim: int
    friction: FrictionLaw

    @property
    def has_torsion(self) -> bool:
        """Whether the contact transmits a moment about its normal (dim 4)."""
        return self.dim == 4

    @abstractmethod
    def capacity_law(self) -> tuple[float, float]:
        """(κ, γ) with f_max(f_n) = κ f_n^γ [N]."""

    def max_shear(self, f_n: ArrayLike) -> np.ndarray:
        """Shear capacity f_max [N] at normal force f_n [N]; 0 where f_n ≤ 0."""
        kappa, gamma = self.capacity_law()
        f_n = np.asarray(f_n, dtype=float)
        return kappa * np.clip(f_n, 0.0, None) ** gamma

    def max_shear_derivative(self, f_n: ArrayLike) -> np.ndarray:
        """d f_max / d f_n [-] (for f_n > 0)."""
        kappa, gamma = self.capacity_law()
        f_n = np.asarray(f_n, dtype=float)
        return kappa * gamma * np.clip(f_n, 1e-300, None) ** (gamma - 1.0)

    def patch_radius(self, f_n: ArrayLike) -> np.ndarray:
        """Contact patch radius a [m] at normal force f_n [N]."""
        return np.zeros_like(np.asarray(f_n, dtype=float))

    def torsion_shear_ratio(self, f_n: ArrayLike) -> np.ndarray:
        """A = f_max / m_max [1/m] at f_n [N]; inf for a contact without torsion."""
        return np.full_like(np.asarray(f_n, dtype=float), np.inf)

    def torsion_shear_ratio_derivative(self, f_n: ArrayLike) -> np.ndarray:
        """dA / df_n [1/(m·N)]."""
        return np.zeros_like(np.asarray(f_n, dtype=float))

    def max_torsion(self, f_n: ArrayLike) -> np.ndarray:
        """Torsion capacity m_max = f_max / A [N·m]."""
        return self.max_shear(f_n) / self.torsion_shear_ratio(f_n)


@dataclass(frozen=True)
class PointContact(ContactModel):
    """Point contact with Coulomb friction: 3 force components, ‖f_t‖ ≤ μ f_n."""

    friction: FrictionLaw = field(default_factory=lambda: Coulomb(0.5))
    name: str = field(default="point", init=False)
    dim: int = field(default=3, init=False)

    def __post_init__(self) -> None:
        _check_friction(self.friction)
        if not isinstance(self.friction, Coulomb):
            raise InputError("friction: a point contact has no patch; "
                             "use Coulomb friction {mu: ...}")

    def capacity_law(self) -> tuple[float, float]:
        return self.friction.coefficient, 1.0


class _PatchContact(ContactModel):
    """Shared parts of the contacts that carry torsion over a circular patch."""

    pressure: PressureProfile
    A: float | None
    modulus: float
    poisson: float

    @property
    def zeta(self) -> float:
        """ζ = m_max / (f_max a) of the patch's shear-limit profile."""
        return max_torsion_ratio(self.pressure, friction=self.friction)

    def _check(self, *lengths: str) -> None:
        """Validate the fields shared by the patch contacts and the named lengths [m] (> 0;
        an optional one may be None), each stored as a float (else InputError)."""
        _check_friction(self.friction)
        for name in lengths:
            value = getattr(self, name)
            if value is not None or name not in _OPTIONAL:
                _set(self, name, check_real(f"patch.{name}", value, 0, lo_open=True))
        # a pad's modulus E > 0 [Pa] and Poisson ratio ν ∈ [0, 0.5]
        _set(self, "modulus", check_real("patch.modulus", self.modulus, 0, lo_open=True))
        _set(self, "poisson", check_real("patch.poisson", self.poisson, 0.0, 0.5))
        _set(self, "pressure", as_profile(self.pressure))
        if self.A is not None:
            _set(self, "A", check_real("A", self.A, 0, lo_open=True))


#: the lengths of a patch contact that may be None (absent)
_OPTIONAL = ("thickness",)


def _set(model: ContactModel, name: str, value) -> None:
    object.__setattr__(model, name, value)  # (the models are frozen dataclasses)


def _check_friction(friction) -> None:
    if not isinstance(friction, FrictionLaw):
        raise InputError(f"friction: must be a friction law, Coulomb(mu) or "
                         f"PowerLaw(coefficient, exponent) (got {quote(friction)})")


@dataclass(frozen=True)
class SoftContact(_PatchContact):
    """Spherical elastic fingertip of radius R [m], modulus E [Pa], Poisson ratio ν."""

    friction: FrictionLaw = field(default_factory=lambda: Coulomb(0.5))
    fingertip_radius: float = 0.012
    modulus: float = 2.0e6
    poisson: float = 0.5
    pressure: PressureProfile = field(default_factory=lambda: as_profile("hertz"))
    A: float | None = None
    object_curvatures: tuple[float, float] = (0.0, 0.0)  # [1/m] κ₁, κ₂ at the contact
    name: str = field(default="soft", init=False)
    dim: int = field(default=4, init=False)

    def __post_init__(self) -> None:
        self._check("fingertip_radius")
        curvatures = self.object_curvatures
        k1, k2 = (float(k) for k in check_array("object_curvatures", curvatures, (2,)))
        if not (k1 >= 0.0 and k2 >= 0.0):
            raise InputError(f"object_curvatures: must be >= 0 (convex) (got {k1}, {k2})")
        _set(self, "object_curvatures", (k1, k2))

    @property
    def effective_radius(self) -> float:
        """R* = ((1/R + κ₁)(1/R + κ₂))^(−1/2) [m]: the pad against the object's curvature."""
        k1, k2 = self.object_curvatures
        inv = 1.0 / self.fingertip_radius
        return 1.0 / math.sqrt((inv + k1) * (inv + k2))

    @property
    def effective_modulus(self) -> float:
        """E* = E / (1 − ν²) [Pa] against a rigid object."""
        return self.modulus / (1.0 - self.poisson**2)

    def patch_radius(self, f_n: ArrayLike) -> np.ndarray:
        f_n = np.clip(np.asarray(f_n, dtype=float), 0.0, None)
        return np.cbrt(3.0 * f_n * self.effective_radius / (4.0 * self.effective_modulus))

    def capacity_law(self) -> tuple[float, float]:
        if isinstance(self.friction, Coulomb):
            return self.friction.coefficient, 1.0
        kappa = float(self.friction.patch_capacity(1.0, self.patch_radius(1.0), self.pressure))
        return kappa, (2.0 + self.friction.exponent) / 3.0

    def torsion_shear_ratio(self, f_n: ArrayLike) -> np.ndarray:
        f_n = np.asarray(f_n, dtype=float)
        if self.A is not None:
            return np.full_like(f_n, self.A)
        a = self.patch_radius(f_n)
        with np.errstate(divide="ignore"):
            return 1.0 / (self.zeta * a)

    def torsion_shear_ratio_derivative(self, f_n: ArrayLike) -> np.ndarray:
        f_n = np.asarray(f_n, dtype=float)
        if self.A is not None:
            return np.zeros_like(f_n)
        return -self.torsion_shear_ratio(f_n) / (3.0 * f_n)


def on_surface(model: ContactModel, curvatures) -> ContactModel:
    """``model`` touching a surface of principal curvatures (κ₁, κ₂) [1/m] (soft contacts only).

    Concave curvatures (< 0) are clipped to 0: the Hertz formula needs the pad to be
    more curved than the hollow, which a fingertip in a mesh's concave corner may not be.
    """
    if not isinstance(model, SoftContact):
        return model
    k1, k2 = (max(0.0, float(k)) for k in curvatures)
    return replace(model, object_curvatures=(k1, k2))


@dataclass(frozen=True)
class VerySoftContact(_PatchContact):
    """Flat pad with constant patch radius [m]; default uniform pressure.

    ``modulus`` E [Pa], ``poisson`` ν and ``thickness`` h [m] (None: a half-space) of the
    pad give its stiffness (:mod:`grasp_planner.mechanics.pad`), not its capacity.
    """

    friction: FrictionLaw = field(default_factory=lambda: Coulomb(0.5))
    radius: float = 0.005
    modulus: float = 2.0e6
    poisson: float = 0.5
    thickness: float | None = None
    pressure: PressureProfile = field(default_factory=lambda: as_profile("uniform"))
    A: float | None = None
    name: str = field(default="very_soft", init=False)
    dim: int = field(default=4, init=False)

    def __post_init__(self) -> None:
        self._check("radius", "thickness")

    def patch_radius(self, f_n: ArrayLike) -> np.ndarray:
        return np.full_like(np.asarray(f_n, dtype=float), self.radius)

    def capacity_law(self) -> tuple[float, float]:
        if isinstance(self.friction, Coulomb):
            return self.friction.coefficient, 1.0
        kappa = float(self.friction.patch_capacity(1.0, self.radius, self.pressure))
        return kappa, self.friction.exponent

    def torsion_shear_ratio(self, f_n: ArrayLike) -> np.ndarray:
        f_n = np.asarray(f_n, dtype=float)
        return np.full_like(f_n, self.A if self.A is not None else 1.0 / (self.zeta * self.radius))


def rectangle_radius(size) -> float:
    """The radius a [m] of the flat disc that stands for a flat rectangular pad b × c [m]
    under uniform pressure: the disc with the rectangle's torsion–shear ratio A.

    Under uniform pressure f_max = μ f_n and m_max = μ f_n r̄ with r̄ the mean distance of
    the pad's points from its centre, so A = 1/r̄; a disc has r̄ = ζ a (ζ = 2/3), hence
    a = 3 r̄ / 2. For the rectangle [−h, h] × [−k, k] (h = b/2, k = c/2, d = √(h² + k²)),
    r̄ = (2hkd + h³ ln((k + d)/h) + k³ ln((h + d)/k)) / (6hk): 0.3826 b for a square of
    side b, so a = 0.574 b (a disc of the square's area has a = 0.564 b). The linear
    criterion is then exact for the rectangle; the other limit surfaces and the pad
    stiffness treat the pad as that disc.
    """
    b, c = (float(x) for x in check_array("patch.size", size, (2,)))
    if not (b > 0 and c > 0):
        raise InputError(f"patch.size: both sides must be > 0 m (got {b:g}, {c:g})")
    h, k = b / 2.0, c / 2.0
    d = math.hypot(h, k)
    mean = (2.0 * h * k * d + h**3 * math.log((k + d) / h) + k**3 * math.log((h + d) / k)) \
        / (6.0 * h * k)
    return 1.5 * mean


CONTACT_TYPES: dict[str, type[ContactModel]] = {
    "point": PointContact,
    "soft": SoftContact,
    "very_soft": VerySoftContact,
}


def make_contact(kind: str, **params: Any) -> ContactModel:
    """Build a contact model by name: ``point``, ``soft`` or ``very_soft``."""
    check_choice("contact model", kind, CONTACT_TYPES)
    cls = CONTACT_TYPES[kind]
    known = [f.name for f in fields(cls) if f.init]  # type: ignore[arg-type]
    for name in params:
        if name not in known:
            raise UnknownNameError(f"{kind} contact parameter", name, known)
    if "pressure" in params and params["pressure"] is not None:
        params["pressure"] = as_profile(params["pressure"])
    return cls(**params)


__all__ = ["ContactModel", "PointContact", "SoftContact", "VerySoftContact", "make_contact",
           "on_surface", "rectangle_radius",
           "PressureSpec"]
