"""Solver reuse across grasps: a kept structure gives a fresh build's answers.

The fresh build (``cache=False``) is the independent reference: it assembles the program
and a new Clarabel solver from nothing, while the cached path only writes the new grasp's
numbers (G, Jᵀ rows, load) into a program built for an earlier grasp of the same layout.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from grasp_planner.analysis.kinematics import build_grasp
from grasp_planner.mechanics.contact import PointContact
from grasp_planner.mechanics.friction import Coulomb, PowerLaw
from grasp_planner.mechanics.grasp import ForceLimits, Grasp
from grasp_planner.optimize import ForceOptimizer, ForceOptions, optimize_forces
from grasp_planner.optimize import cache as cache_module
from grasp_planner.optimize import optimizer as optimizer_module
from grasp_planner.optimize import refine as refine_module
from grasp_planner.optimize.iterate import Failure
from grasp_planner.optimize.refine import Refinement
from grasp_planner.optimize.spec import layout_key, make_spec
from grasp_planner.optimize.step import StepResult

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "robots").glob("*.yaml"))


def example_grasp(path: Path) -> Grasp:
    return build_grasp(None, path)


def perturbed(grasp: Grasp, rng, scale: float = 1.0) -> Grasp:
    """The same layout, new numbers: moved contacts, tilted normals, another load and J."""
    normals = np.array([c.normal for c in grasp.contacts])
    normals = normals + 0.15 * scale * rng.normal(size=normals.shape)
    positions = np.array([c.position for c in grasp.contacts])
    positions = positions + 0.003 * scale * rng.normal(size=positions.shape)
    w = grasp.w_ext + scale * np.concatenate([rng.normal(scale=0.3, size=3),
                                              rng.normal(scale=0.005, size=3)])
    J = None if grasp.J is None else grasp.J * (1.0 + 0.1 * scale * rng.normal(size=grasp.J.shape))
    return Grasp.from_contacts(positions, normals, grasp.models, grasp.com, w, J=J,
                               limits=grasp.limits, frames=[c.frame for c in grasp.contacts])


def test_examples_exist():
    assert len(EXAMPLES) >= 4


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_reused_structure_gives_the_fresh_optimum(path):
    """50 random grasps per shipped example: cached == fresh (1e-8; in fact bit for bit),
    one structure built per objective."""
    base = example_grasp(path)
    rng = np.random.default_rng(11)
    cache_module.clear_cache()
    grasps = [perturbed(base, rng) for _ in range(50)]
    objectives = ["min_alpha", "max_margin"]
    compared = 0
    for k, g in enumerate(grasps):
        objective = objectives[k % 2]
        cached = optimize_forces(g, "linear", objective)
        fresh = optimize_forces(g, "linear", objective, cache=False)
        assert cached.status == fresh.status
        if fresh.feasible:
            compared += 1
            # the optimum to 1e-8 (α is of order 1, margins of order 10 N)
            assert cached.objective_value == pytest.approx(fresh.objective_value, rel=1e-8,
                                                           abs=1e-8)
            # the kept structure holds the very numbers a fresh build would (and the Clarabel
            # solver is set up again from them), so even the non-unique parts of a min–max
            # optimum come out the same
            assert np.array_equal(cached.forces, fresh.forces)
            # and the answer is right for *this* grasp, not the one the solver was built for
            assert np.max(np.abs(g.G @ cached.forces + g.w_ext)) < 1e-7
    # a two-pad pinch has no contact to spare: about half its perturbed copies (normals
    # tilted off opposition) cannot be held
    assert compared >= (40 if len(base.contacts) > 2 else 20)
    kept = cache_module._local.optimizers
    assert len(kept) == 2  # one structure per objective for all 50 grasps
    assert all(opt.builds == 1 for opt in kept.values())


def test_a_layout_change_rebuilds():
    """Another contact type, or other torque limits, is never written into the old structure."""
    base = example_grasp(ROOT / "robots" / "allegro_sphere.yaml")
    rng = np.random.default_rng(3)
    opt = ForceOptimizer(base, "linear", "max_margin")
    first = opt.solve()
    assert first.feasible
    same = perturbed(base, rng, 0.3)
    assert opt.set_grasp(same) and opt.builds == 1
    point = list(base.models)
    point[1] = PointContact(Coulomb(0.9))
    changes = {
        "contact type": Grasp.from_contacts(  # contact 1 loses its torsion row
            [c.position for c in base.contacts], [c.normal for c in base.contacts], point,
            base.com, base.w_ext, J=np.delete(base.J, base.slices[1].start + 3, axis=0),
            limits=base.limits),
        "torque limits": Grasp.from_contacts(
            [c.position for c in base.contacts], [c.normal for c in base.contacts],
            base.models, base.com, base.w_ext, J=base.J,
            limits=ForceLimits(base.limits.min_normal, base.limits.max_normal, None)),
        "torque pattern": Grasp.from_contacts(  # a joint that no longer moves contact 0
            [c.position for c in base.contacts], [c.normal for c in base.contacts],
            base.models, base.com, base.w_ext,
            J=np.where(np.arange(base.J.shape[1]) == np.flatnonzero(base.J[0])[0], 0.0,
                       base.J) if base.J is not None else None, limits=base.limits),
    }
    key = layout_key(opt.spec)
    for what, grasp in changes.items():
        spec = make_spec(grasp, "linear", "max_margin")
        assert layout_key(spec) != key, what
        builds = opt.builds
        assert not opt.set_grasp(grasp), what
        assert opt.builds == builds + 1, what
        got = opt.solve()
        fresh = optimize_forces(grasp, "linear", "max_margin", cache=False)
        assert got.status == fresh.status, what
        if fresh.feasible:
            assert got.objective_value == pytest.approx(fresh.objective_value, rel=1e-8,
                                                        abs=1e-8), what
        key = layout_key(opt.spec)
    # and the layout-keyed cache behind optimize_forces keeps them apart too
    cache_module.clear_cache()
    for grasp in (base, *changes.values(), base):
        sol = optimize_forces(grasp, "linear", "max_margin")
        ref = optimize_forces(grasp, "linear", "max_margin", cache=False)
        assert sol.objective_value == pytest.approx(ref.objective_value, rel=1e-8, abs=1e-8)
    assert len(cache_module._local.optimizers) == 1 + len(changes)


@pytest.mark.parametrize("objective", ["min_alpha", "max_margin"])
def test_refinement_result_does_not_depend_on_the_first_anchor(objective):
    """On the Allegro example and grasps near it the first-order model steps only save
    solves: plain majorisation from the conservative forces (no model steps) ends at the
    same stationary point within the solver tolerance, and no worse than the conservative
    answer."""
    base = example_grasp(ROOT / "robots" / "allegro_sphere.yaml")
    rng = np.random.default_rng(5)
    grasps = [base] + [perturbed(base, rng, 0.5) for _ in range(5)]
    fast = [optimize_forces(g, "linear", objective, cache=False) for g in grasps]
    conservative = [optimize_forces(g, "linear", objective, soft="conservative", cache=False)
                    for g in grasps]
    plain = [optimize_forces(g, "linear", objective, cache=False,
                             options=ForceOptions(model_steps=False)) for g in grasps]
    for a, b, c in zip(fast, plain, conservative, strict=True):
        assert a.feasible and b.feasible and a.soft_method.startswith("refine")
        assert a.objective_value == pytest.approx(b.objective_value, rel=1e-7)
        better = -1 if objective == "min_alpha" else 1
        assert better * (a.objective_value - c.objective_value) >= -1e-8


def _same_contacts(grasp: Grasp, models=None, limits: ForceLimits | None = None) -> Grasp:
    """``grasp`` with the same contact places and J, other contact models or limits."""
    return Grasp.from_contacts(
        [c.position for c in grasp.contacts], [c.normal for c in grasp.contacts],
        grasp.models if models is None else models, grasp.com, grasp.w_ext, J=grasp.J,
        limits=grasp.limits if limits is None else limits,
        frames=[c.frame for c in grasp.contacts])


def _block_numbers(grasp: Grasp) -> list[dict]:
    """What the program takes from each contact model (the spec's blocks)."""
    return [dict(kind=b.kind, kappa=b.kappa, gamma=b.gamma, A=b.A_unit,
                 variable_A=b.variable_A, facets=b.facets.tobytes())
            for b in make_spec(grasp, "linear", "max_margin").blocks]


def _key_pairs() -> dict:
    """Per layout-key component that is baked into the built program (not written on reuse):
    (objective, soft, first grasp, second grasp, block numbers that differ), the two grasps
    differing only in that component."""
    base = example_grasp(ROOT / "robots" / "allegro_sphere.yaml")
    L = base.limits
    # the joint torques at the unlimited optimum: half of the largest is a binding limit
    free = optimize_forces(_same_contacts(base, limits=ForceLimits(L.min_normal, L.max_normal)),
                           "linear", "min_alpha", cache=False)
    tau = 0.5 * np.abs(base.J.T @ free.forces).max()

    def models(**change):
        return [dataclasses.replace(m, **change) for m in base.models]

    # γ alone: another power-law exponent with the coefficient scaled to keep κ (κ is
    # proportional to the coefficient), and a constant A, which the exponent would move
    slow = _same_contacts(base, models(A=30.0, friction=PowerLaw(0.8, 0.7)))
    scale = _block_numbers(slow)[0]["kappa"] / _block_numbers(_same_contacts(
        base, models(A=30.0, friction=PowerLaw(1.0, 0.9))))[0]["kappa"]
    return {
        "torque limits": ("min_alpha", "refine", base, _same_contacts(
            base, limits=ForceLimits(L.min_normal, L.max_normal, np.full(base.J.shape[1], tau))),
            set()),
        "kappa (mu)": ("min_alpha", "refine", base, _same_contacts(
            base, models(friction=Coulomb(0.4))), {"kappa"}),
        "gamma (friction law)": ("min_alpha", "refine", slow, _same_contacts(
            base, models(A=30.0, friction=PowerLaw(scale, 0.9))), {"gamma"}),
        "A (constant)": ("min_alpha", "refine", _same_contacts(base, models(A=30.0)),
                         _same_contacts(base, models(A=60.0)), {"A"}),
        "A (Hertz modulus)": ("min_alpha", "conservative", base, _same_contacts(
            base, models(modulus=2.0e7)), {"A"}),
        "max normal": ("max_margin", "refine", base, _same_contacts(
            base, limits=ForceLimits(L.min_normal, 4.0, L.joint_torque)), set()),
        "min normal": ("min_force", "refine", base, _same_contacts(
            base, limits=ForceLimits(3.0, L.max_normal, L.joint_torque)), set()),
    }


KEY_PAIRS = _key_pairs()


@pytest.mark.parametrize("what", list(KEY_PAIRS))
def test_each_baked_in_layout_component_rebuilds(what):
    """Two grasps with the same contacts differing only in κ, γ, A, the torque limits or
    the normal-force bounds: the second is never solved in the first's structure — through
    the cache behind optimize_forces or ForceOptimizer.set_grasp — and gets the fresh
    build's optimum, which differs from the first grasp's (so a reuse would be seen)."""
    objective, soft, first, second, differ = KEY_PAIRS[what]
    for a, b in zip(_block_numbers(first), _block_numbers(second), strict=True):
        assert {k for k in a if a[k] != b[k]} == differ, what  # only the named component
    ref_first = optimize_forces(first, "linear", objective, soft=soft, cache=False)
    ref = optimize_forces(second, "linear", objective, soft=soft, cache=False)
    # (the power law's optimum slips, α > 1: still an optimum the reuse must reproduce)
    assert np.isfinite([ref_first.objective_value, ref.objective_value]).all()
    assert abs(ref.objective_value - ref_first.objective_value) > 1e-4, what

    cache_module.clear_cache()
    optimize_forces(first, "linear", objective, soft=soft)
    got = optimize_forces(second, "linear", objective, soft=soft)
    assert got.status == ref.status
    assert got.objective_value == pytest.approx(ref.objective_value, rel=1e-8, abs=1e-8)
    assert len(cache_module._local.optimizers) == 2, what  # a second structure built

    opt = ForceOptimizer(first, "linear", objective, soft=soft)
    opt.solve()
    assert not opt.set_grasp(second) and opt.builds == 2, what
    assert opt.solve().objective_value == pytest.approx(ref.objective_value, rel=1e-8,
                                                        abs=1e-8)
    assert layout_key(make_spec(first, "linear", objective)) != layout_key(
        make_spec(second, "linear", objective))


def test_a_failed_model_step_falls_back_to_majorisation(monkeypatch):
    """When the first-order model program fails, refinement goes on by majorisation rounds
    and reaches what plain majorisation reaches."""
    base = example_grasp(ROOT / "robots" / "allegro_sphere.yaml")
    plain = optimizer_module.ForceOptimizer(base, "linear", "max_margin",
                                            options=ForceOptions(model_steps=False)).solve()

    def fail(self, anchor, params, value=None):
        raise Failure(StepResult("failed", None, float("nan"), 0, 0.0, "test"))

    monkeypatch.setattr(Refinement, "model_step", fail)
    # from the conservative start, which is not stationary (the optimistic start would be
    # certified before any model step)
    got = optimizer_module.ForceOptimizer(base, "linear", "max_margin",
                                          options=ForceOptions(optimistic_start=False)).solve()
    assert got.soft_method == "refine" and got.refine_iterations >= 1
    assert got.objective_value == pytest.approx(plain.objective_value, rel=1e-9)
    assert got.objective_value > optimize_forces(base, "linear", "max_margin",
                                                 soft="conservative").objective_value + 1e-3


def test_refinement_claims_a_proof_only_when_it_has_one(monkeypatch):
    """An inaccurate model step (a negative promised gain) is no proof: majorisation rounds
    take over and end where plain majorisation ends. An invalid start (its value inf) is
    no anchor to certify. A loop cut short by MAX_REFINE says ``refine-unproven``."""
    # the refinement loop from the conservative start (the optimistic start's answer on the
    # ball is proven optimal before any model step)
    start = ForceOptions(optimistic_start=False)
    base = example_grasp(ROOT / "robots" / "allegro_sphere.yaml")
    cons = optimize_forces(base, "linear", "max_margin", soft="conservative", cache=False,
                           options=start)
    plain = {o: optimize_forces(base, "linear", o, cache=False,
                                options=start.replace(model_steps=False))
             for o in ("max_margin", "min_alpha")}
    real_step = Refinement.model_step

    def inaccurate(self, anchor, params, value=None):
        gain, it = real_step(self, anchor, params, value)
        return -1.0 - abs(gain), it

    with monkeypatch.context() as m:
        m.setattr(Refinement, "model_step", inaccurate)
        got = optimize_forces(base, "linear", "max_margin", cache=False, options=start)
    assert got.soft_method == "refine"
    assert got.objective_value == pytest.approx(plain["max_margin"].objective_value, rel=1e-8)
    assert got.objective_value > cons.objective_value + 1e-3

    real_value = Refinement.program_value
    calls = []

    def start_invalid(self, it, params):
        calls.append(it)
        return float("inf") if len(calls) == 1 else real_value(self, it, params)

    for objective in ("max_margin", "min_alpha"):
        calls.clear()
        with monkeypatch.context() as m:
            m.setattr(Refinement, "program_value", start_invalid)
            got = optimize_forces(base, "linear", objective, cache=False, options=start)
        assert got.soft_method == "refine" and got.refine_iterations > 1, objective
        assert got.objective_value == pytest.approx(plain[objective].objective_value,
                                                    rel=1e-7), objective

    full = optimize_forces(base, "linear", "min_alpha", cache=False, options=start)
    assert full.soft_method == "refine" and full.refine_iterations > 1
    monkeypatch.setattr(refine_module, "MAX_REFINE", 1)
    cut = optimize_forces(base, "linear", "min_alpha", cache=False, options=start)
    assert cut.soft_method == "refine-unproven"
    assert cut.objective_value > full.objective_value + 1e-4
