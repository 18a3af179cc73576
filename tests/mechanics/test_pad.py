"""Pad stiffness from the contact mechanics: closed forms, the Hertz law, overrides, the plan."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.integrate import quad

import grasp_planner as gp
from grasp_planner.errors import InputError
from grasp_planner.io.object_file import Scene
from grasp_planner.mechanics.contact import PointContact, SoftContact, VerySoftContact
from grasp_planner.mechanics.friction import Coulomb
from grasp_planner.mechanics.grasp import Grasp, PadStiffness
from grasp_planner.mechanics.pad import (
    MIN_FORCE,
    at_forces,
    contact_moduli,
    depends_on_forces,
    model_pad_stiffness,
)
from grasp_planner.mechanics.stiffness import contact_stiffness, pad_compliance

ROOT = Path(__file__).resolve().parents[2]
SPHERE = ROOT / "robots" / "allegro_sphere.yaml"


def hertz_force(delta, R, E_star):
    """Hertz: F = (4/3) E* R^½ δ^(3/2) [N] for indentation δ [m]."""
    return 4.0 / 3.0 * E_star * math.sqrt(R) * delta**1.5


@pytest.mark.parametrize(("f_n", "R", "E", "nu"), [(4.8, 0.012, 2.0e6, 0.5),
                                                   (0.7, 0.008, 5.0e5, 0.3),
                                                   (15.0, 0.02, 1.0e7, 0.0)])
def test_hertz_normal_stiffness_is_the_slope_of_the_force_indentation_law(f_n, R, E, nu):
    model = SoftContact(fingertip_radius=R, modulus=E, poisson=nu)
    E_star = E / (1 - nu**2)
    pad = model_pad_stiffness(model, f_n)
    a = float(model.patch_radius(f_n))
    delta = a**2 / R  # Hertz indentation
    assert hertz_force(delta, R, E_star) == pytest.approx(f_n, rel=1e-12)
    assert pad.normal == pytest.approx(3.0 * f_n / (2.0 * delta), rel=1e-12)  # k = 3F/(2δ)
    assert pad.normal == pytest.approx(2.0 * E_star * a, rel=1e-12)
    h = 1e-4 * delta  # central difference of F(δ): error O(h²) ≈ 1e-9 relative
    slope = (hertz_force(delta + h, R, E_star) - hertz_force(delta - h, R, E_star)) / (2 * h)
    assert pad.normal == pytest.approx(slope, rel=1e-7)
    assert pad.source == "hertz"


def test_mindlin_tangential_stiffness_is_the_initial_slope_of_mindlins_law():
    """Mindlin on a rigid object: δ_t = 3μP(2 − ν)/(16 G a) · (1 − (1 − Q/μP)^(2/3))."""
    mu, P, E, nu = 0.8, 4.8, 2.0e6, 0.5
    model = SoftContact(Coulomb(mu), modulus=E, poisson=nu)
    a, G = float(model.patch_radius(P)), E / (2 * (1 + nu))

    def shift(Q):
        return 3 * mu * P * (2 - nu) / (16 * G * a) * (1 - (1 - Q / (mu * P)) ** (2 / 3))

    Q = 1e-6 * mu * P  # no partial slip yet
    k_t = model_pad_stiffness(model, P).tangential
    assert k_t == pytest.approx(Q / shift(Q), rel=1e-5)
    assert k_t == pytest.approx(8 * G / (2 - nu) * a, rel=1e-12)
    # partial slip softens the contact: the secant near the friction limit is below k_t
    assert (0.9 * mu * P) / shift(0.9 * mu * P) < 0.8 * k_t


def test_torsional_stiffness_integrates_the_bonded_patch_traction():
    """Reissner–Sagoci: twisting a bonded patch by β gives τ(r) = 4Gβr / (π√(a² − r²))."""
    model = SoftContact(modulus=3.0e6, poisson=0.4)
    f_n, beta = 2.5, 1e-3
    a, G = float(model.patch_radius(f_n)), 3.0e6 / (2 * 1.4)
    torque, _ = quad(lambda r: 2 * np.pi * r**2 * 4 * G * beta * r / (np.pi * np.sqrt(a**2 - r**2)),
                     0.0, a)
    assert model_pad_stiffness(model, f_n).torsional == pytest.approx(torque / beta, rel=1e-8)


def test_the_issue_numbers_for_the_allegro_pad():
    """R = 12 mm, E = 2 MPa, ν = 0.5 at 4.8 N: a ≈ 2.5 mm, k_n ≈ 13.5 kN/m, k_t ≈ 9 kN/m."""
    pad = model_pad_stiffness(SoftContact(), 4.8)
    a = (3 * 4.8 * 0.012 / (4 * 2.0e6 / 0.75)) ** (1 / 3)
    assert a == pytest.approx(2.53e-3, rel=2e-3)
    assert pad.normal == pytest.approx(13.5e3, rel=5e-3)
    assert pad.tangential == pytest.approx(9.0e3, rel=5e-3)
    assert pad.torsional == pytest.approx(16 / 3 * (2.0e6 / 3) * a**3, rel=1e-12)


def test_contact_moduli_rigid_identical_and_dissimilar():
    E, nu = 2.0e6, 0.5
    G = E / (2 * (1 + nu))
    np.testing.assert_allclose(contact_moduli(E, nu), [E / (1 - nu**2), G / (2 - nu), G])
    np.testing.assert_allclose(contact_moduli(E, nu, E, nu),
                               [E / (2 * (1 - nu**2)), G / (2 * (2 - nu)), G / 2])
    np.testing.assert_allclose(contact_moduli(E, nu, 1e6 * E, 0.3), contact_moduli(E, nu),
                               rtol=2e-6)
    # an explicit effective radius (object curvature) enters through a = (3FR*/(4E*))^(1/3)
    R_star = 1 / (1 / 0.012 + 1 / 0.045)
    k = model_pad_stiffness(SoftContact(), 3.0, radius=R_star).normal
    assert k == pytest.approx(2 * E / (1 - nu**2) * (3 * 3.0 * R_star * (1 - nu**2) / (4 * E))
                              ** (1 / 3), rel=1e-12)


def test_flat_punch_and_layer_forms_of_a_very_soft_pad():
    E, nu, a = 1.0e6, 0.5, 0.006
    G = E / 3
    half_space = VerySoftContact(radius=a, modulus=E, poisson=nu)
    for f in (0.5, 12.0):  # a fixed patch: the same pad at every force
        pad = model_pad_stiffness(half_space, f)
        np.testing.assert_allclose([pad.normal, pad.tangential, pad.torsional],
                                   [2 * E / (1 - nu**2) * a, 8 * G / (2 - nu) * a,
                                    16 / 3 * G * a**3], rtol=1e-12)
        assert pad.source == "flat_punch"
    h = 0.002
    layer = model_pad_stiffness(VerySoftContact(radius=a, modulus=E, poisson=nu, thickness=h), 3)
    np.testing.assert_allclose([layer.normal, layer.tangential, layer.torsional],
                               [E * np.pi * a**2 / h, G * np.pi * a**2 / h,
                                G * np.pi * a**4 / (2 * h)], rtol=1e-12)
    assert layer.source == "layer"
    with pytest.raises(InputError, match="patch.thickness: must be > 0"):
        VerySoftContact(thickness=0.0)


def test_at_forces_resolves_missing_components_only():
    models = [SoftContact(), SoftContact(), PointContact(), SoftContact()]
    pads = [PadStiffness(None, None, None, "model"), PadStiffness(5e3, None, None, "file"),
            PadStiffness(None, None, None, "model"), PadStiffness(1e3, 2e3, 0.1, "file")]
    normals = -np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0.0]])
    g = Grasp.from_contacts(-0.03 * normals, normals, models, np.zeros(3), pads=pads)
    assert depends_on_forces(g)
    with pytest.raises(InputError, match="at_forces"):
        pad_compliance(g)
    forces = np.zeros(g.m)
    forces[g.normal_index] = [2.0, 3.0, 1.0, 0.0]
    held = at_forces(g, forces)
    p0, p1, p2, p3 = (c.pad for c in held.contacts)
    assert p0 == model_pad_stiffness(SoftContact(), 2.0)
    assert (p1.normal, p1.source) == (5e3, "file+hertz")
    assert p1.tangential == model_pad_stiffness(SoftContact(), 3.0).tangential
    assert (p2.normal, p2.tangential, p2.source) == (2000.0, 1000.0, "default")  # no patch
    assert p3 is pads[3]  # given in full: untouched
    assert model_pad_stiffness(SoftContact(), 0.0) == model_pad_stiffness(SoftContact(), MIN_FORCE)
    assert g.contacts[0].pad is pads[0]  # the original grasp is not modified
    K = contact_stiffness(held)  # pads only: K = C_pad⁻¹
    assert K[2, 2] == pytest.approx(p0.normal) and K[1, 1] == pytest.approx(p0.tangential)


def _close(section, pad: PadStiffness) -> bool:
    reported, expected = section.to_dict(), pad.to_dict()
    return reported["source"] == expected["source"] and all(
        reported[k] == pytest.approx(expected[k], rel=1e-9)
        for k in ("normal", "tangential", "torsional"))


def _scene(**edits) -> dict:
    data = yaml.safe_load(SPHERE.read_text())
    for path, value in edits.items():
        node = data
        keys = path.split("/")
        for key in keys[:-1]:
            node = node[int(key)] if key.isdigit() else node[key]
        node[keys[-1]] = value
    return data


def test_file_overrides_per_contact_over_all_over_the_model():
    data = _scene(**{"stiffness/pad": {"normal": 3000.0, "torsional": 0.02},
                     "contacts/1/pad_stiffness": {"normal": 8000.0, "tangential": 4000.0}})
    scene = Scene.from_dict(data)
    c0, c1 = scene.contacts[0].pad, scene.contacts[1].pad
    assert (c0.normal, c0.tangential, c0.torsional, c0.source) == (3000.0, None, 0.02, "file")
    assert (c1.normal, c1.tangential, c1.torsional) == (8000.0, 4000.0, 0.02) and c1.is_complete
    plain = Scene.from_dict(_scene())
    assert plain.pad is None and not plain.contacts[0].pad.is_complete


@pytest.mark.parametrize(("edits", "expected"), [
    ({"contacts/2/pad_stiffness": {"normal": -5.0}},
     r"<dict>: contacts\[2\]\.pad_stiffness\.normal: must be > 0 \(got -5\.0\)$"),
    ({"stiffness/pad": {"normall": 5.0}},
     r"<dict>: stiffness\.pad\.normall: unknown key; did you mean 'normal'"),
    ({"contacts/0/model": "point", "contacts/0/patch": None,
      "contacts/0/pad_stiffness": {"torsional": 0.1}},
     r"<dict>: contacts\[0\]\.pad_stiffness\.torsional: a point contact transmits no torsion$"),
    ({"contacts/0/model": "very_soft", "contacts/0/patch": {"thickness": 0}},
     r"<dict>: contacts\[0\]\.patch\.thickness: must be > 0 \(got 0\)$"),
])
def test_bad_pad_stiffness_is_one_line(edits, expected):
    with pytest.raises(InputError, match=expected):
        Scene.from_dict(_scene(**edits))


@pytest.fixture(scope="module")
def sphere_plan():
    scene = gp.load_scene(SPHERE)
    report = gp.plan("allegro_right_hand", scene, samples=400, redistribute=False)
    return scene, report


def test_plan_uses_and_reports_the_pads_at_the_planned_forces(sphere_plan):
    scene, report = sphere_plan
    grasp = gp.build_grasp(gp.load_hand("allegro_right_hand"), scene)
    forces = np.concatenate([c.force for c in report.contacts])
    for c, model in zip(report.contacts, grasp.models, strict=True):
        assert _close(c.pad_stiffness, model_pad_stiffness(model, c.force[2]))
    # the disturbance statistics are those of the stiffness at these forces
    held = at_forces(grasp, forces)
    stats = gp.analysis.disturbances.evaluate_disturbances(
        held, forces, gp.mechanics.stiffness.force_sensitivity(held),
        gp.analysis.disturbances.sample_wrenches(1.0, 0.05, 400, 0))
    assert report.disturbances.slip_fraction == stats.slip_fraction
    assert report.disturbances.alpha_max == pytest.approx(stats.alpha_max, rel=1e-9)
    assert report.to_dict()["contacts"][0]["pad_stiffness"]["source"] == "hertz"


def test_robust_plan_iterates_to_pads_at_its_own_forces():
    scene = gp.load_scene(SPHERE)
    report = gp.plan("allegro_right_hand", scene, objective="robust", robust_set="cross",
                     samples=200, redistribute=False)
    assert report.status == "holds"
    assert any("pad stiffness at the planned forces after" in n for n in report.notes)
    grasp = gp.build_grasp(gp.load_hand("allegro_right_hand"), scene)
    for c, model in zip(report.contacts, grasp.models, strict=True):
        assert _close(c.pad_stiffness, model_pad_stiffness(model, c.force[2]))
    # the robust forces keep every vertex disturbance inside the limit surface with the
    # stiffness at those forces (to the fixed point's tolerance)
    forces = np.concatenate([c.force for c in report.contacts])
    held = at_forces(grasp, forces)
    vertices = gp.analysis.disturbances.vertex_wrenches(1.0, 0.05, kind="cross")
    sensitivity = gp.mechanics.stiffness.force_sensitivity(held)
    alpha = gp.analysis.disturbances.disturbed_alpha(held, forces, sensitivity, vertices)
    assert alpha.max() <= 1.0 + 1e-3


def test_table_shows_the_pad_stiffness(sphere_plan):
    from rich.console import Console

    from grasp_planner.viz.tables import print_report

    console = Console(width=120, record=True)
    print_report(copy.deepcopy(sphere_plan[1]), console)
    text = console.export_text()
    k = sphere_plan[1].contacts[0].pad_stiffness
    assert "pad stiffness at the planned forces" in text
    assert f"{k.normal / 1e3:.3g}" in text and "hertz" in text


def test_loaded_force_change_follows_the_pads_along_a_large_push(planned):
    """Under pushes of 8 N (eight times the file's disturbance radius) the midpoint fixed
    point δf = S(f + δf/2) δw is within a tenth of the first-order S(f) δw's error of the
    load path integrated finely (δf' = S(f + δf) δw, 200 midpoint steps) in the torsional
    moments (where the pads matter most: 3–12 % first-order error; the forces move by
    < 1 %), satisfies its own fixed point, and tends to S δw for small pushes; pads that
    do not depend on the force give S δw exactly."""
    from grasp_planner.mechanics.pad import loaded_force_change
    from grasp_planner.mechanics.stiffness import force_sensitivity

    grasp, forces = planned
    W = 8.0 * np.vstack([np.eye(6)[:3], -np.eye(6)[:3]])
    S0 = force_sensitivity(at_forces(grasp, forces))
    torsion = [sl.start + 3 for sl in grasp.slices]  # m_n of each soft contact
    mid = loaded_force_change(grasp, forces, W)
    for w, df in zip(W, mid, strict=True):
        ref = np.zeros_like(forces)
        for _ in range(200):  # the load path s ∈ [0, 1], midpoint steps of 1/200
            half = ref + 0.5 / 200 * force_sensitivity(at_forces(grasp, forces + ref)) @ w
            ref = ref + force_sensitivity(at_forces(grasp, forces + half)) @ w / 200
        first_error = np.max(np.abs(S0 @ w - ref)[torsion])
        assert first_error > 0.02 * np.max(np.abs(ref[torsion]))  # the pads matter here
        assert np.max(np.abs(df - ref)[torsion]) < 0.1 * first_error
        np.testing.assert_allclose(
            df, force_sensitivity(at_forces(grasp, forces + 0.5 * df)) @ w, rtol=1e-7)
    small = loaded_force_change(grasp, forces, 1e-4 * W)
    np.testing.assert_allclose(small, 1e-4 * W @ S0.T, rtol=1e-4, atol=1e-12)
    fixed = at_forces(grasp, forces)  # every pad complete: nothing depends on the force
    np.testing.assert_array_equal(loaded_force_change(fixed, forces, W),
                                  W @ force_sensitivity(fixed).T)
    # a push that separates a contact at first order keeps the first-order change
    normal = grasp.normal_index
    apart = [w for w in 20 * W if np.any(forces[normal] + (S0 @ w)[normal] <= 0)]
    assert apart
    np.testing.assert_array_equal(loaded_force_change(grasp, forces, apart[:1]),
                                  np.asarray(apart[:1]) @ S0.T)
    with pytest.raises(InputError, match="wrenches"):
        loaded_force_change(grasp, forces, np.ones((2, 5)))
