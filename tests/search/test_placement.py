"""Fingertip placement, collision checks, force closure, the Hertz effective radius, meshes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from grasp_planner import Grasp, build_grasp, load_hand, load_scene, place_fingertips
from grasp_planner.analysis.closure import force_closure, holdable
from grasp_planner.errors import InputError
from grasp_planner.geometry.shapes import Box, Cylinder, Sphere
from grasp_planner.io.object_file import Scene
from grasp_planner.mechanics.contact import SoftContact, on_surface
from grasp_planner.mechanics.friction import Coulomb
from grasp_planner.robot.collision import CollisionChecker
from grasp_planner.search.placement import UnreachableError
from grasp_planner.search.synthesis import document, placed_document

ROBOTS = Path(__file__).resolve().parents[2] / "robots"


@pytest.fixture(scope="module")
def hand():
    return load_hand("allegro_right_hand")


def _check_placed(hand, scene, placement, targets):
    """Residuals of a placement, measured from the object file it gives (not the solver)."""
    doc = placed_document(document(hand, scene), hand, placement.q, placement.position,
                          placement.rotation, placement.offsets)
    grasp = build_grasp(hand, Scene.from_dict(doc))
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, grasp.q)
    pose = grasp.scene.object.pose
    for c, target in zip(grasp.contacts, targets, strict=True):
        distance = abs(float(grasp.scene.object.signed_distance(c.position)))
        centre = data.oMf[hand.frame_id(c.frame)].translation  # the fingertip sphere's centre
        pad_normal = (c.position - centre) / np.linalg.norm(c.position - centre)
        angle = math.degrees(math.acos(min(1.0, float(pad_normal @ c.normal))))
        assert distance <= 1e-4 and angle <= 1.0, (c.frame, distance, angle)
        assert np.linalg.norm(pose.transform_hand_to_object(c.position) - target) <= 1e-3
        # the pad: the contact is 12 mm from the sphere's centre, within 50° of the pad axis
        assert abs(np.linalg.norm(c.position - centre) - 0.012) <= 1e-6
    assert np.all(grasp.q >= hand.lower) and np.all(grasp.q <= hand.upper)


@pytest.mark.parametrize("name", ["allegro_sphere.yaml", "allegro_box.yaml",
                                  "allegro_cylinder.yaml"])
def test_placement_reaches_targets_on_the_surface(hand, name):
    """Targets: the contact points of a shipped grasp (object frame); start elsewhere."""
    scene = load_scene(ROBOTS / name)
    grasp = build_grasp(hand, scene)
    pose = scene.object.pose
    targets = pose.transform_hand_to_object([c.position for c in grasp.contacts])
    start = (pose.position + np.array([0.006, -0.004, 0.005]), pose.rotation)
    q0 = np.clip(grasp.q + np.random.default_rng(0).uniform(-0.1, 0.1, hand.nq),
                 hand.lower, hand.upper)
    placement = place_fingertips(hand, scene, targets=targets, q0=q0, pose0=start)
    assert placement.ok
    assert float(np.max(np.abs(placement.q - grasp.q))) > 1e-3  # a solve, not the file's q
    _check_placed(hand, scene, placement, targets)


def test_unreachable_targets_give_a_clear_error(hand):
    """Antipodal points of a 0.6 m ball: no hand spans them."""
    scene = Scene.from_dict({
        "robot": "allegro_right_hand", "configuration": "auto",
        "object": {"mass": 0.1, "shape": {"sphere": {"radius": 0.3}}},
        "contacts": [{"frame": "link_3.0_tip", "offset": [0.012, 0, 0]},
                     {"frame": "link_15.0_tip", "offset": [0.012, 0, 0]}],
    }, source="big.yaml")
    with pytest.raises(UnreachableError) as info:
        place_fingertips(hand, scene, targets=[[0.3, 0, 0], [-0.3, 0, 0]])
    message = str(info.value)
    assert message.startswith("big.yaml: cannot place the fingertips on object: ")
    assert "target error" in message and "\n" not in message
    with pytest.raises(InputError, match="targets: expected shape"):
        place_fingertips(hand, scene, targets=[[0.3, 0, 0]])


def test_penetration_of_the_palm_is_measured_by_coal(hand):
    """A ball pushed 5 mm into the palm's collision box (URDF: centre x = −9.3 mm, 40.8 mm
    deep, so its +x face is at x = 11.1 mm)."""
    checker = CollisionChecker(hand, Sphere(0.02))
    face = -0.0093 + 0.0408 / 2
    q = hand.neutral()
    inside = checker.check(q, np.array([face + 0.02 - 0.005, 0.0, -0.06]), np.eye(3))
    assert "palm_link_0" in inside.object_pair
    assert inside.object_distance == pytest.approx(-0.005, abs=1e-6)
    assert checker.collides(inside)
    clear = checker.check(q, np.array([face + 0.02 + 0.003, 0.0, -0.06]), np.eye(3))
    assert clear.object_distance == pytest.approx(0.003, abs=1e-6)
    assert not checker.collides(clear)


def test_fingers_pressed_together_collide(hand):
    """Index and middle bent and turned towards each other (the Allegro's first joint turns
    the finger about its length): their links overlap (coal); the neutral hand has no
    finger–finger penetration."""
    checker = CollisionChecker(hand, Sphere(0.01))
    far = np.array([1.0, 0.0, 0.0])
    assert checker.check(hand.neutral(), far, np.eye(3)).hand_distance > 0.0
    q = hand.configuration({"joint_0.0": -0.47, "joint_4.0": 0.47, "joint_1.0": 1.0,
                            "joint_5.0": 1.0})
    hit = checker.check(q, far, np.eye(3))
    assert checker.collides(hit) and "link_" in hit.hand_pair


def test_force_closure_needs_more_than_two_point_contacts_on_a_ball():
    """Two antipodal point contacts cannot resist a twist about their axis; three at 120°
    on the equator plus one on the pole can resist anything with friction."""
    from grasp_planner.mechanics.contact import PointContact

    point = PointContact(Coulomb(0.5))
    two = Grasp.from_contacts([[0.03, 0, 0], [-0.03, 0, 0]], [[-1, 0, 0], [1, 0, 0]],
                              [point, point], com=np.zeros(3))
    assert not force_closure(two)
    angles = np.radians([0.0, 120.0, 240.0])
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros(3)], axis=1) * 0.03
    positions = np.vstack([ring, [[0, 0, 0.03], [0, 0, -0.03]]])
    normals = -positions / 0.03
    five = Grasp.from_contacts(positions, normals, [point] * 5, com=np.zeros(3),
                               w_ext=[0, 0, -1.0, 0, 0, 0])
    assert force_closure(five) and holdable(five, f_min=0.1)
    # friction so small that the ring cannot hold a sideways load with its poles
    assert not holdable(five, wrench=[5.0, 0, 0, 0, 0, 0], mu=1e-3, f_max=1.0)


def test_hertz_effective_radius_sphere_on_sphere():
    """Closed form (Johnson §4.2): a = (3 F R* / (4 E*))^(1/3), 1/R* = 1/R₁ + 1/R₂."""
    R1, R2, E, nu, F = 0.012, 0.045, 2.0e6, 0.5, 3.0
    pad = SoftContact(fingertip_radius=R1, modulus=E, poisson=nu)
    on_ball = on_surface(pad, (1 / R2, 1 / R2))
    r_star = R1 * R2 / (R1 + R2)
    assert on_ball.effective_radius == pytest.approx(r_star, rel=1e-12)
    a = (3 * F * r_star / (4 * E / (1 - nu**2))) ** (1 / 3)
    assert float(on_ball.patch_radius(F)) == pytest.approx(a, rel=1e-12)
    assert float(on_surface(pad, (0.0, 0.0)).patch_radius(F)) == pytest.approx(
        (3 * F * R1 / (4 * E / (1 - nu**2))) ** (1 / 3), rel=1e-12)  # flat: R* = R
    # a cylinder of radius 25 mm: R* = ((1/R₁ + 1/0.025)(1/R₁))^(−1/2)
    cyl = on_surface(pad, (1 / 0.025, 0.0))
    assert cyl.effective_radius == pytest.approx(1 / math.sqrt((1 / R1 + 40) / R1))


def test_grasps_on_shapes_use_the_object_curvature():
    """The shipped ball grasp: every soft contact's patch is that of R* = R₁R₂/(R₁ + R₂)."""
    grasp = build_grasp(None, ROBOTS / "allegro_sphere.yaml")
    for c in grasp.contacts:
        assert c.model.object_curvatures == pytest.approx((1 / 0.045, 1 / 0.045))
        assert c.model.effective_radius == pytest.approx(0.012 * 0.045 / 0.057)
    box = build_grasp(None, ROBOTS / "allegro_box.yaml")  # very soft, flat pads: unchanged
    assert all(not hasattr(c.model, "object_curvatures") for c in box.contacts)


def test_shape_gradients_match_finite_differences():
    rng = np.random.default_rng(1)
    for shape in (Box((0.05, 0.08, 0.03)), Cylinder(0.025, 0.14), Sphere(0.03)):
        p = rng.normal(size=(300, 3)) * 0.05
        h = 1e-7
        fd = np.stack([(shape.signed_distance(p + h * e) - shape.signed_distance(p - h * e))
                       / (2 * h) for e in np.eye(3)], axis=-1)
        assert np.max(np.linalg.norm(shape.gradient(p) - fd, axis=1)) < 1e-6


def test_mesh_box_matches_the_primitive(tmp_path):
    """A box written as an STL by trimesh: φ, ν and coal distances as the Box primitive's."""
    trimesh = pytest.importorskip("trimesh")
    pytest.importorskip("rtree")
    size = (0.05, 0.08, 0.03)
    path = tmp_path / "box.stl"
    path.write_bytes(trimesh.exchange.stl.export_stl(trimesh.creation.box(extents=size)))
    scene = Scene.from_dict({
        "configuration": "auto",
        "object": {"mass": 0.1, "shape": {"mesh": {"path": "box.stl", "scale": 2.0}}},
        "contacts": [{"frame": "link_3.0_tip", "offset": [0.012, 0, 0]}],
    }, base_dir=tmp_path)
    mesh, box = scene.object.shape, Box(tuple(2 * s for s in size))
    rng = np.random.default_rng(2)
    p = rng.uniform(-0.06, 0.06, size=(200, 3))
    np.testing.assert_allclose(mesh.signed_distance(p), box.signed_distance(p), atol=1e-6)
    outside = p[box.signed_distance(p) > 0.002]  # where the gradient is unique
    np.testing.assert_allclose(mesh.gradient(outside), box.gradient(outside), atol=1e-6)
    hand = load_hand("allegro_right_hand")
    a, b = CollisionChecker(hand, mesh), CollisionChecker(hand, box)
    where = np.array([0.06, 0.0, -0.05])
    assert a.check(hand.neutral(), where, np.eye(3)).object_distance == pytest.approx(
        b.check(hand.neutral(), where, np.eye(3)).object_distance, abs=1e-6)
    with pytest.raises(InputError, match=r"object\.shape\.mesh\.path: \S*none\.stl: mesh file "
                       "not found"):
        Scene.from_dict({"configuration": "auto",
                         "object": {"mass": 0.1, "shape": {"mesh": {"path": "none.stl"}}},
                         "contacts": [{"frame": "link_3.0_tip"}]}, base_dir=tmp_path)


def _urdf_palm_box(hand):
    """The palm's collision box (centre (3,), size (3,)) read from the URDF's XML, not
    through Pinocchio's geometry model."""
    import xml.etree.ElementTree as ET

    link = next(lk for lk in ET.parse(hand.urdf_path).getroot().iter("link")
                if lk.get("name") == "palm_link")
    collision = link.find("collision")
    centre = [float(v) for v in collision.find("origin").get("xyz").split()]
    size = [float(v) for v in collision.find("geometry/box").get("size").split()]
    return np.array(centre), np.array(size)


def test_collision_tolerance_is_one_millimetre(hand):
    """A ball 1.5 mm into the palm box (closed form: the ball's centre faces the box's +x
    face, so the depth is r − (x_c − face)) collides at the default 1 mm tolerance — the
    one the grasp search uses — and not at 2 mm; 0.5 mm deep passes at 1 mm."""
    centre, size = _urdf_palm_box(hand)
    face, radius = centre[0] + size[0] / 2, 0.02
    q = hand.neutral()
    checker = CollisionChecker(hand, Sphere(radius))
    for depth, collides in ((0.0015, True), (0.0005, False)):
        ball = np.array([face + radius - depth, centre[1], -0.06])
        assert abs(ball[2] - centre[2]) < size[2] / 2  # in front of the face
        hit = checker.check(q, ball, np.eye(3))
        assert hit.penetration == pytest.approx(depth, abs=1e-6)
        assert bool(checker.collides(hit)) is collides, depth
    loose = CollisionChecker(hand, Sphere(radius), tolerance=0.002)
    assert not loose.collides(loose.check(q, np.array([face + radius - 0.0015, centre[1],
                                                          -0.06]), np.eye(3)))


def test_placement_tolerances_are_a_tenth_of_a_millimetre_and_one_degree(hand):
    """One flat pad placed on a box, then the object moved 0.2 mm off the pad, or turned
    2° about a line through the pad point in the face (the pad stays on the face): the
    residuals, measured here in closed form (box face, pad normal R_f x̂), are 0.2 mm and
    2°, and each placement is refused; half of each is accepted."""
    from grasp_planner.search.placement import Placer, fingertips

    half = np.array([0.025, 0.04, 0.025])
    scene = Scene.from_dict({
        "robot": "allegro_right_hand", "configuration": "auto",
        "object": {"mass": 0.08, "pose": {"position": [0.0933, 0.02, 0.0178]},
                   "shape": {"box": {"size": (2 * half).tolist()}}},
        "contacts": [{"frame": "link_3.0_tip", "offset": [0.012, 0, 0],
                      "pad_normal": [1, 0, 0]}],
    }, source="flat.yaml")
    q0 = build_grasp(hand, ROBOTS / "allegro_box.yaml").q
    placed = place_fingertips(hand, scene, q0=q0)
    assert placed.ok
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, placed.q)
    tip = data.oMf[hand.frame_id("link_3.0_tip")]
    pad, pad_normal = tip.act(np.array([0.012, 0.0, 0.0])), tip.rotation[:, 0]

    def closed_form(t, R):
        local = R.T @ (pad - t)
        gap = np.abs(local) - half
        i = int(np.argmax(gap))
        outward = R @ (np.sign(local[i]) * np.eye(3)[i])
        return abs(gap[i]), math.degrees(math.acos(min(1.0, -float(pad_normal @ outward)))), \
            outward, np.eye(3)[(i + 1) % 3]

    t, R = placed.position, placed.rotation
    distance, angle, outward, in_face = closed_form(t, R)
    assert distance <= 1e-9 and angle <= 0.01
    placer = Placer(hand, scene.object.shape, fingertips(hand, scene))
    for d_off, d_ok in ((2e-4, False), (5e-5, True)):
        t1 = t - d_off * outward
        moved = placer.measure(np.concatenate([placed.q, t1, np.zeros(3)]), R)
        assert closed_form(t1, R)[0] == pytest.approx(d_off, abs=1e-9)
        assert float(moved.distance[0]) == pytest.approx(d_off, abs=1e-9)
        assert bool(moved.ok) is d_ok, d_off
    for degrees, a_ok in ((2.0, False), (0.5, True)):
        turn = pin.exp3(R @ in_face * math.radians(degrees))
        t2, R2 = pad + turn @ (t - pad), turn @ R
        turned = placer.measure(np.concatenate([placed.q, t2, np.zeros(3)]), R2)
        residual = closed_form(t2, R2)
        assert residual[0] <= 1e-9 and residual[1] == pytest.approx(degrees, abs=0.01)
        assert float(turned.angle[0]) == pytest.approx(degrees, abs=0.01)
        assert bool(turned.ok) is a_ok, degrees
