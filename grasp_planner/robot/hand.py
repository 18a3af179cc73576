"""Robot hands: the kinematic model of a URDF or MJCF file (Pinocchio), by path or by name.

A :class:`Hand` holds the Pinocchio model of a URDF or an MJCF file (kinematics only: no
meshes are read; :meth:`Hand.geometry` reads them), its joint names and limits, and its
frames. The format comes from the file's root element (``<robot>`` or ``<mujoco>``), not
its suffix; an MJCF's linear joint equalities are its mimic joints (below). The *hand frame* is the
URDF root frame (Pinocchio's world). Joint positions q (nq,) [rad or m] and
joint velocities v (nv,) are in Pinocchio's order; for the revolute and
prismatic joints of a hand nq = nv and q_j is the joint angle.

``load_hand`` accepts a URDF path or the name of a robot shipped by
example-robot-data (``allegro_right_hand``, ``allegro_left_hand``, ``panda``, ...;
see :func:`known_robots`). Parsed hands are cached: loading the same file again
returns the same :class:`Hand` object.

Coupled joints: a URDF ``<mimic joint="a" multiplier="k" offset="c"/>`` on joint b
makes b follow a, q_b = k q_a + c (Pinocchio's ``JointModelMimic``, ``mimic=True``):
q and v hold the independent joints only, and every Jacobian Pinocchio computes maps
them (J = J_full · ∂q_full/∂q, with the column of b added k times into a's). a's
limits are narrowed so that b stays within its own URDF limits. :attr:`Hand.mimic`
lists the couplings.

Locked joints: :meth:`Hand.locked` fixes joints at values (the object file's
``locked_joints``; ``pinocchio.buildReducedModel``): the reduced hand has those joints
as fixed ones, so q, v and J have one coordinate fewer per locked joint.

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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from grasp_planner.errors import (
    InputError,
    UnknownNameError,
    check_array,
    check_real,
    printable,
    quote,
)
from grasp_planner.files import MAX_URDF_FILE, read_input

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
    is_path = (isinstance(robot, os.PathLike) or text.endswith((".urdf", ".xml", ".mjcf"))
               or "/" in text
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


@dataclass(frozen=True)
class Mimic:
    """A coupled joint of the URDF: q_joint = multiplier · q_primary + offset [rad or m]."""

    joint: str
    primary: str
    multiplier: float
    offset: float

    def describe(self) -> str:
        sign = "-" if self.offset < 0 else "+"
        return f"{self.joint} = {self.multiplier:g}·{self.primary} {sign} {abs(self.offset):g}"


def _mimics(root: ET.Element) -> dict[str, tuple[Mimic, float | None, float | None]]:
    """The URDF's mimic joints: name → (coupling, its own lower, upper limit or None)."""
    found = {}
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is None:
            continue
        name = joint.get("name", "")

        def number(element, key, default):
            text = element.get(key) if element is not None else None
            try:
                return float(text) if text is not None else default
            except ValueError:
                return default

        limit = joint.find("limit") if joint.get("type") in ("revolute", "prismatic") else None
        found[name] = (Mimic(name, mimic.get("joint", ""), number(mimic, "multiplier", 1.0),
                             number(mimic, "offset", 0.0)),
                       number(limit, "lower", None), number(limit, "upper", None))
    return found


def _narrow_to_mimics(model: pin.Model, mimics, name: str) -> None:
    """Narrow each primary joint's limits so that its mimic joints stay within theirs:
    q_m = k q_p + c ∈ [l_m, u_m] ⇔ q_p ∈ [(l_m − c)/k, (u_m − c)/k] (swapped for k < 0)."""
    for mimic, lo, hi in mimics.values():
        if lo is None or hi is None or mimic.multiplier == 0.0:
            continue
        joint = model.joints[model.getJointId(mimic.primary)]
        if joint.nq != 1:
            continue
        a, b = sorted(((lo - mimic.offset) / mimic.multiplier,
                       (hi - mimic.offset) / mimic.multiplier))
        i = joint.idx_q
        low = max(model.lowerPositionLimit[i], a)
        high = min(model.upperPositionLimit[i], b)
        if low > high:
            raise InputError(f"{name}: mimic joint {mimic.describe()}: no position of "
                             f"{mimic.primary} keeps {mimic.joint} within its limits "
                             f"[{lo:g}, {hi:g}]")
        model.lowerPositionLimit[i], model.upperPositionLimit[i] = low, high


def _primaries_first(root: ET.Element, mimics) -> dict[str, str]:
    """Rename sibling joints in ``root`` (in place) so that every mimic joint's primary
    comes first in the tree; the renaming {original: temporary}, {} if none helps.

    Pinocchio adds a mimic joint only after its primary, walking the tree depth first with
    the child joints of each link in urdfdom's order (by name); the Schunk SVH's index
    spread mimics the finger spread of a later branch. The branches leaving each link are
    ordered so that a branch holding a primary precedes the branches whose mimic joints
    follow it (a topological order, ties by name), and a prefix ``_NNN_`` makes urdfdom
    see that order.
    """
    children: dict[str, list[ET.Element]] = {}
    for joint in root.iter("joint"):
        parent = joint.find("parent")
        if parent is not None and parent.get("link") is not None:
            children.setdefault(parent.get("link", ""), []).append(joint)

    def subtree(joint: ET.Element, seen: set[str]) -> set[str]:  # names of joints below
        names = {joint.get("name", "")}
        child = joint.find("child")
        link = child.get("link", "") if child is not None else ""
        if link not in seen:
            seen.add(link)
            for j in children.get(link, []):
                names |= subtree(j, seen)
        return names

    primary = {m.joint: m.primary for m, _, _ in mimics.values()}
    order: dict[ET.Element, int] = {}
    for siblings in children.values():
        if len(siblings) < 2:
            continue
        below = {id(j): subtree(j, set()) for j in siblings}
        needs = {id(j): {primary[n] for n in below[id(j)] if n in primary} - below[id(j)]
                 for j in siblings}
        left = sorted(siblings, key=lambda j: j.get("name", ""))
        ordered: list[ET.Element] = []
        while left:
            ready = [j for j in left if not any(needs[id(j)] & below[id(k)]
                                                 for k in left if k is not j)]
            if not ready:
                return {}  # the branches need each other: no order helps
            ordered.append(ready[0])
            left.remove(ready[0])
        if [j.get("name") for j in ordered] != sorted(j.get("name", "") for j in siblings):
            order.update({j: k for k, j in enumerate(ordered)})
    if not order:
        return {}
    names = {j.get("name", "") for j in root.iter("joint")}
    renamed = {}
    for joint, k in order.items():
        name = joint.get("name", "")
        temporary = f"_{k:03d}_{name}"
        while temporary in names:
            temporary = "_" + temporary
        renamed[name] = temporary
        joint.set("name", temporary)
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is not None and mimic.get("joint") in renamed:
            mimic.set("joint", renamed[mimic.get("joint", "")])
    return renamed


def _parse_hand(path: Path) -> tuple[pin.Model, dict[str, Mimic], str]:
    """The Pinocchio model of a URDF or MJCF file, its mimic joints and its format
    (``urdf`` or ``mjcf``, from the root element, whatever the suffix)."""
    name = printable(str(path))
    text = read_input(path, "robot file", MAX_URDF_FILE)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InputError(f"{name}: not valid XML ({exc})") from None
    if root.tag == "mujoco":
        model, mimics = _parse_mjcf(path, root)
        return model, mimics, "mjcf"
    if root.tag != "robot":
        raise InputError(f"{name}: neither a URDF (<robot>) nor an MJCF (<mujoco>) file "
                         f"(root element <{printable(root.tag)[:40]}>)")
    model, mimics = _parse_urdf(path, text, root)
    return model, mimics, "urdf"


def _mjcf_mimics(root: ET.Element, name: str) -> list[Mimic]:
    """The MJCF's joint couplings ``<equality><joint joint1="b" joint2="a"
    polycoef="c k 0 0 0"/>``: q_b = c + k q_a (MuJoCo's URDF import writes each URDF
    ``<mimic>`` so). A polynomial of higher degree is refused (one line); an equality
    without joint2 (b held at c) is left out."""
    found = []
    for eq in root.iter("equality"):
        for joint in eq.iter("joint"):
            b, a = joint.get("joint1"), joint.get("joint2")
            if not b or not a or joint.get("active", "true") == "false":
                continue
            try:
                coef = [float(x) for x in (joint.get("polycoef") or "0 1 0 0 0").split()]
            except ValueError:
                coef = []
            if len(coef) < 2 or any(c != 0.0 for c in coef[2:]):
                raise InputError(f"{name}: equality joint {printable(b)} = f("
                                 f"{printable(a)}): polycoef {joint.get('polycoef')!r} is not "
                                 "linear (only q_b = c + k q_a is modelled)")
            found.append(Mimic(b, a, coef[1], coef[0]))
    return found


def _parse_mjcf(path: Path, root: ET.Element) -> tuple[pin.Model, dict[str, Mimic]]:
    """The Pinocchio model of an MJCF file (``pinocchio.buildModelFromMJCF``) and its
    joint couplings (:func:`_mjcf_mimics`, made mimic joints by
    ``pinocchio.transformJointIntoMimic``, the primary's limits narrowed as for a URDF);
    InputError (one line) for anything unusable."""
    name = printable(str(path))
    with _captured_stderr() as captured:
        try:
            model = pin.buildModelFromMJCF(str(path))
        except (ValueError, RuntimeError) as exc:
            detail = "; ".join(captured.lines) or printable(str(exc))
            raise InputError(f"{name}: not a valid MJCF model ({detail[:300]})") from None
    if model.njoints <= 1:
        raise InputError(f"{name}: the MJCF has no movable joints (a hand needs at least one)")
    mimics: dict[str, tuple[Mimic, float | None, float | None]] = {}
    for mimic in _mjcf_mimics(root, name):
        ids = [model.getJointId(n) if model.existJointName(n) else 0
               for n in (mimic.primary, mimic.joint)]
        if 0 in ids or any(model.joints[j].nq != 1 for j in ids):
            raise InputError(f"{name}: equality joint {mimic.describe()}: both must be "
                             "1-dof joints of the model")
        i = model.joints[ids[1]].idx_q
        mimics[mimic.joint] = (mimic, float(model.lowerPositionLimit[i]),
                               float(model.upperPositionLimit[i]))
        try:
            model = pin.transformJointIntoMimic(model, ids[0], ids[1], mimic.multiplier,
                                                mimic.offset)
        except (ValueError, RuntimeError) as exc:
            raise InputError(f"{name}: equality joint {mimic.describe()}: Pinocchio cannot "
                             f"make it a mimic joint ({printable(str(exc))[:200]})") from None
    _narrow_to_mimics(model, mimics, name)
    return model, {n: m for n, (m, _, _) in mimics.items()}


def _parse_urdf(path: Path, text: str, root: ET.Element) -> tuple[pin.Model, dict[str, Mimic]]:
    """The Pinocchio model of a URDF file (its ``text``, parsed as ``root``) and its mimic
    joints; InputError (one line) for anything unusable.

    urdfdom prints its complaints ("Error: ... at line 607 in joint.cpp") on file
    descriptor 2; they are captured around the parse and folded into the message.
    """
    name = printable(str(path))
    mimics = _mimics(root)
    with _captured_stderr() as captured:
        try:
            model = pin.buildModelFromXML(text, mimic=bool(mimics))
        except (ValueError, RuntimeError) as exc:
            model, error = None, exc
    renamed = _primaries_first(root, mimics) if model is None and mimics else {}
    if renamed:
        with _captured_stderr():
            try:
                model = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"),
                                              mimic=True)
            except (ValueError, RuntimeError):
                model = None
        if model is not None:
            for original, temporary in renamed.items():
                if model.existJointName(temporary):
                    model.names[model.getJointId(temporary)] = original
                for f, frame in enumerate(model.frames):
                    if frame.name == temporary:
                        frame.name = original
                        model.frames[f] = frame
    if model is None:
        detail = "; ".join(captured.lines) or printable(str(error))
        if mimics:  # a coupling Pinocchio cannot model: say which joints are coupled
            detail += f"; mimic joints: {', '.join(printable(m) for m in mimics)}"
        raise InputError(f"{name}: not a valid URDF model ({detail[:300]})")
    if model.njoints <= 1:
        raise InputError(f"{name}: the URDF has no movable joints (a hand needs at least one)")
    _narrow_to_mimics(model, mimics, name)
    return model, {n: m for n, (m, _, _) in mimics.items()}


class _captured_stderr:
    """Capture what native code writes to file descriptor 2 (urdfdom's ``Error:`` lines):
    the package's one redirection of fd 2 (nothing is captured without an fd 2).

    ``lines``: the messages, without urdfdom's "at line N in file.cpp" locations.
    """

    def __init__(self) -> None:
        self.lines: list[str] = []
        self._saved: int | None = None

    def __enter__(self):
        sys.stderr.flush()
        try:
            self._saved = os.dup(2)
        except OSError:  # no file descriptor 2: nothing to capture
            return self
        self._file = tempfile.TemporaryFile()
        os.dup2(self._file.fileno(), 2)
        return self

    def __exit__(self, *exc):
        if self._saved is None:
            return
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
        mimic: the coupled joints that follow an independent one, by name (not in q).
        locked_joints: joints fixed at a value [rad or m] (not in q; see :meth:`locked`).
    """

    def __init__(self, model: pin.Model, name: str, urdf_path: Path,
                 mimic: Mapping[str, Mimic] | None = None,
                 locked_joints: Mapping[str, float] | None = None, file_format: str = "urdf"):
        self.model = model
        self.name = name
        self.urdf_path = Path(urdf_path)
        self.file_format = file_format
        self.mimic: dict[str, Mimic] = {n: m for n, m in (mimic or {}).items()
                                        if model.existJointName(n)}
        self.locked_joints: dict[str, float] = dict(locked_joints or {})
        self._reduced: dict[tuple, Hand] = {}
        self._unlocked: Hand = self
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
    def unlocked(self) -> Hand:
        """The hand without locked joints (``self`` when none are locked)."""
        return self._unlocked

    def fixed_joint_values(self, q: ArrayLike) -> dict[str, float]:
        """Positions [rad or m] at q (nq,) of the URDF joints not in q: the locked joints
        and every mimic joint (q_m = k q_p + c, its primary in q or locked)."""
        q = self.check_configuration(q)
        values = dict(self.locked_joints)
        for name in self.joint_names:
            if name in self._joint_q:
                values[name] = float(q[self._joint_q[name]])
        fixed = dict(self.locked_joints)
        for m in self._unlocked.mimic.values():
            if m.primary in values:
                fixed[m.joint] = m.multiplier * values[m.primary] + m.offset
        return fixed

    @functools.cached_property
    def palm_joint(self) -> int:
        """Pinocchio id of the joint that carries the palm: the deepest common ancestor of
        the kinematic tree's leaves (0, the root, for a bare hand; the wrist joint for a
        hand at the end of a forearm or an arm, as in the Shadow hand's URDF)."""
        model = self.model
        has_child = {int(model.parents[j]) for j in range(1, model.njoints)}
        common: list[int] | None = None
        for leaf in (j for j in range(1, model.njoints) if j not in has_child):
            path, j = [], leaf
            while j != 0:
                path.append(j)
                j = int(model.parents[j])
            path = [0, *reversed(path)]  # root → leaf
            if common is None:
                common = path
            else:
                n = 0
                while n < min(len(common), len(path)) and common[n] == path[n]:
                    n += 1
                common = common[:n]
        if not common:
            return 0
        # a single chain (an arm) has its leaf as the common ancestor: no palm above it
        return common[-1] if len(common) > 1 and common[-1] in has_child else 0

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

    def configuration(self, angles: Mapping[str, float] | None = None,
                      field: str = "configuration") -> np.ndarray:
        """q (nq,): the neutral configuration with the named 1-dof joints set [rad or m].

        Raises :class:`UnknownNameError` for a joint name the hand does not have and
        :class:`InputError` for a value outside the joint's position limits.
        ``field`` names the mapping in the messages.
        """
        if angles is not None and not isinstance(angles, Mapping):
            raise InputError(f"{field}: must be a mapping joint name: value "
                             f"(got {quote(angles)})")
        angles = dict(angles or {})
        v = np.zeros(self.nv)
        direct: dict[int, float] = {}
        for jname, value in angles.items():
            if jname in self.mimic:
                raise InputError(f"{field}.{jname}: a mimic joint ({self.mimic[jname].describe()}"
                                 f" in the URDF); set {self.mimic[jname].primary} instead")
            if jname in self.locked_joints:
                raise InputError(f"{field}.{jname}: locked at {self.locked_joints[jname]:g} "
                                 "by locked_joints; change it there")
            if jname not in self._joint_v:
                raise UnknownNameError("joint", jname, list(self._joint_v))
            value = check_real(f"{field}.{jname}", value)
            if jname in self._joint_q:
                iq = self._joint_q[jname]
                lo, hi = self.lower[iq], self.upper[iq]
                if not lo - 1e-12 <= value <= hi + 1e-12:
                    raise InputError(f"{field}.{jname}: {value:g} is outside the joint "
                                     f"limits [{lo:g}, {hi:g}]")
                direct[iq] = value
            else:
                v[self._joint_v[jname]] = value
        q = np.array(pin.integrate(self.model, self.neutral(), v), dtype=float)
        for iq, value in direct.items():
            q[iq] = value
        return q

    def locked(self, values: Mapping[str, float] | None,
               field: str = "locked_joints") -> Hand:
        """This hand with the named 1-dof joints fixed at values [rad or m]; ``self`` if none.

        The reduced model (``pinocchio.buildReducedModel`` at the neutral configuration
        with the values set) turns them into fixed joints: q, v and the Jacobian lose
        their coordinates, the frames and collision geometry stay where they were. A
        locked primary joint takes its mimic joints with it. Reduced hands are cached per
        set of values. Raises :class:`UnknownNameError` (closest names) for a joint the
        hand does not have and :class:`InputError` for a value outside its limits.
        """
        values = dict(values or {})
        base = self._unlocked
        if values == self.locked_joints:
            return self
        if not values:
            return base
        key = tuple(sorted(values.items()))
        with _cache_lock:
            cached = base._reduced.get(key)
        if cached is not None:
            return cached
        q = base.configuration(values, field=field)
        ids = [base.model.getJointId(n) for n in values]
        ids += [base.model.getJointId(m.joint) for m in base.mimic.values()
                if m.primary in values]  # (Pinocchio cannot keep a mimic of a fixed joint)
        model = pin.buildReducedModel(base.model, sorted(set(ids)), q)
        hand = Hand(model, base.name, base.urdf_path, base.mimic, values, base.file_format)
        hand._unlocked = base
        with _cache_lock:
            hand = base._reduced.setdefault(key, hand)
        return hand

    def geometry(self, kind: str = "collision") -> pin.GeometryModel:
        """A new ``pinocchio.GeometryModel`` of the hand's ``collision`` or ``visual``
        geometry: a URDF's with its mesh files resolved by
        :func:`grasp_planner.robot.mesh_paths.resolved_urdf` (one InputError line for a mesh not
        found), an MJCF's by Pinocchio's MJCF parser (MuJoCo's ``meshdir`` rules)."""
        import coal  # noqa: F401  (coal's types must be registered before building)

        from grasp_planner.robot.mesh_paths import resolved_urdf

        kinds = {"collision": pin.GeometryType.COLLISION, "visual": pin.GeometryType.VISUAL}
        path = self.urdf_path
        text = None if self.file_format == "mjcf" else resolved_urdf(
            path, read_input(path, "URDF file", MAX_URDF_FILE), (kind,))
        try:
            if text is None:
                return pin.buildGeomFromMJCF(self.model, str(path), kinds[kind])
            return pin.buildGeomFromUrdfString(self.model, text, kinds[kind])
        except (ValueError, RuntimeError) as exc:
            raise InputError(f"{printable(str(path))}: cannot read the {kind} geometry "
                             f"({printable(str(exc))[:200]})") from None

    def effort_problems(self, largest: float = 50.0) -> tuple[list[str], list[str]]:
        """(joints whose URDF effort limit exceeds ``largest`` [N·m or N], joints with none).

        A hand's joints are rated at a few N·m; a limit of 1000 N·m (the Schunk SVH's
        URDF) is a placeholder, and with ``joint_torque: urdf`` it never binds. Prismatic
        joints (a gripper's jaws) are rated in N, 100 N for the Franka hand's: not judged.
        """
        large = [n for n, e in zip(self.joint_names, self.effort, strict=True)
                 if np.isfinite(e) and e > largest and not self.is_prismatic(n)]
        missing = [n for n, e in zip(self.joint_names, self.effort, strict=True)
                   if not np.isfinite(e)]
        return large, missing

    def is_prismatic(self, name: str) -> bool:
        """Whether joint ``name`` slides (its effort limit is a force [N]): a prismatic
        joint, or the mimic of one."""
        mimic = self.mimic.get(name)
        if mimic is not None:
            name = mimic.primary
        if not self.model.existJointName(name):
            return False
        joint = self.model.joints[self.model.getJointId(name)]
        return joint.shortname() in ("JointModelPX", "JointModelPY", "JointModelPZ",
                                     "JointModelPrismaticUnaligned")

    def check_configuration(self, q: Any) -> np.ndarray:
        """q as a float array (nq,); InputError if the shape is wrong or q is not finite."""
        q = check_array("q", q, finite=False)
        if q.shape != (self.nq,):
            raise InputError(f"q: expected shape ({self.nq},) for {self.name}, got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise InputError("q: must be finite")
        return q

    def named_configuration(self, q: Any) -> dict[str, float]:
        """The 1-dof joints of q (nq,) by name [rad or m]: the inverse of
        :meth:`configuration`, so ``configuration(named_configuration(q))`` is q.

        A joint with one position coordinate gives it; an unbounded revolute joint (cos, sin
        in q) gives its angle, from ``pin.difference`` to the neutral configuration (the
        way :meth:`configuration` sets it). Multi-dof joints, mimic and locked joints (not
        settable by name) are left out.
        """
        q = self.check_configuration(q)
        v = pin.difference(self.model, self.neutral(), q)
        return {name: float(q[self._joint_q[name]]) if name in self._joint_q
                else float(v[self._joint_v[name]])
                for name in self.joint_names if name in self._joint_v}

    def __repr__(self) -> str:
        locked = f", {len(self.locked_joints)} locked" if self.locked_joints else ""
        return (f"<Hand {self.name!r}: nq={self.nq}, nv={self.nv}, "
                f"{len(self.frame_names)} frames{locked}>")


_cache: dict[tuple[str, str, int, int], Hand] = {}
_cache_lock = threading.Lock()


def load_hand(robot: Hand | str | os.PathLike, *, cache: bool = True) -> Hand:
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
    model, mimic, file_format = _parse_hand(path)
    hand = Hand(model, name, path, mimic, file_format=file_format)
    if cache:
        with _cache_lock:
            _cache[key] = hand
    return hand


__all__ = ["Hand", "Mimic", "known_robots", "load_hand", "resolve_robot"]
