"""Reference grasps without a robot, shared by the tests, examples and benchmarks.

Shipped with the package (like qpsolvers' test problems) so that a user can check an
installation, a benchmark can time a known problem and a test can compare against a
closed form, all from the same definitions.

- :func:`pinch`: two fingers squeeze a sphere of radius R along x (contacts at ±R x̂,
  inward normals ∓x̂), gravity along −z (a tangent of both contacts), an optional
  torque T about the pinch axis x, which only the contacts' torsion m_n can resist.
  By symmetry each contact carries f_t = m g / 2 and |m_n| = T / 2 and, pressing at
  f_n, has α = g(m g / 2, A T / 2) / (μ f_n) (linear: (m g/2 + A T/2) / (μ f_n)).
- :func:`sphere_grasp`: n contacts spread over a sphere (a Fibonacci lattice, or
  random points), mixed contact types, any load.
- :func:`random_grasp`: random contacts on a sphere or a box with random types,
  friction and load, for randomised cross-checks.
- :func:`force_scaled`: a grasp with every force quantity multiplied by s, whose optimal
  forces are s times the original's and whose α are the same: the scale-invariance
  reference.
- :func:`tetra_grasp`: four fingers at the vertices of a regular tetrahedron on a sphere,
  each moved by its own joints through a random (seeded) Jacobian, optionally a palm
  joint shared by two fingers; with :func:`squeeze_forces`, balanced forces that press
  every finger by the same amount: the stiffness and disturbance reference.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from grasp_planner.errors import (
    InputError,
    check_array,
    check_bool,
    check_choice,
    check_count,
    check_int,
    check_real,
    quote,
)
from grasp_planner.mechanics.contact import (
    CONTACT_TYPES,
    ContactModel,
    PointContact,
    SoftContact,
    VerySoftContact,
)
from grasp_planner.mechanics.friction import Coulomb, PowerLaw
from grasp_planner.mechanics.grasp import ForceLimits, Grasp, PadStiffness, check_grasp

GRAVITY = 9.81  # [m/s²]
#: bytes a point of :func:`fibonacci_sphere` costs at its peak (the (3,) row and 4 temporaries)
BYTES_PER_POINT = 8 * (3 + 4)
#: bytes a contact of a reference grasp costs: its Contact and model objects, G's column block
BYTES_PER_CONTACT = 4096
#: the joints a finger of :func:`tetra_grasp` may have
MAX_JOINTS_PER_FINGER = 64

#: unit vectors to the vertices of a regular tetrahedron (4, 3)
TETRA = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) / np.sqrt(3)


def _check_rng(rng) -> None:
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: must be a numpy Generator, e.g. numpy.random.default_rng(0) "
                         f"(got {quote(rng)})")


def pinch(models: list[ContactModel], radius: float = 0.03, mass: float = 0.2,
          torque: float = 0.0, limits: ForceLimits | None = None) -> Grasp:
    """Two-finger pinch of a sphere (see the module docstring); ``models`` has 2 entries."""
    if not isinstance(models, list | tuple) or len(models) != 2:
        raise InputError(f"models: a pinch has 2 contacts, one model each (got {quote(models)})")
    radius = check_real("radius", radius, 0.0, lo_open=True)
    mass = check_real("mass", mass, 0.0)
    torque = check_real("torque", torque)
    positions = np.array([[radius, 0.0, 0.0], [-radius, 0.0, 0.0]])
    normals = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    w_ext = np.array([0.0, 0.0, -mass * GRAVITY, torque, 0.0, 0.0])
    return Grasp.from_contacts(positions, normals, models, com=np.zeros(3), w_ext=w_ext,
                               limits=limits or ForceLimits(0.2, 10.0), name="pinch")


def fibonacci_sphere(n: int) -> np.ndarray:
    """n well-spread unit vectors (n, 3) (golden-angle spiral)."""
    n = check_count("n", n, BYTES_PER_POINT, what="points")
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0**0.5) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def random_model(rng: np.random.Generator, kind: str | None = None,
                 power_law: bool = False) -> ContactModel:
    """A contact model of ``kind`` (random if None) with random friction and patch."""
    _check_rng(rng)
    if kind is not None:
        check_choice("contact model", kind, CONTACT_TYPES)
    kind = kind or str(rng.choice(["point", "soft", "very_soft"]))
    if kind == "point":
        return PointContact(Coulomb(float(rng.uniform(0.4, 1.2))))
    # c ≈ 40 Pa^(1/3) gives an apparent μ of order 1 at these loads and patch sizes
    friction = PowerLaw(float(rng.uniform(30.0, 50.0)), 2.0 / 3.0) if power_law else Coulomb(
        float(rng.uniform(0.4, 1.2)))
    if kind == "soft":
        return SoftContact(friction, fingertip_radius=float(rng.uniform(0.008, 0.015)),
                           modulus=float(rng.uniform(1e6, 4e6)))
    if rng.uniform() < 0.5:
        return VerySoftContact(friction, radius=float(rng.uniform(0.003, 0.008)))
    return VerySoftContact(friction, A=float(rng.uniform(150.0, 600.0)))


def sphere_grasp(n: int, radius: float = 0.04, mass: float = 0.1, models=None,
                 w_ext=None, limits: ForceLimits | None = None, directions=None) -> Grasp:
    """n contacts on a sphere at ``directions`` (n, 3) (default: a Fibonacci lattice).

    ``models``: one model for all, a list, or None (soft Hertz contacts, μ = 0.8);
    ``w_ext`` defaults to gravity −z on ``mass`` [kg].
    """
    n = check_count("n", n, BYTES_PER_CONTACT, what="contacts")
    radius = check_real("radius", radius, 0.0, lo_open=True)
    mass = check_real("mass", mass, 0.0)
    dirs = fibonacci_sphere(n) if directions is None else check_array("directions", directions,
                                                                      (n, 3))
    dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    if models is None:
        models = SoftContact(Coulomb(0.8))
    if isinstance(models, ContactModel):
        models = [models] * n
    if not isinstance(models, list | tuple) or len(models) != n:
        got = f"{len(models)}" if isinstance(models, list | tuple) else quote(models)
        raise InputError(f"models: must be one model or {n}, one per contact (got {got})")
    if w_ext is None:
        w_ext = np.array([0.0, 0.0, -mass * GRAVITY, 0.0, 0.0, 0.0])
    return Grasp.from_contacts(radius * dirs, -dirs, list(models), com=np.zeros(3), w_ext=w_ext,
                               limits=limits or ForceLimits(0.2, 20.0), name=f"sphere_{n}")


def _box_points(rng: np.random.Generator, n: int, half: np.ndarray):
    faces = rng.permutation(np.repeat(np.arange(6), (n + 5) // 6))[:n]
    points, normals = [], []
    for face in faces:
        axis, sign = face // 2, 1.0 if face % 2 == 0 else -1.0
        p = rng.uniform(-0.8, 0.8, 3) * half
        p[axis] = sign * half[axis]
        normal = np.zeros(3)
        normal[axis] = -sign
        points.append(p)
        normals.append(normal)
    return np.array(points), np.array(normals)


def random_grasp(rng: np.random.Generator, n: int | None = None, shape: str | None = None,
                 kinds=None, power_law: bool = False, torque_limits: bool = False) -> Grasp:
    """A random grasp: 3–5 contacts on a sphere or box, mixed types, random load.

    ``kinds``: list of contact kinds (default random); ``power_law`` uses elastomer
    friction on the patch contacts; ``torque_limits`` adds a random 8-joint Jacobian
    with limits loose enough to be active only sometimes.
    """
    _check_rng(rng)
    if n is not None:
        n = check_count("n", n, BYTES_PER_CONTACT, what="contacts")
    if shape is not None:
        check_choice("shape", shape, ("sphere", "box"))
    n = n or (len(kinds) if kinds else int(rng.integers(3, 6)))
    shape = shape or str(rng.choice(["sphere", "box"]))
    if shape == "sphere":
        dirs = rng.normal(size=(n, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        radius = float(rng.uniform(0.03, 0.06))
        points, normals = radius * dirs, -dirs
    else:
        points, normals = _box_points(rng, n, rng.uniform(0.02, 0.05, 3))
    kinds = kinds or [None] * n
    models = [random_model(rng, k, power_law) for k in kinds]
    direction = rng.normal(size=3)
    force = float(rng.uniform(0.3, 3.0)) * direction / np.linalg.norm(direction)
    w_ext = np.concatenate([force, rng.uniform(-0.01, 0.01, 3)])
    J = joint_torque = None
    m = sum(mdl.dim for mdl in models)
    if torque_limits:
        J = rng.normal(scale=0.03, size=(m, 8))
        joint_torque = np.full(8, float(rng.uniform(0.3, 1.0)))
    limits = ForceLimits(float(rng.uniform(0.1, 0.5)), float(rng.uniform(8.0, 20.0)), joint_torque)
    return Grasp.from_contacts(points, normals, models, com=np.zeros(3), w_ext=w_ext, J=J,
                               limits=limits, name=f"random_{shape}_{n}")


def force_scaled(grasp: Grasp, s: float) -> Grasp:
    """``grasp`` with its load, normal-force limits and joint-torque limits multiplied by s,
    and every Hertz pad's modulus too (which keeps its patch radius a = (3 f_n R*/4 E*)^⅓,
    so A(f_n), at s times the forces).

    With Coulomb friction (capacity μ f_n) every constraint of the force problem is then
    homogeneous in force: f is feasible for ``grasp`` exactly when s f is for the result,
    with the same α. So the optimum forces and margins scale by s and α does not change.
    Power-law friction (capacity ∝ f_n^γ, γ ≠ 1) is not homogeneous: refused. The result
    keeps the contacts, J and joint stiffness, not the robot, q, hand or scene it was
    built from (a grasp for the optimiser, not for the CLI's hand-level steps).
    """
    check_grasp(grasp)
    s = check_real("s", s, 0.0, lo_open=True)
    if any(not isinstance(m.friction, Coulomb) for m in grasp.models):
        raise InputError("force_scaled: needs Coulomb friction at every contact "
                         "(a power-law capacity does not scale with the force)")
    contacts = [dataclasses.replace(c, model=dataclasses.replace(c.model,
                                                                 modulus=c.model.modulus * s))
                if isinstance(c.model, SoftContact) else c for c in grasp.contacts]
    lim = grasp.limits
    limits = dataclasses.replace(
        lim, min_normal=lim.min_normal * s, max_normal=lim.max_normal * s,
        joint_torque=None if lim.joint_torque is None else np.asarray(lim.joint_torque) * s)
    return Grasp(contacts, grasp.com, grasp.w_ext * s, J=grasp.J, limits=limits,
                 joint_stiffness=grasp.joint_stiffness, name=f"{grasp.name}_x{s:g}")


def tetra_grasp(models=None, *, radius: float = 0.035, mass: float = 0.1,
                joints_per_finger: int = 3, palm: bool = False, joint_stiffness=None,
                pads: list[PadStiffness] | None = None, seed: int = 0) -> Grasp:
    """Four contacts at ``radius`` · :data:`TETRA` on a sphere, inward normals, COM at 0.

    ``models``: four contact models (default soft, μ = 0.8). Finger i is moved by its own
    ``joints_per_finger`` joints through a random block of J (seeded): lever arms of
    5 cm on the f_t, f_n rows [m/rad], 0.5 on the m_n row [rad/rad]; ``palm`` adds one
    joint moving fingers 0 and 1 (4 cm). ``joint_stiffness``: (nv,) [N·m/rad], default
    uniform in [1, 3]. Load: gravity −z on ``mass`` [kg] (0 for none).
    """
    rng = np.random.default_rng(check_int("seed", seed, 0))
    radius = check_real("radius", radius, 0.0, lo_open=True)
    mass = check_real("mass", mass, 0.0)
    if models is None:
        models = [SoftContact(Coulomb(0.8))] * 4
    if not isinstance(models, list | tuple) or len(models) != 4:
        raise InputError(f"models: a tetra grasp has 4 contacts, one model each "
                         f"(got {quote(models)})")
    for i, model in enumerate(models):
        if not isinstance(model, ContactModel):
            raise InputError(f"models[{i}]: must be a ContactModel (got {quote(model)})")
    dims = [mdl.dim for mdl in models]
    nj = check_int("joints_per_finger", joints_per_finger, 1, MAX_JOINTS_PER_FINGER)
    nv = nj * len(models) + int(check_bool("palm", palm))
    J = np.zeros((sum(dims), nv))
    row = 0
    for i, d in enumerate(dims):
        lever = np.array([0.05, 0.05, 0.05, 0.5])[:d, None]
        J[row:row + d, nj * i:nj * (i + 1)] = rng.normal(size=(d, nj)) * lever
        if palm and i < 2:
            J[row:row + d, -1] = rng.normal(size=d) * 0.04
        row += d
    k = rng.uniform(1.0, 3.0, nv) if joint_stiffness is None else joint_stiffness
    return Grasp.from_contacts(radius * TETRA, -TETRA, list(models), np.zeros(3),
                               w_ext=[0.0, 0.0, -mass * GRAVITY, 0.0, 0.0, 0.0], J=J,
                               joint_stiffness=k, pads=pads, name="tetra")


def squeeze_forces(grasp: Grasp, squeeze: float = 3.0, torsion: float = 1e-3) -> np.ndarray:
    """Balanced forces (m,): f_n = ``squeeze`` [N] and m_n = ±``torsion`` [N·m] (alternating,
    so that no contact sits on the kink at m_n = 0), minus the least-squares correction
    G⁺ (G f + w_ext) that makes G f + w_ext = 0."""
    f0 = np.zeros(check_grasp(grasp).m)
    squeeze = check_real("squeeze", squeeze)
    torsion = check_real("torsion", torsion)
    f0[grasp.normal_index] = squeeze
    for i, (c, sl) in enumerate(zip(grasp.contacts, grasp.slices, strict=True)):
        if c.dim == 4:
            f0[sl.start + 3] = torsion * (-1) ** i
    return f0 - np.linalg.pinv(grasp.G) @ grasp.equilibrium_residual(f0)


__all__ = ["GRAVITY", "TETRA", "fibonacci_sphere", "force_scaled", "pinch", "random_grasp",
           "random_model", "sphere_grasp", "squeeze_forces", "tetra_grasp"]
