"""Fingertip pad stiffness from the contact mechanics, at the planned normal force.

The compliance model of :mod:`grasp_planner.mechanics.stiffness` puts each fingertip pad in series
with the finger's joints: C_pad = diag(1/k_t, 1/k_t, 1/k_n(, 1/k_θ)) in contact coordinates
[l, m, n(, θ)]. When the object file does not give ``stiffness.pad`` (or
``contacts[i].pad_stiffness``), the pad's stiffness follows from the contact model it
already describes, linearised at the planned normal force f_n [N], with a the patch radius
[m] at that force (:meth:`~grasp_planner.mechanics.contact.ContactModel.patch_radius`):

``soft`` (elastic sphere of radius R on the object, Hertz patch a = (3 f_n R / (4E*))^(1/3)):

- normal, Hertz: f_n = (4/3) E* R^(1/2) δ^(3/2) with indentation δ = a²/R, so
  k_n = df_n/dδ = 2 E* R^(1/2) δ^(1/2) = 2 E* a = 3 f_n / (2δ)  [N/m];
- tangential, Mindlin (initial stiffness, no partial slip): k_t = 8 G*_t a  [N/m];
- torsional, bonded circular patch twisted rigidly (Reissner–Sagoci; Lubkin's no-slip
  limit): k_θ = (16/3) G*_θ a³  [N·m/rad].

``very_soft`` (flat pad whose patch radius a is fixed):

- on a half-space (no ``thickness``): the rigid-flat-punch forms at that a, k_n = 2 E* a
  (Boussinesq), k_t = 8 G*_t a, k_θ = (16/3) G*_θ a³ — the same closed forms as above, but
  a, and so the stiffness, does not depend on f_n;
- a layer of ``thickness`` h on a rigid core, strained uniformly under the patch (area
  π a², polar moment π a⁴/2): k_n = E π a² / h (unconfined compression), k_t = G π a² / h,
  k_θ = G π a⁴ / (2h) (simple shear and torsion of the layer). Confinement of a bonded
  rubber layer stiffens compression (by about 1 + 2(a/2h)² for an incompressible one), so
  k_n is then a lower bound.

Effective moduli (:func:`contact_moduli`), with G = E / (2(1 + ν)) for each body:
1/E* = (1 − ν₁²)/E₁ + (1 − ν₂²)/E₂, 1/G*_t = (2 − ν₁)/G₁ + (2 − ν₂)/G₂ (Mindlin) and
1/G*_θ = 1/G₁ + 1/G₂ (torsion is antiplane shear: ν does not enter). The object is rigid
(E₂ → ∞), as in :mod:`grasp_planner.mechanics.contact`: E* = E/(1 − ν²), G*_t = G/(2 − ν),
G*_θ = G. For two identical bodies E* = E/(2(1 − ν²)), G*_t = G/(2(2 − ν)), G*_θ = G/2.

Assumptions: linear elasticity, small strain, frictional no-slip (the Mindlin and torsion
stiffnesses are the initial slopes; partial slip near the limit surface softens both),
half-space (a small against R and the pad's size), no coupling between normal, tangential
and torsional compliance (exact for ν = 0.5, the default).

``point`` contacts have no patch: their pad keeps the constant :class:`PadStiffness`
defaults (source ``default``). Below :data:`MIN_FORCE` the stiffness at
:data:`MIN_FORCE` is used, so that a contact at zero force keeps a finite compliance.

Since the stiffness depends on f_n, the disturbance analysis and the stiffness
redistribution use the pads at the planned forces: :func:`at_forces` returns the grasp
with every force-dependent pad evaluated there.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np

from grasp_planner.errors import InputError, check_array, check_real
from grasp_planner.mechanics.contact import ContactModel, SoftContact, VerySoftContact
from grasp_planner.mechanics.grasp import PadStiffness, check_grasp

#: normal force [N] below which the pad stiffness at MIN_FORCE is used
MIN_FORCE = 1e-3


def contact_moduli(modulus: float, poisson: float, object_modulus: float = math.inf,
                   object_poisson: float = 0.5) -> tuple[float, float, float]:
    """(E*, G*_t, G*_θ) [Pa] of a pad (E, ν) against an object (E₂, ν₂); rigid by default.

    1/E* = Σ (1 − νᵢ²)/Eᵢ, 1/G*_t = Σ (2 − νᵢ)/Gᵢ, 1/G*_θ = Σ 1/Gᵢ, Gᵢ = Eᵢ / (2(1 + νᵢ)).
    """
    def shear(E, nu):
        return E / (2.0 * (1.0 + nu))

    inv_e = (1.0 - poisson**2) / modulus
    inv_t = (2.0 - poisson) / shear(modulus, poisson)
    inv_theta = 1.0 / shear(modulus, poisson)
    if math.isfinite(object_modulus):
        inv_e += (1.0 - object_poisson**2) / object_modulus
        inv_t += (2.0 - object_poisson) / shear(object_modulus, object_poisson)
        inv_theta += 1.0 / shear(object_modulus, object_poisson)
    return 1.0 / inv_e, 1.0 / inv_t, 1.0 / inv_theta


def hertz_radius(f_n, radius: float, e_star: float) -> np.ndarray:
    """Hertz patch radius a = (3 f_n R / (4E*))^(1/3) [m] for f_n [N], R [m], E* [Pa]."""
    return np.cbrt(3.0 * np.clip(np.asarray(f_n, dtype=float), 0.0, None) * radius
                   / (4.0 * e_star))


def half_space_stiffness(a, e_star: float, g_t: float, g_theta: float):
    """(k_n, k_t, k_θ) = (2E* a, 8G*_t a, (16/3) G*_θ a³) of a circular patch of radius a [m]."""
    a = np.asarray(a, dtype=float)
    return 2.0 * e_star * a, 8.0 * g_t * a, 16.0 / 3.0 * g_theta * a**3


def layer_stiffness(a, thickness: float, modulus: float, poisson: float):
    """(k_n, k_t, k_θ) = (E πa²/h, G πa²/h, G πa⁴/(2h)): a layer of thickness h, patch a."""
    a = np.asarray(a, dtype=float)
    G = modulus / (2.0 * (1.0 + poisson))
    area = math.pi * a**2
    return modulus * area / thickness, G * area / thickness, G * area * a**2 / (2.0 * thickness)


def model_pad_stiffness(model: ContactModel, f_n: float,
                        radius: float | None = None) -> PadStiffness:
    """The pad stiffness of ``model`` at normal force f_n [N] (closed forms: module docstring).

    ``radius``: the effective Hertz radius R* [m] of a ``soft`` contact (e.g. with the
    object's curvature, 1/R* = 1/R_tip + 1/R_object); None uses the model's own patch
    radius a(f_n). Returns a complete :class:`PadStiffness` whose ``source`` is ``hertz``,
    ``flat_punch``, ``layer`` or (a point contact) ``default``.
    """
    f_n = check_real("f_n", f_n, finite=False)
    f = max(f_n, MIN_FORCE) if math.isfinite(f_n) else MIN_FORCE
    if isinstance(model, SoftContact):
        e_star, g_t, g_theta = contact_moduli(model.modulus, model.poisson)
        a = (hertz_radius(f, radius, e_star) if radius is not None
             else np.asarray(model.patch_radius(f), dtype=float))
        k = half_space_stiffness(a, e_star, g_t, g_theta)
        source = "hertz"
    elif isinstance(model, VerySoftContact):
        if model.thickness is None:
            k = half_space_stiffness(model.radius, *contact_moduli(model.modulus, model.poisson))
            source = "flat_punch"
        else:
            k = layer_stiffness(model.radius, model.thickness, model.modulus, model.poisson)
            source = "layer"
    else:
        return dataclasses.replace(PadStiffness(), source="default")
    k_n, k_t, k_theta = (float(x) for x in k)
    return PadStiffness(k_n, k_t, k_theta, source=source)


def resolve(pad: PadStiffness, model: ContactModel, f_n: float,
            radius: float | None = None) -> PadStiffness:
    """``pad`` with its missing (None) components taken from the contact model at f_n [N].

    The source is the pad's when it gives every component, the model's when it gives none
    and ``file+<model source>`` when both contribute.
    """
    if pad.is_complete:
        return pad
    derived = model_pad_stiffness(model, f_n, radius)
    given = [x is not None for x in (pad.normal, pad.tangential, pad.torsional)]
    source = derived.source if not any(given) else f"{pad.source}+{derived.source}"
    return PadStiffness(
        normal=derived.normal if pad.normal is None else pad.normal,
        tangential=derived.tangential if pad.tangential is None else pad.tangential,
        torsional=derived.torsional if pad.torsional is None else pad.torsional,
        source=source)


def depends_on_forces(grasp) -> bool:
    """Whether some pad of ``grasp`` takes a component from a force-dependent contact model."""
    return any(not c.pad.is_complete and isinstance(c.model, SoftContact)
               for c in grasp.contacts)


def at_forces(grasp, forces, radii=None):
    """A copy of ``grasp`` whose pads are complete, evaluated at the normal forces of ``forces``.

    ``forces``: stacked contact forces (m,) [N, N·m] (their f_n components are used);
    ``radii``: optional effective Hertz radius [m] per contact (None entries: the model's).
    Contacts whose pad the file gives in full are unchanged; G, J and the load are shared.
    """
    check_grasp(grasp)
    forces = check_array("forces", forces, (grasp.m,))
    radii = [None] * len(grasp.contacts) if radii is None else list(radii)
    if len(radii) != len(grasp.contacts):
        raise InputError(f"radii: must be {len(grasp.contacts)}, one per contact "
                         f"(got {len(radii)})")
    fn = forces[grasp.normal_index]
    contacts = tuple(
        c if c.pad.is_complete else dataclasses.replace(c, pad=resolve(c.pad, c.model, f, r))
        for c, f, r in zip(grasp.contacts, fn, radii, strict=True))
    out = copy.copy(grasp)
    out.contacts = contacts
    return out


def pad_change(before, after) -> float:
    """Largest relative change |k'/k − 1| of any pad component between two resolved grasps."""
    change = 0.0
    for a, b in zip(before.contacts, after.contacts, strict=True):
        for name in ("normal", "tangential", "torsional"):
            x, y = getattr(a.pad, name), getattr(b.pad, name)
            if x is None or y is None:
                raise InputError("pad_change: resolve both grasps' pads first (at_forces)")
            change = max(change, abs(y / x - 1.0))
    return change


def loaded_force_change(grasp, forces, wrenches, iterations: int = 50,
                        tol: float = 1e-9) -> np.ndarray:
    """Contact-force changes (k, m) under finite disturbance wrenches (k, 6), the pads
    evaluated along the way: δf = S(f + δf/2) δw, a fixed point iterated from the
    first-order δf = S(f) δw (S :func:`~grasp_planner.mechanics.stiffness.force_sensitivity`, the
    pads of :func:`at_forces`).

    Hertz pads stiffen with the load (k_n = 2E*a, a ∝ f_n^(1/3)), so under a disturbance
    far beyond the planned forces' scale the first-order S δw is off; S at the midpoint
    force is the midpoint rule of δf = ∫₀¹ S(f + s δf) ds δw, exact when S is linear in
    the forces, and δf = S δw when no pad depends on the forces. The pad model ends where
    a contact separates: a wrench under which an iterate (the first-order one included)
    takes some f_n + δf_n to ≤ 0 keeps that iterate (a separated contact: α = ∞ whatever
    the rest), since near f_n = 0 the Hertz stiffness (∝ f_n^(1/3)) has no fixed point to
    converge to.

    Raises SingularGraspError where S does; InputError for bad shapes, or if the
    iteration has not converged (change ≤ ``tol`` (1 + ‖δf‖)) after ``iterations``.
    """
    from grasp_planner.mechanics.stiffness import force_sensitivity

    check_grasp(grasp)
    forces = check_array("forces", forces, (grasp.m,))
    wrenches = np.atleast_2d(np.asarray(wrenches, dtype=float))
    if wrenches.ndim != 2 or wrenches.shape[1] != 6 or not np.all(np.isfinite(wrenches)):
        raise InputError(f"wrenches: must be finite, k × 6 (got shape {wrenches.shape})")
    first = wrenches @ force_sensitivity(at_forces(grasp, forces)).T
    if not depends_on_forces(grasp):
        return first
    out = np.empty_like(first)
    normal = np.asarray(grasp.normal_index)
    for k, (w, df) in enumerate(zip(wrenches, first, strict=True)):
        for _ in range(iterations):
            if np.any(forces[normal] + df[normal] <= 0.0):
                break  # separated: the pad model ends here (docstring)
            new = force_sensitivity(at_forces(grasp, forces + 0.5 * df)) @ w
            done = np.linalg.norm(new - df) <= tol * (1.0 + np.linalg.norm(new))
            df = new
            if done:
                break
        else:
            raise InputError(f"loaded_force_change: wrench {k} did not converge in "
                             f"{iterations} iterations")
        out[k] = df
    return out


__all__ = ["MIN_FORCE", "contact_moduli", "hertz_radius", "half_space_stiffness",
           "layer_stiffness", "model_pad_stiffness", "resolve", "depends_on_forces",
           "at_forces", "loaded_force_change", "pad_change"]
