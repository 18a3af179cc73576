"""Mesh files of a URDF: one resolver for the planner, ``--html`` and ``--export-mujoco``.

A URDF ``<mesh filename="...">`` is one of

- ``package://PKG/REST``: the file REST of the ROS package PKG, looked up in the package
  folders, in this order: the ``--package-path`` folders (:func:`set_package_path`),
  the ``ROS_PACKAGE_PATH`` folders, then the URDF's own folder and each of its parents
  (a package ``PKG`` is either a folder named PKG inside one of them, or that folder
  itself when its name is PKG); the first existing file wins;
- ``file://PATH`` or an absolute path: that file;
- a relative path: from the URDF's folder.

:func:`resolve_mesh` gives the absolute path or raises one :class:`InputError` line
naming the URDF, the mesh and where it looked. :func:`resolved_urdf` returns the URDF
text with the meshes of the chosen kinds (``collision``, ``visual``) replaced by their
absolute paths, so that Pinocchio (``buildGeomFromUrdfString``) and MuJoCo (its URDF
import) read the same files. An MJCF hand's meshes follow MuJoCo's rules
(``compiler meshdir`` relative to the file) and are not rewritten.
"""

from __future__ import annotations

import os
import threading
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

from grasp_planner.errors import InputError, printable

_lock = threading.Lock()
_package_path: list[Path] = []


def set_package_path(folders: Iterable[str | os.PathLike]) -> None:
    """The ``--package-path`` folders searched first for ``package://`` meshes (replaces
    the earlier ones); InputError naming a folder that does not exist."""
    paths = []
    for folder in folders:
        path = Path(folder).expanduser()
        if not path.is_dir():
            raise InputError(f"--package-path: {printable(str(folder))} is not a folder")
        paths.append(path.resolve())
    with _lock:
        _package_path[:] = paths


def package_path() -> list[Path]:
    """The ``--package-path`` folders set by :func:`set_package_path` (a copy)."""
    with _lock:
        return list(_package_path)


def package_dirs(urdf: str | os.PathLike) -> list[Path]:
    """The folders searched for ``package://`` meshes of ``urdf``, in order."""
    with _lock:
        given = list(_package_path)
    ros = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    folder = Path(urdf).resolve().parent
    return [*given, *ros, folder, *folder.parents]


def resolve_mesh(urdf: str | os.PathLike, name: str) -> Path:
    """The absolute path of mesh file ``name`` of ``urdf`` (see the module docstring)."""
    urdf = Path(urdf)
    if name.startswith("package://"):
        package, _, rest = name.removeprefix("package://").partition("/")
        dirs = package_dirs(urdf)
        for folder in dirs if rest else []:
            candidates = [folder / package / rest]
            if folder.name == package:  # the package's own folder
                candidates.append(folder / rest)
            for candidate in candidates:
                if candidate.is_file():
                    return candidate.resolve()
        raise InputError(f"{printable(str(urdf))}: mesh {printable(name)} not found (package "
                         f"{printable(package)} looked up in --package-path, ROS_PACKAGE_PATH "
                         "and the URDF's folder and its parents; give --package-path DIR)")
    path = Path(name.removeprefix("file://")).expanduser()
    path = path if path.is_absolute() else urdf.parent / path
    if not path.is_file():
        raise InputError(f"{printable(str(urdf))}: mesh {printable(name)} not found "
                         f"({printable(str(path))})")
    return path.resolve()


def mesh_elements(root: ET.Element, kinds: Iterable[str]) -> list[ET.Element]:
    """The ``<mesh>`` elements of the links' ``<collision>`` / ``<visual>`` (``kinds``)."""
    out: list[ET.Element] = []
    for link in root.iter("link"):
        for kind in kinds:
            for element in link.findall(kind):
                out.extend(element.iter("mesh"))
    return out


def resolved_urdf(urdf: str | os.PathLike, text: str,
                  kinds: Iterable[str] = ("collision", "visual"), prefix: str = "") -> str:
    """The URDF ``text`` of file ``urdf`` with the mesh files of ``kinds`` made absolute
    (after ``prefix``: Drake's parser of a string wants ``file://``); InputError (one line)
    for a mesh not found or text that is not XML."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InputError(f"{printable(str(urdf))}: not valid XML ({exc})") from None
    meshes = mesh_elements(root, tuple(kinds))
    if not meshes:
        return text
    for mesh in meshes:
        name = mesh.get("filename")
        if name:
            mesh.set("filename", prefix + str(resolve_mesh(urdf, name)))
    return ET.tostring(root, encoding="unicode")


__all__ = ["mesh_elements", "package_dirs", "package_path", "resolve_mesh", "resolved_urdf",
           "set_package_path"]
