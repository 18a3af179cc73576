"""A grasp: contact frames, grasp matrix G, hand Jacobian J and the load to resist.

Conventions (docs/conventions.md): everything in the hand frame; stacked contact forces
f (m,), m = Σ d_i, each block in its contact frame ([f_l, f_m, f_n(, m_n)]) and
applied by the finger to the object; equilibrium G f + w_ext = 0; joint torques
τ = Jᵀ f.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from grasp_planner.errors import InputError, check_array, check_int, check_real, quote
from grasp_planner.geometry.frames import block_slices, grasp_matrix, tangent_basis
from grasp_planner.mechanics.contact import ContactModel

#: how far RᵀR of a contact frame may be from the identity (tangent_basis gives ~1e-16)
ORTHONORMAL_TOL = 1e-6
_EYE3 = np.eye(3)


@dataclass(frozen=True)
class PadStiffness:
    """Fingertip pad stiffness: normal [N/m], tangential [N/m], torsional [N·m/rad].

    A component None is taken from the contact model at the planned normal force
    (:func:`grasp_planner.mechanics.pad.at_forces`); ``source`` says where the numbers come from:
    ``default`` (these constants), ``file``, ``hertz``, ``flat_punch``, ``layer`` or
    ``file+<model>`` (see :mod:`grasp_planner.mechanics.pad`).
    """

    normal: float | None = 2000.0
    tangential: float | None = 1000.0
    torsional: float | None = 0.05
    source: str = "default"

    def __post_init__(self) -> None:
        for name in ("normal", "tangential", "torsional"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, check_real(f"pad_stiffness.{name}", value, 0,
                                                          lo_open=True))

    @property
    def is_complete(self) -> bool:
        """Whether every component is a number (no contact-model value still missing)."""
        return None not in (self.normal, self.tangential, self.torsional)

    def compliance(self, dim: int) -> np.ndarray:
        """Diagonal pad compliance C_pad (dim × dim) in contact coordinates [l, m, n(, θ)]."""
        if self.normal is None or self.tangential is None or self.torsional is None:
            raise InputError("pad stiffness: taken from the contact model at the planned "
                             "normal force; evaluate it first with "
                             "grasp_planner.mechanics.pad.at_forces(grasp, forces)")
        diag = [1.0 / self.tangential, 1.0 / self.tangential, 1.0 / self.normal]
        if dim == 4:
            diag.append(1.0 / self.torsional)
        return np.diag(diag)

    def to_dict(self) -> dict:
        """``{normal, tangential, torsional, source}`` (the report's ``pad_stiffness``)."""
        return {"normal": self.normal, "tangential": self.tangential,
                "torsional": self.torsional, "source": self.source}


#: the constant pad of a contact given none (frozen: one object serves every contact)
_DEFAULT_PAD = PadStiffness()


@dataclass(frozen=True)
class Contact:
    """One contact: a finger frame touching the object.

    ``position`` (3,) [m] and ``rotation`` (3 × 3, columns t1, t2, n) in the hand frame.
    """

    frame: str
    position: np.ndarray
    rotation: np.ndarray
    model: ContactModel
    pad: PadStiffness = field(default_factory=PadStiffness)

    def __post_init__(self) -> None:
        if not isinstance(self.frame, str):
            raise InputError(f"frame: must be a frame name (got {quote(self.frame)})")
        object.__setattr__(self, "position", check_array("position", self.position, (3,)))
        R = check_array("rotation", self.rotation, (3, 3), finite=False)
        # G maps the contact-frame forces through R: it must be a rotation, RᵀR = I (which
        # also refuses inf and nan entries: the comparison is then false)
        if not float(np.abs(R.T @ R - _EYE3).max()) <= ORTHONORMAL_TOL:
            raise InputError(f"rotation: the columns (t1, t2, n) must be orthonormal "
                             f"(got {R.round(6).tolist()})")
        object.__setattr__(self, "rotation", R)
        if not isinstance(self.model, ContactModel):
            raise InputError(f"model: must be a ContactModel (got {quote(self.model)})")
        if not isinstance(self.pad, PadStiffness):
            raise InputError(f"pad: must be a PadStiffness (got {quote(self.pad)})")

    @classmethod
    def _checked(cls, frame: str, position: np.ndarray, rotation: np.ndarray,
                 model: ContactModel, pad: PadStiffness) -> Contact:
        """A contact of parts its builder has validated (float arrays, a ``tangent_basis``
        rotation, a model and a pad), without checking them again: the grasp builders make
        one per contact of every candidate grasp."""
        contact = object.__new__(cls)
        for name, value in (("frame", frame), ("position", position), ("rotation", rotation),
                            ("model", model), ("pad", pad)):
            object.__setattr__(contact, name, value)
        return contact

    @property
    def normal(self) -> np.ndarray:
        """Inward normal n (3,), finger → object."""
        return self.rotation[:, 2]

    @property
    def tangents(self) -> np.ndarray:
        """(t1, t2) as rows, shape (2, 3)."""
        return self.rotation[:, :2].T

    @property
    def dim(self) -> int:
        return self.model.dim


@dataclass(frozen=True)
class ForceLimits:
    """Bounds on the contact forces: f_min ≤ f_n ≤ f_max [N] and |τ_j| ≤ τ_max,j [N·m].

    ``shared_normal``: groups of contact indices (distinct patches of one fingertip) whose
    normal forces share the limit, Σ_{i ∈ group} f_n,i ≤ f_max.
    """

    min_normal: float = 0.2
    max_normal: float = 20.0
    joint_torque: np.ndarray | None = None  # (nv,), inf for an unlimited joint; None = no limit
    shared_normal: tuple[tuple[int, ...], ...] = ()

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # (a frozen dataclass)
        set_(self, "min_normal", check_real("limits.min_normal", self.min_normal))
        # (max_normal = inf: no upper limit)
        set_(self, "max_normal", check_real("limits.max_normal", self.max_normal, finite=False))
        if self.joint_torque is not None:
            tau = check_array("limits.joint_torque", self.joint_torque, (None,), finite=False)
            if not (tau >= 0).all():  # (inf: an unlimited joint; nan fails too)
                bad = int(np.flatnonzero(~(tau >= 0))[0])
                raise InputError(f"limits.joint_torque[{bad}]: must be >= 0 N·m "
                                 f"(got {float(tau[bad])!r})")
            set_(self, "joint_torque", tau)
        try:
            groups = tuple(tuple(check_int(f"limits.shared_normal[{g}]", i, 0) for i in group)
                           for g, group in enumerate(self.shared_normal))
        except TypeError:  # not groups of indices
            raise InputError(f"limits.shared_normal: must be groups of contact indices, e.g. "
                             f"((0, 1),) (got {quote(self.shared_normal)})") from None
        set_(self, "shared_normal", groups)
        if not 0.0 <= self.min_normal < self.max_normal:
            raise InputError(f"limits: need 0 <= min_normal_force < max_normal_force "
                             f"(got {self.min_normal}, {self.max_normal})")


class Grasp:
    """Contacts on an object, with G, J and the external load: plain data, no robot.

    ``Grasp(contacts, com, w_ext=None, *, J=None, ...)`` builds one from
    :class:`Contact` objects; :meth:`from_contacts` from points and normals;
    :func:`grasp_planner.analysis.kinematics.build_grasp` from a hand, an object file and q.

    Attributes:
        contacts: per contact its ``frame``, ``position`` (3,), ``rotation`` (3, 3), ``model``.
        G: grasp matrix (6, m) about the object COM, hand frame.
        J: hand Jacobian (m, nv) in contact coordinates, or None for a grasp without a hand.
        w_ext: external wrench on the object (6,) [N, N·m]: gravity plus any external wrench.
        com: object centre of mass in the hand frame (3,) [m].
        limits: :class:`ForceLimits`.
        joint_stiffness: servo stiffness per joint (nv,) [N·m/rad], or None.
        name: object name; robot: hand name ("" without a hand).
        q: joint configuration (nq,) or None.
        joint_names: names of the nv joint velocity coordinates (columns of J), or None.
        hand, scene: what the grasp was built from, or None.
    """

    def __init__(self, contacts: Sequence[Contact], com: ArrayLike | None = None,
                 w_ext: ArrayLike | None = None, *, J: ArrayLike | None = None,
                 limits: ForceLimits | None = None, joint_stiffness: ArrayLike | None = None,
                 name: str = "object", robot: str = "", q: ArrayLike | None = None,
                 joint_names: Sequence[str] | None = None, hand: Any = None, scene: Any = None):
        if not _is_sequence(contacts):
            raise InputError(f"contacts: must be a list of Contact (got {quote(contacts)}); "
                             "a hand and an object file make a grasp through "
                             "kinematics.build_grasp")
        for i, c in enumerate(contacts):
            if not isinstance(c, Contact):
                raise InputError(f"contacts[{i}]: must be a Contact (got {quote(c)})")
        if not contacts:
            raise InputError("contacts: a grasp needs at least one contact (got none)")
        if com is None:
            raise InputError("com: the object's centre of mass (3,) [m] is required")
        self.contacts: tuple[Contact, ...] = tuple(contacts)
        self.com = check_array("com", com, (3,))
        self.G = grasp_matrix([c.position for c in self.contacts],
                              [c.rotation for c in self.contacts],
                              [c.dim for c in self.contacts], self.com)
        self.w_ext = np.zeros(6) if w_ext is None else check_array("w_ext", w_ext, (6,))
        self.J = None if J is None else check_array("J", J, (self.m, None))
        if limits is not None and not isinstance(limits, ForceLimits):
            raise InputError(f"limits: must be a ForceLimits (got {quote(limits)})")
        self.limits = limits or ForceLimits()
        for group in self.limits.shared_normal:
            for i in group:
                if i >= len(self.contacts):
                    raise InputError(f"limits.shared_normal: contact index {i} out of range "
                                     f"(the grasp has {len(self.contacts)} contacts)")
        # (joint stiffness +inf is a rigid joint; the values are checked where they are used,
        # grasp_planner.mechanics.stiffness)
        self.joint_stiffness = (None if joint_stiffness is None else check_array(
            "joint_stiffness", joint_stiffness,
            (None,) if self.J is None else (self.J.shape[1],), finite=False))
        self.name = name
        self.robot = robot
        self.q = q
        self.joint_names = list(joint_names) if joint_names is not None else None
        self.hand = hand
        self.scene = scene

    @classmethod
    def from_contacts(cls, positions, normals, models: Sequence[ContactModel], com,
                      w_ext=None, *, J=None, limits: ForceLimits | None = None,
                      frames: Sequence[str] | None = None, joint_stiffness=None,
                      pads: Sequence[PadStiffness] | None = None, name: str = "object") -> Grasp:
        """A grasp given directly by contact points (n, 3) and inward normals (n, 3), hand frame.

        Each contact frame is ``tangent_basis(normal)``; ``frames`` default to
        ``contact_0``, ``contact_1``, ...; ``pads`` to the constant :class:`PadStiffness`
        (a component None comes from the contact model at the planned force,
        :func:`grasp_planner.mechanics.pad.at_forces`).
        """
        if not _is_sequence(models):
            raise InputError(f"models: must be a list of ContactModel, one per contact "
                             f"(got {quote(models)})")
        for i, model in enumerate(models):
            if not isinstance(model, ContactModel):
                raise InputError(f"models[{i}]: must be a ContactModel (got {quote(model)})")
        n = len(models)
        positions = check_array("positions", positions, (n, 3))
        normals = check_array("normals", normals, (n, 3))
        for name, per in (("frames", frames), ("pads", pads)):
            if per is not None and (not _is_sequence(per) or len(per) != n):
                raise InputError(f"{name}: must be a list of {n}, one per contact "
                                 f"(got {quote(per)})")
        zero = np.flatnonzero(~(np.einsum("ij,ij->i", normals, normals) > 1e-24))
        if zero.size:
            raise InputError(f"normals[{zero[0]}]: must be a non-zero vector "
                             f"(got {normals[zero[0]].tolist()})")
        for i in range(n):  # (what Contact checks, but for the arrays checked above)
            if frames is not None and not isinstance(frames[i], str):
                raise InputError(f"frames[{i}]: must be a frame name (got {quote(frames[i])})")
            if pads is not None and not isinstance(pads[i], PadStiffness):
                raise InputError(f"pads[{i}]: must be a PadStiffness (got {quote(pads[i])})")
        contacts = [
            Contact._checked(
                frame=frames[i] if frames else f"contact_{i}",
                position=positions[i].copy(),
                rotation=tangent_basis(normals[i]),
                model=models[i],
                pad=pads[i] if pads else _DEFAULT_PAD,
            )
            for i in range(n)
        ]
        return cls(contacts, com, w_ext, J=J, limits=limits, joint_stiffness=joint_stiffness,
                   name=name)

    @property
    def models(self) -> list[ContactModel]:
        """Contact models, one per contact."""
        return [c.model for c in self.contacts]

    @property
    def dims(self) -> list[int]:
        """Contact dimensions d_i (3 or 4)."""
        return [c.dim for c in self.contacts]

    @property
    def m(self) -> int:
        """Number of stacked force components Σ d_i."""
        return int(sum(self.dims))

    @property
    def slices(self) -> list[slice]:
        """The slice of each contact's block in the stacked force vector."""
        return block_slices(self.dims)

    @property
    def normal_index(self) -> np.ndarray:
        """Indices of the f_n components in the stacked force vector, shape (n_contacts,)."""
        return np.array([s.start + 2 for s in self.slices])

    def joint_torques(self, forces: ArrayLike) -> np.ndarray:
        """τ = Jᵀ f (nv,) [N·m]: the joint torques that apply ``forces`` (m,)."""
        if self.J is None:
            raise InputError("this grasp has no hand Jacobian (built from contacts only)")
        return self.J.T @ np.asarray(forces, dtype=float)

    def equilibrium_residual(self, forces: ArrayLike) -> np.ndarray:
        """G f + w_ext (6,): zero when ``forces`` (m,) hold the object."""
        return self.G @ np.asarray(forces, dtype=float) + self.w_ext

    def __repr__(self) -> str:
        frames = ", ".join(c.frame for c in self.contacts)
        return f"<Grasp {self.name!r}: {len(self.contacts)} contacts ({frames}), m={self.m}>"


def check_grasp(value, name: str = "grasp") -> Grasp:
    """``value`` if it is a :class:`Grasp`, else :class:`InputError` (not an AttributeError
    from deep inside the function it was given to)."""
    if not isinstance(value, Grasp):
        raise InputError(f"{name}: must be a Grasp (got {quote(value)})")
    return value


def _is_sequence(value) -> bool:
    """A list or tuple (of contacts, models, ...), not a string (nor a hand or a path)."""
    return isinstance(value, Sequence) and not isinstance(value, str | bytes)
