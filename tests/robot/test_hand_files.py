"""Hand files from the field: each trait on a hand the test writes (robots/tri_hand.urdf changed).

Mimic joints, a wrist to lock, a hand on an arm, meshes in two folders, a fingertip mesh
of 20k triangles: what the dex-urdf LEAP, Shadow, SVH and Ability hands have.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from grasp_planner import build_grasp, load_hand, load_scene
from grasp_planner.analysis.kinematics import contact_kinematics, hand_notes, resolve
from grasp_planner.errors import InputError, UnknownNameError

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
TRI = ROBOTS / "tri_hand.urdf"
FINGERS = ("f1", "f2", "f3")


def _joint(root, name):
    return next(j for j in root.iter("joint") if j.get("name") == name)


def _link(root, name):
    return next(ln for ln in root.iter("link") if ln.get("name") == name)


def write_hand(path: Path, *, mimic=None, arm=(), effort=None) -> Path:
    """tri_hand, changed: ``mimic`` (multiplier, offset): every f*_pip mimics its f*_mcp;
    ``arm``: lengths [m] of a serial chain of revolute joints (about x, ±0.5 rad) from a
    new root link ``arm0`` up to the palm, the last one ``wrist``; ``effort``: every
    joint's URDF effort limit."""
    tree = ET.parse(TRI)
    root = tree.getroot()
    if mimic is not None:
        for f in FINGERS:
            ET.SubElement(_joint(root, f"{f}_pip"), "mimic", joint=f"{f}_mcp",
                          multiplier=str(mimic[0]), offset=str(mimic[1]))
    links = [f"arm{k}" for k in range(len(arm))] + ["palm"]
    for k, length in enumerate(arm):  # arm0 (the root) → arm1 → ... → palm, along z
        root.insert(0, ET.Element("link", name=links[k]))
        joint = ET.SubElement(root, "joint", name="wrist" if k == len(arm) - 1
                              else f"arm_j{k}", type="revolute")
        ET.SubElement(joint, "parent", link=links[k])
        ET.SubElement(joint, "child", link=links[k + 1])
        ET.SubElement(joint, "origin", xyz=f"0 0 {length}", rpy="0 0 0")
        ET.SubElement(joint, "axis", xyz="1 0 0")
        ET.SubElement(joint, "limit", lower="-0.5", upper="0.5", effort="5", velocity="5")
    if effort is not None:
        for limit in root.iter("limit"):
            limit.set("effort", str(effort))
    tree.write(path)
    return path


def sphere_scene(urdf: Path, lift: float = 0.0, **fields) -> dict:
    """The tri_hand ball grasp of robots/tri_hand_sphere.yaml on another URDF, the ball
    ``lift`` [m] higher (a palm at the end of an arm of that length)."""
    doc = yaml.safe_load((ROBOTS / "tri_hand_sphere.yaml").read_text())
    doc["robot"] = str(urdf)
    doc["object"]["pose"]["position"][2] += lift
    doc.update(fields)
    return doc


# --- 1. mimic joints ---------------------------------------------------------------------

def test_mimic_joints_follow_their_primary(tmp_path):
    """f*_pip = 0.5·f*_mcp + 0.1: q has the 6 independent joints, FK and J honour the coupling."""
    hand = load_hand(write_hand(tmp_path / "mimic.urdf", mimic=(0.5, 0.1)), cache=False)
    assert (hand.nq, hand.nv) == (6, 6)
    assert hand.joint_names == [f"{f}_{j}" for f in FINGERS for j in ("abd", "mcp")]
    assert set(hand.mimic) == {f"{f}_pip" for f in FINGERS}
    with pytest.raises(InputError, match=r"configuration\.f1_pip: a mimic joint .*set f1_mcp"):
        hand.configuration({"f1_pip": 0.2})

    q = hand.configuration({"f1_mcp": 0.6, "f2_mcp": -0.2, "f3_abd": 0.1})
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    for f in FINGERS:
        # the pip angle: the rotation between the proximal and distal links about -y
        mcp = q[hand.joint_names.index(f"{f}_mcp")]
        rel = data.oMf[hand.frame_id(f"{f}_proximal")].actInv(
            data.oMf[hand.frame_id(f"{f}_distal")])
        angle = pin.log3(rel.rotation) @ np.array([0.0, -1.0, 0.0])
        assert angle == pytest.approx(0.5 * mcp + 0.1, abs=1e-12)

    # the contact Jacobian over the independent q against finite differences of FK
    frames, offsets = ["f1_tip", "f2_tip"], np.array([[-0.01, 0.0, 0.0], [-0.01, 0, 0]])
    p0, linear, _ = contact_kinematics(hand, q, frames, offsets)
    h = 1e-6
    for k in range(hand.nv):
        dq = np.zeros(hand.nv)
        dq[k] = h
        plus, _, _ = contact_kinematics(hand, q + dq, frames, offsets)
        minus, _, _ = contact_kinematics(hand, q - dq, frames, offsets)
        np.testing.assert_allclose(linear[:, :, k], (plus - minus) / (2 * h), atol=1e-8)
    # and the coupling moves the tip: the mcp column differs from the uncoupled hand's
    free = load_hand(write_hand(tmp_path / "free.urdf"), cache=False)
    qf = free.configuration({"f1_mcp": 0.6, "f1_pip": 0.4})
    _, lin_free, _ = contact_kinematics(free, qf, ["f1_tip"], offsets[:1])
    mcp_free = lin_free[0, :, free.joint_names.index("f1_mcp")]
    pip_free = lin_free[0, :, free.joint_names.index("f1_pip")]
    np.testing.assert_allclose(linear[0, :, hand.joint_names.index("f1_mcp")],
                               mcp_free + 0.5 * pip_free, atol=1e-12)


def test_mimic_limits_narrow_the_primary(tmp_path):
    """f*_pip ∈ [0, 1.7] (its URDF limits) and pip = 2·mcp − 0.4: mcp ∈ [0.2, 1.05]."""
    hand = load_hand(write_hand(tmp_path / "mimic.urdf", mimic=(2.0, -0.4)), cache=False)
    i = hand.joint_names.index("f1_mcp")
    assert (hand.lower[i], hand.upper[i]) == pytest.approx((0.2, 1.05))


def test_implausible_urdf_efforts_are_noted(tmp_path):
    """joint_torque: urdf with efforts of 1000 N·m (the SVH URDF): the report says so."""
    urdf = write_hand(tmp_path / "strong.urdf", effort=1000)
    scene = load_scene(sphere_scene(urdf, limits={"joint_torque": "urdf"}))
    hand, scene = resolve(None, scene)
    notes = hand_notes(hand, scene)
    assert any("implausibly large" in n and "1000 N·m" in n for n in notes), notes
    plain = load_scene(sphere_scene(TRI, limits={"joint_torque": "urdf"}))
    assert not [n for n in hand_notes(*resolve(None, plain)) if "joint_torque" in n]


def test_mimic_of_a_later_branch_loads(tmp_path):
    """f1_abd mimics f3_abd (a spread coupling across fingers, as in the Schunk SVH): the
    primary's branch comes after the mimic's in urdfdom's order, which Pinocchio's mimic
    support refuses ("parent joint of the mimic joint is not in the kinematic tree"); the
    branches are reordered, the names kept, and f1_abd follows f3_abd."""
    urdf = tmp_path / "spread.urdf"
    tree = ET.parse(write_hand(urdf))
    ET.SubElement(_joint(tree.getroot(), "f1_abd"), "mimic", joint="f3_abd",
                  multiplier="-0.5", offset="0.05")
    tree.write(urdf)
    bare, hand = load_hand(TRI), load_hand(urdf, cache=False)
    assert hand.nv == bare.nv - 1 and sorted(hand.joint_names) == sorted(
        n for n in bare.joint_names if n != "f1_abd")
    assert set(hand.model.names) == set(bare.model.names)
    assert hand.mimic["f1_abd"].primary == "f3_abd"
    q = hand.configuration({"f3_abd": 0.3, "f1_mcp": 0.4})
    q0 = bare.configuration({"f3_abd": 0.3, "f1_mcp": 0.4, "f1_abd": -0.5 * 0.3 + 0.05})
    for h, qq in ((hand, q), (bare, q0)):
        pin.framesForwardKinematics(h.model, h.data, qq)
    for tip in ("f1_tip", "f2_tip", "f3_tip"):
        assert np.allclose(hand.data.oMf[hand.frame_id(tip)].translation,
                           bare.data.oMf[bare.frame_id(tip)].translation, atol=1e-12)


# --- 2. locked joints --------------------------------------------------------------------

def test_locked_wrist_leaves_the_fingers(tmp_path):
    """A wrist between a forearm and the palm, locked at 0.3 rad: one DoF fewer, the palm
    where the wrist puts it, and placement moves only the fingers."""
    from grasp_planner import place_fingertips

    urdf = write_hand(tmp_path / "wrist.urdf", arm=(0.05,))
    full = load_hand(urdf, cache=False)
    assert "wrist" in full.joint_names and full.nv == 10
    scene = load_scene(sphere_scene(urdf, 0.05, locked_joints={"wrist": 0.0}))
    hand, _ = resolve(None, scene)
    assert hand.nv == full.nv - 1 and "wrist" not in hand.joint_names
    grasp = build_grasp(None, scene)
    assert grasp.J.shape[1] == full.nv - 1

    locked = full.locked({"wrist": 0.3})
    data = locked.model.createData()
    q = locked.neutral()
    pin.framesForwardKinematics(locked.model, data, q)
    R = data.oMf[locked.frame_id("palm")].rotation
    np.testing.assert_allclose(R, pin.rpy.rpyToMatrix(0.3, 0, 0), atol=1e-12)

    # placement with the wrist locked at 0.3: the full hand at (wrist 0.3, the placed
    # finger angles) has every fingertip sphere (r = 10 mm) tangent to the ball (30 mm)
    bare = build_grasp(TRI, load_scene(sphere_scene(TRI)))
    targets = bare.scene.object.pose.transform_hand_to_object(
        [c.position for c in bare.contacts])
    palm = data.oMf[locked.frame_id("palm")]
    tilted = load_scene(sphere_scene(urdf, 0.05, locked_joints={"wrist": 0.3}))
    hand, _ = resolve(None, tilted)
    assert hand.locked_joints == {"wrist": 0.3}
    placement = place_fingertips(hand, tilted, targets=targets,
                                 pose0=(palm.act(bare.scene.object.pose.position), np.eye(3)))
    assert placement.ok and placement.q.shape == (full.nq - 1,)
    angles = dict(zip(hand.joint_names, placement.q, strict=True))
    q_full = full.configuration({**angles, "wrist": 0.3})
    data = full.model.createData()
    pin.framesForwardKinematics(full.model, data, q_full)
    for f in FINGERS:
        centre = data.oMf[full.frame_id(f"{f}_tip")].translation
        assert np.linalg.norm(centre - placement.position) == pytest.approx(0.04, abs=2e-4)


def test_locked_joints_are_validated(tmp_path):
    urdf = write_hand(tmp_path / "wrist.urdf", arm=(0.05,))
    with pytest.raises(UnknownNameError, match=r"locked_joints: unknown joint 'wrst'; "
                                                r"did you mean 'wrist'"):
        resolve(None, load_scene(sphere_scene(urdf, locked_joints={"wrst": 0.0})))
    with pytest.raises(InputError, match=r"locked_joints\.wrist: 0\.9 is outside the joint "
                                         r"limits \[-0\.5, 0\.5\]"):
        resolve(None, load_scene(sphere_scene(urdf, locked_joints={"wrist": 0.9})))
    with pytest.raises(InputError, match=r"locked_joints\.wrist: must be a number"):
        load_scene(sphere_scene(urdf, locked_joints={"wrist": "up"}))
    with pytest.raises(InputError, match=r"configuration\.wrist: locked at 0"):
        scene = sphere_scene(urdf, 0.05, locked_joints={"wrist": 0.0})
        scene["configuration"] = {**scene["configuration"], "wrist": 0.1}
        build_grasp(None, load_scene(scene))


def test_locking_a_primary_locks_its_mimic_joints(tmp_path):
    full = load_hand(write_hand(tmp_path / "mimic.urdf", mimic=(0.5, 0.1)), cache=False)
    locked = full.locked({"f1_mcp": 0.4})
    assert locked.nv == full.nv - 1 and "f1_pip" not in locked.mimic
    data = locked.model.createData()
    pin.framesForwardKinematics(locked.model, data, locked.neutral())
    rel = data.oMf[locked.frame_id("f1_proximal")].actInv(
        data.oMf[locked.frame_id("f1_distal")])
    assert pin.log3(rel.rotation) @ np.array([0.0, -1.0, 0.0]) == pytest.approx(0.3)
    assert full.locked({"f1_mcp": 0.4}) is locked and locked.locked({}) is full


# --- 3. a hand at the end of an arm ------------------------------------------------------

def test_hand_on_an_arm_is_found_from_its_palm(tmp_path):
    """tri_hand on a 0.4 m chain of three arm links: its fingertips are 0.49 m from the
    root, and the same fingertips as the bare hand's are found (distances from the palm)."""
    from grasp_planner.io.catalog import MAX_SPAN, finger_tips
    from grasp_planner.robot.collision import CollisionChecker

    bare = load_hand(TRI)
    arm = load_hand(write_hand(tmp_path / "arm.urdf", arm=(0.15, 0.15, 0.1)), cache=False)
    tips = finger_tips(bare)
    assert tips == ["f1_tip", "f2_tip", "f3_tip"]
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.neutral())
    assert min(np.linalg.norm(data.oMf[arm.frame_id(t)].translation) for t in tips) > MAX_SPAN
    assert finger_tips(arm) == tips
    assert bare.palm_joint == 0 and arm.model.names[arm.palm_joint] == "wrist"
    # the fingers are still three fingers for the collision checks (palm = the wrist's body)
    fingers = CollisionChecker._fingers(arm.model, arm.palm_joint)
    firsts = {fingers[arm.model.getJointId(f"{f}_pip")] for f in FINGERS}
    assert firsts == {arm.model.getJointId(f"{f}_abd") for f in FINGERS}
    assert {fingers[arm.model.getJointId(n)] for n in ("arm_j0", "arm_j1", "wrist")} == {0}


def test_hand_on_a_locked_arm_is_found_from_its_palm(tmp_path):
    """The same hand with its arm and wrist locked (the Shadow URDF with WRJ1, WRJ2 in
    locked_joints): the reduced model has no joint at the palm, its fingers hang on the
    root 0.4 m away, and the fingertips are still found, measured from the palm body."""
    from grasp_planner.io.catalog import finger_tips

    arm = load_hand(write_hand(tmp_path / "arm.urdf", arm=(0.15, 0.15, 0.1)), cache=False)
    locked = arm.locked({"arm_j0": 0.0, "arm_j1": 0.2, "wrist": -0.3})
    assert locked.palm_joint == 0 and locked.nv == arm.nv - 3
    assert finger_tips(locked) == ["f1_tip", "f2_tip", "f3_tip"]


# --- 4. meshes in two folders ------------------------------------------------------------

def _mesh_geometry(link, path: Path, kinds=("collision",)) -> None:
    """Replace the link's collision geometry by the mesh file ``path`` (and add a visual)."""
    for kind in kinds:
        for element in link.findall(kind):
            link.remove(element)
        element = ET.SubElement(link, kind)
        ET.SubElement(element, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(ET.SubElement(element, "geometry"), "mesh", filename=str(path))


def write_mesh_hand(folder: Path, tip_subdivisions: int = 3) -> Path:
    """tri_hand with an STL palm disc in meshes/palm/ and STL fingertip spheres (an
    icosphere of radius 10 mm) in meshes/tips/, named relative to the URDF."""
    import trimesh

    (folder / "meshes" / "palm").mkdir(parents=True)
    (folder / "meshes" / "tips").mkdir(parents=True)
    disc = trimesh.creation.cylinder(radius=0.045, height=0.01)
    disc.apply_translation([0, 0, -0.005])
    disc.export(folder / "meshes" / "palm" / "palm.stl")
    tip = trimesh.creation.icosphere(subdivisions=tip_subdivisions, radius=0.01)
    tip.export(folder / "meshes" / "tips" / "tip.stl")
    tree = ET.parse(TRI)
    root = tree.getroot()
    _mesh_geometry(_link(root, "palm"), Path("meshes/palm/palm.stl"), ("collision", "visual"))
    for f in FINGERS:
        _mesh_geometry(_link(root, f"{f}_tip"), Path("meshes/tips/tip.stl"),
                       ("collision", "visual"))
    tree.write(folder / "mesh_hand.urdf")
    return folder / "mesh_hand.urdf"


def test_meshes_in_two_folders_export_to_mujoco(tmp_path):
    import mujoco

    from grasp_planner import optimize_forces
    from grasp_planner.sim.scene import export_mjcf

    urdf = write_mesh_hand(tmp_path / "hand")
    scene = sphere_scene(urdf)
    scene["contacts"] = [{**c, "model": "soft", "patch": {"fingertip_radius": 0.01}}
                         for c in scene["contacts"]]
    grasp = build_grasp(None, load_scene(scene))
    forces = optimize_forces(grasp, model="linear", objective="min_alpha").forces
    out = tmp_path / "export" / "scene.xml"
    out.parent.mkdir()
    export_mjcf(grasp, forces, out)
    model = mujoco.MjModel.from_xml_path(str(out))
    names = {model.mesh(k).name for k in range(model.nmesh)}
    assert {"palm", "tip"} <= names
    # the compiled meshes are the files' (MuJoCo moves a mesh into its inertial frame, so
    # compare its diameter): the 90 × 10 mm palm disc, the 20 mm tip
    from scipy.spatial.distance import pdist

    for name, diameter in (("palm", np.hypot(0.09, 0.01)), ("tip", 0.02)):
        m = model.mesh(name)
        verts = model.mesh_vert[m.vertadr[0]:m.vertadr[0] + m.vertnum[0]]
        assert pdist(verts).max() == pytest.approx(diameter, rel=1e-3)


def test_mujoco_scene_keeps_mimic_and_locked_joints(tmp_path):
    """The ball grasp on tri_hand with f*_pip = k·f*_mcp (k from the file's angles) on a
    locked wrist: MuJoCo's keyframe puts every fingertip where Pinocchio does, the wrist
    is held by an equality at its locked value and only the free joints are actuated."""
    import mujoco

    from grasp_planner import optimize_forces
    from grasp_planner.sim.scene import build_scene

    doc = sphere_scene(TRI, locked_joints={"wrist": 0.2})
    tilt = pin.rpy.rpyToMatrix(0.2, 0, 0)  # the palm, turned by the wrist, 5 cm up
    position = doc["object"]["pose"]["position"]
    doc["object"]["pose"]["position"] = (tilt @ position + [0, 0, 0.05]).tolist()
    doc["object"]["pose"]["rpy"] = [0.2, 0.0, 0.0]
    for c in doc["contacts"]:
        c["normal"] = (tilt @ c["normal"]).tolist()
    config = doc["configuration"]
    k = config["f1_pip"] / config["f1_mcp"]
    urdf = write_hand(tmp_path / "both.urdf", mimic=(k, 0.0), arm=(0.05,))
    doc["robot"] = str(urdf)
    doc["configuration"] = {n: v for n, v in config.items() if not n.endswith("_pip")}
    doc["contacts"] = [{**c, "model": "soft", "patch": {"fingertip_radius": 0.01}}
                       for c in doc["contacts"]]
    grasp = build_grasp(None, load_scene(doc))
    assert grasp.J.shape[1] == 6
    forces = optimize_forces(grasp, model="linear", objective="min_alpha").forces
    built = build_scene(grasp, forces)
    model = built.spec.compile()
    assert model.nu == 6
    eq = model.eq("locked_wrist")
    assert eq.type[0] == mujoco.mjtEq.mjEQ_JOINT and eq.data[0] == pytest.approx(0.2)
    assert np.all(eq.data[1:5] == 0.0)
    assert model.qpos0[model.jnt_qposadr[model.joint("wrist").id]] == 0.0  # q_ref
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("planned").id)
    mujoco.mj_kinematics(model, data)
    for joint, value in (("f2_pip", config["f2_pip"]), ("wrist", 0.2)):
        assert data.qpos[model.jnt_qposadr[model.joint(joint).id]] == pytest.approx(value)
    hand = grasp.hand
    pdata = hand.model.createData()
    pin.framesForwardKinematics(hand.model, pdata, grasp.q)
    for f in FINGERS:
        np.testing.assert_allclose(data.body(f"{f}_tip").xpos,
                                   pdata.oMf[hand.frame_id(f"{f}_tip")].translation, atol=1e-9)
    for _ in range(200):  # 0.2 s: the wrist stays locked, the pip follows its mcp
        mujoco.mj_step(model, data)
    wrist = data.qpos[model.jnt_qposadr[model.joint("wrist").id]]
    mcp, pip = (data.qpos[model.jnt_qposadr[model.joint(n).id]] for n in ("f1_mcp", "f1_pip"))
    # (MuJoCo's equalities are soft: a few mrad under the grasp's torques)
    assert wrist == pytest.approx(0.2, abs=1e-3) and pip == pytest.approx(k * mcp, abs=5e-3)


# --- 5. heavy fingertip meshes -----------------------------------------------------------

def test_heavy_fingertip_mesh_gets_a_convex_stand_in(tmp_path):
    """Fingertip icospheres of 20480 triangles (subdivisions 5, r = 10 mm): each becomes a
    convex hull of far fewer triangles, with the same distances up to the facetting, and
    the ball grasp (contacts on those fingertips) still builds and is noted."""
    import coal
    import trimesh

    from grasp_planner.robot.collision import (
        CONVEX_VERTICES,
        MAX_MESH_TRIANGLES,
        hand_geometry,
        simplified_meshes,
    )

    urdf = write_mesh_hand(tmp_path / "hand", tip_subdivisions=5)
    hand = load_hand(urdf, cache=False)
    geoms = {g.name: g.geometry for g in hand_geometry(hand).geometryObjects}
    simplified = simplified_meshes(hand)
    assert [n for n, _, _ in simplified] == [f"{f}_tip_0" for f in FINGERS]
    for name, before, after in simplified:
        assert before == 20480 > MAX_MESH_TRIANGLES and after <= 2 * CONVEX_VERTICES - 4
        assert isinstance(geoms[name], coal.ConvexBase) and geoms[name].num_polygons == after
    assert isinstance(geoms["palm_0"], coal.BVHModelBase)  # 128 triangles: kept

    # distances of points 0.5-5 mm outside, and 1 mm inside, against the original mesh
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.01)
    original = coal.BVHModelOBBRSS()
    original.beginModel(len(sphere.faces), len(sphere.vertices))
    original.addVertices(sphere.vertices)
    original.addTriangles(sphere.faces)
    original.endModel()
    rng = np.random.default_rng(3)
    directions = rng.normal(size=(40, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    convex, at, point = geoms["f1_tip_0"], coal.Transform3s(), coal.Sphere(0.0)

    def distance(geometry, x):
        return coal.distance(geometry, at, point, coal.Transform3s(np.eye(3), x),
                             coal.DistanceRequest(), coal.DistanceResult())

    for u, gap in zip(directions, rng.uniform(5e-4, 5e-3, 40), strict=True):
        x = (0.01 + gap) * u
        assert distance(convex, x) == pytest.approx(distance(original, x), abs=2e-4)
    # inside, the convex stand-in gives the depth (the triangle soup only a positive distance)
    assert distance(convex, 0.009 * directions[0]) == pytest.approx(-1e-3, abs=2e-4)

    scene = sphere_scene(urdf)
    grasp = build_grasp(None, load_scene(scene))
    assert len(grasp.contacts) == 3
    notes = hand_notes(*resolve(None, load_scene(scene)))
    assert any("convex hulls" in n and "20480 →" in n for n in notes), notes
