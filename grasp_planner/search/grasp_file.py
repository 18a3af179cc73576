"""Object files of found grasps: the searched file with joint angles, pose and contacts set.

:func:`document` turns a :class:`~grasp_planner.io.object_file.Scene` back into the mapping of
its object file (what the user set; robot and mesh paths absolute), and
:func:`placed_document` sets a grasp in it. Floats keep every digit, so the written file
(:func:`write_document`) re-plans to the same numbers as the search found.
"""

from __future__ import annotations

import functools
import os
from typing import Any

import numpy as np


def robot_field(hand) -> str:
    """The ``robot`` of an object file for ``hand``: its example-robot-data name, or the
    absolute URDF path."""
    from grasp_planner.robot.hand import known_robots

    return hand.name if hand.name in known_robots() else str(hand.urdf_path)


def document(hand, scene) -> dict[str, Any]:
    """The object file of ``scene`` as a mapping (what the user set), robot and mesh absolute."""
    doc = scene.spec.model_dump(exclude_unset=True, warnings=False)
    shape = scene.object.shape
    if shape is not None:
        doc["object"]["shape"] = {shape.kind: shape.params()}
    doc["robot"] = robot_field(hand)
    return doc


def placed_document(base: dict, hand, q, position, rotation, offsets=None) -> dict[str, Any]:
    """``base`` with the configuration q, the object pose and the contact points set.

    ``offsets`` (k, 3): each contact point in its finger frame (the pad's point where it
    touches). Floats are kept exactly, so the file re-plans to the same numbers.
    """
    import copy

    doc = copy.deepcopy(base)
    if offsets is not None:
        for entry, offset in zip(doc["contacts"], offsets, strict=True):
            entry["offset"] = [float(x) for x in offset]
            entry.pop("pad_normal", None)  # the contact point is given; normal from the shape
    doc["configuration"] = {name: float(v) for name, v in zip(hand.joint_names, q, strict=True)}
    quat = _quaternion(np.asarray(rotation, dtype=float))
    doc["object"]["pose"] = {"position": [float(x) for x in position],
                             "quaternion": [float(x) for x in quat]}
    return doc


def _quaternion(R: np.ndarray) -> np.ndarray:
    """[x, y, z, w] of a rotation matrix (w ≥ 0), Pinocchio's."""
    import pinocchio as pin

    quat = np.array(pin.Quaternion(R).coeffs())
    return quat if quat[3] >= 0 else -quat


def write_document(doc: dict, path: str | os.PathLike, header: str = "",
                   flag: str = "--write-best") -> None:
    """Write an object file (YAML) atomically; floats keep every digit, so it re-plans exactly."""
    from grasp_planner.files import write_output

    write_output(path, header + dump_document(doc), flag)


def dump_document(doc: Any) -> str:
    """The YAML text of an object file (or any plain data): the package's one YAML writer.

    Lists of scalars in flow style (``[x, y, z]``), no aliases, lines up to 100
    characters, floats with every digit, Unicode as is; libyaml's emitter when there is
    one (the pure-Python one costs a quarter of a plan in a batch row).
    """
    import yaml

    return yaml.dump(doc, Dumper=_dumper(), sort_keys=False, width=100, allow_unicode=True)


@functools.cache
def _dumper() -> type:
    import yaml

    base: Any = getattr(yaml, "CSafeDumper", yaml.SafeDumper)

    class _Dumper(base):
        def ignore_aliases(self, data) -> bool:
            return True

    _Dumper.add_representer(list, lambda d, v: d.represent_sequence(
        "tag:yaml.org,2002:seq", v, flow_style=not any(isinstance(x, dict | list) for x in v)))
    return _Dumper



__all__ = ["document", "dump_document", "placed_document", "robot_field", "write_document"]
