"""The one-shot force optimisation: :func:`optimize_forces`."""

from __future__ import annotations

from typing import Any

from numpy.typing import ArrayLike

from grasp_planner.errors import check_bool
from grasp_planner.mechanics.grasp import Grasp, check_grasp
from grasp_planner.optimize.cache import CACHE_SIZE, cached_optimizer, recent
from grasp_planner.optimize.optimizer import ForceOptimizer, check_warm
from grasp_planner.optimize.options import UNSET, ForceOptions, Unset, merge
from grasp_planner.optimize.solution import ForceSolution
from grasp_planner.optimize.spec import make_spec, respec


def optimize_forces(grasp: Grasp, model: str | Unset = UNSET, objective: str | Unset = UNSET,
                    backend: str | Unset = UNSET, *, options: ForceOptions | None = None,
                    soft: str | Unset = UNSET, alpha_target: float | Unset = UNSET,
                    norm: str | Unset = UNSET, n_facets: int | Unset = UNSET,
                    tol: float | Unset = UNSET, parametrize: bool | Unset = UNSET,
                    disturbances: ArrayLike | None = None, sensitivity: ArrayLike | None = None,
                    warm: ForceSolution | None = None, cache: bool = True) -> ForceSolution:
    """Contact forces for ``grasp`` that hold its load with the best slip objective.

    With the Clarabel backend the program's structure is kept per contact layout
    (:func:`cached_optimizer`): a grasp of a layout seen before only writes its numbers
    (grasp matrix, joint-torque rows, load) into the kept program; ``cache=False`` builds
    everything afresh. Either way the answer is the same.

    Args:
        grasp: a :class:`~grasp_planner.mechanics.grasp.Grasp` (G, w_ext, contacts, limits, J).
        model: limit surface, ``linear`` | ``ellipse`` | ``exact`` | ``box``.
        objective: ``min_alpha`` | ``max_margin`` | ``min_force`` | ``robust``.
        backend: ``clarabel`` (direct, default) or ``cvxpy`` (readable reference).
        options: a :class:`~grasp_planner.optimize.options.ForceOptions` (None: its
            defaults); each keyword given here and below replaces its field of that name
            (:class:`ForceOptions` says what each means).
        soft: ``refine`` (default) or ``conservative``.
        alpha_target: the α bound of ``min_force``.
        norm: ``sum`` or ``max``: the norm of the normal forces ``min_force`` minimises.
        n_facets: facets of the ``exact`` surface's inner polygon.
        tol: Clarabel's tolerances (gap and feasibility).
        parametrize: cvxpy backend only: DPP parameters (True) or a rebuild per solve.
        disturbances: (k, 6) disturbance wrenches [N, N·m] (``robust``): the vertices of
            the disturbance polytope.
        sensitivity: S (m, 6), force change per disturbance δf = S δw (``robust``), e.g.
            :func:`grasp_planner.mechanics.stiffness.force_sensitivity`.
        warm: a previous solution of the same problem to start from.
        cache: keep and reuse the solver structure per layout (Clarabel backend).

    Returns:
        a :class:`~grasp_planner.optimize.solution.ForceSolution`.
    """
    opts = merge(options, dict(model=model, objective=objective, backend=backend, soft=soft,
                               alpha_target=alpha_target, norm=norm, n_facets=n_facets, tol=tol,
                               parametrize=parametrize))
    # the arguments make_spec does not see when respec reuses a spec, checked before use
    check_grasp(grasp)
    check_warm(warm)
    if not check_bool("cache", cache) or opts.backend != "clarabel":
        opt = ForceOptimizer(grasp, options=opts, disturbances=disturbances,
                             sensitivity=sensitivity)
        return opt.solve(warm=warm)
    # the spec from the blocks of the optimiser these options used last, when the grasp has
    # its contact models (respec checks that, and gives make_spec's spec); the layout is then
    # looked up by its full key as always
    kept = recent()
    key = (opts.model, opts.objective, *opts.solver_key)
    last = kept.get(key)
    spec_options: dict[str, Any] = dict(
        alpha_target=opts.alpha_target, norm=opts.norm, disturbances=disturbances,
        sensitivity=sensitivity, n_facets=opts.n_facets)
    spec = None if last is None else respec(last.spec, grasp, opts.model, opts.objective,
                                            **spec_options)
    if spec is None:
        spec = make_spec(grasp, opts.model, opts.objective, **spec_options)
    opt = cached_optimizer(spec, options=opts)
    if len(kept) >= CACHE_SIZE:
        kept.clear()
    kept[key] = opt
    return opt.solve(warm=warm, grasp=grasp)
