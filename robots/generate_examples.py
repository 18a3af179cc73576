"""Generate the example object files of robots/ (run: ``python robots/generate_examples.py``).

For each example, the joint angles q and the object pose are found by weighted
least squares (scipy.optimize.least_squares, q inside the joint limits) so that
every contact fingertip *touches* the object:

- the fingertip sphere (centre c = the tip frame, radius r) is tangent to the
  object: φ(c) = r, with φ the object's signed distance;
- the contact point is on the fingertip pad: the direction from c to the object,
  u = −ν (ν the object's outward normal), makes less than ``PAD_CONE`` with the pad
  axis of the tip frame;
- on a box or a cylinder the contact point stays ``FACE_MARGIN`` inside a face;
- no other point of the hand enters the object (points along every finger link
  keep ``clearance`` from it; the palm keeps 3 mm);
- q stays near a hand-picked grasp posture, 0.15 rad inside the joint limits where it
  can, and the object near a target position (its orientation is fixed);
- the thumb's normal opposes the sum of the fingers' normals (Allegro), or the normals
  have a chosen upward component (tri_hand).

A final Newton projection makes φ(c) = r hold to ~1e-12 m; the contact offset in
the tip frame is then r·u, so the contact point c + r·u lies on the object surface
and the fingertip's normal there is the object's inward normal. The script then
reloads every file it wrote and checks it: contact points on the surface
(1e-4 m), normals agreeing, and the grasp holdable (a linear program: G f + w_ext = 0
with f_n ≥ 1 N, |f_t| ≤ 0.5 f_n on an inscribed octagon, no torsion) and in force
closure (the same cones reach ±e_k for every wrench axis k).

Deterministic: no random numbers; running it again rewrites the same files.
"""

from __future__ import annotations

import copy
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from grasp_planner.analysis import closure  # noqa: E402
from grasp_planner.analysis.kinematics import build_grasp  # noqa: E402
from grasp_planner.geometry.shapes import Box, Cylinder, Shape, Sphere  # noqa: E402
from grasp_planner.io.object_file import load_scene  # noqa: E402
from grasp_planner.mechanics.grasp import Grasp  # noqa: E402
from grasp_planner.robot.hand import Hand, load_hand  # noqa: E402

PAD_CONE = math.radians(50.0)  # largest angle between the contact direction and the pad axis
FACE_MARGIN = 0.008  # [m] distance of a contact point from a face's edges
PALM_CLEARANCE = 0.003  # [m]
TIP_GAP = 0.004  # [m] between two fingertip spheres
COMFORT = 0.15  # [rad] joints are pushed this far inside their limits
PAD_PULL = 0.03  # weight pulling the contact direction onto the pad axis
OPPOSITION = 0.3  # weight pulling the thumb's normal against the fingers' ones


@dataclass
class Example:
    """One object file to generate."""

    file: str
    robot: str  # as written in the YAML (a name or a path relative to robots/)
    title: str
    name: str  # object name
    shape: Shape
    mass: float
    tips: list[str]
    tip_radius: float  # [m] fingertip sphere radius (the URDF's collision sphere)
    pad_axis: tuple[float, float, float]  # pad direction in the tip frame
    posture: dict[str, float]  # initial guess and regularisation target for q [rad]
    target_position: tuple[float, float, float]  # object position target (hand frame) [m]
    target_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    clearance: float = 0.010  # [m] link axis points to object surface
    palm_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    contact: dict = field(default_factory=dict)  # model / friction / patch of every contact
    explicit_normals: bool = False
    thumb: str | None = None  # its inward normal should oppose the sum of the others'
    normal_z: float | None = None  # target z component of the inward normals (hand frame)
    extra: dict = field(default_factory=dict)  # limits / stiffness / disturbances sections
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)


def _box_surface_points(center, size, n: int = 7) -> np.ndarray:
    """A grid of points on the surface of an axis-aligned box (palm collision boxes)."""
    center, half = np.asarray(center), np.asarray(size) / 2.0
    g = np.linspace(-1.0, 1.0, n)
    points = []
    for axis in range(3):
        a, b = [k for k in range(3) if k != axis]
        for sign in (-1.0, 1.0):
            for u in g:
                for v in g:
                    p = np.zeros(3)
                    p[axis], p[a], p[b] = sign, u, v
                    points.append(center + p * half)
    return np.array(points)


def _disc_points(radius: float, z: float, n: int = 9) -> np.ndarray:
    g = np.linspace(-radius, radius, n)
    return np.array([(x, y, z) for x in g for y in g if x * x + y * y <= radius * radius])


ALLEGRO_PALM = _box_surface_points((-0.0093, 0.0, -0.0475), (0.0408, 0.1130, 0.095))
TRI_PALM = _disc_points(0.045, 0.0)
ALLEGRO_PATCH = {"fingertip_radius": 0.012, "modulus": 2.0e6, "poisson": 0.5}

EXAMPLES = [
    Example(
        file="allegro_sphere.yaml", name="ball", robot="allegro_right_hand",
        title="Allegro right hand, four soft fingertips (thumb opposing) on a 90 mm ball",
        shape=Sphere(0.045), mass=0.12,
        tips=["link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip"],
        tip_radius=0.012, pad_axis=(1.0, 0.0, 0.0), thumb="link_15.0_tip",
        posture={"joint_1.0": 0.6, "joint_2.0": 0.6, "joint_3.0": 0.4,
                 "joint_5.0": 0.6, "joint_6.0": 0.6, "joint_7.0": 0.4,
                 "joint_9.0": 0.6, "joint_10.0": 0.6, "joint_11.0": 0.4,
                 "joint_12.0": 1.2, "joint_13.0": 0.5, "joint_14.0": 0.5, "joint_15.0": 0.5},
        target_position=(0.1, 0.0, 0.02), palm_points=ALLEGRO_PALM,
        contact={"model": "soft", "friction": {"mu": 0.8}, "patch": ALLEGRO_PATCH},
        extra={
            # A sideways push and a twist about the vertical: shear and torsion both matter.
            "external_wrench": [0.5, 0.0, 0.0, 0.0, 0.0, 0.03],
            "limits": {"max_normal_force": 15.0, "min_normal_force": 0.5, "joint_torque": "urdf"},
            # No stiffness.pad: the pads' stiffness follows from the Hertz patch above.
            "stiffness": {"joint": {"joint_12.0": 4.0, "joint_13.0": 4.0, "joint_14.0": 4.0,
                                    "joint_15.0": 4.0}},
            "disturbances": {"force": 1.0, "torque": 0.05, "samples": 10000, "seed": 0},
        },
    ),
    Example(
        file="allegro_box.yaml", name="box", robot="allegro_right_hand",
        title="Allegro right hand: index, middle and thumb (very soft pads) on a box",
        shape=Box((0.05, 0.08, 0.05)), mass=0.08,
        tips=["link_3.0_tip", "link_7.0_tip", "link_15.0_tip"],
        tip_radius=0.012, pad_axis=(1.0, 0.0, 0.0), thumb="link_15.0_tip",
        posture={"joint_1.0": 0.7, "joint_2.0": 0.5, "joint_3.0": 0.3,
                 "joint_5.0": 0.7, "joint_6.0": 0.5, "joint_7.0": 0.3,
                 "joint_9.0": 0.2, "joint_10.0": 0.2, "joint_11.0": 0.2,
                 "joint_12.0": 1.2, "joint_13.0": 0.5, "joint_14.0": 0.5, "joint_15.0": 0.5},
        target_position=(0.09, 0.02, 0.02), palm_points=ALLEGRO_PALM,
        contact={"model": "very_soft", "friction": {"mu": 0.6}, "patch": {"radius": 0.006}},
    ),
    Example(
        file="allegro_cylinder.yaml", name="cylinder", robot="allegro_right_hand",
        title="Allegro right hand, three fingers and the thumb around a 50 mm cylinder "
              "(elastomer power-law friction)",
        shape=Cylinder(0.025, 0.14), mass=0.1,
        tips=["link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip"],
        tip_radius=0.012, pad_axis=(1.0, 0.0, 0.0), thumb="link_15.0_tip",
        posture={"joint_1.0": 0.7, "joint_2.0": 0.6, "joint_3.0": 0.4,
                 "joint_5.0": 0.7, "joint_6.0": 0.6, "joint_7.0": 0.4,
                 "joint_9.0": 0.7, "joint_10.0": 0.6, "joint_11.0": 0.4,
                 "joint_12.0": 1.2, "joint_13.0": 0.5, "joint_14.0": 0.5, "joint_15.0": 0.5},
        target_position=(0.09, 0.0, 0.02), target_rpy=(math.pi / 2, 0.0, 0.0),
        palm_points=ALLEGRO_PALM,
        contact={"model": "soft", "friction": {"law": "power", "coefficient": 60.0,
                                               "exponent": 0.667},
                 "patch": ALLEGRO_PATCH},
    ),
    Example(
        file="tri_hand_sphere.yaml", name="ball", robot="tri_hand.urdf",
        title="tri_hand (robots/tri_hand.urdf): three point contacts below the equator "
              "of a 60 mm ball",
        shape=Sphere(0.03), mass=0.06,
        tips=["f1_tip", "f2_tip", "f3_tip"], tip_radius=0.01, pad_axis=(-0.7, 0.0, 0.7),
        posture={f"f{k}_{j}": v for k in (1, 2, 3) for j, v in (("mcp", -0.1), ("pip", 0.9))},
        target_position=(0.0, 0.0, 0.115), clearance=0.009, palm_points=TRI_PALM,
        contact={"model": "point", "friction": {"mu": 0.7}}, explicit_normals=True,
        normal_z=0.25,
    ),
]


class Problem:
    """Least-squares residuals of one example over x = [q, object position] (fixed orientation)."""

    def __init__(self, ex: Example, hand: Hand):
        self.ex, self.hand = ex, hand
        model = hand.model
        self.tip_ids = [hand.frame_id(t) for t in ex.tips]
        self.tip_joints = {model.frames[f].parentJoint for f in self.tip_ids}
        self.all_tips = [i for i, f in enumerate(model.frames) if f.name.endswith("tip")
                         and f.type == pin.FrameType.BODY]
        self.R0 = Rotation.from_euler("xyz", ex.target_rpy).as_matrix()  # = Rz Ry Rx
        self.q0 = hand.configuration(ex.posture)
        self.nq = hand.nq
        self.pad = np.asarray(ex.pad_axis) / np.linalg.norm(ex.pad_axis)

    def unpack(self, x):
        return x[:self.nq], x[self.nq:self.nq + 3], self.R0

    def sdf(self, points, t, R):
        return self.ex.shape.signed_distance((np.asarray(points) - t) @ R)

    def kinematics(self, q):
        model, data = self.hand.model, self.hand.data
        pin.framesForwardKinematics(model, data, q)
        return data

    def touch(self, x):
        """φ(c_i) − r for the contact tips (the equations the final projection solves)."""
        q, t, R = self.unpack(x)
        data = self.kinematics(q)
        centres = np.array([data.oMf[f].translation for f in self.tip_ids])
        return self.sdf(centres, t, R) - self.ex.tip_radius

    def link_points(self, data):
        """Points on the axes of the finger links (hand frame) that must keep clearance."""
        model, points = self.hand.model, []
        for j in range(1, model.njoints):
            parent = model.parents[j]
            if parent == 0:
                continue
            a, b = data.oMi[parent].translation, data.oMi[j].translation
            points += [a + s * (b - a) for s in np.linspace(0.0, 1.0, 5)]
        for f in self.all_tips:
            joint = model.frames[f].parentJoint
            a, b = data.oMi[joint].translation, data.oMf[f].translation
            reach = 0.5 if joint in self.tip_joints else 1.0
            points += [a + s * (b - a) for s in np.linspace(0.0, reach, 5)]
        return np.array(points)

    def residuals(self, x):
        ex = self.ex
        q, t, R = self.unpack(x)
        data = self.kinematics(q)
        res = [100.0 * self.touch(x)]
        for f in self.tip_ids:
            centre, rot = data.oMf[f].translation, data.oMf[f].rotation
            local = (centre - t) @ R
            nu = R @ ex.shape.outward_normal(local)
            u = rot.T @ -nu  # contact direction in the tip frame
            res.append([5.0 * max(0.0, math.cos(PAD_CONE) - float(u @ self.pad))])
            res.append(PAD_PULL * (u - self.pad))
            contact = local - ex.tip_radius * ex.shape.outward_normal(local)
            res.append(20.0 * _face_violation(ex.shape, contact))
        if ex.thumb is not None:
            normals = {f: -R @ ex.shape.outward_normal((data.oMf[f].translation - t) @ R)
                       for f in self.tip_ids}
            thumb = self.hand.frame_id(ex.thumb)
            others = sum(n for f, n in normals.items() if f != thumb)
            res.append(OPPOSITION * (others + (len(normals) - 1) * normals[thumb]))
        if ex.normal_z is not None:
            res.append([1.0 * (-(R @ ex.shape.outward_normal((data.oMf[f].translation - t) @ R))[2]
                               - ex.normal_z) for f in self.tip_ids])
        res.append(30.0 * np.clip(ex.clearance - self.sdf(self.link_points(data), t, R), 0, None))
        tips = np.array([data.oMf[f].translation for f in self.all_tips])
        gaps = np.linalg.norm(tips[:, None] - tips[None], axis=-1)[np.triu_indices(len(tips), 1)]
        res.append(30.0 * np.clip(2.0 * ex.tip_radius + TIP_GAP - gaps, 0.0, None))
        if len(ex.palm_points):
            res.append(30.0 * np.clip(PALM_CLEARANCE - self.sdf(ex.palm_points, t, R), 0, None))
        res.append(0.05 * (q - self.q0))
        lo, hi = self.hand.lower + COMFORT, self.hand.upper - COMFORT
        res.append(1.0 * (np.clip(lo - q, 0.0, None) + np.clip(q - hi, 0.0, None)))
        res.append(1.0 * (t - np.asarray(ex.target_position)))
        return np.concatenate([np.atleast_1d(np.asarray(r, dtype=float)) for r in res])


def _face_violation(shape: Shape, p) -> np.ndarray:
    """How far a surface point (object frame) is closer than FACE_MARGIN to an edge."""
    if isinstance(shape, Box):
        half = np.asarray(shape.size) / 2.0
        face = int(np.argmax(np.abs(p) - half))
        others = [k for k in range(3) if k != face]
        return np.clip(np.abs(p[others]) - (half[others] - FACE_MARGIN), 0.0, None)
    if isinstance(shape, Cylinder):
        return np.array([max(0.0, abs(p[2]) - (shape.length / 2.0 - FACE_MARGIN))])
    return np.zeros(1)


def solve(ex: Example, hand: Hand) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, object position, object rotation) of an example."""
    prob = Problem(ex, hand)
    margin = 0.02  # [rad] keep q strictly inside the joint limits
    lo = np.concatenate([hand.lower + margin, np.full(3, -np.inf)])
    hi = np.concatenate([hand.upper - margin, np.full(3, np.inf)])
    x0 = np.concatenate([np.clip(prob.q0, lo[:prob.nq], hi[:prob.nq]), ex.target_position])
    sol = least_squares(prob.residuals, x0, bounds=(lo, hi), x_scale="jac", xtol=1e-10,
                        ftol=1e-10, gtol=1e-10, max_nfev=400)
    x = sol.x
    # Newton projection onto the touch equations over q alone (minimum-norm steps).
    for _ in range(20):
        r = prob.touch(x)
        if np.max(np.abs(r)) < 1e-13:
            break
        jac = np.empty((len(r), prob.nq))
        for k in range(prob.nq):
            dx = np.zeros_like(x)
            dx[k] = 1e-7
            jac[:, k] = (prob.touch(x + dx) - prob.touch(x - dx)) / 2e-7
        x[:prob.nq] -= np.linalg.lstsq(jac, r, rcond=None)[0]
    q, t, R = prob.unpack(x)
    if np.any(q < hand.lower) or np.any(q > hand.upper):
        raise RuntimeError(f"{ex.file}: q left the joint limits")
    print(f"{ex.file}: cost {sol.cost:.3g}, touch residual {np.max(np.abs(prob.touch(x))):.2g} m")
    return q, t, R


def _rounded(values, digits: int) -> list[float]:
    return [round(float(v), digits) + 0.0 for v in values]


def write(ex: Example, hand: Hand, q, t, R) -> Path:
    """Write the YAML of an example at (q, t, R); returns its path.

    q, the position and the rpy angles are rounded first (1e-6 rad, 1e-7 m) and the
    offsets and normals computed at the rounded values, so the file is self-consistent.
    """
    q = np.array(_rounded(q, 6))
    t = np.array(_rounded(t, 7))
    rpy = _rounded(Rotation.from_matrix(R).as_euler("xyz"), 6)  # R = Rz(y) Ry(p) Rx(r)
    R = Rotation.from_euler("xyz", rpy).as_matrix()
    data = hand.data
    pin.framesForwardKinematics(hand.model, data, q)
    contacts = []
    for tip in ex.tips:
        placement = data.oMf[hand.frame_id(tip)]
        centre, rot = placement.translation, placement.rotation
        nu = R @ ex.shape.outward_normal((centre - t) @ R)
        entry: dict = {"frame": tip, "offset": _rounded(rot.T @ (-ex.tip_radius * nu), 9)}
        entry["normal"] = _rounded(-nu, 9) if ex.explicit_normals else "auto"
        entry.update(copy.deepcopy(ex.contact))
        contacts.append(entry)
    doc: dict = {
        "robot": ex.robot,
        "configuration": dict(zip(hand.joint_names, q.tolist(), strict=True)),
        "object": {"name": ex.name, "mass": ex.mass, "com": [0.0, 0.0, 0.0],
                   "pose": {"position": t.tolist(), "rpy": rpy},
                   "shape": {ex.shape.kind: ex.shape.params()}},
        "gravity": list(ex.gravity),
        "contacts": contacts,
    }
    doc.update(ex.extra)
    header = (f"# {ex.title}.\n"
              "# GENERATED by robots/generate_examples.py -- do not edit by hand; edit the script\n"
              "# and run it again. Fingertips touch the object at this configuration: contact\n"
              "# points on the surface, fingertip normals along the object's inward normals.\n")
    path = HERE / ex.file
    text = yaml.dump(doc, Dumper=_Dumper, sort_keys=False, width=100)
    path.write_text(header + text, encoding="utf-8")
    return path


class _Dumper(yaml.SafeDumper):
    """Block-style mappings, flow-style lists of numbers, no anchors."""

    def ignore_aliases(self, data) -> bool:
        return True


_Dumper.add_representer(list, lambda d, v: d.represent_sequence(
    "tag:yaml.org,2002:seq", v, flow_style=not any(isinstance(x, dict | list) for x in v)))


def holdable(grasp: Grasp, wrench=None, mu: float = 0.5, f_min: float = 1.0,
             f_max: float | None = 20.0) -> bool:
    """Whether some f with G f + w = 0 has f_min ≤ f_n ≤ f_max, |f_t| ≤ μ f_n, no torsion
    (the package's linear program, :func:`grasp_planner.analysis.closure.holdable`)."""
    return closure.holdable(grasp, wrench=wrench, mu=mu, f_min=f_min, f_max=f_max)


def smallest_max_force(grasp: Grasp, mu: float = 0.5, f_min: float = 1.0) -> float:
    """The smallest max_i f_n,i [N] over the forces of :func:`holdable` (bisection)."""
    lo, hi = f_min, 1000.0
    if not holdable(grasp, mu=mu, f_min=f_min, f_max=hi):
        return math.inf
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if holdable(grasp, mu=mu, f_min=f_min, f_max=mid) else (mid, hi)
    return hi


def force_closure(grasp: Grasp, mu: float = 0.5) -> bool:
    """Whether the (octagonal, torsion-free) friction cones reach ±e_k for every wrench axis."""
    return closure.force_closure(grasp, mu=mu)


def check(path: Path) -> None:
    """Reload a written file and verify contact, normals and holdability."""
    scene = load_scene(path)
    grasp = build_grasp(None, scene)
    hand = grasp.hand
    data = hand.data
    pin.framesForwardKinematics(hand.model, data, grasp.q)
    for c in grasp.contacts:
        distance = abs(float(scene.object.signed_distance(c.position)))
        centre = data.oMf[hand.frame_id(c.frame)].translation
        pad_normal = (c.position - centre) / np.linalg.norm(c.position - centre)
        angle = math.degrees(math.acos(min(1.0, float(pad_normal @ c.normal))))
        if distance > 1e-6 or angle > 1e-3:
            raise RuntimeError(f"{path.name}: {c.frame} off by {distance:.2g} m / {angle:.2g} deg")
    ok, closure = holdable(grasp), force_closure(grasp)
    if not (ok and closure):
        raise RuntimeError(f"{path.name}: holdable={ok}, force closure={closure}")
    print(f"  {path.name}: {len(grasp.contacts)} contacts on the surface, holdable "
          f"(f_n >= 1 N needs max f_n = {smallest_max_force(grasp):.2f} N at mu = 0.5), "
          "force closure")


def main() -> int:
    for ex in EXAMPLES:
        hand = load_hand(HERE / ex.robot if ex.robot.endswith(".urdf") else ex.robot)
        q, t, R = solve(ex, hand)
        check(write(ex, hand, q, t, R))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
