"""Slip measures of Howe, Kao & Cutkosky (1988) for stacked contact forces.

For contact i with force [f_t, f_n, m_n] under a limit-surface model with gauge g
(:mod:`grasp_planner.mechanics.limit_surface`), shear capacity f_max(f_n) and
torsion–shear ratio A(f_n):

- slip ratio (eq. 3)  α_i = g(‖f_t‖, A|m_n|) / f_max, i.e. the factor by which the
  tangential load would have to be scaled to reach the model's limit surface.
  For the linear model α_i = (‖f_t‖ + A|m_n|) / (μ f_n). α ≥ 1 slips; a contact
  with f_n ≤ 0 has separated and counts as slipping: α = inf;
- potential (eq. 4)   V_i = g(‖f_t‖, A|m_n|) − f_max = f_max (α_i − 1) [N]
  (linear: ‖f_t‖ + A|m_n| − μ f_n); the margin is −V_i (positive = safe); V = inf
  when f_n ≤ 0;
- change (eq. 5)      δV_i = V_i(f + δf) − V_i(f), and to first order (eq. 6)
  δV_i ≈ ∇V_i · δf_i with ∇V_i = [g_x f_t/‖f_t‖, g_y A' |m_n| − f_max', g_y A sign m_n].

Forces have shape (..., m): any leading batch dimensions, m = Σ contact dims.
``contacts`` is a sequence of :class:`~grasp_planner.mechanics.contact.ContactModel` (or of
objects with a ``.model`` attribute, such as :attr:`Grasp.contacts`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from grasp_planner.errors import InputError, check_array, check_choice, quote
from grasp_planner.geometry.frames import block_slices
from grasp_planner.mechanics.contact import ContactModel
from grasp_planner.mechanics.limit_surface import MODELS, LimitSurface, get_surface


def contact_models(contacts: Sequence) -> list[ContactModel]:
    """The contact models of ``contacts`` (models themselves or objects with ``.model``)."""
    try:
        models = [getattr(c, "model", c) for c in contacts]
    except TypeError:  # not a sequence
        raise InputError(f"contacts: must be a list of contacts or contact models "
                         f"(got {quote(contacts)})") from None
    for i, m in enumerate(models):
        if not isinstance(m, ContactModel):
            raise InputError(f"contacts[{i}]: expected a ContactModel, got {type(m).__name__}")
    return models


def surface_of(model: ContactModel, name: str, n_facets: int = 16) -> LimitSurface | None:
    """The limit surface ``name`` for this contact; None for a point contact (Coulomb cone only)."""
    if not model.has_torsion:
        return None
    return get_surface(name, model.pressure, model.friction, n_facets)  # type: ignore[attr-defined]


def _slices(models: Sequence[ContactModel], forces: np.ndarray) -> list[slice]:
    sizes = [m.dim for m in models]
    if forces.shape[-1] != sum(sizes):
        raise InputError(f"forces: expected last dimension {sum(sizes)} (contact dims {sizes}), "
                         f"got shape {forces.shape}")
    return block_slices(sizes)


def _parts(model, fi):
    """(f_t (...,2), f_n (...), m_n (...) or None) of one contact's force block."""
    return fi[..., :2], fi[..., 2], (fi[..., 3] if model.has_torsion else None)


def _numerator(model, surface, ft_norm, fn, mn, with_gradient=True):
    """g(‖f_t‖, A|m_n|) [N] and, for the gradient, (g_x, g_y, A) (None unless requested)."""
    if surface is None:
        if not with_gradient:
            return ft_norm, None
        one = np.ones_like(ft_norm)
        return ft_norm, (one, np.zeros_like(one), np.zeros_like(one))
    A = model.torsion_shear_ratio(np.where(fn > 0, fn, 1.0))
    u, v = ft_norm, A * np.abs(mn)
    g = surface.gauge(u, v)
    if not with_gradient:
        return g, None
    gx, gy = surface.gauge_gradient(u, v)
    return g, (np.broadcast_to(gx, g.shape), np.broadcast_to(gy, g.shape), A)


class _Block(NamedTuple):
    model: ContactModel
    sl: slice
    ft: np.ndarray
    fn: np.ndarray
    mn: np.ndarray | None
    ft_norm: np.ndarray
    g: np.ndarray
    grad: tuple[np.ndarray, np.ndarray, np.ndarray] | None


def _per_contact(forces, contacts, model: str, n_facets: int, with_gradient: bool = True):
    # (forces may hold inf: a separated contact's α is inf; no finiteness pass on this hot path)
    forces = check_array("forces", forces, finite=False)
    check_choice("limit-surface model", model, MODELS)  # (also for point contacts only)
    models = contact_models(contacts)
    for sl, m in zip(_slices(models, forces), models, strict=True):
        ft, fn, mn = _parts(m, forces[..., sl])
        # sqrt(f_l² + f_m²) elementwise: same value as norm(axis=-1), without a slow
        # reduction over a length-2 axis (this is the hot loop of the Monte Carlo)
        ft_norm = np.sqrt(ft[..., 0] * ft[..., 0] + ft[..., 1] * ft[..., 1])
        g, grad = _numerator(m, surface_of(m, model, n_facets), ft_norm, fn, mn, with_gradient)
        yield _Block(m, sl, ft, fn, mn, ft_norm, g, grad)


def alpha(forces, contacts, model: str = "linear", n_facets: int = 16) -> np.ndarray:
    """Slip ratio α (eq. 3) per contact, shape (..., n_contacts); inf where f_n ≤ 0."""
    out = []
    for b in _per_contact(forces, contacts, model, n_facets, with_gradient=False):
        fmax = b.model.max_shear(np.where(b.fn > 0, b.fn, 1.0))
        out.append(np.where(b.fn > 0, b.g / fmax, np.inf))
    return np.stack(out, axis=-1)


def alpha_of_parts(model: ContactModel, fl, fm, fn, mn, surface: str = "linear",
                   n_facets: int = 16) -> np.ndarray:
    """α of one contact from its force components, each the same shape (``mn`` None or
    ignored for a point contact); inf where f_n ≤ 0.

    The same value as :func:`alpha`, for callers that hold the components as separate
    contiguous arrays (the Monte Carlo's contact-major rows).
    """
    ft_norm = np.sqrt(fl * fl + fm * fm)
    positive = fn > 0
    safe = np.where(positive, fn, 1.0)
    g, _ = _numerator(model, surface_of(model, surface, n_facets), ft_norm, safe,
                      mn if model.has_torsion else None, with_gradient=False)
    return np.where(positive, g / model.max_shear(safe), np.inf)


def potential(forces, contacts, model: str = "linear", n_facets: int = 16) -> np.ndarray:
    """Potential V (eq. 4) per contact [N], shape (..., n_contacts); inf where f_n ≤ 0."""
    out = []
    for b in _per_contact(forces, contacts, model, n_facets, with_gradient=False):
        out.append(np.where(b.fn > 0, b.g - b.model.max_shear(b.fn), np.inf))
    return np.stack(out, axis=-1)


def margin(forces, contacts, model: str = "linear", n_facets: int = 16) -> np.ndarray:
    """Slip margin −V [N] per contact: μ f_n − ‖f_t‖ − A|m_n| for the linear model."""
    return -potential(forces, contacts, model, n_facets)


def potential_gradient(forces, contacts, model: str = "linear", n_facets: int = 16) -> np.ndarray:
    """∂V_i/∂f_i stacked, shape (..., m): each contact's block holds the gradient of its own V.

    Where f_t = 0 the (sub)gradient with respect to f_t is taken as 0; where f_n ≤ 0 the
    block is 0 (V is infinite there).
    """
    forces = check_array("forces", forces, finite=False)
    grad = np.zeros_like(forces)
    for b in _per_contact(forces, contacts, model, n_facets):
        m, sl, ft, fn, mn, ft_norm = b.model, b.sl, b.ft, b.fn, b.mn, b.ft_norm
        gx, gy, A = b.grad  # type: ignore[misc]  # requested by default
        safe = np.where(ft_norm > 0, ft_norm, 1.0)
        block = np.zeros(forces.shape[:-1] + (m.dim,))
        block[..., :2] = (gx * np.where(ft_norm > 0, 1.0, 0.0) / safe)[..., None] * ft
        dfn = -m.max_shear_derivative(np.where(fn > 0, fn, 1.0))
        if m.has_torsion:
            dA = m.torsion_shear_ratio_derivative(np.where(fn > 0, fn, 1.0))
            dfn = dfn + gy * dA * np.abs(mn)
            block[..., 3] = gy * A * np.sign(mn)
        block[..., 2] = dfn
        grad[..., sl] = np.where((fn > 0)[..., None], block, 0.0)
    return grad


def potential_change(forces, delta, contacts, model: str = "linear", first_order: bool = False,
                     n_facets: int = 16) -> np.ndarray:
    """δV per contact for a force change ``delta`` (broadcasts against ``forces``), shape (..., n).

    ``first_order=False``: eq. 5, V(f + δf) − V(f) (inf if the change separates the contact,
    nan if it was separated before and after). ``first_order=True``: eq. 6, ∇V(f)·δf.
    """
    forces = check_array("forces", forces, finite=False)
    delta = check_array("delta", delta, finite=False)
    try:
        np.broadcast_shapes(forces.shape, delta.shape)
    except ValueError:
        raise InputError(f"delta: shape {delta.shape} does not broadcast against the forces' "
                         f"{forces.shape}") from None
    if not first_order:
        with np.errstate(invalid="ignore"):  # separated before and after: inf - inf = nan
            return (potential(forces + delta, contacts, model, n_facets)
                    - potential(forces, contacts, model, n_facets))
    models = contact_models(contacts)
    grad = potential_gradient(forces, models, model, n_facets)
    prod = grad * delta
    return np.stack([prod[..., sl].sum(axis=-1) for sl in _slices(models, prod)], axis=-1)


def worst_contact(alphas) -> np.ndarray:
    """Index of the contact closest to slipping (largest α), shape (...)."""
    return np.argmax(check_array("alphas", alphas, finite=False), axis=-1)


__all__ = ["alpha", "alpha_of_parts", "potential", "margin", "potential_gradient",
           "potential_change", "worst_contact", "contact_models", "surface_of"]
