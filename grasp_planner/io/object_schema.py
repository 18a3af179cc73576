"""The object-file schema (docs/object-file.md), validated by pydantic v2, and its error lines.

Every field with a default has it here, in ``Field(default, description=...)``;
:func:`schema_defaults` lists them by dotted path (the patch defaults are those of
:mod:`grasp_planner.mechanics.contact`). Unknown keys are errors that suggest the closest
known key. A :class:`pydantic.ValidationError` becomes one line,
``file: field.path[i].name: problem`` (:func:`one_line`).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    StrictBool,
    Tag,
    ValidationError,
    ValidationInfo,
    model_validator,
)

from grasp_planner.errors import InputError, printable, quote
from grasp_planner.geometry.shapes import SHAPES, Shape
from grasp_planner.mechanics.contact import CONTACT_TYPES
from grasp_planner.mechanics.grasp import ForceLimits, PadStiffness

#: The most contacts an object file may list (a hand has a handful; each costs solver rows).
MAX_CONTACTS = 64
#: Servo stiffness of a joint the object file does not name [N·m/rad].
DEFAULT_JOINT_STIFFNESS = 2.0


class _FieldError(ValueError):
    """A validation error below the validated node: ``subpath`` is appended to its location;
    ``kind`` is the error raised for it (a :class:`~grasp_planner.errors.ResourceError` for a
    mesh too large)."""

    def __init__(self, subpath: str, message: str, kind: type[InputError] = InputError):
        super().__init__(message)
        self.subpath = subpath
        self.kind = kind


def _not_bool(value: Any) -> Any:
    if isinstance(value, bool):
        raise ValueError(f"must be a number (got {value})")
    return value


Number = Annotated[float, BeforeValidator(_not_bool)]
Positive = Annotated[Number, Field(gt=0)]
NonNegative = Annotated[Number, Field(ge=0)]
Vec3 = Annotated[list[Number], Field(min_length=3, max_length=3)]
Vec4 = Annotated[list[Number], Field(min_length=4, max_length=4)]
Vec6 = Annotated[list[Number], Field(min_length=6, max_length=6)]


class _Strict(BaseModel):
    """Base of the schema: unknown keys are errors that suggest the closest known key."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data: Any) -> Any:
        if isinstance(data, Mapping):
            known = list(cls.model_fields)
            for key in data:
                if key not in known:
                    close = difflib.get_close_matches(str(key)[:100], known, n=3, cutoff=0.5)
                    hint = ("did you mean " + ", ".join(repr(c) for c in close) + "?" if close
                            else "known keys: " + ", ".join(known))
                    raise _FieldError(str(key), f"unknown key; {hint}")
        return data


def _defaults(model: type[BaseModel]) -> Any:
    """A default factory: the model with all its defaults."""
    return lambda: model.model_validate({})


def _unit(values: Any) -> list[float] | None:
    """values / ‖values‖ (finite numbers), or None if all are 0.

    Divided by the largest |value| first, so that 1e200 (whose square overflows) and 1e-200
    (whose square underflows) have a direction as well as 1.
    """
    v = np.asarray(values, dtype=float)
    top = float(np.abs(v).max())
    if not top > 0.0:
        return None
    v = v / top
    return (v / np.linalg.norm(v)).tolist()


def _unit_quaternion(value: list[float] | None) -> list[float] | None:
    if value is None:
        return None
    unit = _unit(value)
    if unit is None:
        raise ValueError(f"must be non-zero (got {quote(value)}); a quaternion [x, y, z, w] of "
                         "any length is normalised, [0, 0, 0, 1] is no rotation")
    return unit


class PoseSpec(_Strict):
    position: Vec3 = Field(description="object origin in the hand frame [m] (required)")
    rpy: Vec3 | None = Field(None, description="roll, pitch, yaw [rad] (URDF convention)")
    quaternion: Annotated[Vec4 | None, AfterValidator(_unit_quaternion)] = Field(
        None, description="[x, y, z, w], normalised")

    @model_validator(mode="after")
    def _one_rotation(self) -> PoseSpec:
        if self.rpy is not None and self.quaternion is not None:
            raise ValueError("give rpy or quaternion, not both")
        return self


def _mesh(params: Any, info: ValidationInfo) -> Shape:
    """``{path: file, scale: s}``: a relative path is taken from the object file's folder."""
    from grasp_planner.geometry.mesh import Mesh

    if not isinstance(params, Mapping):
        raise _FieldError("mesh", f"expected a mapping of path, scale (got {params!r})")
    for key in params:
        if key not in ("path", "scale"):
            raise _FieldError(f"mesh.{key}", "unknown key; known keys: path, scale")
    path = params.get("path")
    if not isinstance(path, str) or not path:
        raise _FieldError("mesh.path", f"must be a file name (got {path!r})")
    scale = params.get("scale", 1.0)
    numbers = scale if isinstance(scale, list) else [scale]
    if not all(_is_number(x) for x in numbers) or len(numbers) not in (1, 3):
        raise _FieldError("mesh.scale", f"must be a number or 3 numbers (got {scale!r})")
    base = (info.context or {}).get("base_dir")
    full = Path(path).expanduser()
    if not full.is_absolute() and base is not None:
        full = Path(base) / full
    try:
        size = (tuple(float(x) for x in scale) if isinstance(scale, list)
                else float(scale))
        return Mesh(str(full), size)  # type: ignore[arg-type]
    except InputError as exc:
        field_name, _, message = str(exc).partition(": ")
        raise _FieldError(f"mesh.{field_name}", message, type(exc)) from None


def _shape(value: Any, info: ValidationInfo) -> Shape | None:
    """Build a :class:`Shape` from ``{kind: {param: value}}`` via the :data:`SHAPES` registry."""
    if value is None or isinstance(value, Shape):
        return value
    kinds = ", ".join([*SHAPES, "mesh"])
    if not isinstance(value, Mapping) or len(value) != 1:
        raise ValueError(f"must be one of {{{kinds}}} with its parameters (got {quote(value)})")
    (kind, params), = value.items()
    if kind == "mesh":
        return _mesh(params, info)
    if kind not in SHAPES:
        raise _FieldError(str(kind), f"unknown shape; known: {kinds}")
    cls = SHAPES[kind]
    names = [f.name for f in dataclasses.fields(cls) if f.init]  # type: ignore[arg-type]
    if not isinstance(params, Mapping):
        raise _FieldError(kind, f"expected a mapping of {', '.join(names)} (got {quote(params)})")
    for key in params:
        if key not in names:
            raise _FieldError(f"{kind}.{key}", f"unknown key; known keys: {', '.join(names)}")
    for key in names:
        if key not in params:
            raise _FieldError(f"{kind}.{key}", "missing (required)")
        val = params[key]
        numbers = val if isinstance(val, list) else [val]
        if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in numbers):
            raise _FieldError(f"{kind}.{key}", f"must be numbers (got {quote(val)})")
    try:
        return cls(**{k: tuple(v) if isinstance(v, list) else float(v) for k, v in params.items()})
    except InputError as exc:
        field_name, _, message = str(exc).partition(": ")
        raise _FieldError(f"{kind}.{field_name}", message) from None


class ObjectSpec(_Strict):
    name: str = Field("object", description="object name used in reports")
    mass: Positive = Field(description="mass [kg] (required)")
    com: Vec3 = Field([0.0, 0.0, 0.0], description="centre of mass in the object frame [m]")
    pose: PoseSpec | None = Field(
        description="object frame in the hand frame (required unless configuration: auto)")
    shape: Annotated[Shape | None, BeforeValidator(_shape)] = Field(
        None, description="sphere{radius} | box{size} | cylinder{radius, length} | "
                         "mesh{path, scale}; none")

    model_config = ConfigDict(arbitrary_types_allowed=True)


class CoulombSpec(_Strict):
    law: Literal["coulomb"] = "coulomb"
    mu: Positive = Field(0.5, description="Coulomb friction coefficient")


class PowerSpec(_Strict):
    law: Literal["power"]
    coefficient: Positive = Field(description="c in τ_max = c p^β [Pa^(1-β)]")
    exponent: Annotated[Number, Field(ge=0, le=1)] = Field(2.0 / 3.0, description="β")


class ConstantSpec(_Strict):
    law: Literal["constant"]
    strength: Positive = Field(description="interfacial shear strength τ_max [Pa]")


def _friction_law(value: Any) -> str | None:
    if isinstance(value, Mapping):
        return "~" + str(value.get("law", "coulomb"))
    return None


Friction = Annotated[
    Annotated[CoulombSpec, Tag("~coulomb")] | Annotated[PowerSpec, Tag("~power")]
    | Annotated[ConstantSpec, Tag("~constant")],
    Discriminator(_friction_law, custom_error_type="friction_law",
                  custom_error_message="must be {mu: μ}, {law: power, coefficient: c, "
                                       "exponent: β} or {law: constant, strength: τ}"),
]

Pressure = Literal["hertz", "uniform"] | Positive

_PATCH_FIELDS = {"point": (), "soft": ("fingertip_radius", "modulus", "poisson", "pressure"),
                 "very_soft": ("radius", "size", "pressure", "modulus", "poisson", "thickness")}


class PatchSpec(_Strict):
    fingertip_radius: Positive | None = Field(None, description="soft: pad radius R [m], 0.012")
    modulus: Positive | None = Field(None, description="pad Young's modulus E [Pa], 2.0e6")
    poisson: Annotated[Number, Field(ge=0, le=0.5)] | None = Field(
        None, description="pad Poisson ratio ν, 0.5")
    radius: Positive | None = Field(None, description="very_soft: patch radius [m], 0.005")
    size: Annotated[list[Positive], Field(min_length=2, max_length=2)] | None = Field(
        None, description="very_soft: a rectangular flat pad [b, c] [m] (uniform pressure)")
    thickness: Positive | None = Field(
        None, description="very_soft: pad layer thickness [m] (pad stiffness); none: half-space")
    pressure: Pressure | None = Field(
        None, description="hertz | uniform | Xydas–Kao k; soft: hertz, very_soft: uniform")


def _is_number(x: Any) -> bool:
    try:
        return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
    except OverflowError:  # an int beyond the float range
        return False


def _normal(value: Any) -> Any:
    if value == "auto":
        return value
    if (isinstance(value, list | tuple) and len(value) == 3 and all(map(_is_number, value))
            and np.linalg.norm(np.asarray(value, dtype=float)) > 1e-12):
        return _unit(value)  # a unit direction whatever the scale (1e308 would overflow)
    raise ValueError(f"must be auto or a non-zero vector [x, y, z] (got {quote(value)})")


class PadSpec(_Strict):
    """Explicit pad stiffness; a component left out comes from the contact model."""

    normal: Positive | None = Field(None, description="pad stiffness along n [N/m]")
    tangential: Positive | None = Field(None, description="pad stiffness along t1, t2 [N/m]")
    torsional: Positive | None = Field(None, description="pad stiffness about n [N·m/rad]")

    def stiffness(self, under: PadStiffness | None = None) -> PadStiffness:
        """These components over ``under``'s (missing ones stay None), source ``file``."""
        def pick(name: str) -> float | None:
            value = getattr(self, name)
            return getattr(under, name) if value is None and under is not None else value
        return PadStiffness(pick("normal"), pick("tangential"), pick("torsional"), "file")


class ContactSpec(_Strict):
    frame: str = Field(description="Pinocchio frame of the finger link (required)")
    offset: Vec3 = Field([0.0, 0.0, 0.0], description="contact point in that frame [m]")
    normal: Annotated[Any, BeforeValidator(_normal)] = Field(
        "auto", description="inward normal in the hand frame, or auto (from the shape)")
    model: Literal["point", "soft", "very_soft"] = Field("soft", description="contact model")
    friction: Friction = Field(default_factory=_defaults(CoulombSpec), description="{mu: 0.5}")
    patch: PatchSpec | None = Field(None, description="patch parameters (see PatchSpec)")
    A: Positive | None = Field(None, description="explicit torsion–shear ratio [1/m]")
    distinct_patch: StrictBool = Field(
        False, description="true on every contact of a frame that has several: distinct "
                           "patches of one fingertip, sharing its max_normal_force")
    pad_stiffness: PadSpec | None = Field(
        None, description="this contact's pad stiffness, over stiffness.pad (same keys)")
    target: Vec3 | None = Field(
        None, description="configuration auto: wanted contact point, object frame [m]")
    pad_normal: Vec3 | None = Field(
        None, description="configuration auto: pad's outward normal in the frame "
                          "(default: along offset)")

    @model_validator(mode="after")
    def _patch_matches_model(self) -> ContactSpec:
        allowed = _PATCH_FIELDS[self.model]
        if self.patch is not None:
            for key in self.patch.model_fields_set:
                if key not in allowed:
                    hint = (f"{self.model} patch keys: {', '.join(allowed)}" if allowed
                            else "a point contact has no patch")
                    raise _FieldError(f"patch.{key}", f"not used by model {self.model}; {hint}")
            if self.patch.size is not None:
                if self.patch.radius is not None:
                    raise _FieldError("patch.size", "give radius (a disc) or size (a "
                                      "rectangle), not both")
                if self.patch.pressure not in (None, "uniform"):
                    raise _FieldError("patch.pressure", "a rectangular pad (size) has "
                                      "uniform pressure")
        if (self.model == "point" and self.pad_stiffness is not None
                and self.pad_stiffness.torsional is not None):
            raise _FieldError("pad_stiffness.torsional", "a point contact transmits no torsion")
        if self.model == "point" and self.A is not None:
            raise _FieldError("A", "a point contact transmits no torsion")
        if self.model == "point" and not isinstance(self.friction, CoulombSpec):
            raise _FieldError("friction", "a point contact needs Coulomb friction {mu: ...} "
                                          f"(got law {self.friction.law}); use model soft "
                                          "or very_soft for a power law")
        return self


def _positive_number(x: Any) -> bool:
    return _is_number(x) and x > 0


def _joint_torque(value: Any) -> Any:
    if value is None or value == "none":
        return None
    if value == "urdf":
        return "urdf"
    if _positive_number(value):
        return float(value)
    raise ValueError(f"must be urdf, a number > 0 [N·m] or none (got {quote(value)})")


class LimitsSpec(_Strict):
    max_normal_force: Positive = Field(ForceLimits.max_normal, description="N per contact")
    min_normal_force: NonNegative = Field(ForceLimits.min_normal, description="N per contact")
    joint_torque: Annotated[Any, BeforeValidator(_joint_torque)] = Field(
        "urdf", description="urdf (URDF effort limits), a number [N·m] for every joint, or none")

    @model_validator(mode="after")
    def _ordered(self) -> LimitsSpec:
        if not self.min_normal_force < self.max_normal_force:
            raise _FieldError("min_normal_force", f"must be < max_normal_force "
                              f"(got {self.min_normal_force} >= {self.max_normal_force})")
        return self


def _joint_stiffness(value: Any) -> Any:
    if isinstance(value, Mapping):
        for key, x in value.items():
            if not _positive_number(x):
                raise _FieldError(str(key), f"must be a number > 0 [N·m/rad] (got {quote(x)})")
        return {str(k): float(x) for k, x in value.items()}
    if not _positive_number(value):
        raise ValueError(f"must be a number > 0 [N·m/rad] or a mapping joint: value "
                         f"(got {quote(value)})")
    return float(value)


class StiffnessSpec(_Strict):
    joint: Annotated[Any, BeforeValidator(_joint_stiffness)] = Field(
        DEFAULT_JOINT_STIFFNESS,
        description="servo stiffness [N·m/rad]: one number, or a mapping joint: value "
                    f"(joints not named keep {DEFAULT_JOINT_STIFFNESS})")
    pad: PadSpec | None = Field(
        None, description="pad stiffness of every contact {normal, tangential, torsional}; "
                          "none (or a component left out): from the contact model at the "
                          "planned normal force (grasp_planner.mechanics.pad)")


class DisturbanceSpec(_Strict):
    force: NonNegative = Field(1.0, description="radius of the random force ball [N]")
    torque: NonNegative = Field(0.05, description="radius of the random torque ball [N·m]")
    samples: int = Field(10000, ge=1, description="number of random disturbances")
    seed: int = Field(0, ge=0, description="random seed")


def _configuration(value: Any) -> dict[str, float] | str:
    if value == "auto":
        return "auto"
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"must be a mapping joint: angle [rad] (got {quote(value)})")
    for key, x in value.items():
        if not _is_number(x):
            raise _FieldError(str(key), f"must be a number [rad] (got {quote(x)})")
    return {str(k): float(x) for k, x in value.items()}


def _locked_joints(value: Any) -> Any:
    if value == "auto":
        raise ValueError("must be a mapping joint: position [rad] (auto is for configuration)")
    return _configuration(value)


class RangeSpec(_Strict):
    min: Vec3 = Field(description="lower corner, hand frame [m] (required)")
    max: Vec3 = Field(description="upper corner, hand frame [m] (required)")

    @model_validator(mode="after")
    def _ordered(self) -> RangeSpec:
        if not all(lo <= hi for lo, hi in zip(self.min, self.max, strict=True)):
            raise _FieldError("max", f"must be >= min per axis (got {self.min}, {self.max})")
        return self


class WorkspaceSpec(_Strict):
    position: RangeSpec | None = Field(None, description="box of object positions; none")
    max_angle: Annotated[Number, Field(ge=0, le=math.pi)] = Field(
        math.pi, description="largest rotation from the pose guess's orientation [rad]")


class SearchSpec(_Strict):
    pose_guess: PoseSpec | None = Field(None, description="object pose to start from; none")
    workspace: WorkspaceSpec = Field(default_factory=_defaults(WorkspaceSpec))


def _auto_when_unplaced(data: Any) -> Any:
    """No configuration and no object pose: the grasp is to be found (configuration auto);
    with configuration auto, the object pose may be left out."""
    if not isinstance(data, Mapping):
        return data
    obj = data.get("object")
    if not isinstance(obj, Mapping) or "pose" in obj:
        return data
    if "configuration" not in data:
        data = {**data, "configuration": "auto"}
    if data["configuration"] == "auto":
        data = {**data, "object": {**obj, "pose": None}}
    return data


class GripperSpec(_Strict):
    safety_factor: Annotated[Number, Field(ge=1)] = Field(
        2.0, description="factor on the load that gripper.grip_force holds")


class SceneSpec(_Strict):
    robot: str | None = Field(None, description="URDF path (relative to the file) or robot name")
    configuration: Annotated[Any, BeforeValidator(_configuration)] = Field(
        default_factory=dict, description="joint positions [rad]; joints not named: neutral")
    locked_joints: Annotated[Any, BeforeValidator(_locked_joints)] = Field(
        default_factory=dict, description="joints fixed at a position [rad] for analysis "
                                          "and search (a wrist, a forearm)")
    object: ObjectSpec
    gravity: Vec3 = Field([0.0, 0.0, -9.81], description="gravity in the hand frame [m/s²]")
    external_wrench: Vec6 = Field([0.0] * 6, description="[f; m] at the COM, hand frame")
    contacts: list[ContactSpec] = Field(min_length=1, max_length=MAX_CONTACTS,
                                        description="at least one (required)")
    limits: LimitsSpec = Field(default_factory=_defaults(LimitsSpec))
    stiffness: StiffnessSpec = Field(default_factory=_defaults(StiffnessSpec))
    disturbances: DisturbanceSpec = Field(default_factory=_defaults(DisturbanceSpec))
    search: SearchSpec | None = Field(None, description="configuration auto: where to search")
    gripper: GripperSpec | None = Field(
        None, description="a two-pad pinch's report section (given: the grasp must be one)")

    @model_validator(mode="after")
    def _one_contact_per_frame(self) -> SceneSpec:
        first: dict[str, int] = {}
        for j, c in enumerate(self.contacts):
            i = first.setdefault(c.frame, j)
            if i == j:
                continue
            if not (c.distinct_patch and self.contacts[i].distinct_patch):
                raise _FieldError(f"contacts[{j}].frame", f"{quote(c.frame)} is also the frame "
                                  f"of contacts[{i}]; two contacts on one fingertip would double "
                                  "its force limits: remove one, or set distinct_patch: true on "
                                  "both (they then share max_normal_force)")
            if np.allclose(c.offset, self.contacts[i].offset, atol=1e-6):
                raise _FieldError(f"contacts[{j}].offset", f"the same point as contacts[{i}] "
                                  f"on {quote(c.frame)}; distinct patches need distinct offsets")
        return self

    @model_validator(mode="before")
    @classmethod
    def _auto(cls, data: Any) -> Any:
        return _auto_when_unplaced(data)

    @model_validator(mode="after")
    def _placed(self) -> SceneSpec:
        if self.configuration != "auto" and self.object.pose is None:
            raise _FieldError("object.pose", "must be a pose unless configuration: auto")
        return self


def schema_defaults() -> dict[str, Any]:
    """Every optional field of the object file with its default, by dotted path.

    The patch defaults are those of :class:`~grasp_planner.mechanics.contact.SoftContact` and
    :class:`~grasp_planner.mechanics.contact.VerySoftContact`, per contact model.
    """
    out: dict[str, Any] = {}

    def walk(model: type[BaseModel], prefix: str) -> None:
        for name, info in model.model_fields.items():
            path, annotation = f"{prefix}{name}", info.annotation
            if typing.get_origin(annotation) is list:
                (item,) = typing.get_args(annotation)
                if isinstance(item, type) and issubclass(item, _Strict):
                    walk(item, path + "[].")
                    continue
            if isinstance(annotation, type) and issubclass(annotation, _Strict):
                walk(annotation, path + ".")
            elif not info.is_required():
                default = info.get_default(call_default_factory=True)
                out[path] = (default.model_dump(exclude={"law"})
                             if isinstance(default, BaseModel) else default)
    walk(SceneSpec, "")
    for kind, fields in _PATCH_FIELDS.items():
        if fields:
            model_fields = dataclasses.fields(CONTACT_TYPES[kind])  # type: ignore[arg-type]
            defaults = {f.name: f.default for f in model_fields
                        if f.name in fields and f.default is not dataclasses.MISSING}
            defaults["pressure"] = ("hertz" if kind == "soft" else "uniform")
            out[f"contacts[].patch ({kind})"] = defaults
    return out


# ---------------------------------------------------------------- error messages


def _location(loc: tuple, extra: str = "") -> str:
    text = ""
    for part in loc:
        if isinstance(part, str):
            part = printable(part) if len(part) <= 40 else printable(part[:37]) + "..."
        if isinstance(part, int):
            text += f"[{part}]"
        elif isinstance(part, str) and part.startswith("~"):
            continue  # a union tag, not a field
        elif part:
            text += f".{part}" if text else str(part)
    if extra:
        extra = printable(extra) if len(extra) <= 80 else printable(extra[:77]) + "..."
        text += f".{extra}" if text else extra
    return text


def _problem(error: Any) -> tuple[str, str]:
    """(extra sub-path, problem) of one pydantic error."""
    kind, ctx, value = error["type"], error.get("ctx") or {}, error.get("input")
    got = f" (got {quote(value)})"
    if isinstance(ctx.get("error"), _FieldError):
        return ctx["error"].subpath, str(ctx["error"])
    if kind == "value_error":
        return "", str(ctx.get("error", error["msg"]))
    if kind == "missing":
        return "", "missing (required)"
    bounds = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
              "less_than_equal": "<="}
    if kind in bounds:
        limit = next(iter(ctx.values()))
        return "", f"must be {bounds[kind]} {limit:g}{got}"
    if kind in ("too_short", "too_long"):
        if ctx.get("field_type") == "List" and error["loc"] and error["loc"][-1] == "contacts":
            if kind == "too_short":
                return "", "must list at least one contact"
            return "", (f"at most {MAX_CONTACTS} contacts (got {ctx.get('actual_length')}); "
                        "a hand has a handful")
        n = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
        return "", f"expected {n} entries{got}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return "", f"must be a mapping of fields{got}"
    # pydantic names the schema's classes ("instance of ContactSpec"); the user wrote none
    message = re.sub(r" or (an )?instance of \w+", "", error["msg"])
    message = printable(message.replace("Input should be", "must be"))
    return "", f"{message}{got}"


def one_line(source: str, exc: ValidationError) -> InputError:
    """The first problem of a validation error as one InputError line naming file and field
    (of the kind its _FieldError gives: a ResourceError for a mesh too large)."""
    errors = exc.errors()
    error = errors[0]
    extra, problem = _problem(error)
    where = _location(error["loc"], extra)
    n_more = len(errors) - 1
    more = f" (and {n_more} more problem{'s' if n_more > 1 else ''})" if n_more else ""
    kind = getattr((error.get("ctx") or {}).get("error"), "kind", InputError)
    return kind(f"{source}: {where}: {problem}{more}" if where else f"{source}: {problem}{more}")


__all__ = ["SceneSpec", "one_line", "schema_defaults"]
