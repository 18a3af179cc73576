"""The Clarabel optimisers kept per contact layout, per thread (a least-recently-used cache).

:func:`~grasp_planner.optimize.optimize_forces` solves a grasp of a layout seen before on
the optimiser kept for it (:func:`cached_optimizer`): only the grasp's numbers are written
into the kept programs, and the answer is that of a fresh build.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

from grasp_planner.optimize.optimizer import ForceOptimizer
from grasp_planner.optimize.options import UNSET, ForceOptions, Unset, merge
from grasp_planner.optimize.spec import ProblemSpec, layout_key

#: how many layouts :func:`optimize_forces` keeps a solver for, per thread
CACHE_SIZE = 16
_local = threading.local()


def cached_optimizer(spec: ProblemSpec, soft: str | Unset = UNSET, tol: float | Unset = UNSET,
                     *, options: ForceOptions | None = None) -> ForceOptimizer:
    """The Clarabel optimiser kept for ``spec``'s layout (built on first use), per thread.

    Keyed by :func:`~grasp_planner.optimize.spec.layout_key` with the options' solver
    fields (:attr:`ForceOptions.solver_key`: ``soft``, ``tol``, the refinement switches;
    ``soft`` and ``tol`` given here replace those of ``options``); the least recently used
    of more than :data:`CACHE_SIZE` layouts is dropped. It does not warm-start from
    earlier calls, so its answers are those of a fresh build.
    """
    opts = merge(options, dict(soft=soft, tol=tol))
    cache: OrderedDict | None = getattr(_local, "optimizers", None)
    if cache is None:
        cache = _local.optimizers = OrderedDict()
    layout = layout_key(spec)
    key = (layout, *opts.solver_key)
    opt = cache.get(key)
    if opt is None:
        opt = ForceOptimizer(spec.grasp, options=opts.replace(backend="clarabel"),
                             warm_start=False, spec=spec)
        cache[key] = opt
        while len(cache) > CACHE_SIZE:
            cache.popitem(last=False)
    else:
        cache.move_to_end(key)
        opt.adopt(spec, layout)
    return opt


def recent() -> dict:
    """This thread's last optimiser per (model, objective, solver key) of optimize_forces."""
    kept = getattr(_local, "recent", None)
    if kept is None:
        kept = _local.recent = {}
    return kept


def clear_cache() -> None:
    """Forget this thread's kept optimisers (:func:`cached_optimizer`)."""
    _local.optimizers = OrderedDict()
    _local.recent = {}
