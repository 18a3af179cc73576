"""Robot hands: the kinematic model of a URDF (Pinocchio), by path or by name.

A :class:`Hand` holds the Pinocchio model of a URDF (kinematics only: no meshes
are read), its joint names and limits, and its frames. The *hand frame* is the
URDF root frame (Pinocchio's world). Joint positions q (nq,) [rad or m] and
joint velocities v (nv,) are in Pinocchio's order; for the revolute and
prismatic joints of a hand nq = nv and q_j is the joint angle.

``load_hand`` accepts a URDF path or the name of a robot shipped by
example-robot-data (``allegro_right_hand``, ``allegro_left_hand``, ``panda``, ...;
see :func:`known_robots`). Parsed hands are cached: loading the same file again
returns the same :class:`Hand` object.

Thread safety: a Hand is shared read-only (never modify ``hand.model``); every
thread gets its own ``pinocchio.Data`` from :attr:`Hand.data`, so grasps may be
built from several threads at once.
"""

from __future__ import annotations

import functools
import os
import sys
import tempfile
import threading
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import InputError, UnknownNameError, check_array, check_real, printable, quote
from .files import MAX_URDF_FILE, read_input

_ROBOTS_DIR = ("cmeel.prefix", "share", "example-robot-data", "robots")


@functools.cache
def _robot_index() -> dict[str, Path]:
    """example-robot-data URDFs by robot name: the file stem, or the package if ambiguous.

    The package is the directory name without ``_description``: the two ``anymal.urdf``
    are ``anymal_b_simple`` and ``anymal_c_simple``.
    """
    import importlib.metadata  # here: its import and the file listing only when a name is used

    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return {}
    files = dist.files or []
    # one resolve() of the installation root, not one per file
    root = Path(str(dist.locate_file(""))).resolve()
    urdfs = [f for f in files
             if f.suffix == ".urdf" and tuple(f.parts[:len(_ROBOTS_DIR)]) == _ROBOTS_DIR]
    stems: dict[str, int] = {}
    for f in urdfs:
        stems[f.stem] = stems.get(f.stem, 0) + 1
    index: dict[str, Path] = {}
    for f in urdfs:
        package = f.parts[len(_ROBOTS_DIR)].removesuffix("_description")
        name = f.stem if stems[f.stem] == 1 else package
        if name in index:  # still ambiguous: qualify by both
            name = f"{package}.{f.stem}"
        index[name] = root / f
    return dict(sorted(index.items()))


def known_robots() -> list[str]:
    """Names of the robots of example-robot-data that :func:`load_hand` accepts, sorted."""
    return list(_robot_index())


def resolve_robot(robot: str | os.PathLike,
                  base_dir: str | os.PathLike | None = None) -> tuple[str, Path]:
    """(name, absolute URDF path) of a URDF path or an example-robot-data robot name.

    A path is a ``PathLike``, a string ending with ``.urdf`` or containing a path
    separator, or an existing file that is not a robot name; a relative path is taken
    from ``base_dir`` (default: the working directory). A path's name is its file stem.
    Raises :class:`UnknownNameError` for an unknown robot name.
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    text = os.fspath(robot)
    index = _robot_index()
    is_path = (isinstance(robot, os.PathLike) or text.endswith(".urdf") or "/" in text
               or os.sep in text or (text not in index and (base / text).is_file()))
    if not is_path and text not in index and (base / text).is_dir():
        raise InputError(f"{printable(text)}: is a folder, not a URDF file or a robot name")
    if is_path:
        path = (base / Path(text).expanduser()).resolve()
        if path.is_dir():
            raise InputError(f"{printable(text)}: is a folder, not a URDF file")
        return path.stem, path
    if text not in index:
        err = UnknownNameError("robot", text, index)
        if not index:
            err.args = (f"unknown robot {text!r}: give a URDF path "
                        "(example-robot-data is not installed)",)
        raise err
    return text, index[text]


def _parse_urdf(path: Path) -> pin.Model:
    """The Pinocchio model of a URDF file; InputError (one line) for anything unusable.

    urdfdom prints its complaints ("Error: ... at line 607 in joint.cpp") on file
    descriptor 2; they are captured around the parse and folded into the message.
    """
    name = printable(str(path))
    text = read_input(path, "URDF file", MAX_URDF_FILE)
    try:
        ET.fromstring(text)
    except ET.ParseError as exc:
        raise InputError(f"{name}: not valid XML ({exc})") from None
    with _captured_stderr() as captured:
        try:
            model = pin.buildModelFromXML(text)
        except (ValueError, RuntimeError) as exc:
            model, error = None, exc
    if model is None:
        detail = "; ".join(captured.lines) or printable(str(error))
        raise InputError(f"{name}: not a valid URDF model ({detail[:300]})")
    if model.njoints <= 1:
        raise InputError(f"{name}: the URDF has no movable joints (a hand needs at least one)")
    return model


class _captured_stderr:
    """Capture what native code writes to file descriptor 2 (urdfdom's ``Error:`` lines).

    ``lines``: the messages, without urdfdom's "at line N in file.cpp" locations.
    """

    def __init__(self) -> None:
        self.lines: list[str] = []

    def __enter__(self):
        sys.stderr.flush()
        self._file = tempfile.TemporaryFile()
        self._saved = os.dup(2)
        os.dup2(self._file.fileno(), 2)
        return self

    def __exit__(self, *exc):
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._file.seek(0)
        text = self._file.read(64 * 1024).decode("utf-8", "replace")
        self._file.close()
        for line in text.splitlines():
            line = line.strip()
            if line and not line.startswith("at line "):
                self.lines.append(printable(line.removeprefix("Error:").strip()))
        return False


class Hand:
    """The kinematic model of a hand (Pinocchio), with joint and frame names.

    Attributes:
        name: robot name (example-robot-data name, or the URDF file stem).
        urdf_path: absolute path of the URDF.
        model: ``pinocchio.Model`` (read-only; shared by every user of the cached hand).
        joint_names: names of the nv velocity coordinates in order (the columns of J);
            ``joint[k]`` for the k-th coordinate of a multi-dof joint.
        lower, upper: position limits (nq,) [rad or m].
        effort: URDF effort limits (nv,) [N·m or N]; inf where the URDF gives none (≤ 0).
        frame_names: names of all Pinocchio frames (links, joints, fixed frames).
    """

    def __init__(self, model: pin.Model, name: str, urdf_path: Path):
        self.model = model
        self.name = name
        self.urdf_path = Path(urdf_path)
        self.frame_names: list[str] = [f.name for f in model.frames]
        self._frame_ids = {n: i for i, n in reversed(list(enumerate(self.frame_names)))}
        self.joint_names: list[str] = []
        self._joint_q: dict[str, int] = {}  # 1-dof joint → its q index
        self._joint_v: dict[str, int] = {}
        for j in range(1, model.njoints):
            joint, jname = model.joints[j], model.names[j]
            if joint.nv == 1:
                self.joint_names.append(jname)
                self._joint_v[jname] = joint.idx_v
                if joint.nq == 1:  # unbounded revolute joints (nq = 2) are set through integrate
                    self._joint_q[jname] = joint.idx_q
            else:
                self.joint_names.extend(f"{jname}[{k}]" for k in range(joint.nv))
        self.lower = np.array(model.lowerPositionLimit, dtype=float)
        self.upper = np.array(model.upperPositionLimit, dtype=float)
        effort = np.array(model.effortLimit, dtype=float)
        self.effort = np.where((effort > 0) & np.isfinite(effort), effort, np.inf)
        self._local = threading.local()

    @property
    def nq(self) -> int:
        """Number of position coordinates."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Number of velocity coordinates (columns of J)."""
        return int(self.model.nv)

    @property
    def data(self) -> pin.Data:
        """This thread's ``pinocchio.Data`` for :attr:`model` (created on first use)."""
        data = getattr(self._local, "data", None)
        if data is None:
            data = self._local.data = self.model.createData()
        return data

    def frame_id(self, name: str) -> int:
        """Pinocchio id of frame ``name``; :class:`UnknownNameError` with the closest names."""
        try:
            return self._frame_ids[name]
        except KeyError:
            raise UnknownNameError("frame", name, self.frame_names) from None

    def neutral(self) -> np.ndarray:
        """The neutral configuration q0 (nq,): Pinocchio's (zero angles), clipped into the limits.

        Clipping matters for hands whose zero angle is outside a joint's range (the
        Allegro thumb's ``joint_12.0`` starts at 0.263 rad).
        """
        q = np.array(pin.neutral(self.model), dtype=float)
        idx = np.fromiter(self._joint_q.values(), dtype=int, count=len(self._joint_q))
        q[idx] = np.clip(q[idx], self.lower[idx], self.upper[idx])
        return q

    def configuration(self, angles: Mapping[str, float] | None = None) -> np.ndarray:
        """q (nq,): the neutral configuration with the named 1-dof joints set [rad or m].

        Raises :class:`UnknownNameError` for a joint name the hand does not have and
        :class:`InputError` for a value outside the joint's position limits.
        """
        if angles is not None and not isinstance(angles, Mapping):
            raise InputError(f"angles: must be a mapping joint name: value (got {quote(angles)})")
        angles = dict(angles or {})
        v = np.zeros(self.nv)
        direct: dict[int, float] = {}
        for jname, value in angles.items():
            if jname not in self._joint_v:
                raise UnknownNameError("joint", jname, list(self._joint_v))
            value = check_real(f"configuration.{jname}", value)
            if jname in self._joint_q:
                iq = self._joint_q[jname]
                lo, hi = self.lower[iq], self.upper[iq]
                if not lo - 1e-12 <= value <= hi + 1e-12:
                    raise InputError(f"configuration.{jname}: {value:g} is outside the joint "
                                     f"limits [{lo:g}, {hi:g}]")
                direct[iq] = value
            else:
                v[self._joint_v[jname]] = value
        q = np.array(pin.integrate(self.model, self.neutral(), v), dtype=float)
        for iq, value in direct.items():
            q[iq] = value
        return q

    def check_configuration(self, q) -> np.ndarray:
        """q as a float array (nq,); InputError if the shape is wrong or q is not finite."""
        q = check_array("q", q, finite=False)
        if q.shape != (self.nq,):
            raise InputError(f"q: expected shape ({self.nq},) for {self.name}, got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise InputError("q: must be finite")
        return q

    def __repr__(self) -> str:
        return f"<Hand {self.name!r}: nq={self.nq}, nv={self.nv}, {len(self.frame_names)} frames>"


_cache: dict[tuple[str, str, int, int], Hand] = {}
_cache_lock = threading.Lock()


def load_hand(robot: str | os.PathLike, *, cache: bool = True) -> Hand:
    """The :class:`Hand` of a URDF path or an example-robot-data robot name.

    Args:
        robot: a URDF path (``str`` or ``PathLike``) or a robot name from :func:`known_robots`.
        cache: reuse the hand parsed earlier from the same file (same path, size and
            modification time); ``False`` always parses and does not store the result.

    Raises:
        UnknownNameError: an unknown robot name (the message lists the closest names).
        InputError: a missing file or one Pinocchio cannot parse (the message names it).
    """
    if isinstance(robot, Hand):
        return robot
    if not isinstance(robot, str | os.PathLike):
        raise InputError(f"robot: must be a URDF path, a robot name or a Hand "
                         f"(got {quote(robot)})")
    name, path = resolve_robot(robot)
    try:
        stat = path.stat()
    except OSError:
        raise InputError(f"{path}: URDF file not found") from None
    key = (name, str(path), stat.st_mtime_ns, stat.st_size)
    if cache:
        with _cache_lock:
            hand = _cache.get(key)
        if hand is not None:
            return hand
    hand = Hand(_parse_urdf(path), name, path)
    if cache:
        with _cache_lock:
            _cache[key] = hand
    return hand


__all__ = ["Hand", "known_robots", "load_hand", "resolve_robot"]
