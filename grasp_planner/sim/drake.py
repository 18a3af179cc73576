"""Drake as a second simulator of planned grasps: hydroelastic fingertips, the same protocol.

The scene (:class:`DrakeSimulation`, needs the optional ``drake`` package):

- The hand from its URDF through Drake's ``Parser``, every mesh file name resolved to an
  absolute ``file://`` path by the MuJoCo hand-off's resolver
  (:func:`grasp_planner.robot.mesh_paths.resolved_urdf`); the root link welded to the world (the
  hand frame). Its joint damping is replaced by ``joint_damping`` (the URDF's friction loss
  is ignored by Drake), the hand's gravity is off (MuJoCo's ``gravcomp``).
- Each contact's fingertip is the URDF collision sphere of its link that passes through
  the planned contact point (within :data:`~grasp_planner.robot.fingertip.FINGERTIP_TOLERANCE`);
  a link without one gets a sphere of the object file's fingertip radius at p − R n, as in
  the MuJoCo scene. A pad with a patch (``soft``, ``very_soft``) becomes a *compliant
  hydroelastic* sphere whose hydroelastic modulus E_H makes its patch radius the planned
  one at the planned normal force (E_H = 4R²f/(π a⁴), a Hertz's radius, or a very-soft
  pad's: :func:`~grasp_planner.sim.hydroelastic.matched_modulus`, derived there). On a
  curved object (effective radius R*) the hydroelastic patch is (R/R*)^(1/12) times
  Hertz's (2 % for the Allegro ball). A ``point`` contact becomes a point contact (no patch,
  no torsion, as MuJoCo's condim 3), stiffness :attr:`DrakeOptions.point_stiffness`.
- The rest of the hand collides too: its collision geometry has no hydroelastic
  properties, so Drake's ``hydroelastic_with_fallback`` gives it point contact with the
  object (stiffness ``point_stiffness``). Contacts other than the pads are counted in the
  hold (:attr:`DrakeSimulation.other_contacts`).
- The object is a free rigid-hydroelastic body (sphere, box, cylinder; a mesh as a rigid
  hydroelastic surface mesh written to a temporary OBJ) with the file's mass, COM and the
  uniform solid's inertia at the planned pose.
- Friction: Drake combines two geometries' coefficients as 2 μ_A μ_B / (μ_A + μ_B); the
  object gets μ = :data:`_OBJECT_MU` (10⁶) and each pad μ/2, so a pad's contact has μ (the
  effective coefficient f_max/f_n at the planned f_n, as in the MuJoCo export) to 10⁻⁶;
  the other links get the largest pad μ. Hunt–Crossley dissipation ``dissipation`` [s/m]
  (the object file has no dissipation field).
- Solver: the discrete SAP solver with the ``lagged`` approximation (Drake's convex
  model of Hunt–Crossley contact with regularised friction of stiction tolerance
  ``stiction_tolerance``). Not TAMSI: SAP is needed for the implicit PD actuators below
  (and coupler constraints for ``<mimic>``), and it is Drake's stable choice for the stiff
  near-rigid contacts of a grasp; ``lagged`` rather than ``sap`` because only the
  Hunt–Crossley approximations use the dissipation.
- Actuation: one joint actuator per joint of q with Drake's implicit PD control,
  kp = the file's joint stiffness, kd = 0, the desired state (q_planned, 0) and the
  feed-forward τ_ff = Jᵀ f as actuation, so τ = τ_ff + k_θ (q_ref − q) − d q̇ as in the
  MuJoCo scene; no effort limit. Locked joints are locked (``Joint.Lock``) at their value.

Measurements (:meth:`DrakeSimulation.run`, the same :class:`~grasp_planner.sim.run.PhaseResult`
as MuJoCo's): the patch's force and moment about the normal at its centroid (the
hydroelastic ``F_Ac_W``) in the planned contact frame; slip, spin, drift and rotation from
the bodies' poses exactly as MuJoCo's (material points that were together at the start).
Drake has no friction cone to be "on": the patch's friction is Coulomb's at every point,
so the onset of slip is the patch starting to slide. ``cone`` is therefore the peak
*sliding ratio* max(‖v_t‖, |ω_n| a) / :data:`SLIDE_SPEED` (v_t the object's velocity
relative to the pad at the patch centroid, ω_n the relative spin, a = √(area/π) the
patch's radius, so |ω_n| a is the sliding speed at its rim): ≥ 1 (the verdict's
:data:`~grasp_planner.sim.run.ONSET_CONE`) means sliding at 10× the solver's stiction
tolerance, the speed up to which regularised friction lets a stuck contact creep.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grasp_planner.errors import InputError
from grasp_planner.sim.checks import SIMULATOR_SHAPES, check_handoff
from grasp_planner.sim.hydroelastic import INSTALL_HINT, matched_modulus, require_drake
from grasp_planner.sim.run import PhaseResult, phase_result
from grasp_planner.sim.verify import SimulationResult

#: The object shapes Drake builds here (a mesh as a rigid hydroelastic surface mesh)
DRAKE_SHAPES = SIMULATOR_SHAPES["drake"]
#: [m/s] sliding speed that counts as the onset of slip (10× the stiction tolerance)
SLIDE_SPEED = 1e-3
#: the object's friction coefficient: large, so that Drake's combination 2μ_Aμ_B/(μ_A+μ_B)
#: of a pad's μ/2 with it is μ (module docstring)
_OBJECT_MU = 1e6


@dataclass
class DrakeOptions:
    """Drake simulation settings (SI units; module docstring).

    ``resolution`` is the compliant pads' mesh resolution hint as a multiple of the
    planned patch radius (2: the Allegro ball's patch radii come out within 1 % of Hertz at
    3 ms a step; 0.5 is 20× slower); ``object_resolution`` the rigid object's hint [m]
    (5 mm: a 45 mm ball's facets are 0.07 mm off the sphere, a fifth of a patch's depth).
    """

    timestep: float = 1e-3
    approximation: str = "lagged"
    stiction_tolerance: float = 1e-4  # [m/s]
    dissipation: float = 1.0  # Hunt–Crossley [s/m]
    point_stiffness: float = 1e5  # [N/m] point contacts (the hand's other links, point pads)
    resolution: float = 2.0
    object_resolution: float = 5e-3
    hand_collision: bool = True  # False: only the pads touch the object (as in MuJoCo)
    joint_damping: float = 0.02
    feed_forward: bool = True
    force_scale: float = 1.0
    spin: float | None = None  # unused by Drake (its torsion comes from the patch)


@dataclass(frozen=True)
class DrakePad:
    """One fingertip in Drake: its hydroelastic modulus (0: point contact), friction and
    the sphere (radius [m], from the URDF or the object file)."""

    frame: str
    hydroelastic: bool
    modulus: float  # E_H [Pa]
    mu: float
    radius: float
    from_urdf: bool


def _shape(shape, tmpdir: Path):
    """The Drake shape of an object shape (a mesh: its OBJ written into ``tmpdir``)."""
    from pydrake.geometry import Box, Cylinder, Mesh, Sphere

    kind = shape.kind
    if kind == "sphere":
        return Sphere(shape.radius)
    if kind == "box":
        return Box(*shape.size)
    if kind == "cylinder":
        return Cylinder(shape.radius, shape.length)
    if kind == "mesh":
        path = tmpdir / "object.obj"
        shape.mesh.export(str(path), file_type="obj")
        return Mesh(path)
    raise InputError(f"object.shape: a {kind} has no Drake geometry here "  # pragma: no cover
                     f"(only {', '.join(DRAKE_SHAPES)})")


def _drake_urdf(text: str, tmp: Path) -> str:
    """The URDF text Drake's parser takes: without ``<visual>`` elements (nothing is drawn;
    their COLLADA meshes would not load) and with each STL collision mesh written as an
    OBJ into ``tmp`` (Drake's convex hulls read OBJ, VTK and glTF only)."""
    import xml.etree.ElementTree as ET

    import trimesh

    root = ET.fromstring(text)
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
    for k, mesh in enumerate(root.iter("mesh")):
        name = mesh.get("filename", "")
        if name.lower().endswith(".stl"):
            target = tmp / f"collision_{k}.obj"
            trimesh.load_mesh(name.removeprefix("file://"), force="mesh").export(target)
            mesh.set("filename", f"file://{target}")
    return ET.tostring(root, encoding="unicode")


class DrakeSimulation:
    """The Drake scene of ``grasp`` holding ``forces`` (module docstring): the same interface
    as :class:`~grasp_planner.sim.run.Simulation` (``run``, ``save``, ``restore``)."""

    def __init__(self, grasp, forces, options: DrakeOptions | None = None):
        require_drake()
        if grasp.hand is None or grasp.scene is None:
            raise InputError("simulation: the grasp needs a hand and an object file "
                             "(build_grasp(hand, scene))")
        check_handoff(grasp.scene, "simulation", "drake")
        if options is not None and not isinstance(options, DrakeOptions):
            raise InputError(f"options: Drake takes DrakeOptions (got "
                             f"{type(options).__name__})")
        self.options = options or DrakeOptions()
        self.grasp = grasp
        self.forces = np.asarray(forces, dtype=float)
        self.frames = [c.frame for c in grasp.contacts]
        self.R_plan = np.array([c.rotation for c in grasp.contacts])
        self.load = np.asarray(grasp.scene.external_wrench, dtype=float)
        with tempfile.TemporaryDirectory(prefix="grasp_planner_drake_") as tmp:
            self._build(Path(tmp))  # Drake reads the object's mesh while registering it
        self.reset()

    result_type: Any = None  # set below: DrakeSimulationResult

    @property
    def n(self) -> int:
        return len(self.frames)

    # -- building ---------------------------------------------------------------------------
    def _build(self, tmp: Path) -> None:
        import logging

        from pydrake.geometry import (
            AddCompliantHydroelasticProperties,
            AddContactMaterial,
            AddRigidHydroelasticProperties,
            ProximityProperties,
            Role,
            RoleAssign,
        )
        from pydrake.math import RigidTransform, RotationMatrix
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
        from pydrake.multibody.tree import PdControllerGains, RotationalInertia, SpatialInertia
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import DiagramBuilder

        from grasp_planner.files import MAX_URDF_FILE, read_input
        from grasp_planner.robot.mesh_paths import resolved_urdf
        from grasp_planner.sim.params import contact_params, pad_radius
        from grasp_planner.sim.scene import _refuse_floating_pads, central_inertia

        o, grasp, hand, scene = self.options, self.grasp, self.grasp.hand, self.grasp.scene
        if o.approximation not in ("lagged", "similar", "sap"):
            raise InputError(f"approximation: must be 'lagged', 'similar' or 'sap' (got "
                             f"{o.approximation!r})")
        _refuse_floating_pads(grasp)
        if hand.file_format != "urdf":
            raise InputError(f"{hand.urdf_path}: the Drake check reads the hand from a URDF "
                             f"(this hand is {hand.file_format.upper()})")
        self.params = contact_params(grasp, self.forces, None)
        builder = DiagramBuilder()
        config = MultibodyPlantConfig(time_step=o.timestep, contact_model=
                                      "hydroelastic_with_fallback",
                                      discrete_contact_approximation=o.approximation,
                                      stiction_tolerance=o.stiction_tolerance)
        plant, sg = AddMultibodyPlant(config, builder)
        drake_log = logging.getLogger("drake")
        level = drake_log.level
        drake_log.setLevel(logging.ERROR)  # the URDF's joint friction: ignored, said above
        try:
            text = _drake_urdf(resolved_urdf(hand.urdf_path, read_input(
                hand.urdf_path, "URDF file", MAX_URDF_FILE), prefix="file://"), tmp)
            hand_model = Parser(plant).AddModelsFromString(text, "urdf")[0]
        except RuntimeError as exc:
            raise InputError(f"{hand.urdf_path}: Drake cannot parse it: "
                             f"{str(exc).splitlines()[0]}") from None
        finally:
            drake_log.setLevel(level)
        children = {plant.get_joint(j).child_body().index()
                    for j in plant.GetJointIndices(hand_model)}
        roots = [b for b in plant.GetBodyIndices(hand_model) if b not in children]
        # the URDF's root link is the hand frame (pinocchio's fixed base)
        plant.WeldFrames(plant.world_frame(), plant.get_body(roots[0]).body_frame())

        # the object: a free rigid hydroelastic body
        obj = scene.object
        inst = plant.AddModelInstance("object")
        com = np.asarray(obj.com, dtype=float)
        I = central_inertia(obj.shape, obj.mass)
        inertia = SpatialInertia.MakeFromCentralInertia(obj.mass, com, RotationalInertia(  # type: ignore[arg-type]
            I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))
        body = plant.AddRigidBody("object", inst, inertia)
        self.object_body = body
        props = ProximityProperties()
        AddRigidHydroelasticProperties(o.object_resolution, props)
        AddContactMaterial(o.dissipation, o.point_stiffness,
                           CoulombFriction(_OBJECT_MU, _OBJECT_MU), props)
        try:
            self.object_geometry = plant.RegisterCollisionGeometry(
                body, RigidTransform(), _shape(obj.shape, tmp), "object", props)
        except RuntimeError as exc:
            raise InputError(f"{scene.source}: object.shape: Drake cannot build its rigid "
                             f"hydroelastic geometry: {str(exc).splitlines()[0]}") from None

        # the pads: the URDF sphere through the contact point, else a sphere as MuJoCo's
        inspector = sg.model_inspector()
        fixed = hand.fixed_joint_values(grasp.q)
        q_of = {n: float(grasp.q[hand.model.joints[hand.model.getJointId(n)].idx_q])
                for n in grasp.joint_names}
        positions = {**q_of, **fixed}
        pads: list[DrakePad] = []
        self.pad_geometries = []
        self.pad_bodies = []
        mu_max = max(p.mu for p in self.params)
        pad_geoms = set()
        # link poses come from pinocchio at the planned q (Drake has no context before
        # Finalize; the two kinematics agree: the pads touch where planned, a test checks)
        for c, p in zip(grasp.contacts, self.params, strict=True):
            link = self._link_of(plant, hand_model, c.frame)
            sphere = self._urdf_sphere(plant, inspector, link, c)
            model = c.model
            if sphere is not None:
                gid, radius = sphere
                from_urdf = True
            else:
                from pydrake.geometry import Sphere

                radius = pad_radius(model)
                X_LP = self._pad_pose(c, radius, link)
                gid = plant.RegisterCollisionGeometry(link, X_LP, Sphere(radius),
                                                      f"pad_{c.frame}", ProximityProperties())
                from_urdf = False
            pad_props = ProximityProperties()
            hydro = model.has_torsion
            modulus = 0.0
            if hydro:
                a = float(model.patch_radius(p.fn))
                e_star = model.modulus / (1.0 - model.poisson**2) \
                    if model.name == "soft" else 3.0 * p.fn * radius / (4.0 * a**3)
                modulus = matched_modulus(radius, e_star, p.fn)
                AddCompliantHydroelasticProperties(o.resolution * a, modulus, pad_props)
            AddContactMaterial(o.dissipation, o.point_stiffness,
                               CoulombFriction(p.mu / 2, p.mu / 2), pad_props)
            sg.AssignRole(plant.get_source_id(), gid, pad_props, RoleAssign.kReplace)
            pads.append(DrakePad(c.frame, hydro, modulus, p.mu, radius, from_urdf))
            self.pad_geometries.append(gid)
            self.pad_bodies.append(link)
            pad_geoms.add(gid)
        # the rest of the hand: point contact with the largest pad μ (or none at all)
        for b in plant.GetBodyIndices(hand_model):
            for gid in plant.GetCollisionGeometriesForBody(plant.get_body(b)):
                if gid in pad_geoms:
                    continue
                if not o.hand_collision:
                    sg.RemoveRole(plant.get_source_id(), gid, Role.kProximity)
                    continue
                other = ProximityProperties()
                AddContactMaterial(o.dissipation, o.point_stiffness,
                                   CoulombFriction(mu_max / 2, mu_max / 2), other)
                sg.AssignRole(plant.get_source_id(), gid, other, RoleAssign.kReplace)
        self.pads = self.engine_info = pads

        # joints: damping, actuators with implicit PD, gravity off for the hand
        names = list(grasp.joint_names)
        stiffness = np.asarray(grasp.joint_stiffness, dtype=float)
        for j in plant.GetJointIndices(hand_model):
            joint = plant.get_joint(j)
            if joint.num_velocities() == 1 and hasattr(joint, "set_default_damping"):
                joint.set_default_damping(o.joint_damping)
        for k, name in enumerate(names):
            act = plant.AddJointActuator(f"servo_{name}", plant.GetJointByName(name, hand_model),
                                         float("inf"))
            act.set_controller_gains(PdControllerGains(p=float(stiffness[k]), d=0.0))
        plant.mutable_gravity_field().set_gravity_vector(np.asarray(scene.gravity, dtype=float))
        plant.set_gravity_enabled(hand_model, False)
        plant.Finalize()
        torques = grasp.joint_torques(self.forces) * o.force_scale if o.feed_forward \
            else np.zeros(len(names))
        self.torques = torques
        diagram = builder.Build()
        self.diagram, self.plant, self.scene_graph = diagram, plant, sg
        self.hand_model = hand_model
        self.simulator = Simulator(diagram)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        pc = self.plant_context
        for name, value in positions.items():
            joint = plant.GetJointByName(name, hand_model)
            # one coordinate each: a revolute joint's angle, a prismatic one's slide
            setter = joint.set_angle if hasattr(joint, "set_angle") else joint.set_translation
            setter(pc, value)
        for name in hand.locked_joints:
            plant.GetJointByName(name, hand_model).Lock(pc)
        X_WO = RigidTransform(RotationMatrix(np.asarray(obj.pose.rotation, dtype=float)),
                              np.asarray(obj.pose.position, dtype=float))  # type: ignore[arg-type]
        plant.SetFreeBodyPose(pc, body, X_WO)
        # actuator order: the u and desired-state vectors follow the actuators' order
        order = [plant.get_joint_actuator(a).joint().name()
                 for a in plant.GetJointActuatorIndices(hand_model)]
        tau = dict(zip(names, torques, strict=True))
        self._u_ff = np.array([tau[n] for n in order])
        self._q_des = np.array([q_of[n] for n in order])
        plant.get_actuation_input_port(hand_model).FixValue(pc, self._u_ff)
        plant.get_desired_state_input_port(hand_model).FixValue(
            pc, np.concatenate([self._q_des, np.zeros(len(order))]))
        self._force_port = plant.get_applied_spatial_force_input_port()
        self._initial = self.context.Clone()

    @staticmethod
    def _link_of(plant, hand_model, frame: str):
        if plant.HasBodyNamed(frame, hand_model):
            return plant.GetBodyByName(frame, hand_model)
        if plant.HasFrameNamed(frame, hand_model):
            return plant.GetFrameByName(frame, hand_model).body()
        raise InputError(f"{frame}: Drake's URDF import has no link or frame of this name")

    def _urdf_sphere(self, plant, inspector, link, contact):
        """(geometry id, radius) of the link's collision sphere whose surface passes through
        the contact point (pinocchio's kinematics at the planned q), or None."""
        from pydrake.geometry import Sphere

        from grasp_planner.robot.fingertip import FINGERTIP_TOLERANCE

        X_WL = self._link_pose(link)
        best = None
        for gid in plant.GetCollisionGeometriesForBody(link):
            shape = inspector.GetShape(gid)
            if not isinstance(shape, Sphere):
                continue
            centre = X_WL @ inspector.GetPoseInFrame(gid).translation()
            r = shape.radius()
            err = abs(np.linalg.norm(contact.position - centre) - r)
            if err <= FINGERTIP_TOLERANCE and (best is None or err < best[0]):
                best = (err, gid, r)
        return None if best is None else (best[1], best[2])

    def _link_pose(self, link):
        """Pinocchio's world pose of the Drake link of the same name at the planned q."""
        import pinocchio as pin

        hand = self.grasp.hand
        fid = hand.model.getFrameId(link.name())
        if fid >= len(hand.model.frames):
            raise InputError(f"{link.name()}: no such frame in the hand model")
        data = hand.model.createData()
        pin.framesForwardKinematics(hand.model, data, np.asarray(self.grasp.q, dtype=float))
        X = data.oMf[fid]
        return _Pose(np.asarray(X.rotation), np.asarray(X.translation))

    def _pad_pose(self, contact, radius: float, link):
        from pydrake.math import RigidTransform

        X_WL = self._link_pose(link)
        centre = contact.position - radius * contact.normal
        return RigidTransform(X_WL.R.T @ (centre - X_WL.p))

    # -- state ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the planned configuration with the file's external wrench on."""
        self.restore(self._initial)

    def save(self):
        return self.context.Clone()

    def restore(self, state) -> None:
        self.context.SetTimeStateAndParametersFrom(state)
        self._apply(self.load)
        self.simulator.Initialize()  # Drake's simulator insists, after a change of time

    def _apply(self, wrench) -> None:
        from pydrake.multibody.math import SpatialForce
        from pydrake.multibody.plant import ExternallyAppliedSpatialForce

        f = ExternallyAppliedSpatialForce()
        f.body_index = self.object_body.index()
        f.p_BoBq_B = np.asarray(self.grasp.scene.object.com, dtype=float)  # type: ignore[assignment]
        w = np.asarray(wrench, dtype=float)
        f.F_Bq_W = SpatialForce(tau=w[3:], f=w[:3])  # type: ignore[arg-type]
        self._force_port.FixValue(self.plant_context, [f])

    # -- measuring --------------------------------------------------------------------------
    def contacts(self):
        """Per pad now: force [f_l, f_m, f_n, m_n] (n, 4) of the pad on the object in the
        planned frame, in contact (n,), the patch centroid (n, 3) and radius √(area/π) (n,)
        (0 for a point contact); and the number of other contacts with the object."""
        plant, pc = self.plant, self.plant_context
        results = plant.get_contact_results_output_port().Eval(pc)
        out, centroid = np.zeros((self.n, 4)), np.zeros((self.n, 3))
        radius, touching = np.zeros(self.n), np.zeros(self.n, dtype=bool)
        index = {g: k for k, g in enumerate(self.pad_geometries)}
        obj, other = self.object_geometry, 0

        def pad_of(ids) -> int | None:
            """The pad (its index) the object touches in the pair ``ids``, else None (no
            contact with the object, or one with another link: counted in ``other``)."""
            nonlocal other
            if obj not in ids:
                return None
            k = index.get(ids[0] if ids[1] == obj else ids[1])
            other += k is None
            return k

        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            s = info.contact_surface()
            k = pad_of((s.id_M(), s.id_N()))
            if k is None:
                continue
            pad = self.pad_geometries[k]
            F = info.F_Ac_W()  # on the body of geometry M, at the centroid
            sign = -1.0 if s.id_M() == pad else 1.0  # → the force on the object
            f_w, t_w = sign * F.translational(), sign * F.rotational()
            out[k, :3] = self.R_plan[k].T @ f_w
            out[k, 3] = float(t_w @ self.R_plan[k][:, 2])
            centroid[k] = s.centroid()
            radius[k] = math.sqrt(s.total_area() / math.pi)
            touching[k] = True
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            pair = info.point_pair()
            k = pad_of((pair.id_A, pair.id_B))
            if k is None:
                continue
            # contact_force: on body B; the object's force is it or its negative
            f_w = info.contact_force() * (1.0 if pair.id_B == obj else -1.0)
            out[k, :3] += self.R_plan[k].T @ f_w
            centroid[k] = info.contact_point()
            touching[k] = True
        return out, touching, centroid, radius, other

    def _velocities(self, points: np.ndarray, radius: np.ndarray):
        """Relative tangential speed (n,) and spin rate (n,) of object vs pad at ``points``,
        and the sliding ratio (n,) max(‖v_t‖, |ω_n| a) / SLIDE_SPEED."""
        plant, pc = self.plant, self.plant_context
        V_o = plant.EvalBodySpatialVelocityInWorld(pc, self.object_body)
        x_o = plant.EvalBodyPoseInWorld(pc, self.object_body).translation()
        speeds, spins = np.zeros(self.n), np.zeros(self.n)
        for k, link in enumerate(self.pad_bodies):
            V_b = plant.EvalBodySpatialVelocityInWorld(pc, link)
            x_b = plant.EvalBodyPoseInWorld(pc, link).translation()
            v = (V_o.translational() + np.cross(V_o.rotational(), points[k] - x_o)) - \
                (V_b.translational() + np.cross(V_b.rotational(), points[k] - x_b))
            n = self.R_plan[k][:, 2]
            speeds[k] = np.linalg.norm(v - (v @ n) * n)
            spins[k] = abs((V_o.rotational() - V_b.rotational()) @ n)
        return speeds, spins, np.maximum(speeds, spins * radius) / SLIDE_SPEED

    def _poses(self):
        plant, pc = self.plant, self.plant_context
        bodies = [self.object_body, *self.pad_bodies]
        X = [plant.EvalBodyPoseInWorld(pc, b) for b in bodies]
        return (np.array([x.translation() for x in X]),
                np.array([x.rotation().matrix() for x in X]))

    def run(self, duration: float, wrench=None, ramp: float = 0.0,
            sample_every: int = 5) -> PhaseResult:
        """Advance ``duration`` [s] with an extra wrench (6,) [F; T] on the object (hand
        frame, at the COM), ramped in linearly over ``ramp`` s (as MuJoCo's ``run``)."""
        dt = self.options.timestep
        steps = max(int(round(duration / dt)), 1)
        extra = np.zeros(6) if wrench is None else np.asarray(wrench, dtype=float)
        ramp_steps = int(round(ramp / dt)) if ramp > 0 else 0
        pos0, rot0 = self._poses()
        _, touching, points, radius, _ = self.contacts()
        points = np.where(touching[:, None], points,
                          np.array([c.position for c in self.grasp.contacts]))
        p_obj = (points - pos0[0]) @ rot0[0]
        p_pad = np.einsum("kji,kj->ki", rot0[1:], points - pos0[1:])
        peak_v, peak_w, peak_c = np.zeros(self.n), np.zeros(self.n), np.zeros(self.n)
        tail = steps - max(steps // 3, 1)
        acc, n_acc = np.zeros((self.n, 4)), 0
        self.other_contacts = 0
        t0 = self.context.get_time()
        s = 0
        while s < steps:
            chunk = min(sample_every, steps - s)
            if s <= ramp_steps:
                scale = min((s + chunk) / ramp_steps, 1.0) if ramp_steps else 1.0
                self._apply(self.load + scale * extra)
            s += chunk
            self.simulator.AdvanceTo(t0 + s * dt)
            f_now, touching, centroid, radius, other = self.contacts()
            self.other_contacts = max(self.other_contacts, other)
            where = np.where(touching[:, None], centroid, points)
            v, w, ratio = self._velocities(where, radius)
            peak_v, peak_w = np.maximum(peak_v, v), np.maximum(peak_w, w)
            peak_c = np.maximum(peak_c, ratio)
            if s > tail:
                acc += f_now
                n_acc += 1
        force, in_contact, _, _, _ = self.contacts()
        pos1, rot1 = self._poses()
        return phase_result(self.R_plan, (p_obj, p_pad), (pos0, rot0), (pos1, rot1),
                            acc / max(n_acc, 1), peak_c, peak_v, peak_w, in_contact)


@dataclass
class _Pose:
    R: np.ndarray
    p: np.ndarray

    def __matmul__(self, x):
        return self.R @ np.asarray(x, dtype=float) + self.p


class DrakeSimulationResult(SimulationResult):
    """The Drake verdict: MuJoCo's :class:`~grasp_planner.sim.verify.SimulationResult` with
    Drake's settings in the report section and its name in the summary."""

    ENGINE = "Drake"
    ON_CONE = "sliding in Drake"
    options: Any

    def engine_label(self) -> str:
        return f"Drake, hydroelastic pads, {self.options.approximation} SAP"

    def engine_fields(self) -> dict[str, Any]:
        o = self.options
        pads = self.engine_info or []
        return dict(
            engine="drake", cone="patch", impratio=None, timestep=o.timestep, solref=[],
            solimp=[], joint_damping=o.joint_damping,
            contacts={p.frame: {"condim": 4 if pad.hydroelastic else 3,
                                "friction": [pad.mu, pad.mu, 0.0, 0.0, 0.0],
                                "mu_spin": p.mu_spin, "max_torsion": p.max_torsion,
                                "planned_force": self.planned[i].tolist(),
                                "hydroelastic_modulus": pad.modulus,
                                "pad_radius": pad.radius, "pad_from_urdf": pad.from_urdf}
                      for i, (p, pad) in enumerate(zip(self.params, pads, strict=True))})


DrakeSimulation.result_type = DrakeSimulationResult


def simulate(grasp, forces, *, options: DrakeOptions | None = None, **kwargs):
    """:func:`grasp_planner.sim.verify.simulate` (same protocol, same arguments) in Drake."""
    from grasp_planner.sim.verify import simulate as run

    return run(grasp, forces, options=options or DrakeOptions(),  # type: ignore[arg-type]
               engine=DrakeSimulation, **kwargs)


__all__ = ["DRAKE_SHAPES", "INSTALL_HINT", "SLIDE_SPEED", "DrakeOptions", "DrakePad",
           "DrakeSimulation", "DrakeSimulationResult", "require_drake",
           "simulate"]
