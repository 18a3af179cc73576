"""The MuJoCo scene of a planned grasp: MJCF built with ``mujoco.MjSpec``.

- The hand comes from its URDF through MuJoCo's own URDF import, with the compiler
  options it needs (``balanceinertia``: the Allegro URDF's inertias violate the triangle
  inequality; ``fusestatic`` off so the fingertip links keep their bodies), or from its
  MJCF file as it is. Every URDF mesh file name (``package://``, relative or absolute) is
  resolved to an absolute path before the import by the planner's resolver
  (:mod:`grasp_planner.robot.mesh_paths`), so meshes may sit in any number of folders
  (dex-urdf's hands keep visual and collision meshes apart). The exported file is
  portable: :func:`export_mjcf` copies the mesh files beside it. The hand's own geoms stay
  as visuals (``contype = conaffinity = 0``).
- Joints not in q: MuJoCo's URDF import turns each ``<mimic>`` into a joint equality
  q_m = c + k q_p; each locked joint (``locked_joints``) gets one holding it at its
  value. Both are as stiff as the contacts (``solref``); only the joints of q have
  actuators.
- The URDF's joint damping (3–10 N·m·s/rad) and friction loss (5–12 N·m) are far larger
  than the torques of a grasp (≈ 0.1 N·m) and would hold the fingers by themselves;
  they are replaced by a small damping (``joint_damping``) and no friction loss.
- Each contact point must lie on its link's collision surface (within 1 mm, facing n:
  :mod:`grasp_planner.robot.fingertip`), else the export is refused: a pad off its link
  would float in the air. Each contact's fingertip becomes a sphere of the object
  file's fingertip radius R on the finger's body, centred at p − R n (p the planned
  contact point, n the inward normal), so it touches the object at p. An explicit
  ``<pair>`` per contact carries the contact parameters of
  :mod:`grasp_planner.sim.params` (condim 4, friction μ μ μ_spin 0 0,
  ``solref``/``solimp``); nothing else collides.
- The object is a free body with the file's mass and COM (inertia of the uniform solid
  of its shape about the COM) at the planned pose.
- Actuation: a position actuator per joint with kp = the object file's joint stiffness
  and a constant bias τ_ff = Jᵀ f (the planned torques), so the actuator force is
  τ = τ_ff + k_θ (q_ref − q); gravity of the fingers is cancelled by ``gravcomp``.
  The keyframe ``planned`` holds the planned configuration, pose and q_ref = q; the
  file's external wrench (no MJCF equivalent) is the ``<numeric name="external_wrench">``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from grasp_planner.errors import InputError, printable
from grasp_planner.sim.checks import SIMULATOR_SHAPES
from grasp_planner.sim.params import ContactParams, contact_params, pad_solref

OBJECT_BODY = "object"
OBJECT_GEOM = "object_geom"


@dataclass
class SimOptions:
    """Simulation settings (SI units).

    ``cone``: ``elliptic`` (this project's ellipse model; default, and needed for
    ``impratio``) or ``pyramidal`` (a linearised cone). ``impratio`` ≈ 100 stops the
    frictional creep of a held object under MuJoCo's soft constraints. ``solref``
    (time constant [s], damping ratio) and ``solimp`` are MuJoCo's contact softness.
    ``spin``: None = matched μ_spin, or a torsional coefficient [m] for every contact.
    ``pad_solref``: each contact's normal row gets its pad's stiffness k_n at the planned
    force (:func:`grasp_planner.sim.params.pad_solref`, impedance ``solimp[1]`` held
    constant, the damping of ``solref``'s time constant, b = 2/τ) instead of ``solref``.
    """

    timestep: float = 1e-3
    cone: str = "elliptic"
    impratio: float = 100.0
    solref: tuple[float, float] = (0.004, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    joint_damping: float = 0.02
    spin: float | None = None
    #: also let every collision geometry of the hand (the URDF's ``<collision>``) touch
    #: the object, except those of the fingertip links the pads stand for (a grasp
    #: benchmark's check that no link rests on or pushes into the object)
    hand_collisions: bool = False
    feed_forward: bool = True
    force_scale: float = 1.0  # multiplies the feed-forward torques (tests: too little squeeze)
    pad_solref: bool = False


@dataclass
class SimScene:
    """A built scene: the spec and the names that link it to the grasp."""

    spec: object  # mujoco.MjSpec
    params: list[ContactParams]
    joint_names: list[str]
    pad_geoms: list[str]
    torques: np.ndarray  # planned τ = Jᵀ f (nv,) [N·m]
    qpos: np.ndarray  # the keyframe
    options: SimOptions = field(default_factory=SimOptions)


def _urdf_with_compiler(urdf: Path) -> str:
    """The URDF text with a ``<mujoco><compiler .../></mujoco>`` extension element and
    every mesh file name resolved to its absolute path
    (:func:`grasp_planner.robot.mesh_paths.resolved_urdf`, as for the planner and ``--html``).

    MuJoCo's URDF import takes one ``meshdir`` for every mesh; dex-urdf's hands keep
    their visual and collision meshes in two folders, so each file is named in full
    instead (``strippath`` off).
    """
    from grasp_planner.files import MAX_URDF_FILE, read_input
    from grasp_planner.robot.mesh_paths import resolved_urdf

    text = resolved_urdf(urdf, read_input(urdf, "URDF file", MAX_URDF_FILE))
    attrs = 'balanceinertia="true" discardvisual="false" fusestatic="false" strippath="false"'
    element = f"<mujoco><compiler {attrs}/></mujoco>"
    text, n = re.subn(r"(<robot\b[^>]*>)", lambda m: m.group(1) + element, text, count=1)
    if n != 1:
        raise InputError(f"{urdf}: no <robot> element")
    return text


def _hand_spec(hand):
    """The MjSpec of the hand: MuJoCo's URDF import of its URDF, or its MJCF file."""
    import mujoco

    try:
        if hand.file_format == "mjcf":
            return mujoco.MjSpec.from_file(str(hand.urdf_path))
        return mujoco.MjSpec.from_string(_urdf_with_compiler(hand.urdf_path))
    except ValueError as exc:
        raise InputError(f"{hand.urdf_path}: MuJoCo cannot read the hand "
                         f"({str(exc).splitlines()[0][:200]})") from None


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    """MuJoCo's [w, x, y, z] of a rotation matrix (w ≥ 0), from Pinocchio's quaternion."""
    import pinocchio as pin

    x, y, z, w = np.array(pin.Quaternion(np.asarray(R, dtype=float)).coeffs())
    return np.array([w, x, y, z]) if w >= 0 else -np.array([w, x, y, z])


#: The object shapes ``--simulate`` hands to MuJoCo. :func:`build_scene` also builds a mesh
#: (benchmarks/synthesis.py), but MuJoCo collides it as its convex hull: exact only for a
#: convex mesh, so the hand-off refuses meshes
GEOM_SHAPES = SIMULATOR_SHAPES["mujoco"]


def _shape_geom(spec, body, shape, mass: float, com: np.ndarray) -> None:
    """Add the object's geom and set its explicit inertial (uniform solid about the COM)."""
    import mujoco

    kind = shape.kind
    if kind == "sphere":
        geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[shape.radius, 0, 0])
    elif kind == "box":
        x, y, z = shape.size
        geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[x / 2, y / 2, z / 2])
    elif kind == "cylinder":
        r, length = shape.radius, shape.length
        geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, length / 2, 0])
    elif kind == "mesh":
        # MuJoCo's collisions of a mesh are those of its convex hull
        mesh = shape.mesh
        name = f"{OBJECT_GEOM}_mesh"
        spec.add_mesh(name=name, uservert=np.asarray(
            mesh.vertices, dtype=float).ravel().tolist(),
            userface=np.asarray(mesh.faces, dtype=int).ravel().tolist())
        geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name)
    else:  # pragma: no cover - every shape of grasp_planner.shapes is handled
        raise InputError(f"object.shape: {kind} has no MuJoCo geom")
    tensor = central_inertia(shape, mass)
    geom.name = OBJECT_GEOM
    geom.rgba = [0.85, 0.55, 0.2, 1.0]
    body.explicitinertial = True
    body.mass = mass
    body.ipos = com
    body.fullinertia = [tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2],
                        tensor[1, 2]]


def _set_pad_solref(spec, grasp, forces, pads, opts: SimOptions) -> None:
    """Each pad's ``<pair>`` a normal spring of the pad's k_n at the planned force
    (:func:`~grasp_planner.sim.params.pad_solref`; Â from the compiled model's
    ``body_invweight0``, which MuJoCo's ``efc_diagApprox`` of a normal row sums)."""
    from grasp_planner.mechanics.pad import at_forces

    model = spec.compile()
    obj = model.body(OBJECT_BODY).id
    damping = 2.0 / opts.solref[0]
    for c, pad in zip(at_forces(grasp, forces).contacts, pads, strict=True):
        body = model.geom_bodyid[model.geom(pad).id]
        diag = float(model.body_invweight0[body, 0] + model.body_invweight0[obj, 0])
        pair = spec.pair(f"contact_{pad.removeprefix('pad_')}")
        solref, solimp = pad_solref(c.pad.normal, diag, opts.solimp[1], damping)
        pair.solref, pair.solimp = solref, solimp


def central_inertia(shape, mass: float) -> np.ndarray:
    """Inertia tensor (3, 3) [kg·m²] of the uniform solid ``shape`` of ``mass`` [kg] about
    its own centre of mass, in the shape's frame: closed forms for a sphere, a box and a
    cylinder along z, trimesh's integral for a mesh. Both simulators put it at the object
    file's COM unshifted (a COM off the solid's centre means a non-uniform body whose
    inertia the file does not give; the uniform solid's is the stand-in)."""
    kind = shape.kind
    if kind == "sphere":
        return np.diag(np.full(3, 0.4 * mass * shape.radius**2))
    if kind == "box":
        x, y, z = shape.size
        return np.diag(mass / 12.0 * np.array([y**2 + z**2, x**2 + z**2, x**2 + y**2]))
    if kind == "cylinder":
        r, length = shape.radius, shape.length
        side = mass * (3 * r**2 + length**2) / 12.0
        return np.diag([side, side, 0.5 * mass * r**2])
    if kind == "mesh":
        solid = shape.mesh
        return np.asarray(solid.moment_inertia, dtype=float) * mass / float(solid.mass)
    raise InputError(f"object.shape: no inertia for a {kind}")


def build_scene(grasp, forces, options: SimOptions | None = None) -> SimScene:
    """The MuJoCo spec of ``grasp`` (built from a hand and an object file) holding ``forces``.

    ``forces`` (m,): the planned contact forces [f_l, f_m, f_n(, m_n)] per contact,
    applied by the fingers to the object. Raises InputError for a grasp without a hand
    or an object without a shape (MuJoCo needs something to collide with).
    """
    import mujoco

    opts = options or SimOptions()
    if grasp.hand is None or grasp.scene is None:
        raise InputError("simulation: the grasp needs a hand and an object file "
                         "(build_grasp(hand, scene))")
    scene, hand = grasp.scene, grasp.hand
    if scene.object.shape is None:
        raise InputError(f"{scene.source}: object.shape: the simulation needs the object's "
                         "shape")
    if opts.cone not in ("elliptic", "pyramidal"):
        raise InputError(f"cone: must be 'elliptic' or 'pyramidal' (got {opts.cone!r})")
    forces = np.asarray(forces, dtype=float)
    params = contact_params(grasp, forces, opts.spin)
    spec = _hand_spec(hand)
    spec.modelname = f"{grasp.robot}_{grasp.name}"
    spec.option.timestep = opts.timestep
    spec.option.cone = (mujoco.mjtCone.mjCONE_ELLIPTIC if opts.cone == "elliptic"
                        else mujoco.mjtCone.mjCONE_PYRAMIDAL)
    spec.option.impratio = opts.impratio
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = np.asarray(scene.gravity, dtype=float)

    # the URDF's collision geoms are the ones MuJoCo's import lets collide
    hand_geoms = [(g, g.parent.name) for g in spec.geoms if g.contype or g.conaffinity]
    for geom in spec.geoms:
        geom.contype = geom.conaffinity = 0
    for body in spec.bodies:
        if body.name != "world":
            body.gravcomp = 1.0
    names = list(grasp.joint_names)
    stiffness = np.asarray(grasp.joint_stiffness, dtype=float)
    torques = grasp.joint_torques(forces) * opts.force_scale if opts.feed_forward \
        else np.zeros(len(names))
    for joint in spec.joints:
        joint.damping = [opts.joint_damping, 0.0, 0.0] if np.ndim(joint.damping) \
            else opts.joint_damping
        joint.frictionloss = 0.0
    # joints not in q: a locked joint is held at its value by a joint equality (MuJoCo's
    # URDF import already turns each <mimic> into one: q_m = c + k q_p)
    fixed = hand.fixed_joint_values(grasp.q)
    for name, value in hand.locked_joints.items():
        eq = spec.add_equality(name=f"locked_{name}", type=mujoco.mjtEq.mjEQ_JOINT,
                               objtype=mujoco.mjtObj.mjOBJ_JOINT, name1=name)
        # polycoef: q − q_ref = a0 (no second joint; the URDF import's q_ref is 0)
        eq.data[:5] = [value, 0.0, 0.0, 0.0, 0.0]
    for eq in spec.equalities:  # as stiff as the contacts (MuJoCo's default: 20 ms)
        eq.solref = list(opts.solref)
    for k, name in enumerate(names):
        act = spec.add_actuator(name=f"servo_{name}", target=name,
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=float(stiffness[k]))
        act.biasprm[0] = float(torques[k])  # feed-forward: τ = τ_ff + kp (ctrl − q)
        act.ctrllimited = 0
        act.forcelimited = 0

    # Pads: positions from the compiled model at the planned q (the kinematics of both
    # libraries agree; a test checks the contact points).
    model0 = spec.compile()
    data0 = mujoco.MjData(model0)
    q = np.asarray(grasp.q, dtype=float)
    hand_qpos = _hand_qpos(model0, hand, [*names, *fixed], q)
    data0.qpos[:] = 0.0
    data0.qpos[hand_qpos] = [q[hand.model.joints[hand.model.getJointId(n)].idx_q]
                             for n in names] + list(fixed.values())
    mujoco.mj_kinematics(model0, data0)
    _refuse_floating_pads(grasp)
    pads = []
    for c, p in zip(grasp.contacts, params, strict=True):
        fid = hand.frame_id(c.frame)
        joint = hand.model.names[hand.model.frames[fid].parentJoint]
        bid = model0.jnt_bodyid[model0.joint(joint).id]
        body = spec.body(model0.body(bid).name)
        centre = c.position - p.radius * c.normal
        R_b, x_b = data0.xmat[bid].reshape(3, 3), data0.xpos[bid]
        pad = body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[p.radius, 0, 0],
                            pos=R_b.T @ (centre - x_b), name=f"pad_{c.frame}")
        pad.contype = pad.conaffinity = 0
        pad.rgba = [0.2, 0.4, 0.9, 0.6]
        pads.append(pad.name)

    obj = scene.object
    body = spec.worldbody.add_body(name=OBJECT_BODY, pos=obj.pose.position,
                                   quat=_quat_wxyz(obj.pose.rotation))
    body.add_freejoint(name="object_free")
    _shape_geom(spec, body, obj.shape, obj.mass, np.asarray(obj.com, dtype=float))
    body.first_geom().contype = body.first_geom().conaffinity = 0
    for pad, p in zip(pads, params, strict=True):
        pair = spec.add_pair(geomname1=pad, geomname2=OBJECT_GEOM, condim=p.condim,
                             name=f"contact_{pad.removeprefix('pad_')}")
        pair.friction = p.friction
        pair.solref = list(opts.solref)
        pair.solimp = list(opts.solimp)
    if opts.hand_collisions:
        tips = {c.frame for c in grasp.contacts}  # the pads stand for these links
        mu = float(np.mean([p.mu for p in params]))
        for k, (geom, link) in enumerate(hand_geoms):
            if link in tips:
                continue
            if not geom.name:
                geom.name = f"hand_collision_{k}"
            pair = spec.add_pair(geomname1=geom.name, geomname2=OBJECT_GEOM, condim=3,
                                 name=f"hand_{geom.name}")
            pair.friction = [mu, mu, 0.0, 0.0, 0.0]
            pair.solref = list(opts.solref)
            pair.solimp = list(opts.solimp)

    if opts.pad_solref:
        _set_pad_solref(spec, grasp, forces, pads, opts)

    qpos = np.zeros(model0.nq + 7)
    qpos[hand_qpos] = data0.qpos[hand_qpos]
    qpos[model0.nq:model0.nq + 3] = obj.pose.position
    qpos[model0.nq + 3:] = _quat_wxyz(obj.pose.rotation)
    ctrl = data0.qpos[hand_qpos[:len(names)]]
    spec.add_key(name="planned", qpos=qpos, ctrl=ctrl)
    # MJCF has no constant body force: the file's external wrench rides along as data and
    # simulate() applies it through xfrc_applied.
    spec.add_numeric(name="external_wrench",
                     data=np.asarray(scene.external_wrench, dtype=float).tolist())
    return SimScene(spec, params, names, pads, torques, qpos, opts)


def _refuse_floating_pads(grasp) -> None:
    """InputError when a contact point is not on its link's collision surface: its pad
    sphere would float in the air (links without collision geometry cannot be checked)."""
    from grasp_planner.robot.fingertip import FINGERTIP_TOLERANCE, check_pads, pad_problem

    checks = check_pads(grasp.hand, grasp.q, [c.frame for c in grasp.contacts],
                        [c.position for c in grasp.contacts],
                        [c.normal for c in grasp.contacts])
    for i, check in enumerate(checks):
        problem = pad_problem(check, FINGERTIP_TOLERANCE)
        if problem:
            source = grasp.scene.source if grasp.scene is not None else "simulation"
            raise InputError(f"{source}: contacts[{i}].offset: {problem}; the pad of the "
                             "MuJoCo scene would not be on its link")


def _hand_qpos(model, hand, names: list[str], q) -> np.ndarray:
    """qpos addresses in the MuJoCo model of the hand's 1-dof joints ``names``."""
    try:
        return np.array([model.jnt_qposadr[model.joint(n).id] for n in names])
    except KeyError as exc:
        raise InputError(f"{hand.urdf_path}: MuJoCo's URDF import has no joint {exc}") from None


def export_mjcf(grasp, forces, path, options: SimOptions | None = None) -> SimScene:
    """Write the scene's MJCF to ``path`` (atomically) and return the scene.

    The file loads with ``mujoco.MjModel.from_xml_path(path)``. It is portable: the
    hand's mesh (and texture) files are copied into the folder ``<stem>_meshes/`` beside
    it (:func:`mesh_folder`) and named relative to it, so the scene and that folder can
    be moved together (``path`` ``-``, standard output: the absolute paths of the hand's
    files). The folder is written whole or not at all: copied into a temporary folder,
    put in place once the MJCF is written; an earlier export's folder of that name is
    replaced (:func:`check_mesh_folder` refuses anything else).
    """
    import shutil
    import tempfile

    from grasp_planner.files import write_output

    if str(path) != "-":
        check_mesh_folder(path)
    built = build_scene(grasp, forces, options)
    text = mjcf_text(built)
    if str(path) == "-":  # standard output keeps the absolute paths: no folder to copy to
        write_output(path, text, flag="--export-mujoco")
        return built
    folder = mesh_folder(path)
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        text = _relative_assets(text, _copy_assets(built.spec, staging, folder, grasp.hand))
        write_output(path, text, flag="--export-mujoco")
        if folder.is_dir():
            shutil.rmtree(folder)
        os.replace(staging, folder)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return built


def mesh_folder(path: str | os.PathLike[str]) -> Path:
    """The folder ``<stem>_meshes`` beside an exported scene ``path``."""
    path = Path(path)
    return path.parent / f"{path.stem}_meshes"


def check_mesh_folder(path: str | os.PathLike[str],
                      inputs: Iterable[str | os.PathLike[str] | None] = ()) -> None:
    """InputError (one line, naming the folder) unless the export to ``path`` may write
    its mesh folder: absent, or an earlier export's (regular files only, none of them one
    of ``inputs``, the files the run reads)."""
    folder = mesh_folder(path)
    if not folder.exists() and not folder.is_symlink():
        return
    shown = printable(str(folder))
    if folder.is_symlink() or not folder.is_dir():
        raise InputError(f"--export-mujoco: {shown} exists and is not a folder (the scene's "
                         "meshes go there); remove it or export under another name")
    read = {Path(p).resolve() for p in inputs if p is not None}
    for entry in folder.iterdir():
        if entry.is_symlink() or not entry.is_file():
            raise InputError(f"--export-mujoco: {shown} holds {printable(entry.name)}, not "
                             "a mesh an export wrote; remove it or export under another name")
        if entry.resolve() in read:
            raise InputError(f"--export-mujoco: {shown} holds {printable(entry.name)}, a "
                             "file this run reads; export under another name")


def _copy_assets(spec, staging: Path, folder: Path, hand) -> dict[str, str]:
    """Copy the spec's mesh and texture files into ``staging`` (to become ``folder``);
    their new names relative to folder's parent, by name in the spec (each file once; two
    files of one name get a suffix)."""
    import shutil

    base = hand.urdf_path.parent
    meshdir = Path(spec.compiler.meshdir or "")
    texturedir = Path(spec.compiler.texturedir or "")
    renamed: dict[str, str] = {}
    used: dict[str, Path] = {}
    for assets, where in ((spec.meshes, meshdir), (spec.textures, texturedir)):
        for asset in assets:
            name = asset.file
            if not name or name in renamed:
                continue
            source = Path(name) if Path(name).is_absolute() else base / where / name
            if not source.is_file():
                raise InputError(f"{hand.urdf_path}: mesh {name} not found ({source})")
            target = source.name
            k = 1
            while target in used and used[target] != source.resolve():
                target, k = f"{source.stem}_{k}{source.suffix}", k + 1
            if source.resolve().parent == folder.resolve():
                raise InputError(f"--export-mujoco: {printable(str(folder))} holds the hand's "
                                 f"own mesh {printable(source.name)}; export under another "
                                 "name")
            if target not in used:
                shutil.copyfile(source, staging / target)
                used[target] = source.resolve()
            renamed[name] = f"{folder.name}/{target}"
    return renamed


def _relative_assets(text: str, renamed: dict[str, str]) -> str:
    """The MJCF ``text`` with its asset files renamed (``file`` attributes) and no
    ``meshdir``/``texturedir``: the names are relative to the scene file's folder."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(text)
    for element in root.iter():
        name = element.get("file")
        if name in renamed:
            element.set("file", renamed[name])
        if element.tag == "compiler":
            for key in ("meshdir", "texturedir", "assetdir"):
                element.attrib.pop(key, None)
    return ET.tostring(root, encoding="unicode")


def mjcf_text(built: SimScene) -> str:
    """The MJCF of a built scene. MjSpec.to_xml drops the URDF's ``balanceinertia``
    (MuJoCo 3–4): it is put back, else the Allegro hand does not compile."""
    text = built.spec.to_xml()  # type: ignore[attr-defined]
    if "balanceinertia" not in text:
        text = text.replace("<compiler ", '<compiler balanceinertia="true" ', 1)
    return text


__all__ = ["OBJECT_BODY", "OBJECT_GEOM", "SimOptions", "SimScene", "build_scene",
           "check_mesh_folder", "export_mjcf", "mesh_folder", "mjcf_text",
           "central_inertia"]
