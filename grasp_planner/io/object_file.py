"""Object files (docs/object-file.md): the object, its pose, the contacts and the load.

``load_scene(path)`` reads a YAML object file, validates it (pydantic v2; unknown
keys are errors) and returns a :class:`Scene` whose contact models, friction
laws, shape and pad stiffness are built objects. Every problem is one
:class:`~grasp_planner.errors.InputError` line naming the file, the field path
and what is wrong, e.g. ``object.yaml: contacts[2].friction.mu: must be > 0 (got -0.3)``.

Every field, with its unit, frame and default, is in docs/object-file.md (checked
against the schema by the tests). The defaults live in one place, the
``Field(default, description=...)`` of the schema classes in
:mod:`grasp_planner.io.object_schema`; :func:`schema_defaults` lists them by dotted path.
``object.mass``, ``object.pose`` (unless ``configuration: auto``, or neither
``configuration`` nor ``object.pose`` is given: a grasp to be found) and ``contacts`` are
required. For a search (:mod:`grasp_planner.search.synthesis`), ``contacts[].offset`` is the
pad (from the fingertip sphere's centre, the frame, to the pad's centre), or with
``contacts[].pad_normal`` a flat pad's point and outward normal; ``contacts[].target`` an
optional wanted contact point (object frame); ``search`` an optional ``pose_guess`` and
``workspace`` (box of object positions ``position: {min, max}``, hand frame;
``max_angle`` from the guess's orientation).

Pad stiffness, per component: ``contacts[i].pad_stiffness`` (default none; the same keys
as ``stiffness.pad``) over ``stiffness.pad`` over the contact model at the planned normal
force (point contacts: the constant :class:`~grasp_planner.mechanics.grasp.PadStiffness` defaults).

Conventions: the pose maps object coordinates to hand coordinates,
p_hand = R p_obj + t, with R from ``rpy`` (URDF convention, R = Rz(y) Ry(p) Rx(r))
or from a unit ``quaternion`` [x, y, z, w] (at most one of the two; neither is the
identity). Gravity, external wrench and explicit normals are in the hand frame;
the external wrench acts at the object COM.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from grasp_planner.errors import GraspPlannerError, InputError, printable, quote, with_context
from grasp_planner.files import MAX_OBJECT_FILE, read_input
from grasp_planner.geometry.shapes import Shape
from grasp_planner.mechanics.contact import ContactModel, make_contact
from grasp_planner.mechanics.friction import Coulomb, FrictionLaw, PowerLaw
from grasp_planner.mechanics.grasp import PadStiffness
from grasp_planner.robot.hand import Hand, _robot_index, resolve_robot

if TYPE_CHECKING:  # the pydantic models are imported when a scene is validated
    from grasp_planner.io.object_schema import (
        ConstantSpec,
        ContactSpec,
        CoulombSpec,
        DisturbanceSpec,
        PatchSpec,
        PoseSpec,
        PowerSpec,
        SceneSpec,
        schema_defaults,
    )


def __getattr__(name: str):
    if name in ("SceneSpec", "schema_defaults"):
        from grasp_planner.io import object_schema as _schema

        return getattr(_schema, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ---------------------------------------------------------------- the scene


@dataclass(frozen=True, eq=False)
class Pose:
    """Object frame in the hand frame: p_hand = rotation @ p_obj + position."""

    position: np.ndarray  # (3,) [m]
    rotation: np.ndarray  # (3, 3)

    def transform_object_to_hand(self, points) -> np.ndarray:
        """Points (..., 3) in the object frame → hand frame."""
        return np.asarray(points, dtype=float) @ self.rotation.T + self.position

    def transform_hand_to_object(self, points) -> np.ndarray:
        """Points (..., 3) in the hand frame → object frame."""
        return (np.asarray(points, dtype=float) - self.position) @ self.rotation


@dataclass(frozen=True, eq=False)
class SceneObject:
    """The held object: mass [kg], COM (3,) in the object frame, pose, optional shape."""

    name: str
    mass: float
    com: np.ndarray
    pose: Pose
    shape: Shape | None

    @property
    def com_in_hand(self) -> np.ndarray:
        """Centre of mass in the hand frame (3,) [m]."""
        return self.pose.transform_object_to_hand(self.com)

    def signed_distance(self, points_hand) -> np.ndarray:
        """Signed distance (...) [m] to the shape of points (..., 3) in the hand frame."""
        return self._shape().signed_distance(self.pose.transform_hand_to_object(points_hand))

    def outward_normal(self, points_hand) -> np.ndarray:
        """Outward unit surface normal (..., 3) in the hand frame at points (..., 3), hand frame."""
        local = self._shape().outward_normal(self.pose.transform_hand_to_object(points_hand))
        return local @ self.pose.rotation.T

    def _shape(self) -> Shape:
        if self.shape is None:
            raise InputError(f"object {self.name!r} has no shape")
        return self.shape


@dataclass(frozen=True, eq=False)
class ContactInput:
    """One contact of the file: finger frame, offset (3,) in it, inward normal (3,) or None."""

    frame: str
    offset: np.ndarray
    normal: np.ndarray | None
    model: ContactModel
    field: str  # "contacts[i]", for error messages
    pad: PadStiffness = PadStiffness(None, None, None, "model")  # None: from the model


@dataclass(frozen=True, eq=False)
class Scene:
    """A validated object file. ``robot`` is an example-robot-data name, a resolved Path or None.

    ``joint_torque`` is ``"urdf"``, a number [N·m] or None; ``joint_stiffness`` a number
    [N·m/rad] or a mapping joint → value; ``pad`` the file's ``stiffness.pad`` (None when
    absent; each contact's own, resolved pad is ``contacts[i].pad``).
    """

    source: str
    path: Path | None
    robot: str | Path | None
    configuration: Mapping[str, float]
    object: SceneObject
    gravity: np.ndarray
    external_wrench: np.ndarray
    contacts: tuple[ContactInput, ...]
    max_normal_force: float
    min_normal_force: float
    joint_torque: str | float | None
    joint_stiffness: float | Mapping[str, float]
    pad: PadStiffness | None
    disturbances: DisturbanceSpec
    #: the validated file; a grasp search reads its ``search`` and pad fields and writes
    #: the grasps it finds from it
    spec: SceneSpec | None = None
    #: joints fixed at a position [rad or m] (``locked_joints``): not part of q
    locked_joints: Mapping[str, float] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>",
                  base_dir: str | os.PathLike | None = None, path: Path | None = None) -> Scene:
        """Validate ``data`` (the parsed YAML); ``source`` names it in error messages."""
        if not isinstance(data, Mapping):
            raise InputError(f"{source}: expected a mapping of fields (robot, object, "
                             f"contacts, ...) at the top level (got {quote(data)})")
        from pydantic import ValidationError

        from grasp_planner.io.object_schema import MAX_CONTACTS, SceneSpec, one_line

        contacts = data.get("contacts")
        if isinstance(contacts, list) and len(contacts) > MAX_CONTACTS:  # before validating each
            raise InputError(f"{source}: contacts: at most {MAX_CONTACTS} contacts (got "
                             f"{len(contacts)}); a hand has a handful")
        try:
            spec = SceneSpec.model_validate(data, context={"base_dir": base_dir})
        except ValidationError as exc:
            raise one_line(source, exc) from None
        return cls._build(spec, source, Path(base_dir) if base_dir else None, path)

    @classmethod
    def _build(cls, spec: SceneSpec, source: str, base_dir: Path | None,
               path: Path | None) -> Scene:
        obj = spec.object
        # configuration auto: the pose guess (or the hand frame) until a search places it
        given = obj.pose or (spec.search.pose_guess if spec.search else None)
        pose = (Pose(np.array(given.position, dtype=float), _rotation(given)) if given
                else Pose(np.zeros(3), np.eye(3)))
        contacts = []
        for i, c in enumerate(spec.contacts):
            where = f"contacts[{i}]"
            try:
                params = _patch_params(c.patch)
                if c.A is not None:
                    params["A"] = c.A
                model = make_contact(c.model, friction=_friction(c.friction), **params)
            except GraspPlannerError as exc:
                raise with_context(f"{source}: {where}.", exc) from None
            normal = None if isinstance(c.normal, str) else np.array(c.normal, dtype=float)
            if normal is not None:
                normal = normal / np.linalg.norm(normal)
            contacts.append(ContactInput(c.frame, np.array(c.offset, dtype=float), normal,
                                         model, where, _pad(spec, c)))
        return cls(
            source=source, path=path, robot=_robot(spec.robot, base_dir, source),
            configuration=({} if spec.configuration == "auto"
                           else dict(spec.configuration)),  # type: ignore[arg-type]
            object=SceneObject(obj.name, obj.mass, np.array(obj.com, dtype=float), pose,
                               obj.shape),
            gravity=np.array(spec.gravity, dtype=float),
            external_wrench=np.array(spec.external_wrench, dtype=float),
            contacts=tuple(contacts),
            max_normal_force=spec.limits.max_normal_force,
            min_normal_force=spec.limits.min_normal_force,
            joint_torque=spec.limits.joint_torque,
            joint_stiffness=spec.stiffness.joint,
            pad=spec.stiffness.pad.stiffness() if spec.stiffness.pad is not None else None,
            disturbances=spec.disturbances, spec=spec,
            locked_joints=dict(spec.locked_joints),
        )

    @property
    def w_ext(self) -> np.ndarray:
        """External wrench on the object about its COM, hand frame (6,): [m g + f_ext; m_ext]."""
        w = self.external_wrench.copy()
        w[:3] += self.object.mass * self.gravity
        return w

    def error(self, field: str, message: str) -> InputError:
        """An InputError ``source: field: message`` about this file."""
        return InputError(f"{self.source}: {field}: {message}")

    @property
    def auto(self) -> bool:
        """``configuration: auto``: the grasp (q and object pose) is to be searched for."""
        return self.spec is not None and self.spec.configuration == "auto"

    def configuration_for(self, hand: Hand) -> np.ndarray:
        """q (nq,) of ``hand``: neutral with the file's named joints set."""
        if self.auto:
            raise InputError(f"{self.source}: configuration: auto: there is no grasp to "
                             "analyse yet; search for one (plan-grasp --search N, or "
                             "grasp_planner.search_grasps)")
        try:
            return hand.configuration(self.configuration)
        except GraspPlannerError as exc:
            message = exc.args[0] if exc.args else str(exc)
            prefix = f"{self.source}: " if message.startswith("configuration") \
                else f"{self.source}: configuration: "
            raise with_context(prefix, exc) from None

    def __repr__(self) -> str:
        shape = self.object.shape.describe() if self.object.shape else "no shape"
        return (f"<Scene {self.source}: {self.object.name!r} ({shape}), "
                f"{len(self.contacts)} contacts, robot={self.robot}>")


def _rotation(pose: PoseSpec) -> np.ndarray:
    """The pose's R (Pinocchio's): of its unit quaternion [x, y, z, w], else of its rpy
    (URDF: Rz(yaw) Ry(pitch) Rx(roll)), else the identity."""
    import pinocchio as pin

    if pose.quaternion is not None:
        x, y, z, w = pose.quaternion  # unit: the schema normalises it (_schema._unit)
        return np.array(pin.Quaternion(w, x, y, z).toRotationMatrix())
    roll, pitch, yaw = pose.rpy if pose.rpy is not None else (0.0, 0.0, 0.0)
    return np.array(pin.rpy.rpyToMatrix(roll, pitch, yaw))


def _friction(spec: CoulombSpec | PowerSpec | ConstantSpec) -> FrictionLaw:
    from grasp_planner.io.object_schema import ConstantSpec, PowerSpec

    if isinstance(spec, PowerSpec):
        return PowerLaw(spec.coefficient, spec.exponent)
    if isinstance(spec, ConstantSpec):
        return PowerLaw(spec.strength, 0.0)
    return Coulomb(spec.mu)


def _pad(spec: SceneSpec, contact: ContactSpec) -> PadStiffness:
    """The contact's pad: its own ``pad_stiffness`` over ``stiffness.pad``; None: the model's."""
    common = spec.stiffness.pad.stiffness() if spec.stiffness.pad is not None else None
    if contact.pad_stiffness is not None:
        return contact.pad_stiffness.stiffness(common)
    return common if common is not None else PadStiffness(None, None, None, "model")


def _patch_params(patch: PatchSpec | None) -> dict[str, Any]:
    if patch is None:
        return {}
    params = {k: getattr(patch, k) for k in patch.model_fields_set
              if getattr(patch, k) is not None}
    if "size" in params:  # a rectangular flat pad: the disc of its torsion-shear ratio
        from grasp_planner.mechanics.contact import rectangle_radius

        params["radius"] = rectangle_radius(params.pop("size"))
    return params


def _robot(robot: str | None, base_dir: Path | None, source: str) -> str | Path | None:
    """A URDF path (absolute, resolved against the file's folder) or a known robot name."""
    if robot is None:
        return None
    try:
        name, path = resolve_robot(robot, base_dir)
    except GraspPlannerError as exc:
        raise with_context(f"{source}: robot: ", exc) from None
    if _robot_index().get(robot) == path:
        return robot
    if not path.is_file():
        raise InputError(f"{source}: robot: URDF file not found: {path}")
    return path


class _UniqueKeyLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """Safe loader (libyaml's when available) that rejects duplicate keys.

    PyYAML would otherwise keep the last of two equal keys without a word.
    """


def _mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    seen: dict[Any, Any] = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark)
        seen[key] = loader.construct_object(value_node, deep=deep)
    return seen


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


#: The most YAML nodes an object file may expand to, aliases counted at every use (the
#: shipped files have about 300); a "billion laughs" file is refused before it is built.
MAX_YAML_NODES = 100_000
#: The deepest nesting of an object file (the schema needs 5 levels).
MAX_YAML_DEPTH = 32


def _check_expansion(node: yaml.Node, name: str, max_nodes: int, hint: str) -> None:
    """InputError if the node tree, aliases expanded, exceeds the size or depth bounds."""
    stack = [(node, 1)]
    count = 0
    while stack:
        current, depth = stack.pop()
        count += 1
        if count > max_nodes:
            raise InputError(f"{name}: too many YAML nodes (more than {max_nodes} with "
                             f"aliases expanded); {hint}")
        if depth > MAX_YAML_DEPTH:
            raise InputError(f"{name}: YAML nested too deeply (more than {MAX_YAML_DEPTH} "
                             "levels)")
        if isinstance(current, yaml.SequenceNode):
            stack.extend((child, depth + 1) for child in current.value)
        elif isinstance(current, yaml.MappingNode):
            for key, value in current.value:
                stack.append((key, depth + 1))
                stack.append((value, depth + 1))


def parse_yaml(text: str, name: str, *, max_nodes: int = MAX_YAML_NODES,
               hint: str = "an object file needs a few hundred") -> Any:
    """The YAML document ``text`` (safe loader, duplicate keys refused, bounded expansion).

    The one YAML reader of the package (object files, batch manifests): every problem —
    bad syntax, a duplicate key, more than ``max_nodes`` nodes with aliases expanded,
    nesting beyond :data:`MAX_YAML_DEPTH`, a value Python cannot hold (an integer of more
    than 4300 digits) — is one :class:`InputError` line starting with ``name``; ``hint``
    ends the too-many-nodes message.
    """
    loader = _UniqueKeyLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_expansion(node, name, max_nodes, hint)
        return loader.construct_document(node)
    except InputError:
        raise
    except (ValueError, OverflowError) as exc:  # e.g. an integer of more than 4300 digits
        raise InputError(f"{name}: a value cannot be read ({quote(str(exc), 120)})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputError(f"{name}: invalid YAML{at}: {printable(str(problem))[:200]}") from None
    finally:
        loader.dispose()


def load_scene(source: str | os.PathLike | Mapping | Scene) -> Scene:
    """Read and validate an object file (YAML; docs/object-file.md), or a mapping of its fields.

    Only a regular file of at most :data:`~grasp_planner.files.MAX_OBJECT_FILE` bytes is
    read; YAML aliases may not expand beyond :data:`MAX_YAML_NODES` nodes.

    Raises:
        InputError: a missing, unreadable, empty or oversized file, bad YAML, or a field
            that is missing, unknown or wrong; one line ``file: field.path: problem``.
    """
    if isinstance(source, Scene):
        return source
    if isinstance(source, Mapping):
        return Scene.from_dict(source)
    if not isinstance(source, str | os.PathLike):
        raise InputError(f"scene: must be an object-file path, a mapping of its fields or a "
                         f"Scene (got {quote(source)})")
    name = printable(os.fspath(source))
    path = Path(os.fspath(source)).expanduser()
    return Scene.from_dict(read_object_file(path), source=name, base_dir=path.resolve().parent,
                           path=path.resolve())


def read_object_file(path: str | os.PathLike) -> Any:
    """The YAML data of the object file at ``path`` (not validated: :meth:`Scene.from_dict`
    does that): a regular file of at most :data:`~grasp_planner.files.MAX_OBJECT_FILE`
    bytes, parsed by :func:`parse_yaml`; InputError if it is missing, unreadable, too large,
    bad YAML or empty."""
    name = printable(os.fspath(path))
    data = parse_yaml(read_input(Path(path), "object file", MAX_OBJECT_FILE), name)
    if data is None:
        raise InputError(f"{name}: the object file is empty")
    return data


#: URDF mesh references read by :func:`run_inputs` (a hand has a few dozen)
MAX_URDF_MESHES = 1000


def run_inputs(scene: Scene, robot: Any = None) -> list[Path]:
    """Every file a run of ``scene`` with ``robot`` reads, so that no output replaces one.

    They are: the object file; the URDF of ``robot`` (a path taken from the working
    directory, a robot name, or a loaded hand; None: the file's ``robot``, resolved
    against the file's folder); the mesh of ``object.shape.mesh``; and the URDF's
    ``<mesh filename=...>`` files that exist, found as every output finds them
    (:func:`grasp_planner.robot.mesh_paths.resolve_mesh`: relative to the URDF,
    ``file://``, or ``package://`` in ``--package-path``, ``ROS_PACKAGE_PATH`` and the
    URDF's folders). What cannot be resolved is left out: loading it later says
    what is wrong. The paths are not resolved: an output is compared with them by device
    and inode (:func:`grasp_planner.files.check_outputs`), which catches links as well.
    """
    out: list[Path] = [] if scene.path is None else [scene.path]
    shape = scene.object.shape
    if shape is not None and shape.kind == "mesh":
        out.append(Path(shape.path))  # type: ignore[attr-defined]
    urdf: Path | None = None
    robot = scene.robot if robot is None else robot
    try:
        if hasattr(robot, "urdf_path"):  # a loaded Hand
            urdf = Path(robot.urdf_path)
        elif robot is not None:
            urdf = resolve_robot(robot)[1]
    except GraspPlannerError:
        urdf = None
    if urdf is not None:
        out.append(urdf)
        out += _urdf_meshes(urdf)
    return out


def _urdf_meshes(urdf: Path) -> list[Path]:
    """The existing files of the ``<mesh filename=...>`` references of ``urdf``."""
    import re

    from grasp_planner.files import MAX_URDF_FILE

    try:
        text = read_input(urdf, "URDF file", MAX_URDF_FILE)
    except InputError:
        return []
    from grasp_planner.robot.mesh_paths import resolve_mesh

    names = re.findall(r"""<mesh\s[^>]*filename\s*=\s*["']([^"']+)["']""", text)
    out = []
    for name in dict.fromkeys(names[:MAX_URDF_MESHES]):
        try:
            out.append(resolve_mesh(urdf, name))  # the planner's resolver
        except InputError:
            continue
    return out


__all__ = ["ContactInput", "Pose", "Scene", "SceneObject", "SceneSpec", "load_scene",
           "run_inputs", "schema_defaults"]
