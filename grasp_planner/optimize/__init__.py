"""Slip-margin contact-force optimisation: second-order-cone programs solved by Clarabel.

For contact forces f = [f_i], f_i = [f_l, f_m, f_n(, m_n)] (m,) [N, N·m], every objective
keeps

    G f + w_ext = 0,   f_min ≤ f_n,i ≤ f_max,   |Jᵀ f| ≤ τ_max (finite entries, if J),

and measures slip with g_i(f) (:mod:`grasp_planner.mechanics.limit_surface`; u = ‖f_t‖, v = |m_n|,
A_i [1/m] the torsion–shear ratio) against the capacity D_i = κ_i f_n^γ_i (Coulomb:
μ f_n; power-law friction γ < 1, concave, a power cone): α_i = g_i / D_i with

    point contact  g = u                       (Coulomb cone, whatever the model)
    linear         g = u + A v                 box      g = max(u, A v)
    ellipse        g = ‖(f_l, f_m, A m_n)‖     exact    g = max_k (c_k u + d_k A v)

(``exact``: the facets of an inscribed polygon of the exact curve, so conservative).

Objectives (``objective=``):

- ``min_alpha``: minimise max_i α_i, a quasiconvex min–max of ratios, by the generalised
  Dinkelbach method (Crouzeix, Ferland & Schaible 1985) in its normalised form: with
  λ_k = max_i α_i(f_k), solve  min t  s.t.  g_i(f) − λ_k D_i(f) ≤ t · D_i(f_k)  (a cone
  program), set f_{k+1} to its solution and λ_{k+1} = max α(f_{k+1}) ≤ λ_k. The optimal t
  is ≤ 0 and is 0 only at the optimum; λ_k − λ* ≤ −t_k · max_i D_i(f_k)/D_i(f*), so the
  loop stops when −t_k ≤ 10 tol · max(1, λ_k), or when λ improves by less than that (the
  solver's noise). It converges at least linearly, superlinearly under
  mild conditions (that is what the normalisation by D_i(f_k) buys). The first step
  (phase 1) is the max-margin program (λ = 1, D_i(f_k) replaced by 1 N), whose solution
  is feasible whenever any forces are; each step only rewrites the λ and D_i(f_k)
  entries of the constraint matrix (``DefaultSolver.update``). The program holds
  D_i(f_k)/s and τ = s t with s = max(S, max_i D_i(f_k)), S the spec's force unit
  (``ProblemSpec.force_unit``: 1 N unless f_max is below it), so that τ's column stays at
  most 1 at kN loads (``dinkelbach.tau_column``). Needs f_min > 0 (a slack contact has α = ∞).
- ``max_margin``: maximise min_i (D_i − g_i) [N], one cone program.
- ``min_force``: minimise Σ f_n (``norm="sum"``) or max f_n (``norm="max"``) subject to
  α_i ≤ ``alpha_target`` (1 = just not slipping; 1/s keeps a safety factor s).
- ``robust``: maximise t such that for every disturbance δw_j (rows of ``disturbances``
  (k, 6)) and the compliant force change δf_j = S δw_j (``sensitivity`` S (m, 6)),
  g_i(f + δf_j) + t ≤ D_i(f + δf_j) and f_n + δf_n ≥ f_min, for all i, j (and the
  nominal δw = 0). One cone program with k + 1 copies of the friction cones. For a
  convex polytope of disturbances the vertices suffice: f + S δw is affine in δw and
  g_i − D_i is convex in the force (g convex, D concave), so g_i(f + S δw) − D_i(f + S δw)
  is convex in δw and its maximum over the polytope is attained at a vertex.

A holds iff max α ≤ 1 (≤ ``alpha_target`` for min_force); otherwise the status is
``infeasible`` with a reason found by re-solving with the constraint groups added one
at a time (friction, then f_max, then joint torques, then disturbances): "no contact
forces balance the load within the friction limits", "the normal force limits ...",
"the joint torque limits ...", "the disturbances ...".

Soft contacts (Hertz, A(f_n) = Ā (f_n/f̄)^(−1/3)) make the torsion term A(f_n)|m_n| — and
so the criterion — non-convex in f. ``soft="conservative"``: A frozen at f_min, the
largest value A takes on the feasible set: a tighter constraint than the true one — safe,
one convex solve (or Dinkelbach run). (With f_min = 0, A(0) = ∞: A is then frozen at
1 mN, :data:`~grasp_planner.optimize.spec.A_FLOOR_FORCE`, and the verifier below judges
the forces with the true A.) ``soft="refine"`` (default): sequential refinement from
the conservative solution (for min_alpha its max-margin phase 1). Each round solves
the *first-order model* at the anchor forces f̄: the torsion term replaced by
Ā|m_n| − ȳ (f_n/f̄ − 1)/3, whose value and directional derivatives equal A(f_n)|m_n|'s at
f̄ (the |m_n| kink included; derived in :mod:`~grasp_planner.optimize.spec`; the cones
are a fixed-A program's, plus two linear rows per contact); min_alpha makes one
Dinkelbach step on it (λ and D at the anchor). If the model cannot improve on the anchor
by more than the solvers' noise, max(1e-9, 10 tol) relative to max(1, |objective|), the
anchor is proven stationary and the loop stops. If it can, and its answer passes the
checks below and is better, that answer is the next anchor. For max_margin (one
scenario) the start and every answer of a model step that kept its promise are first
offered to a *dual certificate*: the dual of the solve that gave them, repaired for the
model at them (:mod:`~grasp_planner.optimize.certificate`), bounds that model's optimum
from below, and a bound within the noise of the anchor's value proves it stationary
without solving the model there. If the model's promise does not hold up (it is not a
bound), or the step realised less than a quarter of it (a trust-region ratio test that
keeps the steps from crawling), a *majorisation* round follows: the torsion term
replaced by a convex upper bound that is exact, with the exact gradient, at the anchor
(two rotated SOC(3) (x³ t ≥ 1), four nonnegative rows and an SOC(5) per contact), whose
answer satisfies the true criterion and is no worse than the anchor. A round that gains
no more than the noise is a fixed point of the bound; as a bound of much curvature can
stall short of a stationary point, the model step at the anchor then decides (proven if
it gains nothing or is inaccurate, no proof if it promises a gain it does not deliver).
min_force, whose answers must keep α ≤ α_target, uses majorisation rounds only and ends
at such a fixed point. "Better" and "gain" are in the program's own criterion with each
contact's own A(f_n): for ``exact`` that is its inscribed polygon, so the anchor is
stationary for the polygon.

max_margin under the ``linear`` model with a normal-force limit first solves a
*relaxation*: A at f_max, the smallest it takes on the feasible set (the model at the
anchor f_n = f_max, m_n = 0). Its optimum bounds every force's true margin from above; an
answer whose true margin meets the bound within the noise is optimal — globally — and is
returned after that one solve. The linear surface's kink at m_n = 0 often leaves only the
torsion-loaded contacts with m_n ≠ 0, and those at f_max, where A(f_max) is exact: on the
Allegro ball example the bound is met for every grasp tried. Otherwise the refinement
above follows from the conservative start, as without this solve.

The refined answer is safe because every candidate is judged by the verifier below with
each contact's own A(f_n) and the model's own curve, and the best verified iterate, the
conservative start included, is returned. It is not proven globally optimal (but for the
relaxation's answer): the limit is a stationary point of the non-convex problem, and
from other starts another one may be found. A very-soft contact or an explicit A is
constant (``soft_method`` ``constant``).

Every answer is verified, not trusted: each solve's forces are re-evaluated
independently of the solver (:class:`~grasp_planner.optimize.checks.Verifier`, one
vectorised pass: G f + w_ext, the normal-force and joint-torque bounds, and α with each
contact's own A(f_n) and the model's own curve); iterates that break a constraint
(equilibrium, bounds, α ≤ α_target for min_force) are discarded and the best remaining
one by that evaluation is returned (the proven iterate, where it is within the noise of
the best); ``soft_method`` says how far refinement got: ``refine`` (the returned forces
are the iterate proven stationary, or the relaxation's optimal answer),
``refine-fallback`` (the conservative start, without such a proof) or
``refine-unproven`` (another refined iterate: the verifier rated it better than the
proven one, or the loop ended at its round limit or on a solver failure before a proof).
If none remains the status is ``failed``.

Backends: ``clarabel`` builds the standard form min qᵀx s.t. Ax + s = b, s ∈ K directly
(:func:`build_force_problem`, :class:`ForceProblem`; no cvxpy import) and keeps the solver
between solves (:class:`ForceOptimizer`): a new load rewrites the six equilibrium entries
of b, a Dinkelbach step only the a, b entries of A and b, in place (``DefaultSolver.update``);
a new grasp of the same contact layout only the entries of G and Jᵀ
(:func:`optimize_forces` keeps one solver per layout, :func:`cached_optimizer`);
``cvxpy`` writes the same program readably
(a cross-check), optionally with DPP parameters.
"""

from grasp_planner.optimize.cache import cached_optimizer, clear_cache
from grasp_planner.optimize.forces import optimize_forces
from grasp_planner.optimize.optimizer import ForceOptimizer, solve_force_problem
from grasp_planner.optimize.options import BACKENDS, ForceOptions
from grasp_planner.optimize.problem import ForceProblem, VariableLayout, build_force_problem
from grasp_planner.optimize.solution import ForceSolution
from grasp_planner.optimize.spec import OBJECTIVES, SOFT_METHODS

__all__ = ["BACKENDS", "OBJECTIVES", "SOFT_METHODS", "ForceOptimizer", "ForceOptions",
           "ForceProblem", "ForceSolution", "VariableLayout", "build_force_problem",
           "cached_optimizer", "clear_cache", "optimize_forces", "solve_force_problem"]
