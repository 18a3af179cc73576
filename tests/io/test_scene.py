"""Object files: validation messages, defaults, poses, robots, friction laws."""

from __future__ import annotations

import copy
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from grasp_planner.analysis.kinematics import build_grasp
from grasp_planner.errors import InputError, UnknownNameError
from grasp_planner.io.object_file import Scene, load_scene, schema_defaults
from grasp_planner.mechanics.contact import PointContact, SoftContact, VerySoftContact
from grasp_planner.mechanics.friction import Coulomb, PowerLaw

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
#: shipped object files written by hand, each with its own test (the others are generated)
BY_HAND = {"panda_bar.yaml": "tests/analysis/test_gripper.py"}
SHIPPED = sorted(p for p in ROBOTS.glob("*.yaml") if p.name not in BY_HAND)

MINIMAL = {
    "object": {"mass": 0.1, "pose": {"position": [0.05, 0.0, 0.09]}},
    "contacts": [{"frame": "link_3.0_tip"}],
}

FULL = {
    "robot": "allegro_right_hand",
    "object": {"name": "ball", "mass": 0.12, "pose": {"position": [0.05, 0.0, 0.09]},
               "shape": {"sphere": {"radius": 0.035}}},
    "contacts": [
        {"frame": "link_3.0_tip", "friction": {"mu": 0.9}},
        {"frame": "link_7.0_tip", "model": "very_soft", "patch": {"radius": 0.004}},
        {"frame": "link_15.0_tip", "model": "point"},
    ],
}


def write(tmp_path: Path, data, name: str = "object.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def mutate(path: list, value=None, delete: bool = False) -> dict:
    data = copy.deepcopy(FULL)
    node = data
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


def test_defaults_from_a_minimal_file(tmp_path):
    scene = load_scene(write(tmp_path, MINIMAL))
    assert scene.robot is None and scene.configuration == {}
    assert scene.object.name == "object" and scene.object.shape is None
    np.testing.assert_array_equal(scene.object.com, [0, 0, 0])
    np.testing.assert_array_equal(scene.object.pose.rotation, np.eye(3))
    np.testing.assert_array_equal(scene.gravity, [0, 0, -9.81])
    np.testing.assert_array_equal(scene.external_wrench, np.zeros(6))
    (c,) = scene.contacts
    np.testing.assert_array_equal(c.offset, [0, 0, 0])
    assert c.normal is None  # auto
    assert isinstance(c.model, SoftContact) and c.model.friction == Coulomb(0.5)
    assert (c.model.fingertip_radius, c.model.modulus, c.model.poisson) == (0.012, 2.0e6, 0.5)
    assert c.model.pressure.name == "hertz" and c.model.A is None
    assert (scene.max_normal_force, scene.min_normal_force) == (20.0, 0.2)
    assert scene.joint_torque == "urdf" and scene.joint_stiffness == 2.0
    assert scene.pad is None and not c.pad.is_complete  # pads from the contact model
    d = scene.disturbances
    assert (d.force, d.torque, d.samples, d.seed) == (1.0, 0.05, 10000, 0)
    np.testing.assert_allclose(scene.w_ext, [0, 0, -0.981, 0, 0, 0])


def test_schema_defaults_lists_every_default():
    defaults = schema_defaults()
    assert defaults["contacts[].friction"] == {"mu": 0.5}
    assert defaults["contacts[].model"] == "soft" and defaults["contacts[].normal"] == "auto"
    assert defaults["contacts[].patch (soft)"] == {
        "fingertip_radius": 0.012, "modulus": 2.0e6, "poisson": 0.5, "pressure": "hertz"}
    assert defaults["contacts[].patch (very_soft)"] == {
        "radius": 0.005, "pressure": "uniform", "modulus": 2.0e6, "poisson": 0.5,
        "thickness": None}
    assert defaults["stiffness.pad"] is None and defaults["disturbances.seed"] == 0
    assert "object.mass" not in defaults and "object.pose" not in defaults


def test_contact_models_and_friction_laws_are_built():
    data = mutate(["contacts", 0, "friction"], {"law": "power", "coefficient": 60.0})
    data["contacts"].append({"frame": "link_11.0_tip", "model": "very_soft",
                             "friction": {"law": "constant", "strength": 1.0e4},
                             "patch": {"pressure": 4}, "A": 300.0})
    scene = Scene.from_dict(data)
    soft, very_soft, point, constant = (c.model for c in scene.contacts)
    assert isinstance(soft, SoftContact)
    assert soft.friction == PowerLaw(60.0, 2.0 / 3.0)
    assert isinstance(very_soft, VerySoftContact) and very_soft.radius == 0.004
    assert very_soft.pressure.name == "uniform"
    assert isinstance(point, PointContact) and point.friction == Coulomb(0.5)
    assert constant.friction == PowerLaw(1.0e4, 0.0) and constant.A == 300.0
    assert constant.pressure.exponent == 4


@pytest.mark.parametrize("path, value, field, problem", [
    (["contacts", 2, "friction"], {"mu": -0.3}, "contacts[2].friction.mu",
     "must be > 0 (got -0.3)"),
    (["contacts", 0, "friction"], {"muu": 0.3}, "contacts[0].friction.muu", "did you mean 'mu'"),
    (["contacts", 0, "friction"], {"law": "magic"}, "contacts[0].friction", "law: power"),
    (["contacts", 0, "friction"], {"law": "power"}, "contacts[0].friction.coefficient",
     "missing"),
    (["contacts", 2, "friction"], {"law": "power", "coefficient": 60.0},
     "contacts[2].friction", "point contact needs Coulomb friction"),
    (["contacts", 0, "patch"], {"radius": 0.01}, "contacts[0].patch.radius",
     "not used by model soft"),
    (["contacts", 1, "patch"], {"radius": -0.01}, "contacts[1].patch.radius", "must be > 0"),
    (["contacts", 0, "normal"], [0, 0, 0], "contacts[0].normal", "non-zero vector"),
    (["contacts", 0, "offset"], [0, 0], "contacts[0].offset", "expected 3 entries"),
    (["contacts", 0, "model"], "hard", "contacts[0].model", "'point', 'soft' or 'very_soft'"),
    (["contacts", 0, "fram"], "x", "contacts[0].fram", "did you mean 'frame'"),
    (["contacts"], [], "contacts", "at least one contact"),
    (["object", "mass"], None, "object.mass", "missing (required)"),
    (["object", "mass"], -1.0, "object.mass", "must be > 0 (got -1.0)"),
    (["object", "mass"], "heavy", "object.mass", "must be a valid number"),
    (["object", "pose"], {"position": [0, 0, 0], "rpy": [0, 0, 0], "quaternion": [0, 0, 0, 1]},
     "object.pose", "rpy or quaternion, not both"),
    (["object", "pose"], {"position": [0, 0, 0], "quaternion": [0, 0, 0, 0]},
     "object.pose.quaternion", "must be non-zero"),
    (["object", "pose", "position"], None, "object.pose.position", "missing"),
    (["object", "shape"], {"sphere": {"radius": -1}}, "object.shape.sphere.radius",
     "must be > 0"),
    (["object", "shape"], {"cube": {"size": 1}}, "object.shape.cube", "unknown shape"),
    (["object", "shape"], {"box": {"size": [1, 2]}}, "object.shape.box.size", "3 lengths"),
    (["object", "shape"], {"cylinder": {"radius": 1}}, "object.shape.cylinder.length",
     "missing"),
    (["object", "shape"], {"sphere": {"radius": 1}, "box": {"size": [1, 1, 1]}},
     "object.shape", "must be one of"),
    (["gravity"], [0, 0, "down"], "gravity[2]", "must be a valid number"),
    (["configuration"], "sometimes", "configuration", "must be a mapping joint: angle"),
    (["limits"], {"min_normal_force": 30.0}, "limits.min_normal_force",
     "must be < max_normal_force"),
    (["limits"], {"joint_torque": "lots"}, "limits.joint_torque", "urdf, a number > 0"),
    (["stiffness"], {"joint": {"joint_1.0": 0}}, "stiffness.joint.joint_1.0", "must be a number"),
    (["disturbances"], {"samples": 0}, "disturbances.samples", "must be >= 1"),
    (["robt"], "x", "robt", "did you mean 'robot'"),
    (["robot"], "allegro", "robot", "did you mean 'allegro_left_hand', 'allegro_right_hand'"),
])
def test_validation_errors_are_one_line_with_file_and_field(tmp_path, path, value, field,
                                                            problem):
    file = write(tmp_path, mutate(path, value, delete=value is None))
    with pytest.raises(InputError) as info:
        load_scene(file)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{file}: {field}: "), message
    assert problem in message


def test_object_pose_missing_is_an_error_unless_the_grasp_is_to_be_found():
    data = mutate(["object", "pose"], None, delete=True)
    data["configuration"] = {"joint_1.0": 0.3}
    with pytest.raises(InputError, match=r"^<dict>: object\.pose: missing \(required\)$"):
        Scene.from_dict(data)
    del data["configuration"]  # no configuration and no pose: configuration auto
    scene = Scene.from_dict(data)
    assert scene.auto and scene.configuration == {}
    with pytest.raises(InputError, match=r"^<dict>: configuration: auto: .*--search"):
        build_grasp(None, scene)


def test_bad_yaml_missing_file_duplicate_keys(tmp_path):
    bad = write(tmp_path, "object: {mass: 0.1\ncontacts: [", "bad.yaml")
    with pytest.raises(InputError, match=r"bad\.yaml: invalid YAML at line \d+, column \d+"):
        load_scene(bad)
    with pytest.raises(InputError, match=r"nothere\.yaml: object file not found"):
        load_scene(tmp_path / "nothere.yaml")
    dup = write(tmp_path, "object: {mass: 0.1, mass: 0.2}\n", "dup.yaml")
    with pytest.raises(InputError, match=r"dup\.yaml: invalid YAML .*duplicate key 'mass'"):
        load_scene(dup)
    listed = write(tmp_path, "- 1\n- 2\n", "list.yaml")
    with pytest.raises(InputError, match=r"list\.yaml: expected a mapping"):
        load_scene(listed)


def test_rpy_convention_and_quaternion_agree():
    rpy = [0.3, -0.4, 1.1]
    quat = Rotation.from_euler("xyz", rpy).as_quat()  # extrinsic x-y-z = Rz Ry Rx (URDF)
    by_rpy = Scene.from_dict(mutate(["object", "pose", "rpy"], rpy))
    data = mutate(["object", "pose", "quaternion"], list(2.0 * quat))  # normalised on load
    by_quat = Scene.from_dict(data)
    rz = Rotation.from_euler("z", 1.1).as_matrix()
    ry = Rotation.from_euler("y", -0.4).as_matrix()
    rx = Rotation.from_euler("x", 0.3).as_matrix()
    np.testing.assert_allclose(by_rpy.object.pose.rotation, rz @ ry @ rx, atol=1e-14)
    np.testing.assert_allclose(by_quat.object.pose.rotation, rz @ ry @ rx, atol=1e-14)


@pytest.mark.parametrize("size", [1e200, 1e-300, 5e-324])
def test_a_quaternion_of_any_length_is_normalised(size):
    """[x, y, z, w] = size (0, 0, 1, 1): 90° about z, Rz = [[0, −1, 0], [1, 0, 0],
    [0, 0, 1]], whether its square overflows (1e200), underflows (1e-300) or it is the
    smallest float; the pose guess of a search is read alike."""
    turn = size > 1e-320  # the smallest float as w alone: the identity
    quaternion = [0.0, 0.0, size, size] if turn else [0.0, 0.0, 0.0, size]
    unit = [0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)] if turn else [0.0, 0.0, 0.0, 1.0]
    want = [[0, -1, 0], [1, 0, 0], [0, 0, 1]] if turn else np.eye(3)
    pose = {"position": [0.0, 0.0, 0.1], "quaternion": quaternion}
    scene = Scene.from_dict(mutate(["object", "pose"], pose))
    np.testing.assert_allclose(scene.object.pose.rotation, want, atol=1e-15)
    data = mutate(["search"], {"pose_guess": pose})
    data["configuration"] = "auto"
    del data["object"]["pose"]
    guess = Scene.from_dict(data)
    np.testing.assert_allclose(guess.object.pose.rotation, want, atol=1e-15)
    assert guess.spec.search.pose_guess.quaternion == pytest.approx(unit, abs=1e-15)


@pytest.mark.parametrize("where", [["object", "pose"], ["search", "pose_guess"]])
def test_a_zero_quaternion_is_refused(where):
    pose = {"position": [0, 0, 0.1], "quaternion": [0.0, -0.0, 0.0, 0.0]}
    data = mutate(["object", "pose"], pose)
    if where[0] == "search":
        data.update(configuration="auto", search={"pose_guess": pose})
        del data["object"]["pose"]
    with pytest.raises(InputError, match=rf"{'.'.join(where)}\.quaternion: must be non-zero "
                                         r"\(got \[0\.0, -0\.0, 0\.0, 0\.0\]\); a quaternion"):
        Scene.from_dict(data, source="obj.yaml")


def test_pose_maps_object_to_hand_and_com():
    data = mutate(["object", "pose"], {"position": [0.1, 0.2, 0.3], "rpy": [0, 0, math.pi / 2]})
    data["object"]["com"] = [0.01, 0.0, 0.0]
    scene = Scene.from_dict(data)
    # yaw 90°: the object x axis is the hand y axis
    np.testing.assert_allclose(scene.object.com_in_hand, [0.1, 0.21, 0.3], atol=1e-15)
    p = np.array([[0.0, 0.0, 0.035]])
    back = scene.object.pose.transform_hand_to_object(scene.object.pose.transform_object_to_hand(p))
    np.testing.assert_allclose(back, p, atol=1e-15)


def test_robot_path_is_relative_to_the_file(tmp_path):
    shutil.copy(ROBOTS / "tri_hand.urdf", tmp_path / "my_hand.urdf")
    sub = tmp_path / "objects"
    sub.mkdir()
    data = {"robot": "../my_hand.urdf", **MINIMAL}
    scene = load_scene(write(sub, data))
    assert scene.robot == (tmp_path / "my_hand.urdf").resolve()
    assert scene.path == (sub / "object.yaml").resolve()
    missing = write(sub, {**data, "robot": "nothere.urdf"}, "missing.yaml")
    with pytest.raises(InputError, match=r"missing\.yaml: robot: URDF file not found"):
        load_scene(missing)
    assert Scene.from_dict(FULL).robot == "allegro_right_hand"


def test_unknown_frame_names_the_file_and_the_contact(tmp_path):
    data = mutate(["contacts", 0, "frame"], "link_3_tip")
    file = write(tmp_path, data)
    with pytest.raises(UnknownNameError) as info:
        build_grasp(None, file)
    message = str(info.value)
    assert message.startswith(f"{file}: contacts[0].frame: unknown frame 'link_3_tip'")
    assert "did you mean 'link_3.0_tip'" in message


def test_unknown_joints_in_configuration_and_stiffness(tmp_path):
    data = mutate(["configuration"], {"joint_1": 0.3})
    with pytest.raises(UnknownNameError, match=r"^<dict>: configuration: unknown joint "
                                               r"'joint_1'; did you mean 'joint_1\.0'"):
        build_grasp(None, Scene.from_dict(data))
    data = mutate(["configuration"], {"joint_1.0": 2.5})
    with pytest.raises(InputError, match=r"configuration\.joint_1\.0: 2\.5 is outside"):
        build_grasp(None, Scene.from_dict(data))
    data = mutate(["stiffness"], {"joint": {"joint_99": 1.0}})
    with pytest.raises(UnknownNameError, match=r"^<dict>: stiffness\.joint: unknown joint "
                                               r"'joint_99'"):
        build_grasp(None, Scene.from_dict(data))


def test_load_scene_accepts_a_mapping_and_a_scene():
    scene = load_scene(FULL)
    assert scene.source == "<dict>" and load_scene(scene) is scene


def test_the_shipped_files_written_by_hand_say_so_and_are_tested():
    root = ROBOTS.parent
    for name, test in BY_HAND.items():
        text = (ROBOTS / name).read_text()
        assert text.startswith("#") and "Written by hand" in text[:600] and test in text[:600]
        assert name in (root / test).read_text()
        load_scene(ROBOTS / name)


@pytest.mark.parametrize("file", SHIPPED, ids=lambda p: p.name)
def test_shipped_files_load(file):
    scene = load_scene(file)
    assert scene.robot is not None and scene.object.shape is not None
    assert 0.05 <= scene.object.mass <= 0.15
    assert file.read_text().startswith("#") and "GENERATED" in file.read_text()[:400]
