"""Drake as a second simulator (grasp_planner.sim.drake): the CLI choice everywhere; a short
hold in Drake and its cross-checks when Drake is installed."""

from __future__ import annotations

import functools
import importlib.util
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

import grasp_planner as gp
from grasp_planner.cli import command as cli

ROOT = Path(__file__).resolve().parents[2]
SPHERE = ROOT / "robots" / "allegro_sphere.yaml"
MESH = ROOT / "benchmarks" / "data" / "hex_prism_grasp.yaml"


def _no_drake(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "pydrake" else real(name, *a))


def test_simulator_drake_without_drake_exits_2_with_the_install_command(monkeypatch, capsys):
    _no_drake(monkeypatch)
    code = cli.main([str(SPHERE), "--simulate", "--simulator", "drake", "--no-disturbances"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("plan-grasp: error: Drake ")
    assert "needs pydrake, not installed" in err
    assert "pip install '.[drake]'" in err


def test_simulator_needs_simulate_and_is_a_choice(capsys):
    assert cli.main([str(SPHERE), "--simulator", "drake"]) == 2
    assert "--simulator: only with --simulate" in capsys.readouterr().err
    assert cli.main([str(SPHERE), "--simulate", "--simulator", "bullet"]) == 2
    assert "invalid choice: 'bullet'" in capsys.readouterr().err


def test_mujoco_still_refuses_a_mesh_object_but_drake_takes_it(monkeypatch):
    """The refusal of a mesh object is MuJoCo's: Drake's check lets it through."""
    from grasp_planner.errors import InputError
    from grasp_planner.sim.checks import check_handoff

    scene = gp.load_scene(MESH)
    with pytest.raises(InputError, match="a mesh has no MuJoCo geom"):
        check_handoff(scene, "--simulate")
    check_handoff(scene, "--simulate", "drake")  # no error


def test_matched_modulus_is_the_hertz_patch_of_a_hydroelastic_sphere():
    """E_H = 4R²f/(π a⁴) with a Hertz's; the pressure field E_H (1 − r/R) of a sphere pressed
    into a plane, integrated numerically, carries f at that patch radius."""
    from grasp_planner.sim.hydroelastic import matched_modulus

    R, e_star, f = 0.012, 2e6 / 0.75, 4.0
    E_H = matched_modulus(R, e_star, f)
    a = (3 * f * R / (4 * e_star)) ** (1 / 3)
    d = R - math.sqrt(R**2 - a**2)  # depth at which the sphere's rim on the plane is a
    rho = np.linspace(0.0, a, 20001)
    p = E_H * (1.0 - np.sqrt((R - d) ** 2 + rho**2) / R)
    force = float(np.sum((p[1:] * rho[1:] + p[:-1] * rho[:-1]) / 2 * np.diff(rho)) * 2 * np.pi)
    assert force == pytest.approx(f, rel=0.01)


pydrake = pytest.importorskip("pydrake")


@pytest.fixture(scope="module")
def held_ball():
    """The Allegro ball grasp held for a short time in Drake (pads only, as MuJoCo's)."""
    from grasp_planner.sim.drake import DrakeOptions, DrakeSimulation

    scene = gp.load_scene(SPHERE)
    grasp = gp.build_grasp(None, scene)
    forces = gp.optimize_forces(grasp, model="linear", objective="min_alpha").forces
    sim = DrakeSimulation(grasp, forces, DrakeOptions(hand_collision=False))
    sim.run(0.3)
    phase = sim.run(0.1)
    return grasp, forces, sim, phase


def test_drake_holds_the_ball_and_the_pads_carry_its_weight(held_ball):
    """At rest the pads' forces on the ball balance gravity and the file's external force:
    Σ R_i f_i + m g + F_ext = 0 within 2 % of the load (independent of the planner)."""
    grasp, _, sim, phase = held_ball
    assert phase.in_contact.all() and phase.drift < 1e-3 and (phase.cone < 1).all()
    force, touching, centroid, _, other = sim.contacts()
    assert touching.all() and other == 0
    # at the start, Drake's kinematics puts the pad links where pinocchio's does
    start = sim.plant.GetMyContextFromRoot(sim._initial)
    for link in sim.pad_bodies:
        X = sim.plant.EvalBodyPoseInWorld(start, link)
        np.testing.assert_allclose(X.translation(), sim._link_pose(link).p, atol=1e-9)
    # the patches stay near the planned points (the thumb's servo yields most: 2 mm)
    planned_points = np.array([c.position for c in grasp.contacts])
    assert np.linalg.norm(centroid - planned_points, axis=1).max() < 3e-3
    f_world = np.einsum("kij,kj->i", sim.R_plan, force[:, :3])
    scene = grasp.scene
    load = scene.object.mass * np.asarray(scene.gravity) + np.asarray(scene.external_wrench[:3])
    np.testing.assert_allclose(f_world, -load, atol=0.02 * np.linalg.norm(load))


def test_drake_patch_radius_is_hertz_at_the_measured_normal_force(held_ball):
    """Each pad's hydroelastic patch √(area/π) against Hertz a = (3 f_n R*/4E*)^(1/3) at the
    normal force Drake measures (R* the pad against the ball): within 6 % (the matched
    modulus is for a plane, (R/R*)^(1/12) = 2 % larger on the ball; the rest is meshing)."""
    grasp, _, sim, _ = held_ball
    force, _, _, radius, _ = sim.contacts()
    for k, c in enumerate(grasp.contacts):
        m = c.model
        r_star = 1 / (1 / m.fingertip_radius + 1 / grasp.scene.object.shape.radius)
        hertz = (3 * force[k, 2] * r_star / (4 * m.modulus / (1 - m.poisson**2))) ** (1 / 3)
        assert radius[k] == pytest.approx(hertz, rel=0.06), c.frame
    assert all(p.from_urdf and p.radius == 0.012 for p in sim.pads)  # the URDF's spheres


def test_cli_drake_simulation_section(tmp_path, monkeypatch, capsys):
    """``--simulator drake``: the report's simulation section is Drake's and validates."""
    from grasp_planner.sim import drake

    quick = functools.partial(drake.simulate, wrenches=[], settle=0.2, hold=0.1)
    monkeypatch.setattr(drake, "simulate", quick)
    out = tmp_path / "r.json"
    code = cli.main([str(ROOT / "robots" / "tri_hand_sphere.yaml"), "--no-disturbances",
                     "--simulate", "--simulator", "drake", "--json", str(out)])
    assert code == 0
    assert "simulation (Drake, hydroelastic pads, lagged SAP): holds" in capsys.readouterr().out
    data = json.loads(out.read_text())
    sim = data["simulation"]
    assert sim["engine"] == "drake" and sim["cone"] == "patch"
    # point contacts stay point contacts in Drake: no hydroelastic modulus
    assert all(c["condim"] == 3 and c["hydroelastic_modulus"] == 0
               for c in sim["contacts"].values())
    pytest.importorskip("jsonschema")
    from grasp_planner.report.schema import validate

    validate(data)


def test_mujoco_options_are_refused_by_drake(held_ball):
    from grasp_planner.errors import InputError
    from grasp_planner.sim import SimOptions
    from grasp_planner.sim.drake import DrakeSimulation

    grasp, forces, _, _ = held_ball
    with pytest.raises(InputError, match="options: Drake takes DrakeOptions"):
        DrakeSimulation(grasp, forces, SimOptions())


def test_drake_reads_stl_collision_meshes_as_obj_and_no_visuals(tmp_path):
    """Drake's convex hulls take no STL: each STL collision mesh is handed over as an OBJ
    of the same triangles, and the visuals (COLLADA on the panda) are left out."""
    import trimesh

    from grasp_planner.sim.drake import _drake_urdf

    stl = tmp_path / "pad.STL"
    trimesh.creation.box(extents=[0.02, 0.01, 0.005]).export(stl)
    text = (f'<robot name="r"><link name="a"><visual><geometry><mesh filename="file://{stl}"/>'
            f'</geometry></visual><collision><geometry><mesh filename="file://{stl}"/>'
            '</geometry></collision></link></robot>')
    out = _drake_urdf(text, tmp_path)
    assert "<visual" not in out and ".STL" not in out
    (name,) = re.findall(r'filename="file://([^"]+)"', out)
    obj = trimesh.load_mesh(name)
    assert name.endswith(".obj")
    np.testing.assert_allclose(obj.bounds, trimesh.load_mesh(stl).bounds, atol=1e-9)
