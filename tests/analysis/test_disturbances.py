"""Random disturbances: sampling, Monte Carlo statistics and first-order worst directions."""

import json

import numpy as np
import pytest

from grasp_planner.analysis.disturbances import (
    disturbed_alpha,
    evaluate_disturbances,
    rigid_sensitivity,
    sample_wrenches,
    vertex_wrenches,
    worst_directions,
)
from grasp_planner.errors import InputError, SingularGraspError
from grasp_planner.io.reference_grasps import squeeze_forces, tetra_grasp
from grasp_planner.mechanics import slip
from grasp_planner.mechanics.contact import PointContact, SoftContact, VerySoftContact
from grasp_planner.mechanics.friction import Coulomb
from grasp_planner.mechanics.grasp import Grasp, PadStiffness
from grasp_planner.mechanics.stiffness import force_sensitivity


def make_grasp(seed=0, models=None, pads=None, squeeze=3.0):
    """Four mixed contacts on a 35 mm sphere, a random finger Jacobian, squeeze + gravity."""
    models = models or [SoftContact(Coulomb(0.5)), SoftContact(Coulomb(0.9)),
                        VerySoftContact(Coulomb(0.9)), PointContact(Coulomb(0.9))]
    g = tetra_grasp(models, pads=pads, seed=seed)
    return g, squeeze_forces(g, squeeze)


def test_sample_wrenches_are_uniform_in_the_balls():
    F, T, n = 2.0, 0.05, 40000
    W = sample_wrenches(F, T, n, seed=1)
    assert W.shape == (n, 6)
    rf, rt = np.linalg.norm(W[:, :3], axis=1), np.linalg.norm(W[:, 3:], axis=1)
    assert rf.max() <= F and rt.max() <= T
    # uniform in a 3-ball: P(r ≤ R/2) = 1/8, E r² = 3/5 R², mean 0 (4-sigma bounds)
    sd = np.sqrt(0.125 * 0.875 / n)
    assert abs(np.mean(rf <= F / 2) - 0.125) < 4 * sd
    assert abs(np.mean(rt <= T / 2) - 0.125) < 4 * sd
    assert np.mean(rf**2) == pytest.approx(0.6 * F**2, rel=0.02)
    np.testing.assert_allclose(W.mean(axis=0) / [F, F, F, T, T, T], 0.0, atol=4 * 0.45 / np.sqrt(n))
    assert abs(np.corrcoef(rf, rt)[0, 1]) < 4 / np.sqrt(n)  # independent balls
    np.testing.assert_array_equal(W, sample_wrenches(F, T, n, seed=1))
    assert not np.array_equal(W[:10], sample_wrenches(F, T, 10, seed=2))


def test_vertex_wrenches():
    C = vertex_wrenches(2.0, 0.1, "cross")
    assert C.shape == (12, 6)
    assert np.all(np.count_nonzero(C, axis=1) == 1)
    np.testing.assert_allclose(np.abs(C).sum(axis=0), [4, 4, 4, 0.2, 0.2, 0.2])
    B = vertex_wrenches(2.0, 0.1, "box")
    assert B.shape == (64, 6) and len(np.unique(B, axis=0)) == 64
    np.testing.assert_allclose(np.abs(B), np.tile([2, 2, 2, 0.1, 0.1, 0.1], (64, 1)))
    with pytest.raises(InputError, match="kind"):
        vertex_wrenches(1, 1, "sphere")
    with pytest.raises(InputError, match=r"^force_radius: must be >= 0 \(got -1.0\)$"):
        sample_wrenches(-1.0, 0.1, 10)
    with pytest.raises(InputError, match=r"^n: must be >= 1 \(got 0\)$"):
        sample_wrenches(1.0, 0.1, 0)


def brute_force(grasp, forces, S, W, model):
    """Per-sample loop over the whole stacked force vector (independent of the chunking)."""
    a = np.array([slip.alpha(forces + S @ w, grasp.contacts, model) for w in W])
    return a


@pytest.mark.parametrize("model", ["linear", "ellipse", "box"])
def test_statistics_match_a_per_sample_loop(model):
    g, f = make_grasp()
    S = force_sensitivity(g)
    W = sample_wrenches(3.0, 0.08, 501, seed=3)
    a = brute_force(g, f, S, W, model)
    np.testing.assert_allclose(disturbed_alpha(g, f, S, W, model), a, rtol=1e-12)
    st = evaluate_disturbances(g, f, S, W, model, chunk=64)
    worst = a.max(axis=1)
    slipping = worst >= 1
    assert 0 < slipping.mean() < 1  # a meaningful test set
    assert np.count_nonzero(np.bincount(a[slipping].argmax(axis=1))) >= 2
    assert st.slip_fraction == pytest.approx(slipping.mean())
    srt = np.sort(worst)
    assert st.alpha_p50 == pytest.approx(srt[int(np.ceil(0.5 * 501)) - 1], rel=1e-12)
    assert st.alpha_p95 == pytest.approx(srt[int(np.ceil(0.95 * 501)) - 1], rel=1e-12)
    assert st.alpha_max == pytest.approx(worst.max(), rel=1e-12)
    assert st.worst_index == int(np.argmax(worst))
    np.testing.assert_array_equal(st.worst_wrench, W[st.worst_index])
    first = np.bincount(a[slipping].argmax(axis=1), minlength=4) / slipping.sum()
    np.testing.assert_allclose(st.first_slip, first)
    np.testing.assert_allclose(st.contact_slip_fraction, (a >= 1).mean(axis=0))
    one = evaluate_disturbances(g, f, S, W, model, chunk=10**6)
    assert one.to_dict() == st.to_dict()
    json.dumps(st.to_dict(), allow_nan=False)


def test_separation_counts_as_slip():
    g, f = make_grasp()
    S = force_sensitivity(g)
    # pull the object hard along contact 0's inward normal: contact 0 lets go
    W = np.array([np.r_[20.0 * g.contacts[0].normal, 0, 0, 0], np.zeros(6)])
    st = evaluate_disturbances(g, f, S, W)
    assert (f + S @ W[0])[2] <= 0
    assert st.slip_fraction == 0.5 and st.alpha_max == np.inf
    assert st.worst_contact == "contact_0" and st.first_slip[0] == 1.0
    d = st.to_dict()
    assert list(d)[:5] == ["samples", "slip_fraction", "alpha_p50", "alpha_p95", "alpha_max"]
    assert d["samples"] == 2 and d["worst_sample"]["index"] == 0


def test_progress_is_reported():
    g, f = make_grasp()
    calls = []
    evaluate_disturbances(g, f, force_sensitivity(g), sample_wrenches(1, 0.01, 250),
                          chunk=100, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(100, 250), (200, 250), (250, 250)]


def test_rigid_sensitivity_is_minimum_norm_balance():
    g, _ = make_grasp()
    S = rigid_sensitivity(g)
    np.testing.assert_allclose(g.G @ S, -np.eye(6), atol=1e-12)
    dw = np.array([0.4, -0.1, 0.3, 0.01, 0.02, -0.03])
    np.testing.assert_allclose(S @ dw, np.linalg.lstsq(g.G, -dw, rcond=None)[0], rtol=1e-9,
                               atol=1e-14)
    P = np.array([[0.03, 0, 0], [-0.03, 0, 0]])
    pair = Grasp.from_contacts(P, -P / 0.03, [PointContact()] * 2, [0, 0, 0])
    with pytest.raises(SingularGraspError):
        rigid_sensitivity(pair)


def test_isotropic_unit_stiffness_makes_compliant_equal_rigid():
    # K = k·I (no joints, pads with the same number in every direction): −K Gᵀ K_g⁻¹ = −G⁺
    iso = PadStiffness(normal=500.0, tangential=500.0, torsional=500.0)
    g, _ = make_grasp(pads=[iso] * 4)
    g = Grasp.from_contacts([c.position for c in g.contacts], [c.normal for c in g.contacts],
                            g.models, g.com, pads=[iso] * 4)
    np.testing.assert_allclose(force_sensitivity(g), rigid_sensitivity(g), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("model", ["linear", "ellipse", "box"])
def test_worst_directions_against_finite_differences(model):
    g, f = make_grasp(seed=4)
    S = force_sensitivity(g)
    F, T = 1.5, 0.04
    D = np.array([F, F, F, T, T, T])
    wd = worst_directions(g, f, S, model, F, T)
    np.testing.assert_allclose(np.linalg.norm(wd.directions, axis=1), 1.0)
    np.testing.assert_allclose(wd.wrenches, wd.directions * D)
    V0 = slip.potential(f, g.contacts, model)
    eps = 1e-6
    for i in range(4):
        Vp = slip.potential(f + S @ (eps * wd.wrenches[i]), g.contacts, model)[i]
        Vm = slip.potential(f - S @ (eps * wd.wrenches[i]), g.contacts, model)[i]
        assert (Vp - Vm) / (2 * eps) == pytest.approx(wd.rates[i], rel=1e-5)
    U = np.random.default_rng(5).normal(size=(2000, 6))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    dV = (slip.potential(f + (eps * U * D) @ S.T, g.contacts, model) - V0) / eps
    assert np.all(dV <= wd.rates + 1e-6 * np.abs(wd.rates).max())
    assert np.all(dV.max(axis=0) > 0.5 * wd.rates)  # the bound is approached, not loose


def test_bad_inputs():
    g, f = make_grasp()
    S = force_sensitivity(g)
    with pytest.raises(InputError, match="forces: expected shape"):
        evaluate_disturbances(g, f[:-1], S, np.zeros((3, 6)))
    with pytest.raises(InputError, match="S: expected shape"):
        evaluate_disturbances(g, f, S[:, :3], np.zeros((3, 6)))
    with pytest.raises(InputError, match="wrenches"):
        evaluate_disturbances(g, f, S, np.zeros((0, 6)))
    with pytest.raises(InputError, match="chunk"):
        evaluate_disturbances(g, f, S, np.zeros((3, 6)), chunk=0)
