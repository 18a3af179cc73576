"""Stability of grasps: closed forms, an independent finite-difference model, unstable boxes.

The explicit model here (:func:`energy`) is the potential the module docstring of
grasp_planner.analysis.stability states, written out without any of its formulas: the object is
moved by exp coordinates, the hand by Pinocchio's forward kinematics (or the constant J of
a grasp without a hand), and the gap is the shape's own signed distance from the
fingertip's centre. Its central-difference Hessian must equal the analytic one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import grasp_planner as gp
from grasp_planner.analysis import stability as st
from grasp_planner.analysis.planner import analyse
from grasp_planner.geometry.frames import tangent_basis
from grasp_planner.geometry.shapes import Box, Sphere
from grasp_planner.io.reference_grasps import squeeze_forces
from grasp_planner.mechanics.contact import PointContact, SoftContact, VerySoftContact
from grasp_planner.mechanics.friction import Coulomb
from grasp_planner.mechanics.grasp import Grasp, PadStiffness
from grasp_planner.mechanics.stiffness import grasp_length, pad_compliance

ROBOTS = Path(__file__).resolve().parents[2] / "robots"


def _exp(phi):
    th = np.linalg.norm(phi)
    K = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
    if th < 1e-12:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th**2 * K @ K


def energy(grasp, forces, geometry, shape=None, to_object=None):
    """U(z), z = [δq (nv); δp (3); φ (3)]: servos, pads and preloads of every contact.

    ``shape``/``to_object`` default to the grasp's scene (shape, hand → object frame).
    """
    import pinocchio as pin

    hand = grasp.hand
    nv = 0 if grasp.J is None else grasp.J.shape[1]
    if shape is None:
        shape = grasp.scene.object.shape
        to_object = grasp.scene.object.pose.transform_hand_to_object
    com = grasp.com
    C = pad_compliance(grasp)
    q0 = None if hand is None else np.asarray(grasp.q, float)
    if hand is not None:
        data = pin.Data(hand.model)
        pin.framesForwardKinematics(hand.model, data, q0)
    items = []
    for c, sl, g in zip(grasp.contacts, grasp.slices, geometry, strict=True):
        f, block = forces[sl], C[sl, sl]
        rho = g.centre_distance  # the fingertip centre's distance from the surface, ρ − δ
        item = dict(n=c.normal, p=c.position, rho=rho, fn=f[2],
                    Ft=c.rotation[:, :2] @ f[:2], m=f[3] if c.dim == 4 else 0.0,
                    kn=1 / block[2, 2], kt=1 / block[0, 0],
                    kth=1 / block[3, 3] if c.dim == 4 else 0.0)
        if hand is not None:
            M = data.oMf[hand.frame_id(c.frame)]
            item.update(fid=hand.frame_id(c.frame), R0=np.array(M.rotation),
                        off=M.rotation.T @ (c.position - M.translation),
                        cen=M.rotation.T @ (c.position - rho * c.normal - M.translation))
        elif nv:
            item.update(Jlin=c.rotation @ grasp.J[sl][:3],
                        Jth=grasp.J[sl][3] if c.dim == 4 else np.zeros(nv))
        centre = c.position - rho * c.normal
        item["gap0"] = float(shape.signed_distance(to_object(centre))) - rho
        items.append(item)
    tau = grasp.J.T @ forces if nv else np.zeros(0)
    k = np.asarray(grasp.joint_stiffness, float) if nv else np.zeros(0)

    def U(z):
        dq, dp, phi = z[:nv], z[nv:nv + 3], z[nv + 3:]
        R = _exp(phi)
        e = 0.5 * dq @ (k * dq) - tau @ dq - grasp.w_ext @ np.concatenate([dp, phi])
        if hand is not None:
            d = pin.Data(hand.model)
            pin.framesForwardKinematics(hand.model, d, pin.integrate(hand.model, q0, dq))
        for it in items:
            if hand is not None:
                M = d.oMf[it["fid"]]
                xf = M.rotation @ it["off"] + M.translation
                cf = M.rotation @ it["cen"] + M.translation
                th_f = it["n"] @ pin.log3(M.rotation @ it["R0"].T)
            else:
                move = it["Jlin"] @ dq if nv else np.zeros(3)
                xf, cf = it["p"] + move, it["p"] - it["rho"] * it["n"] + move
                th_f = it["Jth"] @ dq if nv else 0.0
            seen = com + R.T @ (cf - com - dp)  # the centre in the object's reference pose
            # measured from the planned state: a contact point may sit within the surface
            # tolerance of the shape rather than on it
            gap = float(shape.signed_distance(to_object(seen))) - it["rho"] - it["gap0"]
            D = com + dp + R @ (it["p"] - com) - xf
            P = np.eye(3) - np.outer(it["n"], it["n"])
            th = it["n"] @ phi - th_f
            e += (-it["fn"] * gap + 0.5 * it["kn"] * gap**2 - it["Ft"] @ D
                  + 0.5 * it["kt"] * (P @ D) @ (P @ D) + 0.5 * it["kth"] * th**2 - it["m"] * th)
        return e

    return U, nv


def fd_hessian(U, steps):
    n = len(steps)
    H = np.zeros((n, n))
    E = np.diag(steps)
    for i in range(n):
        for j in range(i, n):
            H[i, j] = H[j, i] = (U(E[i] + E[j]) - U(E[i] - E[j]) - U(E[j] - E[i])
                                 + U(-E[i] - E[j])) / (4 * steps[i] * steps[j])
    return H


def _scaled(grasp, H, nv):
    L = grasp_length(grasp)
    D = np.r_[np.ones(nv), 1, 1, 1, 1 / L, 1 / L, 1 / L]
    return D[:, None] * H * D[None, :]


def _pinch(N, R=0.03, rho=0.012, kt=800.0, kn=3000.0, kth=0.05, models=None, mass=0.0):
    """Two opposed fingertips (pads only) squeezing a sphere of radius R with N each."""
    models = models or [SoftContact(Coulomb(0.8))] * 2
    g = Grasp.from_contacts([[R, 0, 0], [-R, 0, 0]], [[-1, 0, 0], [1, 0, 0]], models,
                            com=np.zeros(3), w_ext=[0, 0, -mass * 9.81, 0, 0, 0],
                            pads=[PadStiffness(kn, kt, kth)] * 2)
    geo = [st.ContactGeometry((np.eye(3) - np.outer(c.normal, c.normal)) / R, rho)
           for c in g.contacts]
    return g, squeeze_forces(g, N, torsion=0.0), geo


@pytest.mark.parametrize("side", [0.98, 1.02])
def test_sphere_pinch_flips_at_the_closed_form_squeeze(side):
    """Lateral stiffness 2 k_t − 2 N/(R + ρ): stable below N* = k_t (R + ρ), unstable above."""
    R, rho, kt = 0.03, 0.012, 800.0
    n_star = kt * (R + rho)
    g, f, geo = _pinch(side * n_star, R, rho, kt)
    s = st.analyse(g, f, geometry=geo)
    lateral = 2 * kt - 2 * side * n_star / (R + rho)
    assert s.kind == "object" and s.min_eigenvalue == pytest.approx(lateral, rel=1e-9)
    assert s.stable == (side < 1)
    assert abs(s.mode[0]) < 1e-9 and np.linalg.norm(s.mode[3:]) < 1e-9  # sideways, no turn
    assert sorted(d[0] for d in s.drivers) == ["contact_0", "contact_1"]
    assert all(v == pytest.approx(-side * n_star / (R + rho), rel=1e-9) for _, v in s.drivers)
    assert ("unstable" in s.reason() and "contact_0" in s.reason()) == (side > 1)


@pytest.mark.parametrize("side", [0.98, 1.02])
def test_pressed_in_pads_move_the_pinch_flip_to_the_closed_form_squeeze(side):
    """Pads pressed in by δ = N/k_n (linear pads): the fingertip centres sit R + ρ − δ from
    the ball's centre, the lateral stiffness is 2 k_t − 2 N/(R + ρ − N/k_n) and the pinch
    turns unstable where k_t (R + ρ − N/k_n) = N: N* = k_t (R + ρ) / (1 + k_t / k_n)."""
    R, rho, kt, kn = 0.03, 0.012, 800.0, 3000.0
    n_star = kt * (R + rho) / (1 + kt / kn)
    g, f, _ = _pinch(side * n_star, R, rho, kt, kn)
    geo = [st.ContactGeometry((np.eye(3) - np.outer(c.normal, c.normal)) / R, rho,
                              indentation=st.indentation(c, f[sl][2]))
           for c, sl in zip(g.contacts, g.slices, strict=True)]
    assert [x.indentation for x in geo] == pytest.approx([side * n_star / kn] * 2, rel=1e-12)
    s = st.analyse(g, f, geometry=geo)
    N = side * n_star
    assert s.min_eigenvalue == pytest.approx(2 * kt - 2 * N / (R + rho - N / kn), rel=1e-9)
    assert s.stable == (side < 1)
    # without the indentation the same squeeze is stable on both sides (N* = k_t (R + ρ))
    assert st.analyse(g, f, geometry=[st.ContactGeometry(x.curvature, rho) for x in geo]).stable


def test_indentation_of_linear_and_hertz_pads_and_its_limit():
    """δ = f_n/k_n for a linear pad, 3 f_n/(2 k_n) = a²/R for a Hertz pad (at its own f_n);
    the planned forces give it to contact_geometry, and a pad pressed in as far as the
    fingertip radius is a one-line InputError, not a Hessian."""
    from grasp_planner.mechanics.pad import at_forces, contact_moduli

    result = analyse(None, ROBOTS / "allegro_sphere.yaml", disturbances=False)
    g, f = at_forces(result.grasp, result.forces), result.forces
    c, fn = g.contacts[0], f[g.slices[0]][2]
    assert c.pad.source == "hertz" and fn > 0
    # Hertz: f_n = (4/3) E* √R* δ^(3/2), R* of the fingertip and the 90 mm ball together
    e_star = contact_moduli(c.model.modulus, c.model.poisson)[0]
    r_star = 1 / (1 / c.model.fingertip_radius + 1 / 0.045)
    delta = (3 * fn / (4 * e_star * np.sqrt(r_star))) ** (2 / 3)
    assert st.indentation(c, fn) == pytest.approx(delta, rel=1e-9)
    geo = st.contact_geometry(g, f)
    assert geo[0].indentation == st.indentation(c, fn) and "pressed in" in geo[0].source
    assert all(x.indentation == 0.0 for x in st.contact_geometry(g))
    box = _compliant_plate(12.0)[0]
    assert st.indentation(box.contacts[0], 12.0) == pytest.approx(12.0 / 32000.0, rel=1e-12)
    with pytest.raises(gp.InputError, match="pressed in by 13 mm, as far as the fingertip"):
        st.gap_hessian([0.0, 0.0, 0.03], [0.0, 0.0, -1.0], np.zeros(3),
                       st.ContactGeometry(np.zeros((3, 3)), 0.012, indentation=0.013))


def test_point_pinch_has_a_neutral_spin_and_a_flat_tip_only_the_sphere():
    """Point contacts: the spin about the pinch axis is free (neutral, left out); ρ = 0
    gives the lateral term −2N/R."""
    R, kt, N = 0.03, 800.0, 10.0
    g, f, geo = _pinch(N, R, 0.0, kt, models=[PointContact(Coulomb(0.8))] * 2)
    s = st.analyse(g, f, geometry=geo)
    assert len(s.neutral) == 1 and "axis [+1.000, +0.000, +0.000]" in s.neutral[0]
    assert s.min_eigenvalue == pytest.approx(2 * kt - 2 * N / R, rel=1e-9) and s.stable


def test_squeezed_face_gains_tilt_stiffness_2N_a_plus_rho():
    """A face between two held fingertips: H_φyφy = 2 k_t a² + 2 N (a + ρ) (rocking)."""
    a, rho, kt, N = 0.025, 0.012, 900.0, 7.0
    g = Grasp.from_contacts([[-a, 0, 0], [a, 0, 0]], [[1, 0, 0], [-1, 0, 0]],
                            [PointContact(Coulomb(0.8))] * 2, com=np.zeros(3),
                            pads=[PadStiffness(3000.0, kt, 0.05)] * 2)
    f = squeeze_forces(g, N, torsion=0.0)
    H = st.hessian(g, f, [st.ContactGeometry(np.zeros((3, 3)), rho)] * 2)
    assert H[4, 4] == pytest.approx(2 * kt * a**2 + 2 * N * (a + rho), rel=1e-12)
    # pads pressed in by δ: the lever of the squeeze against tilting is a + ρ − δ
    delta = N / 3000.0
    H = st.hessian(g, f, [st.ContactGeometry(np.zeros((3, 3)), rho, indentation=delta)] * 2)
    assert H[4, 4] == pytest.approx(2 * kt * a**2 + 2 * N * (a + rho - delta), rel=1e-12)


def _compliant_plate(N, a=0.025, rho=0.012, ell=0.06, k=2.0, kt=21000.0, offset=0.0):
    """A plate of half-thickness a squeezed along x by two fingers that translate with J =
    ℓ Rᵀ (3 joints each, stiffness k: k_f = k/ℓ² [N/m]) onto sphere tips of radius ρ."""
    P = np.array([[-a, offset, 0.0], [a, -offset, 0.0]])
    normals = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    J = np.zeros((8, 6))
    for i in range(2):
        J[4 * i:4 * i + 3, 3 * i:3 * i + 3] = tangent_basis(normals[i]).T * ell
    g = Grasp.from_contacts(P, normals, [VerySoftContact(Coulomb(0.6), radius=0.006)] * 2,
                            com=np.zeros(3), J=J, joint_stiffness=np.full(6, k),
                            pads=[PadStiffness(32000.0, kt, 0.77)] * 2)
    return g, squeeze_forces(g, N, torsion=0.0), [st.ContactGeometry(np.zeros((3, 3)), rho)] * 2


def _tilt_stiffness(N, a, rho, kt, kf):
    """Per finger: N (a + ρ) + k_t a² − (N + k_t a)² / (k_t + k_f) (fingertip free to
    slide sideways on its finger spring k_f: the turning normal pushes it)."""
    return 2 * (N * (a + rho) + kt * a**2 - (N + kt * a) ** 2 / (kt + kf))


@pytest.mark.parametrize("side", [0.97, 1.03])
def test_squeezed_plate_on_compliant_fingers_flips_where_the_fingers_give_way(side):
    """The tilt stiffness of the plate falls with the squeeze once the fingertips can move:
    the Schur complement's φ_z entry is the closed form, and the grasp turns unstable at
    its root N*; held fingertips (no J) stay stable there."""
    a, rho, ell, k, kt = 0.025, 0.012, 0.1, 2.0, 21000.0
    kf = k / ell**2
    roots = np.roots([-2 / (kt + kf), 2 * (a + rho) - 4 * kt * a / (kt + kf),
                      2 * kt * a**2 - 2 * (kt * a) ** 2 / (kt + kf)])
    n_star = float(min(r.real for r in roots if r.real > 0))
    g, f, geo = _compliant_plate(side * n_star, a, rho, ell, k, kt)
    s = st.analyse(g, f, geometry=geo)
    assert s.object_stiffness[5, 5] == pytest.approx(
        _tilt_stiffness(side * n_star, a, rho, kt, kf), rel=1e-8)
    assert s.stable == (side < 1)
    if not s.stable:
        assert "rotation about axis [+0.000, +0.000, +1.000]" in s.mode_description
    held = Grasp.from_contacts([c.position for c in g.contacts], [c.normal for c in g.contacts],
                               g.models, com=np.zeros(3), pads=[c.pad for c in g.contacts])
    assert st.analyse(held, f, geometry=geo).stable


def test_offset_squeezed_plate_on_compliant_fingers_is_unstable_with_its_drivers():
    """The offset opposed pinch (20 N, offset 5 mm, fingers 200 N/m sideways): unstable,
    the mode turns the plate, both contacts drive it; the fingertips-held model calls the
    same forces stable (the rocking term 2N(a + ρ))."""
    g, f, geo = _compliant_plate(20.0, ell=0.1, offset=0.005)
    assert f[0] != 0.0  # the offset couple is carried by friction
    s = st.analyse(g, f, geometry=geo)
    assert not s.stable and s.kind == "object" and s.min_eigenvalue < -100.0
    assert {d[0] for d in s.drivers} == {"contact_0", "contact_1"}
    assert s.elastic > 0 > s.geometric and s.elastic + s.geometric == pytest.approx(
        s.min_eigenvalue, rel=1e-9)


@pytest.mark.parametrize("case", ["pinch_gravity", "compliant_plate"])
def test_hessian_matches_finite_differences_of_the_potential_without_a_hand(case):
    if case == "pinch_gravity":  # tangential preloads (gravity on the pads) and torsion
        g, f, geo = _pinch(6.0, mass=0.2)
        shape = Sphere(0.03)
    else:
        g, f, geo = _compliant_plate(12.0, ell=0.08, offset=0.004)
        shape = Box((0.05, 0.2, 0.2))
    U, nv = energy(g, f, geo, shape, lambda x: x)
    steps = np.r_[np.full(nv, 1e-4), np.full(3, 1e-5), np.full(3, 1e-4)]
    H_fd, H = fd_hessian(U, steps), st.hessian(g, f, geo)
    err = np.abs(_scaled(g, H - H_fd, nv)).max() / np.abs(_scaled(g, H, nv)).max()
    assert err < 1e-6, err


@pytest.mark.parametrize("name", ["tri_hand_sphere", "allegro_cylinder", "allegro_box"])
def test_hessian_matches_finite_differences_with_the_hand(name):
    """Point tips on URDF spheres (tri hand), soft pads on a cylinder's side (curvature in
    one direction), very soft pads on box faces: the analytic hand–object Hessian, geometric
    part included, equals the explicit model's second differences along 16 random
    directions y (length-scaled [δq; δp; L φ]; a symmetric matrix whose quadratic form
    vanishes on random directions is zero)."""
    result = analyse(None, ROBOTS / f"{name}.yaml", disturbances=False)
    g, f = result.grasp, result.forces
    geo = st.contact_geometry(g, f)  # the pads pressed in by the planned forces
    assert all(x.indentation > 0 for x in geo)
    U, nv = energy(g, f, geo)
    elastic, parts, kin = st.hessian(g, f, geo, parts=True)
    H = _scaled(g, elastic + sum(parts), nv)
    geometric = np.abs(_scaled(g, sum(parts), nv)).max()
    assert kin.modelled and geometric > 1.0  # the geometric part is there and not tiny
    L = grasp_length(g)
    D = np.r_[np.ones(nv), 1, 1, 1, 1 / L, 1 / L, 1 / L]
    t, u0 = 1e-5, U(np.zeros(nv + 6))
    errors, elastic_errors = [], []
    for y in np.random.default_rng(3).normal(size=(16, nv + 6)):
        y /= np.linalg.norm(y)
        second = (U(t * D * y) - 2 * u0 + U(-t * D * y)) / t**2
        errors.append(abs(y @ H @ y - second))
        elastic_errors.append(abs(y @ _scaled(g, elastic, nv) @ y - second))
    assert max(errors) < 1e-5 * geometric, (max(errors), geometric)
    assert max(elastic_errors) > 100 * max(errors)  # the check sees the geometric part


def test_fingertip_radius_and_curvature_come_from_the_files():
    tri = analyse(None, ROBOTS / "tri_hand_sphere.yaml", disturbances=False).grasp
    geo = st.contact_geometry(tri)
    assert [g.fingertip_radius for g in geo] == [0.01] * 3  # URDF sphere, point contacts
    assert geo[0].principal_curvatures() == pytest.approx([1 / 0.03, 1 / 0.03])
    cyl = analyse(None, ROBOTS / "allegro_cylinder.yaml", disturbances=False).grasp
    geo = st.contact_geometry(cyl)
    assert geo[0].fingertip_radius == 0.012  # the soft pad's own radius
    assert geo[0].principal_curvatures() == pytest.approx([1 / 0.025, 0.0], abs=1e-9)
    axis = cyl.scene.object.pose.rotation[:, 2]
    assert abs(axis @ geo[0].curvature @ axis) < 1e-12  # straight along the axis


def test_the_squeezed_offset_allegro_box_pinch_is_unstable(offset_pinch_document):
    """robots/allegro_box.yaml with the hand and two fingertips moved (conftest.py): the
    index and the thumb squeeze ~20 N on opposite faces at offset points."""
    scene = gp.Scene.from_dict(offset_pinch_document, source="offset pinch")
    report = gp.plan(None, scene, disturbances=False)
    assert report.status == "holds" and report.max_alpha < 0.5  # nominal: it "holds"
    s = report.stability
    assert not s.stable and s.kind == "object" and s.min_eigenvalue < -10.0
    assert max(c.force[2] for c in report.contacts) > 19.0
    assert s.drivers[0].contact == "link_15.0_tip" and s.hand_model
    assert not report.passes("stable") and report.passes("nominal")


#: candidate 139 of ``plan-grasp robots/allegro_box.yaml --search 200 --seed 1 --require
#: nominal`` (rank 6; benchmarks/verdict_agreement.py's box_r6_c139): index and thumb press
#: 19–20 N on opposite faces along a line 29° off their normals (max α 0.97)
MARGINAL_PINCH = {
    "configuration": {
        "joint_0.0": -0.06773279707841283, "joint_1.0": 0.4010961959802662,
        "joint_2.0": 0.9109273780392683, "joint_3.0": 0.9886185608596405,
        "joint_12.0": 0.8553612609576325, "joint_13.0": 0.15476463461265466,
        "joint_14.0": 0.6939844451471102, "joint_15.0": 0.4149295359768292,
        "joint_4.0": -0.15446444840180454, "joint_5.0": 0.6287397779789262,
        "joint_6.0": 0.8818991307775585, "joint_7.0": 1.3070258894884728,
        "joint_8.0": -0.055196252871200065, "joint_9.0": -0.16906555271477275,
        "joint_10.0": 0.42181174715097897, "joint_11.0": 0.4272121645050335},
    "pose": {"position": [0.07869463793473742, 0.03740854027924189, 0.01447400269735127],
             "quaternion": [0.16286959771251766, -0.11227052573428341, 0.917620777100325,
                            0.344733132475116]},
    "offsets": [[0.009947290450304345, 0.004578688793616839, 0.004907854050806973],
                [0.006567483168554359, 0.00336562569934655, 0.009462596307645336],
                [0.006076802421098008, 0.0036325016319952268, 0.009689035240597867]],
}


def _box_variant(config):
    import yaml

    doc = yaml.safe_load((ROBOTS / "allegro_box.yaml").read_text())
    doc["configuration"] = dict(config["configuration"])
    doc["object"]["pose"] = dict(config["pose"])
    for contact, offset in zip(doc["contacts"], config["offsets"], strict=True):
        contact["offset"] = list(offset)
    return gp.Scene.from_dict(doc, source="box variant")


@pytest.mark.parametrize("case", ["marginal_pinch", "shipped_box"])
def test_box_grasps_that_mujoco_drops_slowly_are_unstable_with_their_pads_pressed_in(case):
    """Two box grasps whose equilibrium is stable only with the fingertip spheres just
    touching (λ_min ≈ +6 and +7.8 N/m of an elastic ≈ 320 and 240 N/m) and that MuJoCo
    drops under gravity alone (box_r6_c139 at 0.36 s; the shipped box turns slowly along
    the same mode and falls after 4 s: docs/report.md). The squeeze of ~20 N presses the
    6 mm pads in by δ = f_n/k_n ≈ 0.6 mm (MuJoCo's own contacts: 0.35 mm): the fingertip
    centres sit that much nearer the faces, the squeeze's rocking lever a + ρ − δ shrinks,
    and both turn unstable, along the rotation the fingertip-touching model called the
    softest."""
    from grasp_planner.mechanics.pad import at_forces

    if case == "shipped_box":
        result = analyse(None, ROBOTS / "allegro_box.yaml", disturbances=False)
    else:
        result = analyse(None, _box_variant(MARGINAL_PINCH), disturbances=False)
    g, f = at_forces(result.grasp, result.forces), result.forces
    geo = st.contact_geometry(g, f)
    pressed = [x.indentation for x in geo]
    assert all(x.indentation == pytest.approx(f[sl][2] / 32000.0, rel=1e-9)
               for x, sl in zip(geo, g.slices, strict=True))
    assert max(pressed) > 5e-4  # the two squeezing fingertips
    touching = st.analyse(g, f, geometry=[st.ContactGeometry(x.curvature, x.fingertip_radius)
                                          for x in geo])
    s = st.analyse(g, f)
    assert touching.stable and 0 < touching.min_eigenvalue < 10.0
    assert not s.stable and s.kind == "object" and s.min_eigenvalue < -5.0
    assert abs(s.mode @ touching.mode) / np.linalg.norm(s.mode) / np.linalg.norm(
        touching.mode) > 0.98
    assert not result.report.passes("stable") and result.report.passes("nominal")
    assert result.report.stability.min_eigenvalue == pytest.approx(s.min_eigenvalue)


def test_a_finger_gives_way_under_its_squeeze_when_its_servos_are_soft():
    """The shipped box with servos 10× softer (joint_scale 0.1): with the object held, the
    thumb's joints are no longer stiff enough for the ~20 N it presses with (the hand-side
    term ∂²(F · x)/∂q² of its kinematics): a finger mode, reported in joint angles."""
    result = analyse(None, ROBOTS / "allegro_box.yaml", disturbances=False)
    g, f = result.grasp, result.forces
    nominal = st.analyse(g, f)
    soft = st.analyse(g, f, joint_scale=0.1)
    assert nominal.kind == "object" and nominal.finger_eigenvalue > 0  # the fingers hold
    assert not soft.stable and soft.kind == "finger" and soft.units == "N·m/rad"
    assert soft.min_eigenvalue == soft.finger_eigenvalue < 0 and soft.mode.shape == (g.J.shape[1],)
    assert soft.elastic + soft.geometric == pytest.approx(soft.min_eigenvalue, rel=1e-9)
    assert soft.elastic > 0 > soft.geometric
    moved = {c.frame for c, sl in zip(g.contacts, g.slices, strict=True)
             if np.linalg.norm(g.J[sl] @ soft.mode) > 1e-3}
    assert soft.drivers[0][0] in moved and "a finger gives way" in soft.reason()
    assert soft.section().to_dict()["kind"] == "finger"
