"""Grasp synthesis: from a hand and an object to ranked, collision-free grasps that hold.

``search_grasps(hand, scene, n, seed=...)`` tries n candidates. Candidate i, with its own
random generator ``SeedSequence([seed, i])`` (so the result does not depend on the
number of workers, nor on n), is:

1. **a start**: joint angles q_s uniform in the middle 60 % of every joint's range, and
   an object pose whose centre is the *opposition centre* of the pads at q_s — the point
   c minimising Σ_i ‖(I − n_i n_iᵀ)(c − p_i)‖², closest to every pad's normal line (p_i,
   n_i the pad points and normals), where the pads' pushes meet — plus 5 mm of noise,
   clipped into the workspace box; the orientation is uniform within ``max_angle`` of the
   pose guess's. With ``search.pose_guess`` the centre is the guess plus 1 cm of noise.
   This puts the object where the fingers, as posed, would squeeze it from all sides,
   which is far more often reachable and in opposition than a blind random pose;
2. **placement** (:mod:`grasp_planner.search.placement`): q and the pose move together until
   every pad touches the surface with its normal against the surface's, the contact of a
   spherical pad free to roll over its cap (``pad_cap``, default
   :data:`DEFAULT_PAD_CAP` = 90°, the pad's half of the sphere; held within
   :data:`PREFERRED_CAP` of the pad's centre first), and with every other collision
   geometry of the hand kept out of the object and the fingers out of each other by coal
   distance rows in the same solve — or the candidate is *unreachable* (the pads cannot
   touch at all) or, when the pads alone can be placed but not the hand, *collision*. A
   grasp placed near the pads' centres that then lacks force closure or is unstable is
   placed once more from its start with the whole cap. With ``strategy="hand"`` the
   start is hand-first instead (:mod:`grasp_planner.search.sampling`: approach, pre-shape,
   fingers closed onto the surface);
3. **collisions** (:mod:`grasp_planner.robot.collision`, coal): a hand link in the object or
   two fingers in each other beyond 1 mm — *collision*; then the pads
   (:mod:`grasp_planner.robot.fingertip`): a contact point more than 1 mm off its fingertip's
   collision geometry, or where that faces more than 30° away from the contact normal
   (an ``offset`` that is not on the pad) — *off_pad*;
4. **force closure** (:mod:`grasp_planner.analysis.closure`) — else *no_force_closure*;
5. **forces**: the planner's ``min_alpha`` analysis of the grasp written as an object
   file (:func:`grasp_planner.plan`, with the file's random disturbances): *infeasible*
   forces, the object *slips* (max α > 1), or the verdict's levels
   (:data:`~grasp_planner.report.document.LEVELS`) up to ``require``: an equilibrium that is not
   stable — *unstable* — or, with ``require="robust"``, that slips under too many of the
   disturbances — *not_robust*; else it *holds*;
6. **ranking** of the holding grasps by one of three criteria (``rank=``):

   - ``survival`` (default): by what survives — a stable equilibrium first, then the
     smallest slip fraction (the share of the file's random disturbances, with the
     compliance model, under which some contact slips or separates: the analysis of
     step 5), then the largest ``margin`` below as tie-breaker (many grasps slip under
     none of the disturbances). The issue it answers: the best-by-margin cylinder grasp
     slipped under 86 % of its disturbances while the fifth slipped under 15 %;
   - ``margin``: the largest worst-case slip margin min_i (f_max,i − g_i) [N]
     the forces can reach within the hand's force and torque limits (the ``max_margin``
     objective). It is the force-space analogue of the Ferrari–Canny quality (the
     largest disturbance the grasp resists using all of the hand's strength), it is
     comparable across grasps because every grasp gets the same limits, and a grasp
     with a large margin also tolerates an overestimated μ; but it says nothing about
     the compliance of the hand, so a grasp with a large margin may still slip when
     pushed;
   - ``squeeze``: the least total squeeze Σ f_n [N] that holds with a safety factor s on
     friction (the ``min_force`` objective with α_i ≤ 1/s), for fragile objects or weak
     hands; grasps that cannot keep the safety factor rank after those that can.

Every candidate keeps its fate; nothing is dropped. Candidates are independent, so
``workers > 1`` spreads them over a process pool (at most one process per available
core); each worker loads the hand once, and gets chunks of up to 16 candidates,
:data:`IN_FLIGHT` chunks per worker at a time, so that what is queued does not grow
with n (at most :data:`MAX_CANDIDATES`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from grasp_planner.errors import GraspPlannerError, InputError, ResourceError, check_choice, quote
from grasp_planner.report.document import DEFAULT_REQUIRE
from grasp_planner.resources import SEARCH_WORKER_BYTES, cap_workers
from grasp_planner.robot.mesh_paths import package_path

if TYPE_CHECKING:
    from grasp_planner.analysis.kinematics import RobotLike, SceneLike
from grasp_planner.search.candidates import FATES, RANKS, Candidate, SearchResult
from grasp_planner.search.grasp_file import document, placed_document, robot_field, write_document

DEFAULT_SAFETY = 2.0
#: Disturbance samples per candidate in a search (the file's number is used by plain plans).
SEARCH_SAMPLES = 1000
#: Separation the collision-avoiding placement aims for [m] (the check allows −1 mm).
AVOID_CLEARANCE = 0.002
#: Separation the final placement keeps [m]: half the tolerance of the check.
FINAL_CLEARANCE = 0.0005
#: Evaluations of the residuals the two placement solves may take (the first, pulled
#: towards the start posture, only brings the pads near the surface).
FIRST_EVALUATIONS = 30
FINAL_EVALUATIONS = 100
PADS_EVALUATIONS = 40  # the pads alone, when the hand could not be placed
#: Weight of the pull of q towards the sampled posture in the first solve [m/rad].
POSTURE_PULL = 0.002
#: Most candidates one search tries: each takes about a second, so 10⁶ are days of work,
#: and the result keeps every one of them.
MAX_CANDIDATES = 10**6
#: The levels a candidate can be required to reach (``simulated`` would need a simulation
#: of every candidate).
SEARCH_LEVELS = ("nominal", "stable", "robust")
#: Half-angle [deg] of the cap of a spherical fingertip the contact may roll over, about
#: the pad direction (the file's ``offset``): 90, the pad's half of the sphere.
DEFAULT_PAD_CAP = 90.0
#: The placement first holds a contact this close [deg] to its pad's centre, and widens
#: to the whole pad cap only when that fails (a contact near the cap's rim on a ball or a
#: cylinder often leaves the grasp without force closure; a flat face needs the rim).
PREFERRED_CAP = 50.0
#: Fates of a grasp placed within PREFERRED_CAP that get a second placement from the same
#: start with the whole cap (on a ball, contacts near the pads' centres are rarely stable).
WIDEN_ON = ("no_force_closure", "unstable")
#: The start of a candidate (:data:`~grasp_planner.search.sampling.STRATEGIES`).
DEFAULT_STRATEGY = "object"
#: Chunks of candidates submitted per worker at a time (the next when one completes).
IN_FLIGHT = 3


def search_grasps(hand: RobotLike, scene: SceneLike, n: int, seed: int = 0, *,
                  rank: str = "survival",
                  safety: float = DEFAULT_SAFETY, workers: int = 1,
                  samples: int | None = SEARCH_SAMPLES, model: str = "linear",
                  require: str = DEFAULT_REQUIRE,
                  progress: Callable[[int, int], None] | None = None,
                  strategy: str = DEFAULT_STRATEGY,
                  pad_cap: float = DEFAULT_PAD_CAP) -> SearchResult:
    """Search ``n`` candidate grasps of ``scene``'s object by ``hand``; ranked, all kept.

    Args:
        hand: a :class:`~grasp_planner.robot.hand.Hand`, URDF path or robot name (None:
            ``scene.robot``).
        scene: a :class:`~grasp_planner.io.object_file.Scene` or object-file path, with
            ``object.shape`` and the fingertips as ``contacts`` (pad point ``offset``).
        n: number of candidates, an int from 1 to :data:`MAX_CANDIDATES`.
        seed: candidate i uses ``numpy.random.SeedSequence([seed, i])`` (a whole number
            >= 0).
        rank: ``survival`` (default), ``margin`` or ``squeeze`` (see the module
            docstring).
        safety: s of ``squeeze``: forces keep α_i ≤ 1/s (a finite number >= 1).
        workers: processes (1: in this process); at most the cores this process may run
            on and the number of chunks of candidates.
        samples: disturbance samples per candidate, an int >= 0 (0: none; None: the
            file's).
        model: limit-surface model of the force analysis.
        require: the level of the verdict
            (:data:`~grasp_planner.report.document.LEVELS`) a candidate
            must reach to hold: ``nominal``, ``stable`` (default) or ``robust`` (needs
            ``samples`` > 0); one that reaches nominal but not this level is ``unstable``
            or ``not_robust``. ``simulated`` is refused (no simulation per candidate).
        progress: called as ``progress(done, n)``.
        strategy: the starts, ``object`` (default: the object where the posed pads meet)
            or ``hand`` (the palm approaches, pre-shaped, the fingers closed onto the
            surface); :mod:`grasp_planner.search.sampling`.
        pad_cap: half-angle [deg] of the cap of a spherical fingertip the contact may
            roll over, about the pad direction (the contact's ``offset``), in (0, 180];
            default :data:`DEFAULT_PAD_CAP`.

    Returns:
        a :class:`SearchResult`; iterate it for the holding candidates, best first.

    Raises:
        InputError: a bad argument (the message names it), before any work;
            ResourceError for ``n`` above :data:`MAX_CANDIDATES` or too many samples.
    """
    import time

    from grasp_planner.analysis.kinematics import resolve

    options = _check_arguments(n, seed, rank, safety, workers, samples, model, require,
                               progress, strategy, pad_cap)
    hand, scene = resolve(hand, scene)
    start = time.perf_counter()
    searcher = _Searcher(hand, scene, options)  # validates the scene before any worker starts
    workers = cap_workers(workers, SEARCH_WORKER_BYTES)[0]
    chunk = max(1, min(16, n // (4 * workers)))
    workers = min(workers, -(-n // chunk))  # never more processes than chunks
    results: list[Candidate] = []
    if workers == 1:
        for i in range(n):
            results.append(_evaluate_chunk([i], searcher)[0])
            if progress:
                progress(i + 1, n)
    else:
        # a bounded number of chunks in flight, the next submitted as one completes: the
        # futures (and the index lists they hold) do not grow with n
        chunks = (list(range(i, min(n, i + chunk))) for i in range(0, n, chunk))
        with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                                 initargs=(robot_field(hand), scene, options,
                                           package_path())) as pool:
            pending = {pool.submit(_evaluate_chunk, c)
                       for c in itertools.islice(chunks, IN_FLIGHT * workers)}
            try:
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for future in done:
                        results.extend(future.result())
                        if progress:
                            progress(len(results), n)
                    pending |= {pool.submit(_evaluate_chunk, c)
                                for c in itertools.islice(chunks, len(done))}
            finally:
                for future in pending:  # an error or an interrupt: drop what has not run
                    future.cancel()
    results.sort(key=lambda c: c.index)
    return SearchResult(results, options["rank"], options["safety"], options["seed"],
                        elapsed=time.perf_counter() - start)


def _check_arguments(n, seed, rank, safety, workers, samples, model, require,
                     progress, strategy: str = DEFAULT_STRATEGY,
                     pad_cap: float = DEFAULT_PAD_CAP) -> dict:
    """The search's options from its arguments, each checked (InputError naming it)."""
    from grasp_planner.analysis.planner import check_samples, check_seed
    from grasp_planner.mechanics.limit_surface import MODELS

    if not _is_int(n):
        raise InputError(f"--search: the number of candidates must be an integer "
                         f"(got {quote(n)})")
    if n < 1:
        raise InputError(f"--search: the number of candidates must be >= 1 (got {digits(n)})")
    if n > MAX_CANDIDATES:
        raise ResourceError(f"--search: at most {MAX_CANDIDATES} candidates (got {digits(n)})")
    seed = check_seed(seed)
    check_choice("rank", rank, RANKS)
    if isinstance(safety, bool) or not isinstance(safety, int | float | np.integer
                                                  | np.floating) \
            or not (math.isfinite(safety) and safety >= 1.0):
        raise InputError(f"safety: must be a finite number >= 1 (got {quote(safety)})")
    if not _is_int(workers) or workers < 1:
        raise InputError(f"workers: must be an integer >= 1 (got {quote(workers)})")
    if samples is not None:
        if not _is_int(samples):
            raise InputError(f"samples: must be an integer or None (got {quote(samples)})")
        samples = check_samples(samples)  # >= 0 (0: none, as for a plan), and memory
    check_choice("limit-surface model", model, MODELS)
    check_choice("require level", require, SEARCH_LEVELS)
    if require == "robust" and samples == 0:
        raise InputError("require: robust needs the disturbance analysis (samples > 0)")
    if progress is not None and not callable(progress):
        raise InputError(f"progress: must be a function progress(done, n) or None "
                         f"(got {quote(progress)})")
    from grasp_planner.search.sampling import STRATEGIES

    check_choice("start strategy", strategy, STRATEGIES)
    if isinstance(pad_cap, bool) or not isinstance(pad_cap, int | float | np.integer
                                                   | np.floating) \
            or not (math.isfinite(pad_cap) and 0.0 < pad_cap <= 180.0):
        raise InputError(f"pad_cap: must be an angle in degrees, > 0 and <= 180 (got "
                         f"{quote(pad_cap)})")
    return {"rank": rank, "safety": float(safety), "samples": samples, "model": model,
            "seed": seed, "require": require, "strategy": strategy,
            "pad_cap": float(pad_cap)}


def _is_int(value) -> bool:
    """Whether ``value`` is an integer (Python's or numpy's), not a bool nor a float."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)


def digits(n) -> str:
    """An integer for a message: its digits, or its order of magnitude when it is huge (Python
    refuses to print integers of more than 4300 digits)."""
    n = int(n)
    if abs(n).bit_length() <= 64:
        return str(n)
    return f"{'-' if n < 0 else ''}about 10**{math.floor(math.log10(abs(n)))}"


_worker: Any = None


def _init_worker(robot: str, scene, options: dict, packages: list[Path]) -> None:
    """A search process's hand and searcher; ``packages``: the parent's ``--package-path``
    folders (a spawned process does not inherit the module's state)."""
    from grasp_planner.analysis.kinematics import resolve
    from grasp_planner.robot.mesh_paths import set_package_path

    set_package_path(packages)

    global _worker
    _worker = _Searcher(resolve(robot, scene)[0], scene, options)


def _evaluate_chunk(indices: list[int], searcher: _Searcher | None = None) -> list[Candidate]:
    """The candidates ``indices`` on ``searcher`` (this worker's by default), with one BLAS
    thread: the placement's least squares takes an SVD of its (pairs × nq + 6) Jacobian at
    every step — 1 900 rows for the LEAP hand's 71 collision geometries — and OpenBLAS's
    threads, one per core in every search process, wait on each other: 3.8× slower on
    this 2-core machine at load 8 (4 LEAP candidates in 53 s, 14 s with one thread)."""
    from threadpoolctl import threadpool_limits

    searcher = _worker if searcher is None else searcher
    with threadpool_limits(limits=1, user_api="blas"):
        return [searcher.evaluate(i) for i in indices]


class _Searcher:
    """The per-process state of a search: the hand, the placement and the collision models."""

    def __init__(self, hand, scene, options: dict):
        from grasp_planner.robot.collision import CollisionChecker
        from grasp_planner.search.placement import Placer, fingertips
        from grasp_planner.search.sampling import StartSampler

        if scene.object.shape is None:
            raise scene.error("object.shape", "a grasp search needs the object's shape")
        self.hand, self.scene, self.options = hand, scene, options
        self.tips = fingertips(hand, scene)
        # a mesh answers the placement from its distance field (grasp_planner.geometry.sdf)
        self.placer = Placer(hand, scene.object.shape.for_search(), self.tips,
                             np.radians(options["pad_cap"]))
        self.collisions = CollisionChecker(hand, scene.object.shape)
        self.sampler = StartSampler(hand, scene, self.placer, self.collisions,
                                    options["strategy"])
        self.base = document(hand, scene)
        targets = [c.target for c in scene.spec.contacts]
        self.targets = (np.array(targets, dtype=float)
                        if all(t is not None for t in targets) else None)

    def evaluate(self, index: int) -> Candidate:
        """Candidate ``index``: sample, place, check, analyse (never raises on a bad grasp)."""
        rng = np.random.default_rng(np.random.SeedSequence([self.options["seed"], index]))
        self.collisions.reset()  # so that candidate i does not depend on the ones before
        q0, t0, R0 = self.sampler.sample(rng)
        cand = self._attempt(index, q0, t0, R0, narrow=True)
        if cand.fate in WIDEN_ON and self.placer.pad_cone > np.radians(PREFERRED_CAP):
            # placed near the pads' centres, but the grasp does not hold there: once more
            # from the same start with the whole pad cap (contacts towards the rim)
            self.collisions.reset()
            wide = self._attempt(index, q0, t0, R0, narrow=False)
            if wide.holds:
                return wide
        return cand

    def _attempt(self, index: int, q0, t0, R0, narrow: bool) -> Candidate:
        """Place from (q0, t0, R0), check and analyse (``narrow``: see :meth:`_place`)."""
        place = self._place(q0, t0, R0, narrow)
        cand = Candidate(index=index, fate="unreachable", robot=self._robot(),
                         ik_distance=float(np.max(place.distance)),
                         ik_angle=float(np.max(place.angle)))
        if not place.ok:
            cand.detail = place.describe()
            return cand
        if not self.sampler.within(place.rotation):
            cand.detail = "orientation outside the workspace's max_angle"
            return cand
        hit = self.collisions.check(place.q, place.position, place.rotation)
        cand.q, cand.position, cand.rotation = place.q, place.position, place.rotation
        cand.offsets = place.offsets
        cand.ik_distance = float(np.max(place.distance))
        cand.ik_angle = float(np.max(place.angle))
        cand.penetration = hit.penetration
        if self.collisions.collides(hit):
            cand.fate, cand.detail = "collision", hit.describe()
            return cand
        problem = self._off_pad(place)
        if problem:
            cand.fate, cand.detail = "off_pad", problem
            return cand
        return self._analyse(cand)

    def _off_pad(self, place) -> str | None:
        """Why a placed contact is not on its fingertip (None when every one is): the check
        of :func:`~grasp_planner.robot.fingertip.check_pads` that the grasp's file would fail."""
        from grasp_planner.analysis.kinematics import SURFACE_TOLERANCE
        from grasp_planner.robot.fingertip import check_pads, pad_problem

        R, t = place.rotation, place.position
        inward = -self.placer.shape.outward_normal((place.contacts - t) @ R) @ R.T
        checks = check_pads(self.hand, place.q, [tip.frame for tip in self.tips],
                            place.contacts, inward)
        problems = (pad_problem(check, SURFACE_TOLERANCE) for check in checks)
        return next((problem for problem in problems if problem), None)

    def _place(self, q0, t0, R0, narrow: bool = True):
        """Placement: first with a pull towards the start posture, then from there without
        it; both with the collision rows (coal distances of every hand geometry but the
        pad spheres from the object, and of the fingers from each other, as penalty rows
        (c − d)₊, c = :data:`AVOID_CLEARANCE` then :data:`FINAL_CLEARANCE`), so the hand is
        placed, not only its pads. ``narrow``: the contacts held within
        :data:`PREFERRED_CAP` of the pads' centres first, the whole pad cap when that
        fails; else the whole cap at once. When that fails too, the pads alone, from where
        it ended (placed so, the candidate fails the collision check)."""
        placer = self.placer
        bounds: dict[str, Any] = {"position_bounds": self.sampler.position_bounds,
                  "max_rotation": self.sampler.max_angle}
        cap = placer.pad_cone
        try:
            placer.avoid, placer.regularize = self.collisions, POSTURE_PULL
            placer.clearance = AVOID_CLEARANCE
            if narrow:
                placer.pad_cone = min(cap, np.radians(PREFERRED_CAP))
            first = placer.solve(q0, t0, R0, self.targets, max_nfev=FIRST_EVALUATIONS,
                                 **bounds)
            placer.regularize, placer.clearance = 0.0, FINAL_CLEARANCE
            place = placer.solve(first.q, first.position, first.rotation, self.targets,
                                 max_nfev=FINAL_EVALUATIONS, **bounds)
            if place.ok:
                return place
            if placer.pad_cone < cap:  # the whole pad cap, from there
                placer.pad_cone = cap
                place = placer.solve(place.q, place.position, place.rotation, self.targets,
                                     max_nfev=FINAL_EVALUATIONS, **bounds)
                if place.ok:
                    return place
            # the pads alone: placed, the candidate is a collision (the hand cannot touch
            # there without entering the object), else unreachable
            placer.avoid, placer.pad_cone = None, cap
            return placer.solve(place.q, place.position, place.rotation, self.targets,
                                max_nfev=PADS_EVALUATIONS, **bounds)
        finally:
            placer.regularize, placer.avoid, placer.pad_cone = 0.0, None, cap

    def _robot(self) -> str:
        return robot_field(self.hand)

    def _analyse(self, cand: Candidate) -> Candidate:
        from grasp_planner.analysis.closure import force_closure
        from grasp_planner.analysis.kinematics import build_grasp
        from grasp_planner.analysis.planner import plan
        from grasp_planner.io.object_file import Scene
        from grasp_planner.optimize.options import ForceOptions

        doc = placed_document(self.base, self.hand, cand.q, cand.position, cand.rotation,
                              cand.offsets)
        cand.document = doc
        try:
            scene = Scene.from_dict(doc, source=f"candidate {cand.index}")
            grasp = build_grasp(self.hand, scene)
        except GraspPlannerError as exc:
            cand.detail = str(exc)
            return cand
        cand._grasp = grasp
        if not force_closure(grasp):
            cand.fate, cand.detail = "no_force_closure", "friction cones do not span all wrenches"
            return cand
        opts = self.options
        force = ForceOptions(model=opts["model"])  # the force problem's options of the search
        report = plan(self.hand, scene, force, redistribute=False, samples=opts["samples"])
        cand.report = report
        if report.status != "holds":
            cand.fate = "slips" if report.status == "slips" else "infeasible"
            cand.detail = report.reason or f"max alpha {report.max_alpha:.3g}"
            return cand
        verdict = report.judge(opts["require"])
        if not verdict.passed:
            cand.fate = "unstable" if verdict.failed == "stable" else "not_robust"
            cand.detail = verdict.reason
            return cand
        cand.fate = "holds"
        if opts["rank"] in ("survival", "margin"):
            ranked = plan(self.hand, scene, force.replace(objective="max_margin"),
                          disturbances=False)
            cand.margin = float(ranked.min_margin) if ranked.status != "infeasible" else None
            if opts["rank"] == "margin":
                cand.score = cand.margin
            else:
                fraction = cand.slip_fraction
                cand.score = fraction if math.isfinite(fraction) else None
        else:
            ranked = plan(self.hand, scene, force.replace(
                objective="min_force", alpha_target=1.0 / opts["safety"]), disturbances=False)
            cand.score = (float(sum(c.force[2] for c in ranked.contacts))
                          if ranked.status == "holds" else None)
        return cand



__all__ = ["FATES", "MAX_CANDIDATES", "RANKS", "Candidate", "SearchResult", "document",
           "placed_document", "search_grasps", "write_document"]
