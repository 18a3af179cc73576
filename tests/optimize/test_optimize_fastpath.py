"""The cached path's shortcuts against the full computations they skip.

The spec: a spec made from a kept spec's blocks is make_spec's spec.

``optimize_forces`` builds the spec of a new grasp from the blocks of the spec it used last
with the same options (:func:`~grasp_planner.optimize.spec.respec`) when the grasp has the
same contact models, and then looks the layout up by its full key. These tests hold the
shortcut to the full construction: every field and derived array equal to make_spec's, the
same layout key, and a fall-back (None) whenever a contact model or an option differs.

The verifier: its branch for all contacts pressed, all-Hertz A and one facet per contact
against slip.alpha / slip.margin on the shipped (all-soft) examples.

Parameter writes: after any sequence of new parameters (a new anchor, new scales only, equal
values in new arrays) A and b hold bit for bit what a fresh assembly with the last ones holds,
and only what changed is written.

The refinement's criterion: made from the verifier's gauge and capacity when those are the
program's, bit for bit model_tau's / model_alpha's, and computed again where they are not
(exact, a clamped κ, an A floor reached, a lifted contact, parameters of another A).
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from grasp_planner.analysis.kinematics import build_grasp
from grasp_planner.errors import InputError
from grasp_planner.mechanics import slip
from grasp_planner.mechanics.contact import PointContact
from grasp_planner.mechanics.friction import Coulomb
from grasp_planner.mechanics.grasp import ForceLimits, Grasp
from grasp_planner.optimize import cache as cache_module
from grasp_planner.optimize import optimize_forces
from grasp_planner.optimize import optimizer as optimizer_module
from grasp_planner.optimize.blocks import KAPPA_PROGRAM_MAX
from grasp_planner.optimize.checks import Verifier
from grasp_planner.optimize.iterate import Iterate
from grasp_planner.optimize.problem import assemble
from grasp_planner.optimize.refine import Refinement
from grasp_planner.optimize.spec import Parameters, layout_key, make_spec, respec

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "robots").glob("*.yaml"))


def moved(grasp: Grasp, rng, models=None, limits=None) -> Grasp:
    """Same contacts, new numbers (positions, normals, load, J); optionally other models."""
    normals = np.array([c.normal for c in grasp.contacts]) + 0.1 * rng.normal(
        size=(len(grasp.contacts), 3))
    positions = np.array([c.position for c in grasp.contacts]) + 0.003 * rng.normal(
        size=(len(grasp.contacts), 3))
    J = None if grasp.J is None else grasp.J * (1.0 + 0.1 * rng.normal(size=grasp.J.shape))
    return Grasp.from_contacts(positions, normals, grasp.models if models is None else models,
                               grasp.com, grasp.w_ext + 0.1 * rng.normal(size=6), J=J,
                               limits=grasp.limits if limits is None else limits,
                               frames=[c.frame for c in grasp.contacts])


def assert_same_spec(got, want) -> None:
    """Every attribute of two specs equal: arrays by value, dtype and shape."""
    assert set(vars(got)) == set(vars(want))
    for name, a in vars(want).items():
        b = getattr(got, name)
        if name == "_blocks_key":
            assert b[1] == a[1], name
        elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            assert isinstance(b, np.ndarray) and a.dtype == b.dtype, name
            assert np.array_equal(a, b), name
        elif isinstance(a, tuple):  # state_columns
            assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True)), name
        else:
            assert a == b, name
    assert layout_key(got) == layout_key(want)


def robust_options(grasp: Grasp, rng) -> dict:
    return dict(disturbances=rng.normal(scale=0.2, size=(3, 6)),
                sensitivity=rng.normal(scale=0.1, size=(grasp.m, 6)))


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_respec_is_make_spec(path):
    base = build_grasp(None, path)
    rng = np.random.default_rng(17)
    for model in ("linear", "ellipse", "exact", "box"):
        for objective, extra in (("min_alpha", {}), ("max_margin", {}),
                                 ("min_force", {"norm": "max", "alpha_target": 0.8}),
                                 ("robust", robust_options(base, rng))):
            template = make_spec(base, model, objective, **extra)
            grasp = moved(base, rng)
            got = respec(template, grasp, model, objective, **extra)
            assert got is not None and got.blocks is template.blocks  # the shortcut was taken
            assert_same_spec(got, make_spec(grasp, model, objective, **extra))
    # shared normal-force rows stacked under the joint rows
    L = base.limits
    shared = moved(base, rng, limits=ForceLimits(L.min_normal, L.max_normal, L.joint_torque,
                                                 shared_normal=((0, 1),)))
    template = make_spec(base, "linear", "max_margin")
    want = make_spec(shared, "linear", "max_margin")
    assert want.torque_rows.shape[0] == (0 if base.J is None else base.J.shape[1]) + 1
    assert_same_spec(respec(template, shared, "linear", "max_margin"), want)
    # a majorised or relaxed template still gives make_spec's plain spec
    template = dataclasses.replace(make_spec(base, "linear", "max_margin"), use_torque=False,
                                   use_max_normal=False).majorized_copy().linearized_copy()
    grasp = moved(base, rng)
    assert_same_spec(respec(template, grasp, "linear", "max_margin"),
                     make_spec(grasp, "linear", "max_margin"))


def test_respec_falls_back_on_any_difference():
    base = build_grasp(None, ROOT / "robots" / "allegro_sphere.yaml")
    rng = np.random.default_rng(2)
    template = make_spec(base, "linear", "min_alpha")
    grasp = moved(base, rng)
    assert respec(template, grasp, "linear", "min_alpha") is not None
    for options in (dict(model="ellipse"), dict(objective="max_margin"),
                    dict(alpha_target=0.5), dict(n_facets=8), dict(norm="bogus")):
        args = dict(model="linear", objective="min_alpha") | options
        assert respec(template, grasp, **args) is None, options
    # one contact model changed (another μ), or one contact fewer
    models = list(base.models)
    models[2] = dataclasses.replace(models[2], friction=Coulomb(0.3))
    assert respec(template, moved(base, rng, models), "linear", "min_alpha") is None
    point = list(base.models)
    point[1] = PointContact(Coulomb(0.9))
    other = Grasp.from_contacts([c.position for c in base.contacts],
                                [c.normal for c in base.contacts], point, base.com, base.w_ext)
    assert respec(template, other, "linear", "min_alpha") is None
    # equal (not identical) models carry the blocks over
    copies = [dataclasses.replace(m) for m in base.models]
    assert copies[0] is not base.models[0]
    assert respec(template, moved(base, rng, copies), "linear", "min_alpha") is not None
    # a model whose == is elementwise (not a truth value) is "not the same", not an error
    @dataclasses.dataclass(frozen=True, eq=False)
    class ArrayEq(type(base.models[0])):
        def __eq__(self, other):
            return np.ones(3, dtype=bool)

        __hash__ = object.__hash__

    odd = [ArrayEq(**{f.name: getattr(m, f.name) for f in dataclasses.fields(m) if f.init})
           for m in base.models]
    assert not template.same_contacts(moved(base, rng, odd))
    # and the grasp's own numbers are validated as make_spec validates them
    L = base.limits
    slack = moved(base, rng, limits=ForceLimits(0.0, L.max_normal, L.joint_torque))
    with pytest.raises(InputError, match="min_normal"):
        respec(template, slack, "linear", "min_alpha")
    with pytest.raises(InputError, match="joint_torque"):  # refused when the limits are made
        ForceLimits(L.min_normal, L.max_normal, -np.ones(base.J.shape[1]))
    limits = ForceLimits(L.min_normal, L.max_normal, np.ones(base.J.shape[1]))
    object.__setattr__(limits, "joint_torque", -np.ones(base.J.shape[1]))  # (bypassing that)
    with pytest.raises(InputError, match="joint_torque"):
        respec(template, moved(base, rng, limits=limits), "linear", "min_alpha")


def test_layout_key_recomputes_the_blocks_of_a_changed_list():
    """The blocks' key part is kept with the list it came from: another list is keyed anew."""
    base = build_grasp(None, ROOT / "robots" / "allegro_sphere.yaml")
    spec = make_spec(base, "linear", "max_margin")
    key = layout_key(spec)
    other = make_spec(moved(base, np.random.default_rng(4), [
        dataclasses.replace(m, friction=Coulomb(0.3)) for m in base.models]), "linear",
        "max_margin")
    spec.blocks = other.blocks  # (not something the package does: the key must still see it)
    assert layout_key(spec) != key
    assert layout_key(spec)[10] == layout_key(other)[10]


def test_optimize_forces_shortcut_never_reuses_another_layout():
    """Alternating contact models through optimize_forces: each grasp gets its own layout's
    optimum (the fresh build's, bit for bit), the shortcut only when the models are the same."""
    base = build_grasp(None, ROOT / "robots" / "allegro_sphere.yaml")
    rng = np.random.default_rng(8)
    slippery = [dataclasses.replace(m, friction=Coulomb(0.35)) for m in base.models]
    cache_module.clear_cache()
    for k in range(6):
        grasp = moved(base, rng, slippery if k % 2 else None)
        got = optimize_forces(grasp, "linear", "max_margin", soft="conservative")
        ref = optimize_forces(grasp, "linear", "max_margin", soft="conservative", cache=False)
        assert got.status == ref.status and np.array_equal(got.forces, ref.forces), k
    kept = cache_module._local.optimizers
    assert len(kept) == 2 and all(opt.builds == 1 for opt in kept.values())


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_verifier_on_the_examples_matches_slip(path):
    """α and the objective of Verifier.evaluate against slip.alpha / slip.margin, with every
    contact pressed (the shortcut) and with one contact lifted off (the general branch)."""
    grasp = build_grasp(None, path)
    rng = np.random.default_rng(23)
    idx = grasp.normal_index
    for model in ("linear", "ellipse", "box"):
        for objective in ("max_margin", "min_alpha"):
            verifier = Verifier(make_spec(grasp, model, objective))
            for trial in range(4):
                f = rng.normal(scale=0.3, size=grasp.m)
                f[idx] = rng.uniform(0.5, 5.0, len(idx))
                if trial == 3:
                    f[idx[1]] = -0.1
                ev = verifier.evaluate(f, grasp.w_ext)
                alpha = slip.alpha(f, grasp.contacts, model)
                np.testing.assert_allclose(ev.alpha[0], alpha, rtol=1e-12, atol=1e-12)
                if objective == "min_alpha":
                    assert ev.value == pytest.approx(alpha.max(), rel=1e-12)
                elif trial == 3:
                    assert ev.value == np.inf  # a separated contact: margin −inf
                else:
                    margin = slip.margin(f, grasp.contacts, model)
                    assert ev.value == pytest.approx(-margin.min(), rel=1e-12, abs=1e-12)


def _criterion(opt, f, params, w):
    """(program_value, the value computed again, whether the verifier's terms were used)."""
    it = Iterate(f, params)
    got = Refinement(opt, w).program_value(it, params)
    spec = opt.spec
    want = (float(np.max(spec.model_alpha(f, params))) if spec.objective == "min_alpha"
            else spec.model_tau(f, params))
    terms = it.checked.program_terms
    used = terms is not None and bool((params.A == terms[2]).all())
    return got, want, used, it.checked


def _pressed_forces(grasp, rng, low=0.5):
    f = rng.normal(scale=0.3, size=grasp.m)
    f[grasp.normal_index] = rng.uniform(low, 5.0, len(grasp.normal_index))
    return f


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_program_value_from_the_verifier_is_the_programs(path):
    """On random pressed forces (balanced load, within the bounds) the criterion made from
    the verifier's N and D equals model_tau / model_alpha bit for bit (sign of 0 included);
    for ``exact`` (the verifier judges the curve) it is always computed again."""
    grasp = build_grasp(None, path)
    grasp = Grasp.from_contacts([c.position for c in grasp.contacts],
                                [c.normal for c in grasp.contacts], grasp.models, grasp.com,
                                grasp.w_ext, limits=ForceLimits(0.2, 20.0))  # no torque rows
    rng = np.random.default_rng(29)
    for model in ("linear", "ellipse", "box", "exact"):
        for objective, extra in (("max_margin", {}), ("min_alpha", {}), ("robust", dict(
                disturbances=rng.normal(scale=0.1, size=(3, 6)),
                sensitivity=rng.normal(scale=0.05, size=(grasp.m, 6))))):
            opt = optimizer_module.ForceOptimizer(grasp, model, objective, **extra)
            used = 0
            for _ in range(6):
                f = _pressed_forces(grasp, rng)
                got, want, shortcut, checked = _criterion(opt, f, opt.spec.linearization(f),
                                                          -(grasp.G @ f))
                assert not checked.problems
                assert got == want and np.copysign(1.0, got) == np.copysign(1.0, want)
                used += shortcut
            assert used == (0 if model == "exact" else 6), (model, objective)


def test_program_value_falls_back_where_the_verifier_differs():
    """An A floor reached, a lifted contact, parameters with another A or a clamped κ: the
    verifier's numbers are not the program's, so the criterion is computed again (and differs
    from what the verifier's numbers would give)."""
    base = build_grasp(None, ROOT / "robots" / "allegro_sphere.yaml")
    rng = np.random.default_rng(31)

    def grasp(limits, models=None):
        return Grasp.from_contacts([c.position for c in base.contacts],
                                   [c.normal for c in base.contacts],
                                   base.models if models is None else models, base.com,
                                   base.w_ext, limits=limits)

    # f_min = 0: the A floor is A_FLOOR_FORCE, below which a pressed contact may be
    slack = grasp(ForceLimits(0.0, 20.0))
    opt = optimizer_module.ForceOptimizer(slack, "linear", "max_margin")
    f = _pressed_forces(slack, rng)
    f[slack.normal_index[1]] = 0.5 * opt.spec.A_floor  # linearization freezes A at the floor
    got, want, used, checked = _criterion(opt, f, opt.spec.linearization(f), -(slack.G @ f))
    assert not checked.problems and checked.program_terms is not None
    assert not used and got == want
    N, D, _ = checked.program_terms
    assert float(np.max(N - D)) != want  # the guard matters
    f[slack.normal_index[2]] = 0.0  # a lifted contact: the verifier's masked branch
    got, want, used, checked = _criterion(opt, f, opt.spec.linearization(f), -(slack.G @ f))
    assert not checked.problems and checked.program_terms is None and got == want
    # parameters of another A (the conservative ones, A at f_min)
    for objective in ("max_margin", "min_alpha"):
        tight = grasp(ForceLimits(0.2, 20.0))
        opt = optimizer_module.ForceOptimizer(tight, "linear", objective)
        f = _pressed_forces(tight, rng)
        got, want, used, checked = _criterion(opt, f, opt._base, -(tight.G @ f))
        assert not checked.problems and not used and got == want
        assert (checked.value if objective == "min_alpha" else float(np.max(
            checked.program_terms[0] - checked.program_terms[1]))) != want
    # μ beyond the program's clamp: the verifier judges with the true κ
    sticky = grasp(ForceLimits(0.2, 20.0),
                   [dataclasses.replace(m, friction=Coulomb(1e6)) for m in base.models])
    opt = optimizer_module.ForceOptimizer(sticky, "linear", "max_margin")
    assert np.all(opt.spec.kappa == KAPPA_PROGRAM_MAX)
    f = _pressed_forces(sticky, rng)
    got, want, used, checked = _criterion(opt, f, opt.spec.linearization(f),
                                          -(sticky.G @ f))
    assert not checked.problems and checked.program_terms is None and got == want
    assert checked.value != want


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_parameter_writes_equal_a_fresh_assembly(path):
    grasp = build_grasp(None, path)
    rng = np.random.default_rng(37)
    for objective, extra in (("min_alpha", {}), ("robust", robust_options(grasp, rng))):
        base = make_spec(grasp, "linear", objective, **extra)
        for spec in (base, base.majorized_copy(), base.linearized_copy()):
            anchor = _pressed_forces(grasp, rng)
            params = (spec.majorization(anchor) if spec.majorize
                      else spec.linearization(anchor))
            problem = assemble(spec, params, grasp.w_ext)
            for step in range(6):
                if step % 3 == 0:  # a new anchor: every parameter entry
                    anchor = _pressed_forces(grasp, rng)
                    new = (spec.majorization(anchor) if spec.majorize
                           else spec.linearization(anchor))
                elif step % 3 == 1:  # new scales (a Dinkelbach step): the a, b entries only
                    new = params.with_scales(rng.uniform(0.5, 2.0),
                                             rng.uniform(0.5, 2.0, (1, spec.n_contacts)))
                else:  # the same numbers in new arrays: nothing
                    new = params.copy()
                pos, rows = problem.set_parameters(new)
                want = assemble(spec, new, grasp.w_ext)
                assert np.array_equal(problem.csc.data, want.csc.data), (spec.majorize, step)
                assert np.array_equal(problem.b, want.b), (spec.majorize, step)
                # what differs, array by array: nothing, a and b only, or the anchor
                differs = [not np.array_equal(getattr(new, k), getattr(params, k))
                           for k in Parameters.KEYS]
                slots = problem.slots
                if any(differs[2:]):
                    assert np.array_equal(pos, slots.entry_pos), step
                elif any(differs):
                    ab = slots.entry_pos[slots.entry_kind <= 1]
                    assert len(ab) and np.array_equal(np.sort(pos), np.sort(ab)), step
                else:
                    assert len(pos) == len(rows) == 0, step
                params = new
