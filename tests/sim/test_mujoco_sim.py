"""MuJoCo hand-off: the exported MJCF and the simulated grasp (skipped without MuJoCo)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import grasp_planner as gp
from grasp_planner.cli import command as cli

SPHERE = Path(__file__).resolve().parents[2] / "robots" / "allegro_sphere.yaml"

mujoco = pytest.importorskip("mujoco")
from grasp_planner.sim import SimOptions, export_mjcf, simulate  # noqa: E402


def test_exported_mjcf_loads_with_the_formulas(planned, hertz_spin, tmp_path):
    grasp, forces = planned
    path = tmp_path / "grasp.xml"
    export_mjcf(grasp, forces, path)
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.npair == 4 and list(model.pair_dim) == [4] * 4
    np.testing.assert_allclose(model.pair_friction[:, 2], hertz_spin(grasp, forces), rtol=1e-5)
    np.testing.assert_allclose(model.pair_friction[:, :2], 0.8)
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and model.opt.impratio == 100
    np.testing.assert_allclose(model.opt.gravity, grasp.scene.gravity)
    # joint impedance: kp = the file's joint stiffness, bias = feed-forward Jᵀ f
    names = [model.joint(model.actuator_trnid[k, 0]).name for k in range(model.nu)]
    order = [grasp.joint_names.index(n) for n in names]
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], grasp.joint_stiffness[order])
    np.testing.assert_allclose(model.actuator_biasprm[:, 0],
                               (grasp.J.T @ forces)[order], rtol=1e-5, atol=1e-9)
    assert np.all(model.dof_frictionloss[:16] == 0) and np.all(model.dof_damping[:16] < 0.1)
    body = model.body("object")
    assert body.mass[0] == pytest.approx(0.12)
    np.testing.assert_allclose(model.key_qpos[0][-7:-4], grasp.scene.object.pose.position,
                               atol=1e-6)  # the MJCF keeps 6 significant digits


def test_mujoco_and_pinocchio_kinematics_agree(planned):
    grasp, forces = planned
    from grasp_planner.sim import Simulation

    sim = Simulation(grasp, forces)
    hand = grasp.hand
    for c in grasp.contacts:
        pin_pos = hand.data.oMf[hand.frame_id(c.frame)].translation
        np.testing.assert_allclose(sim.data.xpos[sim.model.body(c.frame).id], pin_pos,
                                   atol=1e-6)
        pad = sim.model.geom(f"pad_{c.frame}")
        # the pad touches the object at the planned contact point
        np.testing.assert_allclose(sim.data.geom_xpos[pad.id] + pad.size[0] * c.normal,
                                   c.position, atol=1e-6)


def test_planned_grasp_holds_with_the_planned_forces(planned):
    """Feed-forward Jᵀf, no disturbance: MuJoCo's contact forces within 10 % of f_n of the
    plan (normal forces within 3 %), the object held for 2 s, and the measured forces
    balance the load (an independent check of the sign conventions)."""
    grasp, forces = planned
    result = simulate(grasp, forces, wrenches=[], hold=2.0)
    assert result.holds and result.hold_time == 2.0
    assert result.hold.drift < 1e-3 and np.all(result.hold.slip < 1e-3)
    assert np.max(result.force_error()) < 0.10
    fn_sim, fn_plan = result.hold.force[:, 2], forces[grasp.normal_index]
    np.testing.assert_allclose(fn_sim, fn_plan, rtol=0.03)
    # m_n: MuJoCo's soft torsion carries less than planned (docs/mujoco.md), within the tolerance
    from grasp_planner.sim.verify import MOMENT_TOL

    assert np.all(result.moment_error() <= MOMENT_TOL)
    # the sign where the plan has a torsional moment at all (a planned 1e-14 N·m has none)
    twisted = np.abs(result.planned[:, 3]) > 1e-6
    assert twisted.any()
    assert np.all(np.sign(result.hold.force[twisted, 3]) == np.sign(result.planned[twisted, 3]))
    residual = grasp.equilibrium_residual(result.hold.force.reshape(-1))
    assert np.linalg.norm(residual[:3]) < 0.05 and np.linalg.norm(residual[3:]) < 5e-3


def test_pad_solref_gives_each_contact_its_pad_normal_stiffness(planned):
    """With ``pad_solref`` MuJoCo's held contacts press in by f_n / k_n, k_n the pad's
    tangent stiffness 2E*a at the planned force (grasp_planner.mechanics.pad), to 1.5 %; the default
    solref is 3–5 times stiffer (the test fails without the option)."""
    from grasp_planner.mechanics.pad import at_forces
    from grasp_planner.sim import Simulation

    grasp, forces = planned
    k_n = np.array([c.pad.normal for c in at_forces(grasp, forces).contacts])
    for option, expected in ((True, k_n), (False, None)):
        sim = Simulation(grasp, forces, SimOptions(pad_solref=option))
        sim.run(1.0)  # settled: at 0.5 s the forces are still 2 % off their rest
        force, in_contact, _ = sim.forces()
        assert in_contact.all()
        depth = np.array([-sim.data.contact[i].dist for i in sim._contacts()])
        if expected is not None:
            np.testing.assert_allclose(force[:, 2] / depth, expected, rtol=0.015)
        else:
            assert np.all(force[:, 2] / depth > 3 * k_n)


def test_exported_mjcf_keeps_the_pad_solref(planned, tmp_path):
    """The scene's pairs carry solref = (−k_n (1 − d) Â, −b d), Â the pad's and the
    object's translational body_invweight0 of the compiled scene, and the exported file
    keeps them (MJCF's 6 digits)."""
    from grasp_planner.mechanics.pad import at_forces
    from grasp_planner.sim.scene import build_scene

    grasp, forces = planned
    opts = SimOptions(pad_solref=True)
    model = build_scene(grasp, forces, opts).spec.compile()
    path = tmp_path / "grasp.xml"
    export_mjcf(grasp, forces, path, opts)
    exported = mujoco.MjModel.from_xml_path(str(path))
    d = opts.solimp[1]
    obj = model.body("object").id
    for k, c in enumerate(at_forces(grasp, forces).contacts):
        body = model.geom_bodyid[model.pair_geom1[k]]
        diag = model.body_invweight0[body, 0] + model.body_invweight0[obj, 0]
        assert model.pair_solref[k, 0] == pytest.approx(-c.pad.normal * (1 - d) * diag,
                                                        rel=1e-9)
        assert model.pair_solref[k, 1] == pytest.approx(-2.0 / opts.solref[0] * d)
        np.testing.assert_allclose(model.pair_solimp[k, :2], [d, d])
    np.testing.assert_allclose(exported.pair_solref, model.pair_solref, rtol=1e-5)
    np.testing.assert_allclose(exported.pair_solimp, model.pair_solimp, rtol=1e-5)


def test_fingers_pushing_too_little_drop_the_object(planned):
    grasp, forces = planned
    result = simulate(grasp, forces, wrenches=[[1.0, 0, 0, 0, 0, 0]], labels=["+Fx"],
                      hold=1.0, options=SimOptions(force_scale=0.1))
    assert not result.holds
    assert result.hold.drift > 0.01 or not result.hold.in_contact.all()
    # a dropped object is not disturbed: no agreement is claimed
    assert result.disturbances == [] and not result.disturbed
    assert result.to_dict()["agreement"] is None
    assert "agreement not applicable" in result.summary()


@pytest.mark.slow
def test_cli_simulate_reports_and_prints_the_comparison(tmp_path, capsys, monkeypatch):
    from grasp_planner.sim import handoff

    monkeypatch.setattr(handoff, "CLI_SAMPLES", 2)  # the twelve axis pushes + 2 (test time)
    out, scene = tmp_path / "r.json", tmp_path / "s.xml"
    code = cli.main(["allegro_right_hand", str(SPHERE), "--no-disturbances", "--simulate",
                     "--json", str(out), "--export-mujoco", str(scene)])
    assert code == 0
    assert "simulation (MuJoCo, elliptic cone): holds for 2 s" in capsys.readouterr().out
    data = json.loads(out.read_text())
    pytest.importorskip("jsonschema")
    from grasp_planner.report.schema import validate

    validate(data)  # the typed simulation section
    sim = data["simulation"]
    assert sim["hold"]["holds"] and len(sim["disturbances"]) == 12 + 2
    assert [d["label"] for d in sim["disturbances"][:3]] == ["+Fx", "+Fy", "+Fz"]
    for table in sim["agreement"].values():
        assert all(sum(c.values()) == 14 for c in table.values())
    assert mujoco.MjModel.from_xml_path(str(scene)).npair == 4


def test_pyramidal_cone_is_selectable(planned):
    grasp, forces = planned
    from grasp_planner.sim import build_scene

    model = build_scene(grasp, forces, SimOptions(cone="pyramidal")).spec.compile()
    assert model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL


def test_predicted_torsional_slip_shows_in_mujoco(planned):
    """A twist of 0.08 N·m about z: the planner predicts slip (α > 1) and MuJoCo's contacts
    reach their cone and spin; a 1 N push along x: neither predicts nor shows slip."""
    grasp, forces = planned
    wrenches = [[0, 0, 0, 0, 0, 0.08], [1.0, 0, 0, 0, 0, 0]]
    result = simulate(grasp, forces, wrenches=wrenches, labels=["+Tz", "+Fx"], hold=0.1)
    twist, push = result.disturbances
    assert twist.predicted_slip("linear") and twist.result.onset().any()
    assert np.max(twist.result.spin) > 10 * np.max(push.result.spin)
    assert not push.predicted_slip("linear") and not push.result.onset().any()
    assert push.result.drift < 2e-3


def test_per_model_predictions_and_the_sign_of_the_torsional_moment(planned):
    """Twists about z just past the linear criterion but inside the ellipse (α 1.06 / 0.77
    and 1.01 / 0.86 by S δw): each model's α is its own, so the models' agreement tables
    differ; and MuJoCo's m_n in the planned frame has the predicted sign under ±Tz."""
    from grasp_planner.mechanics import slip

    grasp, forces = planned
    wrenches = [[0, 0, 0, 0, 0, 0.065], [0, 0, 0, 0, 0, -0.075]]
    result = simulate(grasp, forces, wrenches=wrenches, labels=["+Tz", "-Tz"], hold=0.1)
    for d in result.disturbances:
        assert d.predicted_slip("linear") and not d.predicted_slip("ellipse")
        f = np.concatenate([d.predicted_force[i, :len(forces[sl])]
                            for i, sl in enumerate(grasp.slices)])
        for m in ("linear", "ellipse", "exact", "box"):
            np.testing.assert_allclose(d.alpha[m], slip.alpha(f[None], grasp.contacts,
                                                              model=m)[0], rtol=1e-9)
        # the contacts that carry most of the twist: observed m_n has the predicted sign
        pred, obs = d.predicted_force[:, 3], d.result.force[:, 3]
        big = np.abs(pred) > 0.5 * np.max(np.abs(pred))
        assert np.all(np.sign(obs[big]) == np.sign(pred[big])), (d.label, pred, obs)
    onset = result.agreement("onset")
    predicted = {m: onset[m]["both"] + onset[m]["predicted_only"] for m in onset}
    assert predicted["linear"] == 2 and predicted["ellipse"] == 0


@pytest.mark.slow
def test_point_contacts_simulate_and_report():
    """tri_hand: three point contacts (condim 3) through the whole report section."""
    scene = gp.load_scene(SPHERE.parent / "tri_hand_sphere.yaml")
    grasp = gp.build_grasp(None, scene)
    forces = gp.optimize_forces(grasp).forces
    result = simulate(grasp, forces, samples=1, hold=0.5)
    assert [p.condim for p in result.params] == [3, 3, 3]
    assert result.holds and np.max(result.force_error()) < 0.05
    data = json.loads(json.dumps(result.to_dict()))
    assert len(data["disturbances"]) == 13 and data["force_change_error"]["disturbances"] >= 0


def test_hand_collisions_pair_every_link_but_the_pads_with_the_object(planned):
    """SimOptions(hand_collisions=True): one contact pair per collision geom of the URDF
    (palm and finger boxes), none for the fingertip links the pads stand for; without it,
    only the pads touch the object; the scene compiles with those pairs and steps."""
    from grasp_planner.sim import SimOptions, build_scene
    from grasp_planner.sim.run import Simulation

    grasp, forces = planned
    plain = build_scene(grasp, forces).spec
    every = build_scene(grasp, forces, SimOptions(hand_collisions=True)).spec
    pads = {p.name for p in plain.pairs}
    assert len(pads) == len(grasp.contacts)
    links = [p for p in every.pairs if p.name not in pads]
    tips = {c.frame for c in grasp.contacts}
    owners = {every.geom(p.geomname1).parent.name for p in links}
    assert "palm_link" in owners and not owners & tips
    # the Allegro URDF has one collision geom per link: every link but the four tips
    assert len(links) == sum(1 for g in plain.geoms if g.group == 0
                             and not g.name.startswith("pad_")) - len(tips) - 1
    sim = Simulation(grasp, forces, SimOptions(hand_collisions=True))
    assert sim.model.npair == len(every.pairs)
    assert np.isfinite(sim.run(0.05).drift)


def test_a_mesh_object_builds_with_its_mass_and_inertia(tmp_path):
    """build_scene takes a mesh object (its convex hull collides): the body has the file's
    mass and the uniform solid's inertia about the COM, that of the same box primitive."""
    import trimesh
    import yaml

    from grasp_planner.sim import build_scene

    path = tmp_path / "box.stl"
    doc = yaml.safe_load((SPHERE.parent / "allegro_box.yaml").read_text())
    size = doc["object"]["shape"]["box"]["size"]
    path.write_bytes(trimesh.exchange.stl.export_stl(trimesh.creation.box(extents=size)))
    grasp = gp.build_grasp(None, gp.load_scene(SPHERE.parent / "allegro_box.yaml"))
    forces = gp.optimize_forces(grasp, model="linear", objective="min_alpha").forces
    box = build_scene(grasp, forces).spec.compile()
    doc["object"]["shape"] = {"mesh": {"path": str(path)}}
    from grasp_planner.io.object_file import Scene

    scene = Scene.from_dict(doc, source=str(tmp_path / "mesh.yaml"))
    meshed = gp.build_grasp(None, scene)
    model = build_scene(meshed, forces).spec.compile()
    a, b = box.body("object"), model.body("object")
    assert b.mass[0] == pytest.approx(a.mass[0])
    np.testing.assert_allclose(np.sort(b.inertia), np.sort(a.inertia), rtol=1e-6)
