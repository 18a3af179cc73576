"""What ``plan-grasp`` knows without a checkout: bundled examples and the robots that are hands.

Bundled examples: the object files and ``tri_hand.urdf`` of the repository's ``robots/``
folder, with its ``search/`` files (grasps to search for) and their ``meshes/``, installed
as the package data ``grasp_planner/examples/`` (pyproject maps that package onto
``robots/``, so there is one copy of each file). A source checkout reads
``robots/`` directly. An example's name is its file stem (``allegro_sphere``).

Hands: a robot is listed as a hand when its kinematic tree has at least
:data:`MIN_FINGERS` serial branches (fingers) of at least two joints each, or is a
parallel-jaw gripper — exactly two branches (jaws) each ending in a prismatic joint (or a
mimic of one) — and every branch tip lies within :data:`MAX_SPAN` of the palm at the
neutral configuration. That keeps the Allegro hands and the Franka hand (``panda``: its
jaws ``panda_leftfinger`` and ``panda_rightfinger``) and drops arms (one branch),
quadrupeds (legs of about 0.3 m and more) and humanoids. The palm is the body of the deepest
common ancestor of the branches (:attr:`~grasp_planner.robot.hand.Hand.palm_joint`): the
root for a bare hand, the wrist for a hand on a forearm or an arm (the Shadow URDF's
fingertips are 0.41–0.44 m from its forearm root). A finger's tip frame is the body
frame of its last link farthest from that link's joint. Distances are measured from the
palm body the finger's first joint hangs on, so that a hand whose wrist and forearm
joints are locked (``locked_joints``) is still found.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from grasp_planner.errors import UnknownNameError

MIN_FINGERS = 3
MAX_SPAN = 0.25  # [m]


def examples_dir() -> Path | None:
    """The folder of bundled examples: installed package data, else the checkout's robots/."""
    here = Path(__file__).resolve().parents[1]  # the package folder
    for folder in (here / "examples", here.parent / "robots"):
        if (folder / "tri_hand.urdf").is_file():
            return folder
    return None


#: The subfolder of the bundled examples that need a grasp search (``configuration: auto``)
SEARCH_FOLDER = "search"


def bundled_examples() -> dict[str, Path]:
    """Bundled object files that give a grasp, by name (file stem), sorted."""
    folder = examples_dir()
    if folder is None:
        return {}
    return {p.stem: p for p in sorted(folder.glob("*.yaml"))}


def search_examples() -> dict[str, Path]:
    """Bundled object files of grasps to search for (the search/ folder), by name, sorted."""
    folder = examples_dir()
    if folder is None:
        return {}
    return {p.stem: p for p in sorted((folder / SEARCH_FOLDER).glob("*.yaml"))}


def find_example(name: str) -> Path:
    """The bundled object file called ``name`` (either kind); UnknownNameError with the
    closest names."""
    found = {**bundled_examples(), **search_examples()}
    if name not in found:
        err = UnknownNameError("example", name, list(found))
        err.args = (f"{name}: no such file, and {err}",)
        raise err
    return found[name]


def looks_like_name(text: str) -> bool:
    """True for a bare name (no folder, no suffix) that is not an existing file."""
    path = Path(text)
    return not path.suffix and len(path.parts) == 1 and not path.exists()


def finger_tips(hand) -> list[str]:
    """Tip frame of each finger of ``hand`` (see the module docstring); [] if not a hand."""
    import pinocchio as pin

    model = hand.model
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[model.parents[j]].append(j)
    data = model.createData()
    pin.forwardKinematics(model, data, hand.neutral())
    pin.updateFramePlacements(model, data)
    tips = []
    leaves = [j for j in range(1, model.njoints) if not children[j]]
    # a parallel-jaw gripper: two branches, each ending in a prismatic joint (its jaw)
    gripper = len(leaves) == 2 and all(_prismatic(hand, leaf) for leaf in leaves)
    for leaf in leaves:
        depth, j = 0, leaf  # joints from the leaf up to the branch point (or the root)
        while j != 0:
            depth += 1
            if len(children[model.parents[j]]) > 1:
                break
            j = model.parents[j]
        if depth < 2 and not gripper:
            return []
        origin = np.asarray(data.oMi[leaf].translation)
        frames = [f for f in range(model.nframes) if model.frames[f].parentJoint == leaf
                  and model.frames[f].type == pin.FrameType.BODY]
        if not frames:
            return []
        tip = max(frames, key=lambda f: (np.linalg.norm(data.oMf[f].translation - origin), f))
        # the palm: the body the finger's first joint hangs on (a wrist or arm locked by
        # locked_joints leaves no joint at the palm: the reduced model's root is the forearm)
        first = model.getFrameId(model.names[j], pin.FrameType.JOINT) if j else None
        palm = (data.oMf[model.frames[first].parentFrame].translation if first is not None
                else data.oMi[hand.palm_joint].translation)
        if np.linalg.norm(data.oMf[tip].translation - palm) > MAX_SPAN:
            return []
        tips.append(model.frames[tip].name)
    return tips if len(tips) >= MIN_FINGERS or gripper else []


def _prismatic(hand, joint: int) -> bool:
    """Whether joint ``joint`` (a Pinocchio id) slides: a prismatic joint or its mimic."""
    return hand.is_prismatic(hand.model.names[joint])


@functools.cache
def known_hands() -> dict[str, list[str]]:
    """Example-robot-data robots and bundled URDFs that are hands → their fingertip frames."""
    from grasp_planner.errors import GraspPlannerError
    from grasp_planner.robot.hand import known_robots, load_hand

    names: list[str | Path] = list(known_robots())
    folder = examples_dir()
    if folder is not None:
        names += sorted(folder.glob("*.urdf"))
    hands = {}
    for robot in names:
        try:
            hand = load_hand(robot)  # (it captures what urdfdom prints to fd 2)
        except GraspPlannerError:  # a URDF Pinocchio cannot read is not a hand we can plan for
            continue
        tips = finger_tips(hand)
        if tips:
            key = robot.name if isinstance(robot, Path) else robot
            hands[key] = tips
    return hands


def catalog_text(hands: bool = True, examples: bool = True) -> str:
    """The text of ``plan-grasp --list-hands`` / ``--list-examples``."""
    lines = []
    if hands:
        lines.append("hands (robot: fingertip frames):")
        lines += [f"  {name}: {', '.join(tips)}" for name, tips in known_hands().items()]
    if examples:
        folder = examples_dir()
        lines.append(f"bundled examples ({folder}):" if folder else "bundled examples: none")
        lines += [f"  {name}" for name in bundled_examples()]
        lines += [f"  {name} (with --search N)" for name in search_examples()]
    return "\n".join(lines) + "\n"


def hand_text(robot) -> str:
    """The text of ``plan-grasp --list-hands ROBOT``: the hand's file, its fingertip frames
    and the pad found on each (:func:`grasp_planner.robot.pad_geometry.find_pads`, in the
    fingertip frame). Raises the loading's InputError / UnknownNameError."""
    from grasp_planner.robot.hand import load_hand
    from grasp_planner.robot.pad_geometry import find_pads

    hand = load_hand(robot)  # it captures Pinocchio's own messages
    tips = finger_tips(hand)
    lines = [f"{hand.name} ({hand.file_format.upper()} {hand.urdf_path}): {hand.nv} joints, "
             f"{len(tips)} fingertips (frame: pad in the fingertip frame)"]
    if not tips:
        lines.append(f"  no fingers found (a hand has at least {MIN_FINGERS} branches of two "
                     f"joints, tips within {MAX_SPAN:g} m of the palm)")
    for frame, pad in find_pads(hand, tips).items():
        lines.append(f"  {frame}: " + (pad.describe() if pad is not None else
                                       "no pad found (no collision geometry facing the "
                                       "flexion of its joint)"))
    return "\n".join(lines) + "\n"


__all__ = ["MAX_SPAN", "MIN_FINGERS", "bundled_examples", "catalog_text", "examples_dir",
           "find_example", "finger_tips", "hand_text", "known_hands", "looks_like_name",
           "search_examples"]
