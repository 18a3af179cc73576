"""kinematics.build_grasp: J, G, conventions, checks and the shipped examples."""

from __future__ import annotations

import math
import threading
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import linprog

from grasp_planner.analysis.kinematics import SURFACE_TOLERANCE, build_grasp, resolve
from grasp_planner.errors import InputError
from grasp_planner.io.object_file import Scene, load_scene
from grasp_planner.mechanics.grasp import Grasp
from grasp_planner.robot.hand import load_hand

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
# the generated examples, whose fingertips are spheres (robots/panda_bar.yaml's flat pads
# are checked by tests/analysis/test_gripper.py)
SHIPPED = sorted(p for p in ROBOTS.glob("*.yaml") if "GENERATED" in p.read_text())

# A drawable two-finger pinch: the left finger slides along +x and rolls about x,
# the right finger slides along -x; a 60 x 40 x 40 mm box sits at the origin.
PINCH_URDF = """<robot name="pinch">
  <link name="base"/>
  <link name="left_slider"><inertial><mass value="0.01"/>
    <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>
  <link name="left_finger"><inertial><mass value="0.01"/>
    <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>
  <link name="right_finger"><inertial><mass value="0.01"/>
    <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>
  <joint name="left_slide" type="prismatic"><parent link="base"/><child link="left_slider"/>
    <origin xyz="-0.05 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.02" upper="0.04" effort="10" velocity="1"/></joint>
  <joint name="left_roll" type="revolute"><parent link="left_slider"/><child link="left_finger"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="0.5" velocity="1"/></joint>
  <joint name="right_slide" type="prismatic"><parent link="base"/><child link="right_finger"/>
    <origin xyz="0.05 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-0.02" upper="0.04" effort="10" velocity="1"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def pinch_urdf(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("pinch") / "pinch.urdf"
    path.write_text(PINCH_URDF)
    return path


def pinch_scene(urdf: Path, **contact_changes) -> dict:
    left = {"frame": "left_finger", "offset": [0.02, 0.01, 0.0]}  # at (-0.03, 0.01, 0)
    left.update(contact_changes)
    return {
        "robot": str(urdf),
        "object": {"mass": 0.1, "pose": {"position": [0, 0, 0]},
                   "shape": {"box": {"size": [0.06, 0.04, 0.04]}}},
        "contacts": [left, {"frame": "right_finger", "offset": [-0.02, 0.0, 0.0]}],
    }


def test_pinch_grasp_matrix_by_hand(pinch_urdf):
    grasp = build_grasp(None, Scene.from_dict(pinch_scene(pinch_urdf)))
    left, right = grasp.contacts
    # left: n = +x, t1 = y, t2 = z; right: n = -x, t1 = y, t2 = n × t1 = -z
    np.testing.assert_allclose(left.rotation, np.column_stack([[0, 1, 0], [0, 0, 1], [1, 0, 0]]))
    np.testing.assert_allclose(right.rotation, np.column_stack([[0, 1, 0], [0, 0, -1], [-1, 0, 0]]))
    np.testing.assert_allclose(left.position, [-0.03, 0.01, 0.0], atol=1e-15)
    G = np.array([  # columns [f_l, f_m, f_n, m_n] left, then right; rows [force; moment]
        [0, 0, 1, 0, 0, 0, -1, 0],
        [1, 0, 0, 0, 1, 0, 0, 0],
        [0, 1, 0, 0, 0, -1, 0, 0],
        [0, 0.01, 0, 1, 0, 0, 0, -1],
        [0, 0.03, 0, 0, 0, 0.03, 0, 0],
        [-0.03, 0, -0.01, 0, 0.03, 0, 0, 0],
    ])
    np.testing.assert_allclose(grasp.G, G, atol=1e-15)
    # Squeezing with 1 N: no net force; pushing +x at a point above (y > 0) the COM
    # turns the object clockwise about z.
    squeeze = np.array([0, 0, 1, 0, 0, 0, 1, 0.0])
    np.testing.assert_allclose(grasp.G @ squeeze, [0, 0, 0, 0, 0, -0.01], atol=1e-15)
    np.testing.assert_allclose(grasp.w_ext, [0, 0, -0.981, 0, 0, 0])


def test_pinch_jacobian_by_hand(pinch_urdf):
    grasp = build_grasp(None, Scene.from_dict(pinch_scene(pinch_urdf)))
    assert grasp.joint_names == ["left_slide", "left_roll", "right_slide"]
    J = np.array([  # columns: left_slide, left_roll, right_slide
        [0, 0, 0],  # left f_l (y): nothing moves the point along y
        [0, 0.01, 0],  # left f_m (z): rolling about x moves a point at y = 0.01 along +z
        [1, 0, 0],  # left f_n (x): the slide
        [0, 1, 0],  # left m_n: the roll is about the normal
        [0, 0, 0],
        [0, 0, 0],
        [0, 0, 1],  # right f_n (-x): the slide along -x
        [0, 0, 0],
    ])
    np.testing.assert_allclose(grasp.J, J, atol=1e-15)
    # τ = Jᵀ f: the slides carry the normal forces, the roll the torsion plus the
    # moment of f_m about the roll axis.
    f = np.array([0.3, 0.5, 2.0, 0.004, 0.1, 0.2, 3.0, 0.0])
    np.testing.assert_allclose(grasp.joint_torques(f), [2.0, 0.01 * 0.5 + 0.004, 3.0])
    np.testing.assert_allclose(grasp.limits.joint_torque, [10.0, 0.5, 10.0])


def test_contact_checks(pinch_urdf):
    far = pinch_scene(pinch_urdf, offset=[0.015, 0.01, 0.0])  # 5 mm short of the face
    with pytest.raises(InputError, match=r"^<dict>: contacts\[0\]: the contact point of "
                                         r"left_finger is 5 mm outside the object surface"):
        build_grasp(None, Scene.from_dict(far))
    outward = pinch_scene(pinch_urdf, normal=[-1, 0, 0])
    with pytest.raises(InputError, match=r"contacts\[0\]\.normal: .* points out of the object"):
        build_grasp(None, Scene.from_dict(outward))
    tilted = pinch_scene(pinch_urdf, normal=[1, 1, 0])  # explicit, into the object: kept
    grasp = build_grasp(None, Scene.from_dict(tilted))
    np.testing.assert_allclose(grasp.contacts[0].normal, [2**-0.5, 2**-0.5, 0])
    no_shape = pinch_scene(pinch_urdf)
    del no_shape["object"]["shape"]
    with pytest.raises(InputError, match=r"contacts\[0\]\.normal: auto needs object\.shape"):
        build_grasp(None, Scene.from_dict(no_shape))
    no_shape["contacts"] = [{"frame": "left_finger", "offset": [0.3, 0, 0], "normal": [1, 0, 0]}]
    assert build_grasp(None, Scene.from_dict(no_shape)).m == 4  # no shape: nothing to check against


def test_limits_and_stiffness_options(pinch_urdf):
    data = pinch_scene(pinch_urdf)
    data["limits"] = {"joint_torque": "none", "max_normal_force": 5.0}
    data["stiffness"] = {"joint": {"left_roll": 0.5}}
    grasp = build_grasp(None, Scene.from_dict(data))
    assert grasp.limits.joint_torque is None and grasp.limits.max_normal == 5.0
    np.testing.assert_array_equal(grasp.joint_stiffness, [2.0, 0.5, 2.0])
    data["limits"] = {"joint_torque": 1.5}
    data["stiffness"] = {"joint": 3.0}
    grasp = build_grasp(None, Scene.from_dict(data))
    np.testing.assert_array_equal(grasp.limits.joint_torque, [1.5, 1.5, 1.5])
    np.testing.assert_array_equal(grasp.joint_stiffness, [3.0, 3.0, 3.0])


def test_hand_and_q_arguments(pinch_urdf):
    scene = Scene.from_dict(pinch_scene(pinch_urdf))
    hand = load_hand(pinch_urdf)
    grasp = build_grasp(hand, scene, q=np.array([0.0005, 0.3, 0.0]))  # 0.5 mm into the box
    assert grasp.hand is hand and grasp.robot == "pinch" and grasp.scene is scene
    np.testing.assert_allclose(grasp.contacts[0].position,
                               [-0.0295, 0.01 * math.cos(0.3), 0.01 * math.sin(0.3)], atol=1e-15)
    with pytest.raises(InputError, match=r"q: expected shape \(3,\)"):
        build_grasp(hand, scene, q=np.zeros(2))
    nameless = pinch_scene(pinch_urdf)
    del nameless["robot"]
    with pytest.raises(InputError, match="no robot given"):
        build_grasp(None, Scene.from_dict(nameless))


def test_surface_tolerance_is_an_argument(pinch_urdf):
    far = Scene.from_dict(pinch_scene(pinch_urdf, offset=[0.015, 0.01, 0.0]))  # 5 mm short
    assert SURFACE_TOLERANCE == 1e-3
    with pytest.raises(InputError, match=r"5 mm outside .* \(tolerance 1 mm\)"):
        build_grasp(None, far)
    grasp = build_grasp(None, far, surface_tolerance=6e-3)
    # the normal is still the box face's: the point is off the surface, not the frame
    np.testing.assert_allclose(grasp.contacts[0].normal, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(grasp.contacts[0].position, [-0.035, 0.01, 0.0], atol=1e-15)
    with pytest.raises(InputError, match=r"5 mm outside .* \(tolerance 4 mm\)"):
        build_grasp(None, far, surface_tolerance=4e-3)
    with pytest.raises(InputError, match="surface_tolerance: must be >= 0"):
        build_grasp(None, far, surface_tolerance=-1.0)


def test_resolve_is_the_one_place_robot_and_scene_are_found(pinch_urdf):
    data = pinch_scene(pinch_urdf)
    hand, scene = resolve(None, data)  # the file's robot, a mapping loaded into a Scene
    assert isinstance(scene, Scene) and hand is load_hand(pinch_urdf)
    assert resolve(hand, scene) == (hand, scene)  # loaded objects pass through
    assert resolve(str(pinch_urdf), scene)[0] is hand  # a path, through the hand cache
    del data["robot"]
    with pytest.raises(InputError, match=r"^<dict>: robot: no robot given"):
        resolve(None, data)
    with pytest.raises(InputError, match="no object file given"):
        resolve(hand, None)
    with pytest.raises(InputError, match=r"contacts\[1\]\.frame: unknown frame 'nope'"):
        data["contacts"][1]["frame"] = "nope"
        build_grasp(hand, data)


# ---------------------------------------------------------------- Jacobian and duality


def fd_contact_jacobian(grasp: Grasp, h: float = 1e-6) -> np.ndarray:
    """J by central differences of Pinocchio forward kinematics (points fixed on the links)."""
    hand, q0 = grasp.hand, grasp.q
    model, data = hand.model, hand.model.createData()

    def placements(q):
        pin.framesForwardKinematics(model, data, q)
        return [data.oMf[hand.frame_id(c.frame)].copy() for c in grasp.contacts]

    base = placements(q0)
    offsets = [M.actInv(c.position) for M, c in zip(base, grasp.contacts, strict=True)]
    cols = []
    for k in range(hand.nv):
        step = np.zeros(hand.nv)
        step[k] = h
        plus = placements(pin.integrate(model, q0, step))
        minus = placements(pin.integrate(model, q0, -step))
        col = []
        for i, c in enumerate(grasp.contacts):
            dp = (plus[i].act(offsets[i]) - minus[i].act(offsets[i])) / (2 * h)
            col.extend(c.rotation.T @ dp)
            if c.dim == 4:
                R0 = base[i].rotation
                dw = R0 @ (pin.log3(R0.T @ plus[i].rotation)
                           - pin.log3(R0.T @ minus[i].rotation)) / (2 * h)
                col.append(c.normal @ dw)
        cols.append(col)
    return np.array(cols).T


@pytest.mark.parametrize("file", ["allegro_sphere.yaml", "tri_hand_sphere.yaml",
                                  "allegro_cylinder.yaml"])
def test_jacobian_matches_finite_differences(file):
    grasp = build_grasp(None, load_scene(ROBOTS / file))
    assert grasp.J.shape == (grasp.m, grasp.hand.nv)
    fd = fd_contact_jacobian(grasp)
    np.testing.assert_allclose(grasp.J, fd, atol=1e-6 * max(1.0, np.abs(fd).max()))
    assert np.abs(grasp.J).max() > 0.01  # the comparison is not between zeros


@pytest.mark.parametrize("file", SHIPPED, ids=lambda p: p.name)
def test_grasp_matrix_is_dual_to_contact_velocities(file):
    grasp = build_grasp(None, load_scene(file))
    rng = np.random.default_rng(7)
    for _ in range(5):
        v, w = rng.normal(size=3), rng.normal(size=3)
        expected = []
        for c in grasp.contacts:
            expected.extend(c.rotation.T @ (v + np.cross(w, c.position - grasp.com)))
            if c.dim == 4:
                expected.append(c.normal @ w)
        np.testing.assert_allclose(grasp.G.T @ np.concatenate([v, w]), expected, atol=1e-12)


# ---------------------------------------------------------------- shipped examples


def tip_radius(urdf: Path, link: str) -> float:
    """Radius of the collision sphere of a fingertip link, read from the URDF."""
    for node in ET.parse(urdf).getroot().iter("link"):
        if node.get("name") == link:
            return float(node.find("collision/geometry/sphere").get("radius"))
    raise KeyError(link)


def holdable(grasp: Grasp, wrench=None, mu: float = 0.5, f_min: float = 1.0,
             f_max: float | None = None) -> bool:
    """LP: G f + w = 0, f_min ≤ f_n ≤ f_max, ‖f_t‖ ≤ μ f_n (inscribed octagon), m_n = 0."""
    w = grasp.w_ext if wrench is None else np.asarray(wrench, dtype=float)
    rows, bounds = [], []
    for c, s in zip(grasp.contacts, grasp.slices, strict=True):
        for k in range(8):
            row = np.zeros(grasp.m)
            row[s.start:s.start + 3] = [math.cos(k * math.pi / 4), math.sin(k * math.pi / 4),
                                        -mu * math.cos(math.pi / 8)]
            rows.append(row)
        bounds += [(None, None), (None, None), (f_min, f_max)] + [(0.0, 0.0)] * (c.dim - 3)
    result = linprog(np.zeros(grasp.m), A_ub=np.array(rows), b_ub=np.zeros(len(rows)),
                     A_eq=grasp.G, b_eq=-w, bounds=bounds, method="highs")
    return result.status == 0


def test_holdable_check_can_fail(pinch_urdf):
    # Symmetric pinch of 0.981 N: each finger carries half by friction along z, so
    # f_n ≥ 0.981 / (2 μ cos(π/8)) = 1.0618 N with the inscribed octagon.
    grasp = build_grasp(None, Scene.from_dict(pinch_scene(pinch_urdf, offset=[0.02, 0.0, 0.0])))
    assert holdable(grasp, f_max=1.07) and not holdable(grasp, f_max=1.05)
    # off-centre (y = 10 mm) without torsion, the squeeze's moment cannot be balanced
    assert not holdable(build_grasp(None, Scene.from_dict(pinch_scene(pinch_urdf))))


@pytest.mark.parametrize("file", SHIPPED, ids=lambda p: p.name)
def test_shipped_fingertips_touch_the_object(file):
    scene = load_scene(file)
    grasp = build_grasp(None, scene)
    hand = grasp.hand
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, grasp.q)
    assert np.all(grasp.q >= hand.lower) and np.all(grasp.q <= hand.upper)
    for c in grasp.contacts:
        centre = data.oMf[hand.frame_id(c.frame)].translation
        radius = tip_radius(hand.urdf_path, c.frame)
        # contact point on the object surface and on the fingertip sphere
        assert abs(float(scene.object.signed_distance(c.position))) <= 1e-4
        assert np.linalg.norm(c.position - centre) == pytest.approx(radius, abs=1e-6)
        # the fingertip's normal, the object's inward normal and the contact normal agree
        finger_normal = (c.position - centre) / np.linalg.norm(c.position - centre)
        inward = -scene.object.outward_normal(c.position)
        assert finger_normal @ inward > math.cos(1e-3)
        assert c.normal @ inward > math.cos(1e-3)
        # the fingertip sphere touches without entering the object
        assert float(scene.object.signed_distance(centre)) == pytest.approx(radius, abs=1e-4)
    # no joint of the hand is inside (or within 5 mm of) the object
    joints = np.array([data.oMi[j].translation for j in range(1, hand.model.njoints)])
    assert scene.object.signed_distance(joints).min() > 0.005


@pytest.mark.parametrize("file", SHIPPED, ids=lambda p: p.name)
def test_shipped_grasps_are_holdable_and_in_force_closure(file):
    grasp = build_grasp(None, load_scene(file))
    assert holdable(grasp, f_max=20.0)
    for k in range(6):  # the cones reach ±e_k for every wrench axis: force closure
        for sign in (1.0, -1.0):
            assert holdable(grasp, wrench=sign * np.eye(6)[k], f_min=0.0)


def test_allegro_sphere_sections():
    grasp = build_grasp(None, load_scene(ROBOTS / "allegro_sphere.yaml"))
    assert len(grasp.contacts) == 4 and grasp.dims == [4, 4, 4, 4]
    assert grasp.contacts[3].frame == "link_15.0_tip"
    thumb = [grasp.joint_names.index(f"joint_{k}.0") for k in (12, 13, 14, 15)]
    expected = np.full(16, 2.0)
    expected[thumb] = 4.0
    np.testing.assert_array_equal(grasp.joint_stiffness, expected)
    np.testing.assert_array_equal(grasp.limits.joint_torque, np.full(16, 15.0))
    assert (grasp.limits.min_normal, grasp.limits.max_normal) == (0.5, 15.0)
    # gravity on 0.12 kg plus the file's sideways push (0.5 N along x) and twist (0.03 N·m about z)
    np.testing.assert_allclose(grasp.w_ext, [0.5, 0, -0.12 * 9.81, 0, 0, 0.03])
    np.testing.assert_allclose(grasp.com, grasp.scene.object.pose.position)


def test_grasps_from_several_threads_agree():
    scene = load_scene(ROBOTS / "allegro_sphere.yaml")
    reference = build_grasp(None, scene).J
    results = []

    def build():
        for _ in range(20):
            results.append(build_grasp(None, scene).J)

    threads = [threading.Thread(target=build) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 80
    for J in results:
        np.testing.assert_array_equal(J, reference)
