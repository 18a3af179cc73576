"""Random disturbance wrenches on a held object and how often they make a finger slip.

A disturbance δw = [δF; δT] (6,) [N, N·m] on the object (hand frame, about the COM)
changes the contact forces linearly, f' = f + S δw, with S (m × 6) either the compliant
sensitivity of :func:`grasp_planner.mechanics.stiffness.force_sensitivity` (S = −K Gᵀ K_g⁻¹) or the
rigid-grasp change S = −G⁺ (:func:`rigid_sensitivity`, the minimum-norm force change).
Both satisfy G S = −I. The grasp slips under δw when some contact reaches its limit
surface, α_i(f') ≥ 1 (:func:`grasp_planner.mechanics.slip.alpha`), or separates, f'_n ≤ 0.

Disturbance sets: δF uniform in the ball ‖δF‖ ≤ F and δT uniform in the ball ‖δT‖ ≤ T,
independent (:func:`sample_wrenches`), or the vertices of the cross-polytope / box with
half-widths (F, F, F, T, T, T) (:func:`vertex_wrenches`).

First-order worst direction of contact i (:func:`worst_directions`): with δw = D u,
D = diag(F, F, F, T, T, T), ‖u‖ = 1, the potential changes at the rate
r_i(u) = ∇V_iᵀ S_i D u (eq. 6 with δf_i = S_i δw), largest for u* = D S_iᵀ∇V_i / ‖D S_iᵀ∇V_i‖
where it equals ‖D S_iᵀ∇V_i‖ [N per unit disturbance].
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from grasp_planner.errors import (
    InputError,
    check_array,
    check_callable,
    check_choice,
    check_count,
    check_int,
    check_real,
    make_rng,
)
from grasp_planner.mechanics import slip
from grasp_planner.mechanics.grasp import check_grasp
from grasp_planner.mechanics.limit_surface import MAX_FACETS, MODELS
from grasp_planner.mechanics.stiffness import check_resisted
from grasp_planner.report.sections import DisturbanceSection, WorstPush, WorstSample

#: bytes one sampled wrench costs at its peak in :func:`sample_wrenches` (the (6,) row, the
#: (3,) Gaussian direction and the radius of one ball at a time)
BYTES_PER_WRENCH = 8 * (6 + 3 + 1)


def _radii(force_radius, torque_radius) -> np.ndarray:
    F = check_real("force_radius", force_radius, 0)
    T = check_real("torque_radius", torque_radius, 0)
    return np.array([F, F, F, T, T, T])


def _uniform_ball(rng: np.random.Generator, n: int, radius: float,
                  out: np.ndarray | None = None) -> np.ndarray:
    """n points uniform in the 3-ball of ``radius``: Gaussian direction, radius ∝ U^(1/3).

    Written into ``out`` (n, 3) if given (e.g. columns of a preallocated wrench array).
    """
    d = rng.standard_normal((n, 3))
    scale = np.cbrt(rng.random(n))
    scale *= radius
    scale /= np.sqrt(np.einsum("ij,ij->i", d, d))  # the row norms without a reduction pass
    if out is None:
        return d * scale[:, None]
    np.multiply(d, scale[:, None], out=out)
    return out


def sample_wrenches(force_radius, torque_radius, n: int, seed=0) -> np.ndarray:
    """n random wrenches (n × 6): δF uniform in ‖δF‖ ≤ F [N], δT uniform in ‖δT‖ ≤ T [N·m].

    ``seed``: an int or a :class:`numpy.random.Generator`.
    """
    D = _radii(force_radius, torque_radius)
    n = check_count("n", n, BYTES_PER_WRENCH, what="wrenches")
    rng = make_rng("seed", seed)
    out = np.empty((n, 6))
    _uniform_ball(rng, n, D[0], out[:, :3])
    _uniform_ball(rng, n, D[3], out[:, 3:])
    return out


#: the vertex sets of :func:`vertex_wrenches`
VERTEX_SETS = ("cross", "box")


def vertex_wrenches(force_radius, torque_radius, kind: str = "cross") -> np.ndarray:
    """Extreme wrenches (k × 6): ``cross`` ±F e_i, ±T e_i (12 rows); ``box`` all (±F,…,±T) (64)."""
    D = _radii(force_radius, torque_radius)
    check_choice("vertex-set kind", kind, VERTEX_SETS)
    if kind == "cross":
        E = np.vstack([np.eye(6), -np.eye(6)])
    else:  # box
        E = np.array(np.meshgrid(*[[-1.0, 1.0]] * 6, indexing="ij")).reshape(6, -1).T
    return E * D


def rigid_sensitivity(grasp) -> np.ndarray:
    """S = −G⁺ = −Gᵀ (G Gᵀ)⁻¹ (m × 6): the minimum-norm force change balancing δw (rigid grasp)."""
    check_grasp(grasp)
    GGt = grasp.G @ grasp.G.T
    check_resisted(grasp, GGt, "G Gᵀ")
    return -np.linalg.solve(GGt, grasp.G).T


@dataclass
class DisturbanceStats:
    """Slip statistics of a grasp over a set of disturbance wrenches.

    ``worst_alpha`` (samples,): per sample, the largest α over the contacts (inf when a
    contact separates). Quantiles are empirical (inverted CDF, no interpolation, so that
    inf values stay meaningful). ``first_slip`` (n_contacts,): among the samples that
    slip, the fraction in which each contact has the largest α (sums to 1 when any
    sample slips, else zeros). ``contact_slip_fraction`` (n_contacts,): fraction of all
    samples in which that contact slips.
    """

    samples: int
    model: str
    slip_fraction: float
    alpha_p50: float
    alpha_p95: float
    alpha_max: float
    worst_index: int
    worst_wrench: np.ndarray
    worst_contact: str
    frames: tuple[str, ...]
    first_slip: np.ndarray
    contact_slip_fraction: np.ndarray
    worst_alpha: np.ndarray = field(repr=False)

    def section(self, worst: WorstDirections | None = None) -> DisturbanceSection:
        """The report's ``disturbances`` section (with the first-order ``worst`` pushes)."""
        pushes = {} if worst is None else {
            frame: WorstPush(w.tolist(), float(r))
            for frame, w, r in zip(worst.frames, worst.wrenches, worst.rates, strict=True)}
        return DisturbanceSection(
            samples=self.samples, slip_fraction=self.slip_fraction, alpha_p50=self.alpha_p50,
            alpha_p95=self.alpha_p95, alpha_max=self.alpha_max, model=self.model,
            worst_sample=WorstSample(self.worst_index, self.worst_wrench.tolist(),
                                     self.worst_contact),
            first_slip=dict(zip(self.frames, self.first_slip.tolist(), strict=True)),
            contact_slip_fraction=dict(zip(self.frames, self.contact_slip_fraction.tolist(),
                                           strict=True)),
            worst_directions=pushes,
            separated_fraction=float(np.mean(np.isinf(self.worst_alpha))))

    def to_dict(self) -> dict:
        """JSON data of :meth:`section` without the worst directions (non-finite → None)."""
        data = self.section().to_dict()
        del data["worst_directions"]
        return data


def _check_inputs(grasp, forces, S, wrenches=None, model: str = "linear", n_facets: int = 16):
    """The arrays as finite float arrays of their shapes, and the model and facets checked."""
    check_grasp(grasp)
    check_choice("limit-surface model", model, MODELS)
    check_int("n_facets", n_facets, 1, MAX_FACETS)
    forces = check_array("forces", forces, (grasp.m,))
    S = check_array("S", S, (grasp.m, 6))
    if wrenches is None:
        return forces, S
    wrenches = check_array("wrenches", wrenches, (None, 6))
    if len(wrenches) == 0:
        raise InputError("wrenches: need at least one disturbance wrench (got shape (0, 6))")
    return forces, S, wrenches


def disturbed_alpha(grasp, forces, S, wrenches, model: str = "linear", n_facets: int = 16):
    """α_i(f + S δw) for each wrench, shape (k, n_contacts), wrenches (k × 6); no chunking."""
    forces, S, wrenches = _check_inputs(grasp, forces, S, wrenches, model, n_facets)
    return _alpha_rows(grasp, forces, S, wrenches, model, n_facets).T


def _alpha_rows(grasp, forces, S, wrenches, model, n_facets) -> np.ndarray:
    """(n_contacts, k): contact-major so that reductions over contacts are elementwise."""
    out = np.empty((len(grasp.contacts), len(wrenches)))
    # δwᵀ (6, k) once: each contact's force change S_i δwᵀ (d_i, k) then has its components
    # as contiguous rows (strided columns of a (k, d_i) block cost twice as much)
    Wt = np.ascontiguousarray(wrenches.T)
    for i, (c, sl) in enumerate(zip(grasp.contacts, grasp.slices, strict=True)):
        F = S[sl] @ Wt
        F += forces[sl, None]
        mn = F[3] if c.model.has_torsion else None
        out[i] = slip.alpha_of_parts(c.model, F[0], F[1], F[2], mn, model, n_facets)
    return out


def evaluate_disturbances(grasp, forces, S, wrenches, model: str = "linear",
                          chunk: int = 8192, n_facets: int = 16,
                          progress: Callable[[int, int], None] | None = None) -> DisturbanceStats:
    """Slip statistics of f + S δw over the disturbance ``wrenches`` (N × 6).

    ``forces`` (m,) nominal contact forces; ``S`` (m × 6) force sensitivity (compliant or
    rigid). Samples are processed ``chunk`` at a time, vectorised within a chunk, so the
    working memory is O(chunk · m) besides the (N,) per-sample worst α kept for quantiles.
    ``progress(done, total)`` is called after each chunk. The default chunk keeps the
    temporaries (chunk × 4 doubles) small enough to stay in cache and below the allocator's
    mmap threshold; 32768 was 4–5× slower on the reference machine.
    """
    forces, S, wrenches = _check_inputs(grasp, forces, S, wrenches, model, n_facets)
    chunk = check_int("chunk", chunk, 1)
    check_callable("progress", progress)
    n, nc = len(wrenches), len(grasp.contacts)
    worst = np.empty(n)
    first = np.zeros(nc, dtype=np.int64)
    per_contact = np.zeros(nc, dtype=np.int64)
    for start in range(0, n, chunk):
        a = _alpha_rows(grasp, forces, S, wrenches[start:start + chunk], model, n_facets)
        w = np.max(a, axis=0)
        worst[start:start + a.shape[1]] = w
        per_contact += np.count_nonzero(a >= 1.0, axis=1)  # α = inf where a contact separates
        slipping = w >= 1.0
        if slipping.any():
            first += np.bincount(np.argmax(a[:, slipping], axis=0), minlength=nc)
        if progress is not None:
            progress(start + a.shape[1], n)
    n_slip = int(first.sum())
    k = int(np.argmax(worst))
    a_k = _alpha_rows(grasp, forces, S, wrenches[k:k + 1], model, n_facets)[:, 0]
    p50, p95 = np.quantile(worst, [0.5, 0.95], method="inverted_cdf")
    frames = tuple(c.frame for c in grasp.contacts)
    return DisturbanceStats(
        samples=n, model=model, slip_fraction=n_slip / n, alpha_p50=float(p50),
        alpha_p95=float(p95), alpha_max=float(worst[k]), worst_index=k,
        worst_wrench=wrenches[k].copy(), worst_contact=frames[int(np.argmax(a_k))],
        frames=frames, first_slip=first / max(n_slip, 1), contact_slip_fraction=per_contact / n,
        worst_alpha=worst)


class WorstDirections(NamedTuple):
    """Per contact, the disturbance that raises its slip potential fastest (first order).

    ``directions`` (n_contacts × 6): unit u*; ``wrenches`` (n_contacts × 6): δw* = D u*
    [N, N·m]; ``rates`` (n_contacts,): ‖D S_iᵀ ∇V_i‖ [N per unit disturbance], the
    first-order increase of V_i along δw* (a separated contact, f_n ≤ 0, gets nan).
    """

    frames: tuple[str, ...]
    directions: np.ndarray
    wrenches: np.ndarray
    rates: np.ndarray


def worst_directions(grasp, forces, S, model: str = "linear", force_radius: float = 1.0,
                     torque_radius: float = 0.05, n_facets: int = 16) -> WorstDirections:
    """u*_i = D S_iᵀ∇V_i / ‖D S_iᵀ∇V_i‖ for each contact (see the module docstring)."""
    forces, S = _check_inputs(grasp, forces, S, model=model, n_facets=n_facets)
    D = _radii(force_radius, torque_radius)
    grad = slip.potential_gradient(forces, grasp.contacts, model, n_facets)
    sls = grasp.slices
    V = np.array([D * (S[sl].T @ grad[sl]) for sl in sls])  # (n_contacts, 6)
    rates = np.linalg.norm(V, axis=1)
    separated = forces[grasp.normal_index] <= 0
    with np.errstate(invalid="ignore", divide="ignore"):
        U = np.where((rates > 0)[:, None], V / rates[:, None], 0.0)
    U[separated] = np.nan
    rates = np.where(separated, np.nan, rates)
    return WorstDirections(tuple(c.frame for c in grasp.contacts), U, U * D, rates)


__all__ = ["VERTEX_SETS", "sample_wrenches", "vertex_wrenches", "rigid_sensitivity",
           "DisturbanceStats", "disturbed_alpha", "evaluate_disturbances", "WorstDirections",
           "worst_directions"]
