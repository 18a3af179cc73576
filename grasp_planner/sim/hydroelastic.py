"""Drake hydroelastic pads: the modulus that gives the Hertz patch, and a one-pad bench.

Drake's compliant-hydroelastic geometry carries a pressure field p = E_h · e(x) [Pa], with
E_h the *hydroelastic modulus* [Pa] and e ∈ [0, 1] the *extent* (not a strain: E_h is not
Young's modulus). Two bodies in contact meet on the surface where their pressures are
equal; against a rigid body it is the part of the rigid surface inside the compliant
volume, with the compliant field's pressure there. Friction is applied over that surface
(one quadrature point per face), so shear and torsion limits come from the patch.

**Sphere** of radius R (a soft fingertip; only its lower hemisphere touches): e = 1 − |x|/R.
Pressed a depth δ ≪ R into a rigid plane (centre at height R − δ), a point of the plane
at radius ρ is at |x| = √((R − δ)² + ρ²) ≈ R − δ + ρ²/(2R), so

    p(ρ) ≈ (E_h / R) (δ − ρ² / (2R))   over ρ ≤ a = √(2Rδ),

a paraboloid p = p₀ (1 − ρ²/a²), p₀ = E_h δ / R. Its resultant is

    f = ∫₀ᵃ p 2πρ dρ = (E_h/R) 2π (δ a²/2 − a⁴/(8R)) = π E_h δ² = π E_h a⁴ / (4R²),

so a = (4R² f / (π E_h))^(1/4) ∝ f^(1/4) (Hertz: ∝ f^(1/3)). Matching Hertz's patch
a_H = (3 f R / (4E*))^(1/3) at one force f gives (:func:`matched_modulus`)

    E_h = 4 R² f / (π a_H⁴),

right at that force only: at f' the patch is a_H(f) (f'/f)^(1/4) instead of a_H(f) (f'/f)^(1/3)
(2^(−1/12) = 0.944 of Hertz's at twice the force). Measured on Drake's contact surface
(1 mm mesh, E_h matched at 3 N, R = 12 mm): the patch radius √(area/π) within 0.3 % of
(4R²f/(πE_h))^(1/4) at 1, 3 and 9 N, the depth 2–5 % above √(f/(πE_h)) (the tessellated
sphere's piecewise-linear field is below 1 − |x|/R between its vertices).

The torsional friction limit of the paraboloid under Coulomb friction τ ≤ μ p is
m = μ ∫ p ρ dA = μ 2π p₀ a³ (1/3 − 1/5), against f_max = μ f = μ 2π p₀ a² (1/2 − 1/4):

    m_max = (8/15) μ f a = 0.533 μ f a   (:data:`PARABOLOID_ZETA`),

against Hertz's (3π/16) μ f a = 0.589 μ f a for the same patch radius: Drake's sphere
carries 9.5 % less torsion than the planner's Hertz contact with the same a, because its
pressure is not √(1 − r²) but 1 − r² (:data:`PARABOLOID`, usable as a ``pressure`` in
:mod:`grasp_planner.mechanics.limit_surface`). Shear is μ f for either. On the bench below, pure
shear slips at 1.006–1.015 μ f and pure torsion at 1.02–1.05 (8/15) μ f a with Drake's a
(benchmarks/hydroelastic_limit.py, docs/hydroelastic.md).

**Flat disc** (a very-soft pad: a cylinder of radius R and length L with a flat face on the
plate): Drake's cylinder field is e = d(x)/H with d the distance to the cylinder's
boundary and H = min(R, L/2). Pressed a depth δ < R, the plate is at distance δ below the
face, so p(ρ) = (E_h/H) min(δ, R − ρ): uniform except a rim of width δ, and

    f = (π E_h / H) (R² δ − R δ² + δ³/3) ≈ π R² E_h δ / H,   k_n = df/dδ ≈ π R² E_h / H,

the patch radius is the disc's whatever E_h (as for the planner's ``very_soft`` contact),
and E_h only sets the stiffness: :func:`flat_pad_modulus` gives the E_h whose k_n is the
planner's pad stiffness (e.g. the flat punch 2E*R of :mod:`grasp_planner.mechanics.pad`). Its limits
are the uniform ones, f_max = μ f and m_max = (2/3) μ f R (1 − O(δ/R)).

:func:`pad_scene` builds the bench on which these are measured: one pad on a carriage
(prismatic z, prismatic x, revolute z from the world, so its orientation about x and y is
held: a free sphere would roll under shear), pressed with a constant normal force against
a rigid half-space, gravity off; :meth:`PadScene.ramp` then applies a slowly growing
tangential force and moment until the pad slips. Needs the optional ``drake`` package
(the ``drake`` extra), imported only when a scene is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from grasp_planner.errors import (
    InputError,
    check_choice,
    check_real,
    install_hint,
    require_modules,
)
from grasp_planner.mechanics.pad import hertz_radius
from grasp_planner.mechanics.pressure import PressureProfile

INSTALL_HINT = install_hint("drake")

#: ζ = m_max / (μ f a) of Drake's sphere pressure field (a paraboloid): 8/15
PARABOLOID_ZETA = 8.0 / 15.0


def _paraboloid(r: np.ndarray) -> np.ndarray:
    return np.clip(1.0 - r * r, 0.0, None)


#: the relative pressure p̂(r) = 1 − r² of a Drake sphere on a plane (see the module docstring)
PARABOLOID = PressureProfile("paraboloid", _paraboloid)

SHAPES = ("sphere", "disc")
#: Drake's discrete contact approximations (see :func:`pad_scene`)
APPROXIMATIONS = ("tamsi", "sap", "lagged", "similar")


def matched_modulus(radius: float, e_star: float, force: float) -> float:
    """E_h = 4 R² f / (π a_H⁴) [Pa]: the hydroelastic modulus of a Drake sphere of radius R [m]
    whose patch on a rigid plane at normal force f [N] has the Hertz radius
    a_H = (3 f R / (4E*))^(1/3) of a pad of effective modulus E* [Pa] (module docstring)."""
    radius = check_real("radius", radius, 0.0, lo_open=True)
    e_star = check_real("e_star", e_star, 0.0, lo_open=True)
    force = check_real("force", force, 0.0, lo_open=True)
    a = float(hertz_radius(force, radius, e_star))
    return 4.0 * radius**2 * force / (math.pi * a**4)


def sphere_patch_radius(radius: float, modulus: float, force: float) -> float:
    """a = (4 R² f / (π E_h))^(1/4) [m]: the patch of a Drake sphere (R [m], E_h [Pa]) at f [N]."""
    radius = check_real("radius", radius, 0.0, lo_open=True)
    modulus = check_real("modulus", modulus, 0.0, lo_open=True)
    force = check_real("force", force, 0.0)
    return (4.0 * radius**2 * force / (math.pi * modulus)) ** 0.25


def sphere_depth(modulus: float, force: float) -> float:
    """δ = √(f / (π E_h)) [m]: how far a Drake sphere of modulus E_h [Pa] sinks at f [N]."""
    modulus = check_real("modulus", modulus, 0.0, lo_open=True)
    return math.sqrt(check_real("force", force, 0.0) / (math.pi * modulus))


def field_depth(radius: float, length: float) -> float:
    """H = min(R, L/2) [m]: the depth over which a Drake cylinder's extent rises from 0 to 1."""
    return min(radius, 0.5 * length)


def flat_pad_modulus(radius: float, normal_stiffness: float, length: float | None = None) -> float:
    """E_h = k_n H / (π R²) [Pa]: the modulus of a Drake disc pad (a cylinder of radius R [m],
    length L [m], default 2R) pressed flat whose normal stiffness is k_n [N/m] (small depth)."""
    radius = check_real("radius", radius, 0.0, lo_open=True)
    k_n = check_real("normal_stiffness", normal_stiffness, 0.0, lo_open=True)
    length = 2.0 * radius if length is None else check_real("length", length, 0.0,
                                                              lo_open=True)
    return k_n * field_depth(radius, length) / (math.pi * radius**2)


def disc_force(radius: float, length: float, modulus: float, depth: float) -> float:
    """f = (π E_h / H)(R² δ − R δ² + δ³/3) [N]: a Drake disc pad pressed a depth δ < R [m]."""
    h = field_depth(radius, length)
    r, d = radius, depth
    return math.pi * modulus / h * (r * r * d - r * d * d + d**3 / 3.0)


class Patch(NamedTuple):
    """The contact surface of the pad on the plate, from Drake's contact results."""

    area: float        # [m²]
    radius: float      # √(area / π) [m]: the radius of the disc of that area
    force: np.ndarray  # (3,) contact force on the pad, world frame [N]
    depth: float       # how far the pad's lowest point is below the plate's surface [m]
    faces: int         # polygons of the surface (friction quadrature points)
    shear_limit: float   # μ Σ p_k A_k [N]: the shear the faces can carry
    torque_limit: float  # μ Σ p_k A_k r_k [N·m]: the torsion they can carry about the pad's axis


class Onset(NamedTuple):
    """Where a ramp (f_t, m_n) = s · (shear, torque) made the pad slip."""

    scale: float        # s at the onset
    shear: float        # f_t [N]
    torque: float       # m_n [N·m]
    displacement: float  # Δx [m] of the pad's centre at the onset
    rotation: float     # Δθ [rad] about the normal at the onset


def require_drake() -> None:
    """Raise :class:`~grasp_planner.errors.MissingExtraError` (an InputError and an
    ImportError) naming the install command if Drake is not installed."""
    require_modules("Drake (--simulator drake and the pad bench)", "drake", ("pydrake",))


@dataclass
class PadScene:
    """One pad on a driven carriage over a rigid plate (:func:`pad_scene`); SI units.

    Generalized coordinates: q = (z, x, θ) of the carriage (prismatic along the plate's
    normal, prismatic along x, revolute about the normal); the pad is welded to it. The
    loads are generalized forces on those joints: −f_n on z, f_t on x, m_n on θ.
    """

    shape: str
    radius: float
    modulus: float
    mu: float
    time_step: float
    length: float | None
    diagram: Any = field(repr=False)
    plant: Any = field(repr=False)
    simulator: Any = field(repr=False)
    plate: Any = field(repr=False)  # the plate's GeometryId
    _pressed: Any = field(default=None, repr=False)
    _force: float = 0.0

    @property
    def _context(self):
        return self.plant.GetMyMutableContextFromRoot(self.simulator.get_mutable_context())

    def _apply(self, f_n: float, shear: float = 0.0, torque: float = 0.0) -> None:
        self.plant.get_applied_generalized_force_input_port().FixValue(
            self._context, np.array([-f_n, shear, torque]))

    def press(self, force: float, duration: float = 0.05) -> Patch:
        """Press with a constant normal force f_n [N] for ``duration`` [s] from touching; the
        settled state is kept as the start of every :meth:`ramp`. Returns the patch."""
        force = check_real("force", force, 0.0, lo_open=True)
        duration = check_real("duration", duration, 0.0, lo_open=True)
        sim = self.simulator
        root = sim.get_mutable_context()
        root.SetTime(0.0)
        ctx = self._context
        self.plant.SetPositions(ctx, np.array([self._height(), 0.0, 0.0]))
        self.plant.SetVelocities(ctx, np.zeros(3))
        self._apply(force)
        sim.Initialize()
        sim.AdvanceTo(duration)
        self._pressed, self._force = root.Clone(), force
        return self.patch()

    def _height(self) -> float:
        """z of the carriage at which the pad touches the plate (z = 0 is the plate)."""
        return self.radius if self.shape == "sphere" else 0.0

    def patch(self) -> Patch:
        """The current contact surface (InputError if the pad does not touch the plate)."""
        ctx = self._context
        results = self.plant.get_contact_results_output_port().Eval(ctx)
        if results.num_hydroelastic_contacts() != 1:
            raise InputError(f"pad scene: {results.num_hydroelastic_contacts()} hydroelastic "
                             "contacts, expected the pad on the plate (is it pressed?)")
        info = results.hydroelastic_contact_info(0)
        surface = info.contact_surface()
        area = float(surface.total_area())
        force = np.asarray(info.F_Ac_W().translational(), dtype=float)
        if surface.id_M() == self.plate:  # F_Ac_W acts on body A, geometry M's
            force = -force
        q = np.asarray(self.plant.GetPositions(ctx), dtype=float)
        # Drake's discrete solvers put one contact point per face, at its centroid, carrying
        # the pressure there times the face's area: the patch's own limits at this mesh
        mesh, pressure = surface.poly_mesh_W(), surface.poly_e_MN()
        load = reach = 0.0
        for k in range(mesh.num_elements()):
            c = np.asarray(mesh.element_centroid(k), dtype=float)
            w = float(pressure.EvaluateCartesian(k, c)) * float(mesh.area(k))
            load += w
            reach += w * math.hypot(c[0] - q[1], c[1])
        return Patch(area, math.sqrt(area / math.pi), force, self._height() - float(q[0]),
                     int(surface.num_faces()), self.mu * load, self.mu * reach)

    def ramp(self, shear: float, torque: float, duration: float = 1.0, limit: float = 1.5,
             threshold: float = 2e-5, reach: float | None = None) -> Onset | None:
        """Load the pressed pad along a ray: (f_t, m_n) = s · (shear [N], torque [N·m]) with s
        rising linearly from 0 to ``limit`` over ``duration`` [s], the normal force and the
        pad's tilt held; stop at slip onset.

        Onset: the first step at which the largest displacement of a point of the patch
        relative to the plate, |Δx| + ``reach`` · |Δθ| (``reach``: the patch radius [m],
        default the measured one at the start), exceeds ``threshold`` [m]; s is interpolated
        linearly within that step. Returns None if the pad holds up to s = ``limit``.
        """
        if self._pressed is None:
            raise InputError("pad scene: press() the pad before a ramp")
        shear = check_real("shear", shear)
        torque = check_real("torque", torque)
        duration = check_real("duration", duration, 0.0, lo_open=True)
        limit = check_real("limit", limit, 0.0, lo_open=True)
        threshold = check_real("threshold", threshold, 0.0, lo_open=True)
        sim = self.simulator
        root = sim.get_mutable_context()
        root.SetTimeStateAndParametersFrom(self._pressed)
        self._apply(self._force)
        sim.Initialize()
        if reach is None:
            reach = self.patch().radius
        reach = check_real("reach", reach, 0.0)
        ctx, t0 = self._context, root.get_time()
        q0 = np.array(self.plant.GetPositions(ctx), dtype=float)
        steps = max(1, math.ceil(duration / self.time_step))
        before = (0.0, 0.0, 0.0, 0.0)  # s, slip measure, Δx, Δθ of the previous step
        for k in range(1, steps + 1):
            s = limit * k / steps
            self._apply(self._force, s * shear, s * torque)
            sim.AdvanceTo(t0 + k * self.time_step)
            dq = np.asarray(self.plant.GetPositions(ctx), dtype=float) - q0
            slip = float(abs(dq[1]) + reach * abs(dq[2]))
            if slip > threshold:
                w = (threshold - before[1]) / (slip - before[1])
                s_on = before[0] + w * (s - before[0])
                s_on = float(s_on)
                return Onset(s_on, s_on * shear, s_on * torque, float(dq[1]), float(dq[2]))
            before = (s, slip, float(dq[1]), float(dq[2]))
        return None


def pad_scene(shape: str, radius: float, modulus: float, mu: float, *,
              length: float | None = None, resolution: float | None = None,
              time_step: float = 1e-3, stiction: float = 1e-6, mass: float = 0.01,
              dissipation: float = 5.0, approximation: str = "tamsi") -> PadScene:
    """A Drake scene of one compliant-hydroelastic pad on a rigid plate (module docstring).

    ``shape``: ``"sphere"`` (radius R [m]) or ``"disc"`` (a cylinder of radius R and
    ``length`` [m], default 2R, its flat face down); ``modulus``: E_h [Pa]; ``mu``: Coulomb
    friction of the pair; ``resolution``: the mesh's edge length [m] (default R/10 for the
    sphere, R/6 for the disc); ``stiction``: the friction regularisation's slip speed [m/s]
    (below it friction is viscous: the creep before slip); ``mass`` [kg] of the pad;
    ``dissipation``: Hunt–Crossley [s/m]. The plant is discrete (``time_step`` [s]) with
    Drake's discrete contact ``approximation`` (one of :data:`APPROXIMATIONS`), by default
    ``tamsi``: under ``sap`` the pressed pads were still sinking (the disc) or rising (the
    sphere) towards their depth after 0.2 s, the force already right (neither the
    near-rigid threshold nor the relaxation time changed it), and under ``lagged`` the disc
    crept 10 µm at 0.97 of its shear limit whatever the stiction speed; TAMSI settles in a
    few steps and creeps below 5 µm before slip at ``stiction`` = 1e-6 m/s. (Drake 1.51
    marks TAMSI for removal on or after 2026-09-01.)
    """
    check_choice("pad shape", shape, SHAPES)
    check_choice("contact approximation", approximation, APPROXIMATIONS)
    radius = check_real("radius", radius, 0.0, lo_open=True)
    modulus = check_real("modulus", modulus, 0.0, lo_open=True)
    mu = check_real("mu", mu, 0.0, lo_open=True)
    time_step = check_real("time_step", time_step, 0.0, lo_open=True)
    stiction = check_real("stiction", stiction, 0.0, lo_open=True)
    mass = check_real("mass", mass, 0.0, lo_open=True)
    dissipation = check_real("dissipation", dissipation, 0.0)
    if shape == "disc":
        length = 2.0 * radius if length is None else check_real("length", length, 0.0,
                                                                  lo_open=True)
    resolution = ((radius / 10.0 if shape == "sphere" else radius / 6.0) if resolution is None
                  else check_real("resolution", resolution, 0.0, lo_open=True))
    require_drake()
    # untyped module objects: pydrake's stubs type vectors as ndarray[float64, ...], which
    # no numpy array satisfies under mypy
    from importlib import import_module

    geometry = import_module("pydrake.geometry")
    RigidTransform = import_module("pydrake.math").RigidTransform
    mbp = import_module("pydrake.multibody.plant")
    tree = import_module("pydrake.multibody.tree")
    Simulator = import_module("pydrake.systems.analysis").Simulator

    builder = import_module("pydrake.systems.framework").DiagramBuilder()
    config = mbp.MultibodyPlantConfig(time_step=time_step, contact_model="hydroelastic",
                                      discrete_contact_approximation=approximation,
                                      stiction_tolerance=stiction)
    plant, _ = mbp.AddMultibodyPlant(config, builder)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    friction = mbp.CoulombFriction(mu, mu)
    rigid = geometry.ProximityProperties()
    geometry.AddRigidHydroelasticProperties(resolution, rigid)
    geometry.AddContactMaterial(properties=rigid, friction=friction)
    plate = plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(),
                                            geometry.HalfSpace(), "plate", rigid)
    # the carriage's two intermediate links: light, so that the pad's own mass dominates
    small = tree.SpatialInertia(mass * 0.1, np.zeros(3), tree.UnitInertia.SolidSphere(radius))
    link_z = plant.AddRigidBody("carriage_z", small)
    link_x = plant.AddRigidBody("carriage_x", small)
    pad = plant.AddRigidBody("pad", tree.SpatialInertia.SolidSphereWithMass(mass, radius))
    plant.AddJoint(tree.PrismaticJoint("z", plant.world_frame(), link_z.body_frame(), [0, 0, 1]))
    plant.AddJoint(tree.PrismaticJoint("x", link_z.body_frame(), link_x.body_frame(), [1, 0, 0]))
    plant.AddJoint(tree.RevoluteJoint("theta", link_x.body_frame(), pad.body_frame(), [0, 0, 1]))
    soft = geometry.ProximityProperties()
    geometry.AddCompliantHydroelasticProperties(resolution, modulus, soft)
    geometry.AddContactMaterial(properties=soft, dissipation=dissipation, friction=friction)
    if shape == "sphere":
        plant.RegisterCollisionGeometry(pad, RigidTransform(), geometry.Sphere(radius), "pad",
                                        soft)
    else:
        assert length is not None
        plant.RegisterCollisionGeometry(pad, RigidTransform([0.0, 0.0, 0.5 * length]),
                                        geometry.Cylinder(radius, length), "pad", soft)
    plant.Finalize()
    diagram = builder.Build()
    simulator = Simulator(diagram)
    return PadScene(shape, radius, modulus, mu, time_step, length, diagram, plant, simulator,
                    plate)


__all__ = ["APPROXIMATIONS", "INSTALL_HINT", "PARABOLOID", "PARABOLOID_ZETA", "SHAPES",
           "Onset", "Patch", "PadScene", "disc_force", "field_depth", "flat_pad_modulus",
           "matched_modulus", "pad_scene", "require_drake", "sphere_depth",
           "sphere_patch_radius"]
