"""Object shapes: signed distance and outward surface normal, in the object frame.

Every shape is a solid with a signed distance φ(p) [m] (negative inside, zero on
the surface, positive outside) and an outward unit normal ν(p) at the surface;
the inward contact normal (docs/conventions.md) is n = −ν. Points broadcast: ``p`` has
shape (..., 3), φ has shape (...), ν shape (..., 3).

- :class:`Sphere` of radius r centred on the origin: φ = ‖p‖ − r, ν = p / ‖p‖.
- :class:`Box` with edge lengths (x, y, z) centred on the origin, faces normal to the axes.
- :class:`Cylinder` of radius r and length l, axis the object z axis, centred on the origin.

On an edge or a corner the normal is that of one adjacent face (a contact there
has no well-defined normal; give it explicitly). A new shape is a new subclass
registered in :data:`SHAPES` under its YAML key.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from grasp_planner.errors import InputError


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(norm > 0.0, norm, 1.0)


class Shape(ABC):
    """A solid in its object frame."""

    kind: ClassVar[str]

    @abstractmethod
    def signed_distance(self, points) -> np.ndarray:
        """φ(p) [m] for points (..., 3): < 0 inside, 0 on the surface, > 0 outside; shape (...)."""

    @abstractmethod
    def outward_normal(self, points) -> np.ndarray:
        """Outward unit normal ν (..., 3) at surface points (..., 3) (nearest face's off it)."""

    def describe(self) -> str:
        """A short form such as ``sphere(radius=0.035)``."""
        params = ", ".join(f"{k}={v}" for k, v in self.params().items())
        return f"{self.kind}({params})"

    @abstractmethod
    def params(self) -> dict[str, object]:
        """The parameters as they appear in an object file."""

    def gradient(self, points) -> np.ndarray:
        """∇φ (..., 3) at points (..., 3), also off the surface: the unit direction from the
        nearest surface point outside (rounded about edges), the outward normal inside."""
        return self.outward_normal(points)

    def distance(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(φ (...,) [m], ∇φ (..., 3)) at points (..., 3) in one call, negative inside: the
        search's query (a primitive's closed forms; a mesh's distance field)."""
        return self.signed_distance(points), self.gradient(points)

    def for_search(self) -> Shape:
        """The shape a grasp search places fingers on: itself for a primitive, a mesh
        backed by its distance field (:class:`~grasp_planner.geometry.mesh.FieldMesh`)."""
        return self

    def principal_axes(self) -> np.ndarray:
        """Unit axes (3, 3) (columns) a grasp may squeeze along: the axes of inertia."""
        return np.eye(3)

    def edge_violation(self, points, margin: float) -> np.ndarray:
        """How far (...,) [m] surface points (..., 3) are closer than ``margin`` to an edge
        of their face (0 on a smooth surface, or ``margin`` inside a face)."""
        return np.zeros(np.shape(points)[:-1])

    def curvatures(self, points) -> np.ndarray:
        """Principal curvatures (..., 2) [1/m] of the surface at points (..., 3); 0 = flat.

        Positive for a convex surface. The default is flat (faces of a box or a mesh).
        """
        return np.zeros(np.shape(points)[:-1] + (2,))

    def coal_geometry(self):
        """(coal collision geometry centred like this shape, whether it is a convex solid)."""
        raise NotImplementedError(f"{self.kind}: no collision geometry")


@dataclass(frozen=True)
class Sphere(Shape):
    """A ball of radius [m] centred on the object origin."""

    radius: float
    kind: ClassVar[str] = "sphere"

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise InputError(f"radius: must be > 0 (got {self.radius})")

    def signed_distance(self, points) -> np.ndarray:
        return np.linalg.norm(np.asarray(points, dtype=float), axis=-1) - self.radius

    def outward_normal(self, points) -> np.ndarray:
        return _unit(np.asarray(points, dtype=float))

    def params(self) -> dict[str, object]:
        return {"radius": self.radius}

    def curvatures(self, points) -> np.ndarray:
        return np.full(np.shape(points)[:-1] + (2,), 1.0 / self.radius)

    def coal_geometry(self):
        import coal

        return coal.Sphere(self.radius), True


@dataclass(frozen=True)
class Box(Shape):
    """A box with edge lengths ``size`` = (x, y, z) [m] centred on the object origin.

    With half sizes h and q = |p| − h (per axis): φ = ‖max(q, 0)‖ + min(max_k q_k, 0).
    """

    size: tuple[float, float, float]
    half: np.ndarray = field(init=False, repr=False, compare=False)
    kind: ClassVar[str] = "box"

    def __post_init__(self) -> None:
        size = np.asarray(self.size, dtype=float)
        if size.shape != (3,) or not np.all(size > 0):
            raise InputError(f"size: must be 3 lengths > 0 (got {list(self.size)})")
        object.__setattr__(self, "size", tuple(float(s) for s in size))
        object.__setattr__(self, "half", size / 2.0)

    def _excess(self, points) -> np.ndarray:
        return np.abs(np.asarray(points, dtype=float)) - self.half

    def signed_distance(self, points) -> np.ndarray:
        q = self._excess(points)
        outside = np.linalg.norm(np.clip(q, 0.0, None), axis=-1)
        return outside + np.minimum(q.max(axis=-1), 0.0)

    def outward_normal(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        q = self._excess(p)
        # The face whose plane is nearest (largest excess) owns the point.
        face = np.argmax(q, axis=-1)[..., None] == np.arange(3)
        return np.where(face, np.where(p < 0.0, -1.0, 1.0), 0.0)

    def params(self) -> dict[str, object]:
        return {"size": list(self.size)}

    def edge_violation(self, points, margin: float) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        q = self._excess(p)
        face = np.argmax(q, axis=-1)[..., None] == np.arange(3)
        over = np.clip(np.abs(p) - (self.half - margin), 0.0, None)
        return np.linalg.norm(np.where(face, 0.0, over), axis=-1)

    def gradient(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        out = np.clip(self._excess(p), 0.0, None) * np.where(p < 0.0, -1.0, 1.0)
        norm = np.linalg.norm(out, axis=-1, keepdims=True)
        return np.where(norm > 0.0, out / np.where(norm > 0.0, norm, 1.0),
                        self.outward_normal(p))

    def coal_geometry(self):
        import coal

        return coal.Box(*self.size), True


@dataclass(frozen=True)
class Cylinder(Shape):
    """A solid cylinder of radius [m] and length [m] along the object z axis, centred.

    With ρ = √(x² + y²), d = (ρ − r, |z| − l/2): φ = ‖max(d, 0)‖ + min(max(d), 0).
    """

    radius: float
    length: float
    kind: ClassVar[str] = "cylinder"

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise InputError(f"radius: must be > 0 (got {self.radius})")
        if not self.length > 0:
            raise InputError(f"length: must be > 0 (got {self.length})")

    def _excess(self, points) -> tuple[np.ndarray, np.ndarray]:
        p = np.asarray(points, dtype=float)
        rho = np.linalg.norm(p[..., :2], axis=-1)
        return rho - self.radius, np.abs(p[..., 2]) - self.length / 2.0

    def signed_distance(self, points) -> np.ndarray:
        radial, axial = self._excess(points)
        outside = np.hypot(np.clip(radial, 0.0, None), np.clip(axial, 0.0, None))
        return outside + np.minimum(np.maximum(radial, axial), 0.0)

    def outward_normal(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        radial, axial = self._excess(p)
        side = _unit(np.concatenate([p[..., :2], np.zeros_like(p[..., :1])], axis=-1))
        cap = np.zeros_like(p)
        cap[..., 2] = np.where(p[..., 2] < 0.0, -1.0, 1.0)
        return np.where((radial >= axial)[..., None], side, cap)

    def params(self) -> dict[str, object]:
        return {"radius": self.radius, "length": self.length}

    def gradient(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        radial, axial = self._excess(p)
        rho = np.linalg.norm(p[..., :2], axis=-1, keepdims=True)
        out = np.concatenate([np.clip(radial, 0.0, None)[..., None] * p[..., :2]
                              / np.where(rho > 0.0, rho, 1.0),
                              (np.clip(axial, 0.0, None) * np.where(p[..., 2] < 0.0, -1.0,
                                                                    1.0))[..., None]], axis=-1)
        norm = np.linalg.norm(out, axis=-1, keepdims=True)
        return np.where(norm > 0.0, out / np.where(norm > 0.0, norm, 1.0),
                        self.outward_normal(p))

    def edge_violation(self, points, margin: float) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        radial, axial = self._excess(p)
        rho = np.linalg.norm(p[..., :2], axis=-1)
        side = np.clip(np.abs(p[..., 2]) - (self.length / 2.0 - margin), 0.0, None)
        cap = np.clip(rho - (self.radius - margin), 0.0, None)
        return np.where(radial >= axial, side, cap)

    def curvatures(self, points) -> np.ndarray:
        """Side: (1/r, 0) (round across the axis, straight along it); caps: flat."""
        radial, axial = self._excess(points)
        out = np.zeros(np.shape(points)[:-1] + (2,))
        out[..., 0] = np.where(radial >= axial, 1.0 / self.radius, 0.0)
        return out

    def coal_geometry(self):
        import coal

        return coal.Cylinder(self.radius, self.length), True


SHAPES: dict[str, type[Shape]] = {cls.kind: cls for cls in (Sphere, Box, Cylinder)}

__all__ = ["SHAPES", "Box", "Cylinder", "Shape", "Sphere"]
