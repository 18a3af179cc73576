"""Force closure and holdability of a grasp with inscribed polyhedral friction cones (LPs).

Each contact's friction cone ‖f_t‖ ≤ μ_i f_n is replaced by the inscribed octagonal
pyramid cos θ_k f_l + sin θ_k f_m ≤ μ_i cos(π/8) f_n (θ_k = kπ/4) and no torsion is
used, so both tests are conservative (a grasp they accept is accepted by the cones).
μ_i is the contact's shear capacity per newton at ``f_ref`` (its Coulomb μ, or the
power-law κ f_ref^(γ−1)).

- :func:`holdable`: some f with G f + w = 0 and f_min ≤ f_n ≤ f_max exists (a linear program);
- :func:`force_closure`: the cones reach ±e_k for every wrench axis k, i.e. the grasp
  resists any small wrench by squeezing harder (Murray, Li & Sastry 1994, §5.4).
"""

from __future__ import annotations

import math

import numpy as np


def friction_coefficients(grasp, f_ref: float = 1.0) -> np.ndarray:
    """μ_i = f_max,i(f_ref) / f_ref (k,) of the grasp's contacts."""
    return np.array([float(c.model.max_shear(f_ref)) / f_ref for c in grasp.contacts])


def holdable(grasp, wrench=None, mu=None, f_min: float = 0.0,
             f_max: float | None = None) -> bool:
    """Whether some f with G f + w = 0 has f_min ≤ f_n ≤ f_max inside the octagonal cones.

    ``wrench`` defaults to the grasp's w_ext; ``mu`` (k,) or a number defaults to
    :func:`friction_coefficients`.
    """
    w = grasp.w_ext if wrench is None else np.asarray(wrench, dtype=float)
    mus = friction_coefficients(grasp) if mu is None else np.broadcast_to(
        np.asarray(mu, dtype=float), (len(grasp.contacts),))
    from scipy.optimize import linprog  # (scipy: imported when used)

    theta = np.arange(8) * np.pi / 4
    rows, bounds = [], []
    for i, (c, s) in enumerate(zip(grasp.contacts, grasp.slices, strict=True)):
        for th in theta:
            row = np.zeros(grasp.m)
            row[s.start:s.start + 3] = [math.cos(th), math.sin(th),
                                        -mus[i] * math.cos(np.pi / 8)]
            rows.append(row)
        bounds += [(None, None), (None, None), (f_min, f_max)] + [(0.0, 0.0)] * (c.dim - 3)
    res = linprog(np.zeros(grasp.m), A_ub=np.array(rows), b_ub=np.zeros(len(rows)),
                  A_eq=grasp.G, b_eq=-w, bounds=bounds, method="highs")
    return bool(res.status == 0)


def force_closure(grasp, mu=None) -> bool:
    """Whether the octagonal, torsion-free cones reach ±e_k for every wrench axis k."""
    return all(holdable(grasp, wrench=-sign * np.eye(6)[k], mu=mu)
               for k in range(6) for sign in (1.0, -1.0))


__all__ = ["force_closure", "friction_coefficients", "holdable"]
