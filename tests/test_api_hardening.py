"""Bad arguments to the Python API: the package's errors, one line naming the argument, fast.

Every public entry point (``grasp_planner.__all__`` and :mod:`grasp_planner.optimize`,
but for the grasp search and the batch package, tested with their own code) validates
what it is given before it computes: a wrong type, a non-finite or out-of-range number, a
wrong shape or length, an unknown name or a count too large for the memory is an
:class:`~grasp_planner.errors.InputError` (or its subclasses
:class:`~grasp_planner.errors.UnknownNameError`, :class:`~grasp_planner.errors.ResourceError`)
whose message is one line that names the argument, raised before any work (so within a
fraction of a second), never a TypeError, AttributeError or numpy's ValueError/MemoryError
from deep inside, and never a silently truncated value (``seed=1.5``).
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import grasp_planner as gp
from grasp_planner.analysis import disturbances, redistribute
from grasp_planner.errors import GraspPlannerError, InputError, ResourceError, UnknownNameError
from grasp_planner.io import reference_grasps as problems
from grasp_planner.mechanics import limit_surface, pad, slip, stiffness
from grasp_planner.optimize import (
    ForceOptimizer,
    ForceOptions,
    build_force_problem,
    optimize_forces,
    solve_force_problem,
)

SPHERE = Path(__file__).resolve().parent.parent / "robots" / "allegro_sphere.yaml"
NAN, INF = math.nan, math.inf


@pytest.fixture(scope="module")
def env():
    """Small valid inputs: a pinch (no hand), a tetra grasp (J, joint stiffness), the
    Allegro ball scene and hand, balanced forces, a sensitivity and a few wrenches."""
    soft = gp.SoftContact(gp.Coulomb(0.8))
    pinch = problems.pinch([soft, soft])
    tetra = problems.tetra_grasp()
    forces = problems.squeeze_forces(tetra)
    S = stiffness.force_sensitivity(tetra)
    W = disturbances.sample_wrenches(0.5, 0.01, 20, 0)
    scene = gp.load_scene(SPHERE)
    hand = gp.load_hand(scene.robot)
    solution = optimize_forces(pinch)  # (also imports and warms the solver path)
    return SimpleNamespace(soft=soft, pinch=pinch, tetra=tetra, f=forces, S=S, W=W,
                           scene=scene, hand=hand, solution=solution,
                           f8=solution.forces)


def _contacts(e):
    return list(e.pinch.contacts)


def _from_contacts(e, **kw):
    args = dict(positions=[[0.03, 0, 0], [-0.03, 0, 0]], normals=[[-1, 0, 0], [1, 0, 0]],
                models=[e.soft, e.soft], com=np.zeros(3))
    args.update(kw)
    return gp.Grasp.from_contacts(**args)


# (id, call, what the message must name, the error class)
CASES = [
    # ---- plan / analyse
    ("analyse-samples-float", lambda e: gp.analyse(e.hand, e.scene, samples=1.5), "samples"),
    ("analyse-seed-float", lambda e: gp.analyse(e.hand, e.scene, seed=1.5), "seed"),
    ("analyse-seed-str", lambda e: gp.analyse(e.hand, e.scene, seed="3"), "seed"),
    ("analyse-samples-bool", lambda e: gp.analyse(e.hand, e.scene, samples=True), "samples"),
    ("analyse-samples-huge", lambda e: gp.analyse(e.hand, e.scene, samples=10**12), "samples",
     ResourceError),
    ("plan-samples-negative", lambda e: gp.plan(e.hand, e.scene, samples=-1), "samples"),
    ("analyse-model-unknown", lambda e: gp.analyse(e.hand, e.scene, model="bogus"), "model",
     UnknownNameError),
    ("analyse-objective-unknown", lambda e: gp.analyse(e.hand, e.scene, objective="x"),
     "objective", UnknownNameError),
    ("analyse-backend-unknown", lambda e: gp.analyse(e.hand, e.scene, backend="y"), "backend",
     UnknownNameError),
    ("analyse-model-none", lambda e: gp.analyse(e.hand, e.scene, model=None), "model"),
    ("analyse-objective-list", lambda e: gp.analyse(e.hand, e.scene, objective=["min_alpha"]),
     "objective"),
    ("analyse-robust-set-unknown", lambda e: gp.analyse(e.hand, e.scene, robust_set="y"),
     "robust_set"),
    ("analyse-progress-not-callable", lambda e: gp.analyse(e.hand, e.scene, progress=5),
     "progress"),
    ("analyse-grasp-str", lambda e: gp.analyse_grasp("not a grasp"), "grasp"),
    ("analyse-grasp-options-str", lambda e: gp.analyse_grasp(e.pinch, "max_margin"), "options"),
    ("analyse-grasp-robust-no-vertices",
     lambda e: gp.analyse_grasp(e.pinch, ForceOptions(objective="robust")), "vertices"),
    ("analyse-options-dict", lambda e: gp.analyse(e.hand, e.scene, {"model": "linear"}),
     "options"),
    ("analyse-options-field", lambda e: gp.analyse(e.hand, e.scene, ForceOptions(),
                                                   model="bogus"), "model", UnknownNameError),
    ("analyse-alpha-target-str",
     lambda e: gp.analyse(e.hand, e.scene, objective="min_force", alpha_target="x"),
     "alpha_target"),
    ("analyse-alpha-target-negative",
     lambda e: gp.analyse(e.hand, e.scene, objective="min_force", alpha_target=-1.0),
     "alpha_target"),
    ("analyse-disturbances-str", lambda e: gp.analyse(e.hand, e.scene, disturbances="no"),
     "disturbances"),
    ("analyse-scene-missing", lambda e: gp.analyse(e.hand, "/nonexistent/ball.yaml"),
     "ball.yaml"),
    ("analyse-scene-int", lambda e: gp.analyse(e.hand, 42), "scene"),
    ("analyse-scene-none", lambda e: gp.analyse(e.hand, None), "scene"),
    ("analyse-scene-list", lambda e: gp.analyse(e.hand, [1, 2]), "scene"),
    ("analyse-scene-dict", lambda e: gp.analyse(e.hand, {"bogus": 1}), "bogus"),
    ("analyse-robot-int", lambda e: gp.analyse(42, e.scene), "robot"),
    # ---- build_grasp, load_hand, load_scene, make_contact
    ("build-q-str", lambda e: gp.build_grasp(e.hand, e.scene, q="abc"), "q"),
    ("build-q-shape", lambda e: gp.build_grasp(e.hand, e.scene, q=np.zeros(3)), "q"),
    ("build-q-nan", lambda e: gp.build_grasp(e.hand, e.scene, q=np.full(16, NAN)), "q"),
    ("build-tolerance-str",
     lambda e: gp.build_grasp(e.hand, e.scene, surface_tolerance="x"), "surface_tolerance"),
    ("build-tolerance-negative",
     lambda e: gp.build_grasp(e.hand, e.scene, surface_tolerance=-1.0), "surface_tolerance"),
    ("build-scene-none", lambda e: gp.build_grasp(e.hand, None), "scene"),
    ("load-hand-int", lambda e: gp.load_hand(42), "robot"),
    ("load-hand-none", lambda e: gp.load_hand(None), "robot"),
    ("load-hand-unknown", lambda e: gp.load_hand("bogus_hand"), "bogus_hand", UnknownNameError),
    ("load-scene-int", lambda e: gp.load_scene(42), "scene"),
    ("load-scene-none", lambda e: gp.load_scene(None), "scene"),
    ("load-scene-missing", lambda e: gp.load_scene("/nonexistent/ball.yaml"), "ball.yaml"),
    ("make-contact-none", lambda e: gp.make_contact(None), "contact model"),
    ("make-contact-list", lambda e: gp.make_contact(["soft"]), "contact model"),
    ("make-contact-unknown-param", lambda e: gp.make_contact("soft", bogus=1), "bogus"),
    # ---- contact models and friction laws
    ("coulomb-str", lambda e: gp.Coulomb("0.5"), "mu"),
    ("coulomb-none", lambda e: gp.Coulomb(None), "mu"),
    ("coulomb-bool", lambda e: gp.Coulomb(True), "mu"),
    ("powerlaw-str", lambda e: gp.PowerLaw("c"), "coefficient"),
    ("powerlaw-exponent-str", lambda e: gp.PowerLaw(40.0, exponent="x"), "exponent"),
    ("soft-radius-str", lambda e: gp.SoftContact(fingertip_radius="x"), "fingertip_radius"),
    ("soft-radius-inf", lambda e: gp.SoftContact(fingertip_radius=INF), "fingertip_radius"),
    ("soft-curvatures-length", lambda e: gp.SoftContact(object_curvatures=(1.0,)),
     "object_curvatures"),
    ("soft-A-str", lambda e: gp.SoftContact(A="x"), "A"),
    ("soft-friction-number", lambda e: gp.SoftContact(friction=0.5), "friction"),
    ("very-soft-radius-none", lambda e: gp.VerySoftContact(radius=None), "radius"),
    ("very-soft-thickness-str", lambda e: gp.VerySoftContact(thickness="x"), "thickness"),
    # ---- limits, pads, grasps
    ("limits-min-str", lambda e: gp.ForceLimits(min_normal="a"), "min_normal"),
    ("limits-joint-torque-str", lambda e: gp.ForceLimits(joint_torque="x"), "joint_torque"),
    ("limits-joint-torque-nan", lambda e: gp.ForceLimits(joint_torque=[1.0, NAN]),
     "joint_torque"),
    ("pad-negative", lambda e: gp.PadStiffness(normal=-1.0), "normal"),
    ("pad-str", lambda e: gp.PadStiffness(tangential="x"), "tangential"),
    ("grasp-com-str", lambda e: gp.Grasp(_contacts(e), com="abc"), "com"),
    ("grasp-w-ext-nan", lambda e: gp.Grasp(_contacts(e), np.zeros(3), w_ext=[NAN] * 6),
     "w_ext"),
    ("grasp-J-inf",
     lambda e: gp.Grasp(_contacts(e), np.zeros(3), J=np.full((8, 2), INF)), "J"),
    ("grasp-shared-normal-index",
     lambda e: gp.Grasp(_contacts(e), np.zeros(3), limits=gp.ForceLimits(shared_normal=((0, 9),))),
     "shared_normal"),
    ("grasp-joint-stiffness-shape",
     lambda e: gp.Grasp(_contacts(e), np.zeros(3), J=np.ones((8, 2)), joint_stiffness=[1.0] * 3),
     "joint_stiffness"),
    ("grasp-no-contacts", lambda e: gp.Grasp([], np.zeros(3)), "contacts"),
    ("grasp-contacts-mixed", lambda e: gp.Grasp([e.pinch.contacts[0], "c"], np.zeros(3)),
     "contacts[1]"),
    ("grasp-limits-dict", lambda e: gp.Grasp(_contacts(e), np.zeros(3), limits={"a": 1}),
     "limits"),
    ("limits-shared-normal-flat", lambda e: gp.ForceLimits(shared_normal=(0, 1)),
     "limits.shared_normal"),
    ("contact-rotation-not-orthonormal",
     lambda e: gp.Contact("c", np.zeros(3), 2 * np.eye(3), e.soft), "rotation"),
    ("contact-position-str",
     lambda e: gp.Contact("c", position="abc", rotation=np.eye(3), model=e.soft), "position"),
    ("from-contacts-model-str", lambda e: _from_contacts(e, models=[e.soft, "soft"]),
     "models[1]"),
    ("from-contacts-frames-length", lambda e: _from_contacts(e, frames=["a"]), "frames"),
    ("from-contacts-normal-zero",
     lambda e: _from_contacts(e, normals=[[0, 0, 0], [1, 0, 0]]), "normals"),
    # ---- optimize_forces, ForceOptimizer, build_force_problem
    ("optimize-grasp-str", lambda e: optimize_forces("not a grasp"), "grasp"),
    ("optimize-grasp-none", lambda e: optimize_forces(None), "grasp"),
    ("optimize-model-unknown", lambda e: optimize_forces(e.pinch, model="bogus"), "model",
     UnknownNameError),
    ("optimize-model-none", lambda e: optimize_forces(e.pinch, model=None), "model"),
    ("optimize-backend-unknown", lambda e: optimize_forces(e.pinch, backend="y"), "backend"),
    ("optimize-soft-unknown", lambda e: optimize_forces(e.pinch, soft="x"), "soft"),
    ("optimize-n-facets-float", lambda e: optimize_forces(e.pinch, model="exact", n_facets=1.5),
     "n_facets"),
    ("optimize-n-facets-zero", lambda e: optimize_forces(e.pinch, model="exact", n_facets=0),
     "n_facets"),
    ("optimize-n-facets-huge",
     lambda e: optimize_forces(e.pinch, model="exact", n_facets=10**12), "n_facets"),
    ("optimize-tol-str", lambda e: optimize_forces(e.pinch, tol="x"), "tol"),
    ("optimize-tol-negative", lambda e: optimize_forces(e.pinch, tol=-1.0), "tol"),
    ("optimize-tol-nan", lambda e: optimize_forces(e.pinch, tol=NAN), "tol"),
    ("optimize-alpha-target-str",
     lambda e: optimize_forces(e.pinch, objective="min_force", alpha_target="x"), "alpha_target"),
    ("optimize-warm-str", lambda e: optimize_forces(e.pinch, warm="x"), "warm"),
    ("optimize-robust-sensitivity-shape",
     lambda e: optimize_forces(e.pinch, objective="robust", disturbances=e.W,
                               sensitivity=np.zeros((3, 6))), "sensitivity"),
    ("options-model-unknown", lambda e: ForceOptions(model="elipse"), "model", UnknownNameError),
    ("options-soft-unknown", lambda e: ForceOptions(soft="x"), "soft"),
    ("options-alpha-target-zero", lambda e: ForceOptions(alpha_target=0), "alpha_target"),
    ("options-tol-one", lambda e: ForceOptions(tol=1.0), "tol"),
    ("options-n-facets-float", lambda e: ForceOptions(n_facets=2.5), "n_facets"),
    ("options-model-steps-str", lambda e: ForceOptions(model_steps="no"), "model_steps"),
    ("options-dual-certificate-int", lambda e: ForceOptions(dual_certificate=1),
     "dual_certificate"),
    ("options-optimistic-start-none", lambda e: ForceOptions(optimistic_start=None),
     "optimistic_start"),
    ("options-replace-unknown", lambda e: ForceOptions().replace(modle="linear"), "modle"),
    ("optimize-options-str", lambda e: optimize_forces(e.pinch, options="linear"), "options"),
    ("optimizer-w-ext-nan", lambda e: ForceOptimizer(e.pinch).solve(w_ext=[NAN] * 6), "w_ext"),
    ("optimizer-w-ext-str", lambda e: ForceOptimizer(e.pinch).solve(w_ext="abc"), "w_ext"),
    ("optimizer-tol-zero", lambda e: ForceOptimizer(e.pinch, tol=0.0), "tol"),
    ("problem-n-facets-bool",
     lambda e: build_force_problem(e.pinch, model="exact", n_facets=True), "n_facets"),
    ("optimizer-set-grasp-str", lambda e: ForceOptimizer(e.pinch).set_grasp("x"), "grasp"),
    ("solve-problem-str", lambda e: solve_force_problem("x"), "problem"),
    # ---- disturbances
    ("sample-n-huge", lambda e: disturbances.sample_wrenches(1.0, 0.1, 10**12), "n",
     ResourceError),
    ("sample-seed-float", lambda e: disturbances.sample_wrenches(1.0, 0.1, 10, seed=1.5),
     "seed"),
    ("sample-seed-negative", lambda e: disturbances.sample_wrenches(1.0, 0.1, 10, seed=-1),
     "seed"),
    ("sample-n-str", lambda e: disturbances.sample_wrenches(1.0, 0.1, "x"), "n"),
    ("sample-n-bool", lambda e: disturbances.sample_wrenches(1.0, 0.1, True), "n"),
    ("sample-radius-str", lambda e: disturbances.sample_wrenches("x", 0.1, 10), "force_radius"),
    ("evaluate-chunk-str",
     lambda e: disturbances.evaluate_disturbances(e.tetra, e.f, e.S, e.W, chunk="x"), "chunk"),
    ("evaluate-model-unknown",
     lambda e: disturbances.evaluate_disturbances(e.tetra, e.f, e.S, e.W, model="bogus"),
     "model"),
    ("evaluate-forces-nan",
     lambda e: disturbances.evaluate_disturbances(e.tetra, e.f * NAN, e.S, e.W), "forces"),
    ("evaluate-progress-not-callable",
     lambda e: disturbances.evaluate_disturbances(e.tetra, e.f, e.S, e.W, progress=5),
     "progress"),
    ("evaluate-wrenches-inf",
     lambda e: disturbances.evaluate_disturbances(e.tetra, e.f, e.S, e.W * INF), "wrenches"),
    ("worst-radius-str",
     lambda e: disturbances.worst_directions(e.tetra, e.f, e.S, force_radius="x"),
     "force_radius"),
    ("rigid-grasp-str", lambda e: disturbances.rigid_sensitivity("x"), "grasp"),
    # ---- redistribute
    ("redistribute-n-opt-float",
     lambda e: redistribute.redistribute(e.tetra, e.f, e.W, n_opt=1.5), "n_opt"),
    ("redistribute-seed-float",
     lambda e: redistribute.redistribute(e.tetra, e.f, e.W, seed=1.5), "seed"),
    ("redistribute-temperature-negative",
     lambda e: redistribute.redistribute(e.tetra, e.f, e.W, temperature=-1.0), "temperature"),
    ("redistribute-bounds-length",
     lambda e: redistribute.redistribute(e.tetra, e.f, e.W, bounds=(1.0,)), "bounds"),
    ("redistribute-maxiter-float",
     lambda e: redistribute.redistribute(e.tetra, e.f, e.W, maxiter=1.5), "maxiter"),
    ("redistribute-model-unknown",
     lambda e: redistribute.redistribute(e.tetra, e.f, e.W, model="bogus"), "model"),
    ("redistribute-tolerance-str",
     lambda e: redistribute.redistribute(e.tetra, e.f, e.W, stiffness_tolerance="x"),
     "stiffness_tolerance"),
    # ---- stiffness, slip, limit surfaces, pads
    ("contact-stiffness-scale-str",
     lambda e: stiffness.contact_stiffness(e.tetra, joint_scale="x"), "joint_scale"),
    ("sensitivity-K-str", lambda e: stiffness.force_sensitivity(e.tetra, K="x"), "K"),
    ("slip-alpha-forces-str", lambda e: slip.alpha("abc", e.pinch.contacts), "forces"),
    ("slip-change-delta-shape",
     lambda e: slip.potential_change(e.f8, np.zeros(3), e.pinch.contacts), "delta"),
    ("surface-none", lambda e: limit_surface.get_surface(None), "model"),
    ("surface-n-facets-float",
     lambda e: limit_surface.get_surface("exact", "hertz", n_facets=1.5), "n_facets"),
    ("linear-A-radius-str", lambda e: limit_surface.linear_A("uniform", "x"), "radius"),
    ("pad-at-forces-str", lambda e: pad.at_forces(e.tetra, "x"), "forces"),
    ("pad-at-forces-radii-length", lambda e: pad.at_forces(e.pinch, e.f8, radii=[0.01]),
     "radii"),
    # ---- reference problems
    ("sphere-n-float", lambda e: problems.sphere_grasp(1.5), "n"),
    ("sphere-n-huge", lambda e: problems.sphere_grasp(10**12), "n", ResourceError),
    ("sphere-models-length", lambda e: problems.sphere_grasp(3, models=[e.soft] * 2), "models"),
    ("fibonacci-n-negative", lambda e: problems.fibonacci_sphere(-1), "n"),
    ("pinch-radius-str", lambda e: problems.pinch([e.soft, e.soft], radius="x"), "radius"),
    ("random-grasp-rng-int", lambda e: problems.random_grasp(5), "rng"),
    ("force-scaled-str", lambda e: problems.force_scaled(e.pinch, "x"), "s"),
    ("force-scaled-negative", lambda e: problems.force_scaled(e.pinch, -1.0), "s"),
    ("tetra-joints-float", lambda e: problems.tetra_grasp(joints_per_finger=1.5),
     "joints_per_finger"),
    ("tetra-seed-float", lambda e: problems.tetra_grasp(seed=1.5), "seed"),
    ("squeeze-str", lambda e: problems.squeeze_forces(e.tetra, squeeze="x"), "squeeze"),
    # ---- hands
    ("hand-configuration-str", lambda e: e.hand.configuration({"joint_0.0": "x"}), "joint_0.0"),
    ("hand-configuration-int", lambda e: e.hand.configuration(5), "configuration"),
    ("hand-check-configuration-str", lambda e: e.hand.check_configuration("abc"), "q"),
]


@pytest.mark.parametrize("call, name, kind",
                         [pytest.param(c[1], c[2], c[3] if len(c) > 3 else GraspPlannerError,
                                       id=c[0]) for c in CASES])
def test_a_bad_argument_is_a_one_line_package_error(env, call, name, kind):
    with pytest.raises(GraspPlannerError) as info:
        call(env)
    message = str(info.value)
    assert isinstance(info.value, kind), f"{type(info.value).__name__}: {message}"
    assert isinstance(info.value, InputError)  # a bad argument, not a solver's failure
    assert "\n" not in message and message.isprintable()
    assert _names(message, name), message


def _names(message: str, name: str) -> bool:
    """Whether ``message`` names ``name`` as a word of its own (``s`` is not in ``limits``)."""
    return re.search(rf"(?<!\w){re.escape(name)}(?!\w)", message) is not None


def test_an_unknown_keyword_is_refused_by_the_signature():
    """No keyword bag: an option the planner does not have is Python's TypeError naming it."""
    with pytest.raises(TypeError, match="foo"):
        gp.analyse(None, SPHERE, foo=1)  # type: ignore[call-arg]


def test_keywords_replace_the_fields_of_the_options():
    """The keywords route into the options object: each replaces its field, the rest stay."""
    from grasp_planner.optimize.options import UNSET, merge

    base = ForceOptions(model="ellipse", soft="conservative", optimistic_start=False)
    got = merge(base, dict(model=UNSET, objective="max_margin", tol=1e-7))
    assert got == ForceOptions(model="ellipse", objective="max_margin", soft="conservative",
                               tol=1e-7, optimistic_start=False)
    assert merge(None, dict(model=UNSET)) == ForceOptions()
    with pytest.raises(dataclasses.FrozenInstanceError):
        base.model = "linear"  # type: ignore[misc]


def test_the_corpus_is_large_and_its_ids_unique():
    ids = [c[0] for c in CASES]
    assert len(ids) >= 60 and len(set(ids)) == len(ids)
