"""A small SQP for smooth inequality-constrained problems in a box; QP steps by Clarabel.

Solves, for a handful of variables (n ≲ 50) and constraints (p ≲ 50),

    min_x f(x)   s.t.   c(x) ≥ 0 (p,),   lo ≤ x ≤ hi,

with f, c smooth and their gradients given. It replaces ``scipy.optimize``'s SLSQP on the
default path (importing scipy.optimize costs about 0.5 s CPU, more than the problem it
solves here); the method is the same family — Han–Powell SQP with a quasi-Newton
Hessian and an ℓ1 merit function — with the QP subproblems handed to Clarabel, which the
force optimiser loads anyway.

Iteration k at x (inside the box), g = ∇f(x), c = c(x), J = ∂c/∂x (p × n), H ≻ 0:

    QP:  min_d ½ dᵀ H d + gᵀ d   s.t.  c + J d ≥ 0,   max(lo − x, −Δ) ≤ d ≤ min(hi − x, Δ)

(Δ: trust radius in the ∞-norm). Clarabel also returns the multipliers λ ≥ 0 of the
linearised constraints. If Clarabel does not solve that QP — mostly because the
linearisation has no point in the trust region (x far outside c ≥ 0), but on any status
short of Solved, an iteration limit included — the elastic QP is solved instead:
c + J d + t ≥ 0, t ≥ 0, cost + ρ Σ t.

Merit (Powell): φ(x) = f(x) + Σ_i μ_i max(0, −c_i(x)), μ_i = max(λ_i, ½(μ_i + λ_i)) ≥ λ_i,
which makes d a descent direction of φ: its directional derivative is at most
D = gᵀd + Σ_i μ_i (max(0, −(c + J d)_i) − max(0, −c_i)) ≤ −dᵀ H d + (terms ≤ 0).
Second-order correction: a trial point z = x + a d that violates c ≥ 0 (by more than
``ctol``/10) is projected back, z ← z − J_A(z)⁺ c_A(z) on the rows A with c_i(z) ≤ ``ctol``
(the least-norm step onto the violated and active constraints' linearisation), clipped
to the box, up to three times while the violation falls (these need c and J only, no
f): curved constraints then neither make the merit reject good steps (the Maratos
effect) nor leave the iterates just outside the feasible set.
Backtracking: the largest a ∈ {1, ...} (quadratic interpolation, a shrinks by 2–10×
per trial) with φ(z(a)) ≤ φ(x) + 10⁻⁴ a D. The trust radius doubles after a full
step that reached it, and shrinks to aΔ after a shortened one that reached it; a failed
line search resets H (once) and shrinks Δ tenfold (not below 10⁻⁶, never growing).

Hessian: damped BFGS (Powell) on the Lagrangian L = f − λᵀ c: s = x⁺ − x,
y = ∇L(x⁺) − ∇L(x) (same λ); if sᵀy < 0.2 sᵀHs, y ← θ y + (1 − θ) H s with
θ = 0.8 sᵀHs / (sᵀHs − sᵀy), so that sᵀy = 0.2 sᵀHs > 0 and H stays positive definite;
H ← H − H s sᵀ H / sᵀHs + y yᵀ / sᵀy. H₀ = (‖g₀‖ / δ₀) I (a first step of length about
δ₀ = 0.1 along −g), rescaled to (yᵀy / sᵀy) I before the first update.

Stops (status 0) when |φ(x⁺) − φ(x)| < ``ftol`` with max violation ≤ ``ctol`` (SLSQP's
test), when the step is below ``xtol`` (∞-norm) or when the QP step is zero (a KKT
point of the QP model); status 1 at ``maxiter`` iterations, 2 when the line search
fails twice (the second time after H was reset), 3 when Clarabel fails on a QP.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import clarabel
import numpy as np

from grasp_planner.numerics.conic import clarabel_settings, classify, dense_csc

#: Armijo constant of the line search
ARMIJO = 1e-4
#: first step length along −g (the initial Hessian's scale)
FIRST_STEP = 0.1
#: Newton projections onto c ≥ 0 per trial point (the second-order correction)
RESTORE_STEPS = 3

MESSAGES = {0: "converged", 1: "iteration limit reached", 2: "line search failed",
            3: "QP subproblem failed"}


@dataclass
class SQPResult:
    """Outcome of :func:`minimize_sqp`: the last iterate x, f(x), its max violation
    (max_i max(0, −c_i(x))), the status (0 converged, see the module docstring) with a
    message, the iterations (QP solves that gave an accepted step) and f evaluations."""

    x: np.ndarray
    fun: float
    violation: float
    status: int
    message: str
    nit: int
    nfev: int

    @property
    def success(self) -> bool:
        return self.status == 0


class _QP:
    """The QP subproblem; one Clarabel solver set up per call (the data change every step)."""

    def __init__(self, tol: float = 1e-10):
        self.settings = clarabel_settings(tol)
        # near convergence the QP's optimal value is tiny (≈ gᵀd/2 → 0): an absolute gap
        # of tol would then stop Clarabel with d accurate only to about √tol
        self.settings.tol_gap_abs = 1e-16

    def solve(self, H, g, c, J, lower, upper, rho=None):
        """(d, λ) of the QP (``rho`` None) or of its elastic form (cost ρ Σ t); None unless Solved.

        Rows: −J d (− t) ≤ c, d ≤ upper, −d ≤ −lower (and −t ≤ 0), one nonnegative cone.
        """
        n, p = len(g), len(c)
        eye = np.eye(n)
        if rho is None:
            A = np.vstack([-J, eye, -eye])
            P, q = H, g
            b = np.concatenate([c, upper, -lower])
        else:
            zn, zp = np.zeros((n, p)), np.zeros((p, n))
            A = np.block([[-J, -np.eye(p)], [eye, zn], [-eye, zn], [zp, -np.eye(p)]])
            P = np.block([[H, zn], [zp, np.zeros((p, p))]])
            q = np.concatenate([g, np.full(p, rho)])
            b = np.concatenate([c, upper, -lower, np.zeros(p)])
        solver = clarabel.DefaultSolver(dense_csc(0.5 * (P + P.T), upper=True), q, dense_csc(A),
                                        b, [clarabel.NonnegativeConeT(len(b))], self.settings)
        sol = solver.solve()
        if classify(str(sol.status)) != "solved":
            return None
        return np.asarray(sol.x)[:n], np.asarray(sol.z)[:p]


def _violation(c: np.ndarray) -> np.ndarray:
    return np.maximum(-c, 0.0)


def _projection(c: np.ndarray, J: np.ndarray, ctol: float) -> np.ndarray:
    """Least-norm e with J_A e = −c_A on the rows A = {i: c_i ≤ ctol} (violated or active).

    e = −J_A⁺ c_A (pseudo-inverse): one Gauss–Newton step onto the violated constraints
    that keeps the active ones active to first order. Solved directly rather than as a
    QP: an interior-point answer to min ½‖e‖² is only as good as its absolute gap
    tolerance, √(2 · 10⁻¹⁰) ≈ 10⁻⁵ in e, far more than the violations it corrects.
    """
    rows = c <= ctol
    return -np.linalg.lstsq(J[rows], c[rows], rcond=1e-12)[0]


def minimize_sqp(fun: Callable, grad: Callable, cons: Callable, cons_jac: Callable, x0,
                 lo, hi, *, maxiter: int = 200, ftol: float = 1e-10, xtol: float = 1e-10,
                 ctol: float = 1e-9, radius: float = 1.0,
                 callback: Callable | None = None) -> SQPResult:
    """min f(x) s.t. c(x) ≥ 0, lo ≤ x ≤ hi by SQP (module docstring).

    ``fun(x) -> float``, ``grad(x) -> (n,)``, ``cons(x) -> (p,)``, ``cons_jac(x) -> (p × n)``;
    ``x0`` (n,) is clipped into the box [lo, hi] ((n,) or scalars); ``radius``: the largest
    trust radius Δ (∞-norm, units of x); ``callback(x)`` after every accepted step.
    """
    lo_b = np.broadcast_to(np.asarray(lo, dtype=float), np.shape(x0)).copy()
    hi_b = np.broadcast_to(np.asarray(hi, dtype=float), np.shape(x0)).copy()
    x = np.clip(np.asarray(x0, dtype=float), lo_b, hi_b)
    free = hi_b - lo_b > 1e-12  # a variable with lo = hi is fixed: no QP column
    nfev = 1
    f, c = float(fun(x)), np.asarray(cons(x), dtype=float)
    if not free.any():
        v = float(_violation(c).max(initial=0.0))
        return SQPResult(x, f, v, 0, "converged: no free variables", 0, nfev)
    qp = _QP()

    def restore(x_t):
        """x_t moved back onto c ≥ 0 by a few Newton projections (constraints only)."""
        c_t = np.asarray(cons(x_t), dtype=float)
        for _ in range(RESTORE_STEPS):
            viol = float(_violation(c_t).max(initial=0.0))
            if viol <= 0.1 * ctol:
                break
            x_n = x_t.copy()
            x_n[free] += _projection(c_t, np.asarray(cons_jac(x_t), dtype=float)[:, free], ctol)
            x_n = np.clip(x_n, lo_b, hi_b)
            c_n = np.asarray(cons(x_n), dtype=float)
            if float(_violation(c_n).max(initial=0.0)) >= viol:
                break
            x_t, c_t = x_n, c_n
        return x_t, c_t

    g, J = np.asarray(grad(x), dtype=float)[free], np.asarray(cons_jac(x), dtype=float)[:, free]
    mu = np.zeros(len(c))
    H = _initial_hessian(g)
    fresh_H, reset_done = True, False
    delta = radius
    status, message, nit = 1, MESSAGES[1], 0
    while nit < maxiter:
        lower = np.maximum(lo_b - x, -delta)[free]
        upper = np.minimum(hi_b - x, delta)[free]
        out = qp.solve(H, g, c, J, lower, upper)
        if out is None:  # no point of the linearisation within Δ: the elastic QP
            row = np.linalg.norm(J, axis=1)
            rho = max(10.0 * float(mu.max(initial=0.0)),
                      1e4 * float(np.abs(g).max()) / max(float(row.max(initial=0.0)), 1e-300),
                      1e-8)
            out = qp.solve(H, g, c, J, lower, upper, rho)
        if out is None:
            status, message = 3, MESSAGES[3]
            break
        d_free, lam = out
        d = np.zeros_like(x)
        d[free] = np.clip(d_free, lower, upper)
        if np.abs(d).max() < xtol:
            status, message = 0, "converged: zero QP step (KKT point)"
            break
        lam = np.maximum(lam, 0.0)
        mu = np.maximum(lam, 0.5 * (mu + lam))
        phi = f + float(mu @ _violation(c))
        D = float(g @ d[free] + mu @ (_violation(c + J @ d[free]) - _violation(c)))
        if D >= 0.0:  # no descent: numerically at the model's optimum, or H is poor
            if not fresh_H:
                H = _initial_hessian(g)
                fresh_H = True
                continue
            status, message = 0, "converged: no descent direction of the merit function"
            break
        a, accepted = 1.0, False
        while a * np.abs(d).max() >= xtol:
            x_t, c_t = restore(np.clip(x + a * d, lo_b, hi_b))
            f_t = float(fun(x_t))
            nfev += 1
            phi_t = f_t + float(mu @ _violation(c_t))
            if phi_t <= phi + ARMIJO * a * D:
                accepted = True
                break
            # minimiser of the quadratic through φ(0), φ'(0) = D and φ(a), kept in [a/10, a/2]
            a_q = -D * a * a / (2.0 * (phi_t - phi - a * D))
            a = min(max(a_q, 0.1 * a), 0.5 * a)
        if not accepted:
            if reset_done:
                status, message = 2, MESSAGES[2]
                break
            H = _initial_hessian(g)
            fresh_H, reset_done = True, True
            delta = max(0.1 * delta, min(delta, 1e-6))  # shrinks (never grows) after a failure
            continue
        nit += 1
        if np.abs(d).max() >= 0.99 * delta:  # the radius limited the step
            delta = min(2.0 * delta, radius) if a == 1.0 else max(a * delta, 1e-6)
        g_t = np.asarray(grad(x_t), dtype=float)[free]
        J_t = np.asarray(cons_jac(x_t), dtype=float)[:, free]
        s = (x_t - x)[free]
        y = (g_t - J_t.T @ lam) - (g - J.T @ lam)
        H = _bfgs(H, s, y, fresh_H)
        fresh_H = False
        step = float(np.abs(x_t - x).max())
        change = abs(phi_t - phi)
        x, f, c, g, J = x_t, f_t, c_t, g_t, J_t
        if callback is not None:
            callback(x)
        viol = float(_violation(c).max(initial=0.0))
        if change < ftol and viol <= ctol:
            status, message = 0, f"converged: merit change {change:.1e} < ftol"
            break
        if step < xtol:
            status, message = 0, f"converged: step {step:.1e} < xtol"
            break
    viol = float(_violation(c).max(initial=0.0))
    return SQPResult(x, f, viol, status, message, nit, nfev)


def _initial_hessian(g: np.ndarray) -> np.ndarray:
    """H₀ = (‖g‖ / δ₀) I: the first QP step is about δ₀ = :data:`FIRST_STEP` along −g."""
    return np.eye(len(g)) * max(float(np.linalg.norm(g)), 1e-12) / FIRST_STEP


def _bfgs(H: np.ndarray, s: np.ndarray, y: np.ndarray, first: bool) -> np.ndarray:
    """Powell-damped BFGS update of H ≻ 0 with (s, y) (module docstring); ``first``: rescale."""
    sy = float(s @ y)
    if first and sy > 0.0:
        H = np.eye(len(s)) * (float(y @ y) / sy)
    Hs = H @ s
    sHs = float(s @ Hs)
    if sHs <= 1e-300:
        return H
    if sy < 0.2 * sHs:  # damping keeps sᵀy > 0, so H stays positive definite
        theta = 0.8 * sHs / (sHs - sy)
        y = theta * y + (1.0 - theta) * Hs
        sy = float(s @ y)
    H = H - np.outer(Hs, Hs) / sHs + np.outer(y, y) / sy
    return 0.5 * (H + H.T)


__all__ = ["SQPResult", "minimize_sqp"]
