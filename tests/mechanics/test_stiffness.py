"""Stiffness model: K = (J K_θ⁻¹ Jᵀ + C_pad)⁻¹, K_g = G K Gᵀ, S = −K Gᵀ K_g⁻¹.

Checked against independent formulations: the Woodbury form of K, the equilibrium of the
joint-level spring network (object twist and joint deflections as unknowns, solved
directly and by minimising the potential energy with scipy.optimize), the constrained
limit of one rigid finger, and scale invariance.
"""

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

from grasp_planner.errors import InputError, SingularGraspError, UnknownNameError
from grasp_planner.io.reference_grasps import TETRA, tetra_grasp
from grasp_planner.mechanics.contact import PointContact, SoftContact
from grasp_planner.mechanics.friction import Coulomb
from grasp_planner.mechanics.grasp import Grasp, PadStiffness
from grasp_planner.mechanics.stiffness import (
    contact_stiffness,
    finger_joints,
    finger_scale_to_joint_scale,
    force_sensitivity,
    grasp_stiffness,
    pad_compliance,
    stiffness_change,
)


def make_grasp(seed=0, palm=True, pads=None, kinds=("soft",) * 4, radius=0.035):
    """Four contacts on a sphere; 3 joints per finger plus (palm=True) one joint moving two."""
    models = [SoftContact(Coulomb(0.8)) if k == "soft" else PointContact(Coulomb(0.8))
              for k in kinds]
    return tetra_grasp(models, radius=radius, palm=palm, pads=pads, mass=0.0, seed=seed)


def spring_network_forces(grasp, dw, joint_scale=None):
    """δf from the joint-level network: unknowns z = (δx (6), δθ (nv)), pad deformation
    d = Gᵀ δx − J δθ, energy ½ δθᵀ K_θ δθ + ½ dᵀ C_pad⁻¹ d − δwᵀ δx; δf = −C_pad⁻¹ d."""
    k = grasp.joint_stiffness * (1.0 if joint_scale is None else joint_scale)
    P = np.linalg.inv(pad_compliance(grasp))  # diagonal
    A = np.hstack([grasp.G.T, -grasp.J])
    H = A.T @ P @ A
    H[6:, 6:] += np.diag(k)
    z = np.linalg.solve(H, np.concatenate([dw, np.zeros(len(k))]))
    return -P @ A @ z, (A, P, H)


def test_pads_only_is_inverse_pad_compliance():
    g = make_grasp()
    g0 = Grasp.from_contacts([c.position for c in g.contacts], [c.normal for c in g.contacts],
                             g.models, [0, 0, 0])
    K = contact_stiffness(g0)
    pad = PadStiffness()
    expected = np.diag([pad.tangential, pad.tangential, pad.normal, pad.torsional] * 4)
    np.testing.assert_allclose(K, expected, rtol=1e-12)
    with pytest.raises(InputError, match="no hand Jacobian"):
        contact_stiffness(g0, joint_scale=np.ones(3))


def test_contact_stiffness_matches_woodbury_form():
    g = make_grasp(seed=1)
    s = np.random.default_rng(5).uniform(0.3, 3.0, g.J.shape[1])
    K = contact_stiffness(g, s)
    P = np.linalg.inv(pad_compliance(g))
    Kt = np.diag(g.joint_stiffness * s)
    woodbury = P - P @ g.J @ np.linalg.solve(Kt + g.J.T @ P @ g.J, g.J.T @ P)
    np.testing.assert_allclose(K, woodbury, rtol=1e-9, atol=1e-9 * np.abs(K).max())
    # the palm joint couples contacts 0 and 1 (and only them)
    assert np.abs(K[0:4, 4:8]).max() > 1e-6 * np.abs(K).max()
    assert np.abs(K[0:8, 8:16]).max() < 1e-12 * np.abs(K).max()


@pytest.mark.parametrize("kinds", [("soft",) * 4, ("point", "soft", "point", "soft")])
def test_sensitivity_balances_the_disturbance(kinds):
    g = make_grasp(seed=2, kinds=kinds)
    S = force_sensitivity(g)
    np.testing.assert_allclose(g.G @ S, -np.eye(6), atol=1e-10)


@pytest.mark.parametrize("seed", [0, 3])
def test_force_change_matches_spring_network(seed):
    g = make_grasp(seed=seed)
    s = np.random.default_rng(seed).uniform(0.5, 2.0, g.J.shape[1])
    S = force_sensitivity(g, contact_stiffness(g, s))
    for dw in np.random.default_rng(seed + 10).normal(size=(3, 6)) * [1, 1, 1, 0.05, 0.05, 0.05]:
        df_net, _ = spring_network_forces(g, dw, s)
        np.testing.assert_allclose(S @ dw, df_net, rtol=1e-8, atol=1e-10)


def test_force_change_matches_energy_minimisation():
    g = make_grasp(seed=4)
    dw = np.array([0.3, -0.2, 0.5, 0.01, -0.02, 0.015])
    df_net, (A, P, H) = spring_network_forces(g, dw)
    # Jacobi-preconditioned variables so that BFGS sees a well-scaled quadratic
    D = 1.0 / np.sqrt(np.diag(H))
    b = np.concatenate([dw, np.zeros(g.J.shape[1])])
    k = g.joint_stiffness

    def energy(y):
        z = D * y
        d = A @ z
        return 0.5 * z[6:] @ (k * z[6:]) + 0.5 * d @ (P @ d) - b @ z

    def gradient(y):
        z = D * y
        return D * (A.T @ (P @ (A @ z)) + np.concatenate([np.zeros(6), k * z[6:]]) - b)

    res = minimize(energy, np.zeros(len(b)), jac=gradient, method="BFGS",
                   options={"gtol": 1e-13, "maxiter": 5000})
    df_min = -P @ A @ (D * res.x)
    np.testing.assert_allclose(force_sensitivity(g) @ dw, df_min, rtol=1e-5,
                               atol=1e-6 * np.abs(df_min).max())
    np.testing.assert_allclose(df_min, df_net, rtol=1e-5, atol=1e-6 * np.abs(df_min).max())


def test_uniform_scaling_leaves_force_change_unchanged():
    g = make_grasp(seed=5)
    c = 7.3
    pad = PadStiffness()
    stiff = PadStiffness(c * pad.normal, c * pad.tangential, c * pad.torsional)
    g2 = Grasp.from_contacts([x.position for x in g.contacts], [x.normal for x in g.contacts],
                             g.models, [0, 0, 0], J=g.J, joint_stiffness=c * g.joint_stiffness,
                             pads=[stiff] * 4)
    np.testing.assert_allclose(contact_stiffness(g2), c * contact_stiffness(g), rtol=1e-10)
    np.testing.assert_allclose(force_sensitivity(g2), force_sensitivity(g), rtol=1e-9,
                               atol=1e-12)
    # scaling the joints alone is not a uniform scaling: the pads are in series
    assert not np.allclose(force_sensitivity(g, contact_stiffness(g, c)), force_sensitivity(g))


def test_very_stiff_finger_reduces_to_its_pad():
    g = make_grasp(seed=6, palm=False)
    s = np.ones(g.J.shape[1])
    s[finger_joints(g)[0]] = 1e6
    K = contact_stiffness(g, s)
    pad = PadStiffness()
    np.testing.assert_allclose(
        np.diag(K)[:4], [pad.tangential, pad.tangential, pad.normal, pad.torsional], rtol=1e-4)


def test_very_stiff_finger_takes_the_load_along_its_stiff_directions():
    rigid_pad = PadStiffness(2e9, 1e9, 5e4)  # 10⁶ × the default pad
    g = make_grasp(seed=7, palm=False, pads=[rigid_pad] + [PadStiffness()] * 3)
    s = np.ones(g.J.shape[1])
    s[finger_joints(g)[0]] = 1e6
    S = force_sensitivity(g, contact_stiffness(g, s))
    # rigid finger 0: the object can only move in the null space N of G_0ᵀ, the motions that
    # do not deform contact 0 (rotations about the tangents through the contact point);
    # the other fingers resist those, finger 0 takes the rest
    sl0 = g.slices[0]
    G0, Gr = g.G[:, sl0], g.G[:, 4:]
    Kr = np.zeros((12, 12))
    for i in range(1, 4):
        c, sl = g.contacts[i], slice(4 * (i - 1), 4 * i)
        Ji = g.J[g.slices[i]][:, finger_joints(g)[i]]
        Ci = Ji @ np.diag(1 / g.joint_stiffness[finger_joints(g)[i]]) @ Ji.T
        Kr[sl, sl] = np.linalg.inv(Ci + c.pad.compliance(4))
    _, sv, Vt = np.linalg.svd(G0.T)
    N = Vt[len(sv[sv > 1e-9 * sv[0]]):].T
    assert N.shape == (6, 2)
    for dw in np.random.default_rng(8).normal(size=(3, 6)) * [1, 1, 1, 0.05, 0.05, 0.05]:
        dx = N @ np.linalg.solve(N.T @ Gr @ Kr @ Gr.T @ N, N.T @ dw)
        df_rest = -Kr @ Gr.T @ dx
        df0 = np.linalg.lstsq(G0, -dw - Gr @ df_rest, rcond=None)[0]
        expected = np.concatenate([df0, df_rest])
        np.testing.assert_allclose(S @ dw, expected, rtol=1e-4,
                                   atol=1e-4 * np.abs(expected).max())


def test_singular_grasp_names_the_unresisted_rotation():
    # two point contacts on the x axis: the object spins freely about that axis
    P = np.array([[0.03, 0, 0], [-0.03, 0, 0]])
    g = Grasp.from_contacts(P, -P / 0.03, [PointContact(Coulomb(0.5))] * 2, [0, 0, 0])
    with pytest.raises(SingularGraspError, match=r"rotation about axis \[[+-]1\.000, [+-]0\.000"):
        force_sensitivity(g)
    J = np.random.default_rng(0).normal(size=(6, 4)) * 0.05
    gj = Grasp.from_contacts(P, -P / 0.03, [PointContact(Coulomb(0.5))] * 2, [0, 0, 0], J=J,
                             joint_stiffness=np.full(4, 2.0))
    with pytest.raises(SingularGraspError, match="rotation about axis"):
        force_sensitivity(gj)


def test_two_soft_contacts_resist_everything():
    # the same antipodal pair with torsion: now the spin about x deforms the pads
    P = np.array([[0.03, 0, 0], [-0.03, 0, 0]])
    g = Grasp.from_contacts(P, -P / 0.03, [SoftContact(Coulomb(0.5))] * 2, [0, 0, 0])
    S = force_sensitivity(g)
    np.testing.assert_allclose(g.G @ S, -np.eye(6), atol=1e-10)


def test_finger_joints_and_joint_scale():
    g = make_grasp(seed=9, palm=True)
    joints = finger_joints(g)
    palm = g.J.shape[1] - 1
    assert [list(j) for j in joints] == [[0, 1, 2, palm], [3, 4, 5, palm], [6, 7, 8],
                                         [9, 10, 11]]
    js = finger_scale_to_joint_scale(g, [2.0, 0.5, 3.0, 1.0])
    np.testing.assert_allclose(js, [2, 2, 2, 0.5, 0.5, 0.5, 3, 3, 3, 1, 1, 1, 1.0])
    js = finger_scale_to_joint_scale(g, {"contact_0": 4.0, "contact_1": 2.25})
    assert js[palm] == pytest.approx(3.0)  # geometric mean of 4 and 2.25
    np.testing.assert_allclose(js[6:12], 1.0)
    with pytest.raises(UnknownNameError, match="contact_0"):
        finger_scale_to_joint_scale(g, {"contact_O": 2.0})
    with pytest.raises(InputError, match=r"finger_scale\[1\]"):
        finger_scale_to_joint_scale(g, [1.0, 0.0, 1.0, 1.0])


def test_bad_stiffness_inputs():
    g = make_grasp()
    nv = g.J.shape[1]
    with pytest.raises(InputError, match=r"joint_scale\[2\]: must be finite and > 0"):
        contact_stiffness(g, np.r_[1.0, 1.0, 0.0, np.ones(nv - 3)])
    with pytest.raises(InputError, match="joint_scale: expected shape"):
        contact_stiffness(g, np.ones(nv - 1))
    bad = Grasp.from_contacts(0.035 * TETRA, -TETRA, g.models, [0, 0, 0], J=g.J,
                              joint_stiffness=np.r_[-1.0, np.ones(nv - 1)])
    with pytest.raises(InputError, match=r"joint_stiffness\[0\]: must be > 0"):
        contact_stiffness(bad)
    none = Grasp.from_contacts(0.035 * TETRA, -TETRA, g.models, [0, 0, 0], J=g.J)
    with pytest.raises(InputError, match="no joint stiffness"):
        contact_stiffness(none)
    with pytest.raises(InputError, match="K: expected shape"):
        force_sensitivity(g, np.eye(3))


def test_rigid_joint_is_allowed():
    g = make_grasp(palm=False)
    k = g.joint_stiffness.copy()
    k[finger_joints(g)[2]] = np.inf
    rigid = Grasp.from_contacts(0.035 * TETRA, -TETRA, g.models, [0, 0, 0], J=g.J,
                                joint_stiffness=k)
    pad = PadStiffness()
    np.testing.assert_allclose(np.diag(contact_stiffness(rigid))[8:12],
                               [pad.tangential, pad.tangential, pad.normal, pad.torsional],
                               rtol=1e-12)


def test_stiffness_change_is_unit_free_ratio():
    g = make_grasp(seed=11)
    Kg = grasp_stiffness(g)
    log_det, lo, hi = stiffness_change(Kg, 1.5 * Kg)
    assert (lo, hi) == (pytest.approx(1.5), pytest.approx(1.5))
    assert log_det == pytest.approx(6 * np.log(1.5))
    Kg2 = grasp_stiffness(g, contact_stiffness(g, 2.0))
    log_det, lo, hi = stiffness_change(Kg, Kg2)
    assert 1.0 < lo <= hi < 2.0  # stiffer joints, same pads in series
    assert log_det == pytest.approx(np.log(np.linalg.det(Kg2) / np.linalg.det(Kg)))


ROBOTS = Path(__file__).resolve().parents[2] / "robots"


@pytest.mark.parametrize("name", ["allegro_sphere.yaml", "allegro_box.yaml"])
def test_allegro_sensitivity(name):
    from grasp_planner.analysis.kinematics import build_grasp
    from grasp_planner.io.object_file import load_scene

    scene = load_scene(ROBOTS / name)
    grasp = build_grasp(scene.robot or "allegro_right_hand", scene)
    from grasp_planner.mechanics.pad import at_forces

    f = np.zeros(grasp.m)
    f[grasp.normal_index] = 3.0  # the pads' contact-mechanics stiffness at 3 N
    grasp = at_forces(grasp, f)
    S = force_sensitivity(grasp)
    np.testing.assert_allclose(grasp.G @ S, -np.eye(6), atol=1e-10)
    for dw in np.random.default_rng(0).normal(size=(2, 6)) * [1, 1, 1, 0.05, 0.05, 0.05]:
        df_net, _ = spring_network_forces(grasp, dw)
        np.testing.assert_allclose(S @ dw, df_net, rtol=1e-7, atol=1e-9)
    # each fingertip is moved by its own finger's four joints (Allegro: no shared joint)
    joints = finger_joints(grasp)
    assert all(len(j) == 4 for j in joints)
    assert len(set(np.concatenate(joints))) == 4 * len(joints)
