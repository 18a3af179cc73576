"""Verify a planned grasp in MuJoCo: hold, disturb, and compare with the planner's predictions.

Protocol (:func:`simulate`): from the keyframe ``planned``, settle for ``settle`` s, then
hold under gravity and the object file's external wrench for ``hold`` s (measured: the
contact forces against the planned ones, slip, the object's drift). From the settled
state, each disturbance wrench δw is ramped in over ``ramp`` s (quasi-static, as the
stiffness model assumes: with a 0.15 s ramp the object's own dynamics already pushed
contacts onto their cones) and held until ``duration`` s; it adds to the file's load.
The disturbances are the twelve ±F e_i, ±T e_i at the object file's magnitudes (the
first six, forces along ±x, ±y, ±z, are DexGraspBench's six directions) and ``samples``
of the planner's Monte Carlo disturbances (same radii and seed).

Predictions per disturbance: the compliant force change f' = f + S δw,
S = −K Gᵀ K_g⁻¹ (:mod:`grasp_planner.mechanics.stiffness`), and α_i(f') under every limit-surface
model; a model predicts slip when some α_i ≥ 1 (or f'_n ≤ 0). Observed (see
:mod:`grasp_planner.sim.run`): the onset of slip (a contact reaches MuJoCo's cone) and
gross slip (net slip > 1 mm or spin > 0.1 rad, or separation). The object is *held*
when every contact stays and it drifts ≤ ``DRIFT_TOL`` and turns ≤ ``ROTATION_TOL``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grasp_planner.mechanics import slip
from grasp_planner.mechanics.limit_surface import MODELS
from grasp_planner.sim.run import PhaseResult, Simulation
from grasp_planner.sim.scene import SimOptions

DRIFT_TOL = 0.01  # [m] object translation that counts as lost
ROTATION_TOL = 0.26  # [rad] (15°) object rotation that counts as lost
#: DexGraspBench's six force directions: the protocol's success rate is over exactly these
SIX_DIRECTIONS = ("+Fx", "+Fy", "+Fz", "-Fx", "-Fy", "-Fz")
#: [N·m] tolerance on the hold's torsional moment m_n: MuJoCo's torsion is a soft
#: constraint that settles with a fraction of the planned m_n (module docstring)
MOMENT_TOL = 5e-3
AXES = ("+Fx", "+Fy", "+Fz", "+Tx", "+Ty", "+Tz", "-Fx", "-Fy", "-Fz", "-Tx", "-Ty", "-Tz")


def held(result: PhaseResult) -> bool:
    """Whether the object stayed in the hand: every contact kept, drift and rotation small."""
    return bool(result.in_contact.all() and result.drift <= DRIFT_TOL
                and result.rotation <= ROTATION_TOL)


@dataclass
class Disturbance:
    """One disturbance: its wrench, the predictions and what MuJoCo showed."""

    label: str
    wrench: np.ndarray  # (6,)
    predicted_force: np.ndarray  # (n, d) f + S δw
    alpha: dict[str, np.ndarray]  # model → (n,) predicted α
    result: PhaseResult

    def predicted_slip(self, model: str) -> bool:
        return bool(np.any(self.alpha[model] >= 1.0))

    def to_dict(self, frames) -> dict[str, Any]:
        data = {"label": self.label, "wrench": self.wrench.tolist(),
                "predicted": {"force": self.predicted_force.tolist(),
                              "alpha": {k: v.tolist() for k, v in self.alpha.items()}},
                "observed": self.result.to_dict(frames)}
        data["observed"].update(onset=bool(self.result.onset().any()),  # incl. already on it
                                slip=bool(self.result.slipping().any()),
                                held=held(self.result))
        return data


@dataclass
class SimulationResult:
    """The MuJoCo verdict on a planned grasp (see the module docstring)."""

    frames: list[str]
    planned: np.ndarray  # (n, 4) planned forces [f_l, f_m, f_n, m_n] (m_n = 0: point contact)
    params: list[Any]  # ContactParams per contact
    options: SimOptions
    hold_time: float
    hold: PhaseResult
    disturbances: list[Disturbance] = field(default_factory=list)
    reference: PhaseResult | None = None  # the disturbance protocol with δw = 0
    #: False when the hold failed: disturbances were not run, agreement does not apply
    disturbed: bool = True
    #: the simulator's own description of the scene (Drake: its pads), for the section
    engine_info: Any = None

    #: the simulator's name in the summary line, and what its onset of slip is
    ENGINE = "MuJoCo"
    ON_CONE = "on MuJoCo's cone"

    def engine_label(self) -> str:
        """The simulator and its friction model, for the summary line."""
        return f"MuJoCo, {self.options.cone} cone"

    def engine_fields(self) -> dict[str, Any]:
        """The section's simulator-specific fields (settings and per-contact parameters)."""
        o = self.options
        return dict(
            engine="mujoco", cone=o.cone, impratio=o.impratio, timestep=o.timestep,
            solref=list(o.solref), solimp=list(o.solimp), joint_damping=o.joint_damping,
            contacts={p.frame: {"condim": p.condim, "friction": p.friction,
                                "mu_spin": p.mu_spin, "max_torsion": p.max_torsion,
                                "planned_force": self.planned[i].tolist()}
                      for i, p in enumerate(self.params)})

    def on_cone(self) -> list[str]:
        """Contacts on MuJoCo's friction cone (sliding) without any disturbance."""
        run = self.reference if self.reference is not None else self.hold
        return [f for f, on in zip(self.frames, run.onset(), strict=True) if on]

    def onset(self, d: Disturbance) -> np.ndarray:
        """(n,) bool: contacts the disturbance brought onto MuJoCo's cone, not counting those
        already on it in the same run without disturbance (:attr:`reference`)."""
        already = self.reference.onset() if self.reference is not None else False
        return d.result.onset() & ~already

    def force_change_error(self) -> dict[str, float | int]:
        """How well S δw predicts MuJoCo's force change where MuJoCo stays elastic.

        Over the disturbances with no slip onset in MuJoCo: observed δf = f at the end of
        the disturbance minus f at the end of the same run without one (:attr:`reference`,
        which cancels any creep of the hold); per component c of [f_l, f_m, f_n, m_n] the
        relative error ‖δf_c,obs − (S δw)_c‖ / ‖δf_c,obs‖ over all those contacts.
        """
        elastic = [d for d in self.disturbances if not self.onset(d).any()]
        out: dict[str, float | int] = {"disturbances": len(elastic)}
        if self.reference is None or not elastic:
            return out
        obs = np.array([d.result.force - self.reference.force for d in elastic])
        pred = np.array([d.predicted_force - self.planned for d in elastic])
        for j, name in enumerate(("f_l", "f_m", "f_n", "m_n")):
            scale = np.linalg.norm(obs[..., j])
            out[name] = float(np.linalg.norm(obs[..., j] - pred[..., j]) / scale) \
                if scale > 0 else float("nan")
        return out

    @property
    def holds(self) -> bool:
        """The object stayed through the hold phase without gross slip."""
        return held(self.hold) and not bool(self.hold.slipping().any())

    def force_error(self, relative: bool = True) -> np.ndarray:
        """(n,) ‖f_sim − f_plan‖ over [f_l, f_m, f_n] in the hold phase: divided by the
        contact's planned f_n (``relative``) or in newtons."""
        err = np.linalg.norm(self.hold.force[:, :3] - self.planned[:, :3], axis=1)
        return err / self.planned[:, 2] if relative else err

    def moment_error(self) -> np.ndarray:
        """(n,) |m_n,sim − m_n,plan| [N·m] in the hold phase (0 for point contacts)."""
        return np.abs(self.hold.force[:, 3] - self.planned[:, 3])

    def agreement(self, observed: str = "onset") -> dict[str, dict[str, int]]:
        """Per model the 2 × 2 counts of predicted vs observed slip over the disturbances.

        ``observed``: ``onset`` (:meth:`onset`) or ``slip`` (gross slip).
        Keys: ``both`` (predicted and observed), ``predicted_only``, ``observed_only``,
        ``neither``.
        """
        out = {}
        for model in MODELS:
            counts = {"both": 0, "predicted_only": 0, "observed_only": 0, "neither": 0}
            for d in self.disturbances:
                obs = bool(self.onset(d).any() if observed == "onset"
                           else d.result.slipping().any())
                pred = d.predicted_slip(model)
                key = ("both" if obs else "predicted_only") if pred else \
                    ("observed_only" if obs else "neither")
                counts[key] += 1
            out[model] = counts
        return out

    def six_direction_success(self) -> float:
        """Fraction of DexGraspBench's six force directions (:data:`SIX_DIRECTIONS`, no
        torques) under which the object is held; NaN when they were not simulated."""
        six = [d for d in self.disturbances if d.label in SIX_DIRECTIONS]
        return float(np.mean([held(d.result) for d in six])) if six else float("nan")

    def section(self):
        """The report's typed ``simulation`` section (a ``SimulationSection``)."""
        from grasp_planner.report.sections import SimulationHold, SimulationSection

        return SimulationSection(
            summary=self.summary(), **self.engine_fields(),
            hold=SimulationHold(time=self.hold_time, holds=self.holds,
                                force_error=self.force_error().tolist(),
                                force_error_N=self.force_error(False).tolist(),
                                moment_error_Nm=self.moment_error().tolist(),
                                moment_tolerance_Nm=MOMENT_TOL, on_cone=self.on_cone(),
                                **self.hold.to_dict(self.frames)),
            six_direction_success=self.six_direction_success(),
            force_change_error=self.force_change_error(),
            agreement=({"onset": self.agreement("onset"), "slip": self.agreement("slip")}
                       if self.disturbed else None),
            disturbances=[d.to_dict(self.frames) for d in self.disturbances],
            disturbed=self.disturbed)

    def to_dict(self) -> dict[str, Any]:
        """The report's ``simulation`` section as JSON data."""
        return self.section().to_dict()

    def summary(self) -> str:
        """One line for the report table."""
        err, err_n = float(np.max(self.force_error())), float(np.max(self.force_error(False)))
        onset, gross = self.agreement("onset"), self.agreement("slip")
        n = len(self.disturbances)

        def score(model):
            a, b = onset[model], gross[model]
            return (f"{model} {a['both'] + a['neither']}/{n} (onset), "
                    f"{b['both'] + b['neither']}/{n} (gross)")

        line = (f"simulation ({self.engine_label()}): "
                f"{'holds' if self.holds else 'DROPS'} for {self.hold_time:g} s, "
                f"contact forces within {err_n:.2g} N ({100 * err:.1f} % of f_n) of planned, m_n "
                f"within {1e3 * float(np.max(self.moment_error())):.2g} mN·m, drift "
                f"{self.hold.drift * 1e3:.2f} mm")
        if self.on_cone():
            line += f", {self.ON_CONE} undisturbed: {', '.join(self.on_cone())}"
        if not self.disturbed:
            line += "; disturbances not run (the hold failed): agreement not applicable"
        elif n:
            line += (f"; {n} disturbances: held {sum(held(d.result) for d in self.disturbances)}"
                     f"/{n}, six-direction success {self.six_direction_success():.2f}; "
                     f"prediction and {self.ENGINE} agree on "
                     + "; ".join(score(m) for m in ("linear", "ellipse", "exact", "box")))
        return line


def disturbance_set(grasp, samples: int, seed: int | None = None):
    """(labels, wrenches (k × 6)): the twelve axis pushes and ``samples`` Monte Carlo ones."""
    from grasp_planner.analysis.disturbances import sample_wrenches, vertex_wrenches

    cfg = grasp.scene.disturbances
    wrenches = [vertex_wrenches(cfg.force, cfg.torque, "cross")]
    labels = list(AXES)
    if samples > 0:
        wrenches.append(sample_wrenches(cfg.force, cfg.torque, samples,
                                        cfg.seed if seed is None else seed))
        labels += [f"mc{k}" for k in range(samples)]
    return labels, np.vstack(wrenches)


def simulate(grasp, forces, *, options: SimOptions | None = None, samples: int = 20,
             seed: int | None = None, wrenches=None, labels=None, settle: float = 0.3,
             hold: float = 2.0, duration: float = 0.8, ramp: float = 0.5,
             sensitivity=None, engine=None) -> SimulationResult:
    """Simulate ``grasp`` holding the planned ``forces`` (m,) in MuJoCo and compare.

    ``wrenches`` (k × 6) and ``labels`` replace the default disturbance set
    (:func:`disturbance_set`); ``samples`` = 0 and ``wrenches`` = [] run the hold only.
    Times in seconds (module docstring). Needs the ``mujoco`` package.
    ``engine``: the simulation class (default :class:`~grasp_planner.sim.run.Simulation`;
    :class:`grasp_planner.sim.drake.DrakeSimulation` runs the same protocol in Drake).
    """
    from grasp_planner.mechanics.pad import at_forces
    from grasp_planner.mechanics.stiffness import force_sensitivity

    forces = np.asarray(forces, dtype=float)
    sim = (engine or Simulation)(grasp, forces, options)
    sim.run(settle)
    state = sim.save()
    hold_result = sim.run(hold)
    # [f_l, f_m, f_n, m_n] per contact; m_n = 0 for a point contact
    planned = np.array([np.pad(forces[sl], (0, 4 - len(forces[sl]))) for sl in grasp.slices])
    result = (getattr(sim, "result_type", None) or SimulationResult)(
        sim.frames, planned, sim.params, sim.options, hold, hold_result,
        engine_info=getattr(sim, "engine_info", None))
    if wrenches is None:
        labels, wrenches = disturbance_set(grasp, samples, seed)
    wrenches = np.asarray(wrenches, dtype=float).reshape(-1, 6)
    if len(wrenches) == 0:
        return result
    if not result.holds:
        # the object is already lost: a disturbance would be judged on a dropped object
        result.disturbed = False
        return result
    labels = list(labels) if labels is not None else [f"w{k}" for k in range(len(wrenches))]
    sim.restore(state)
    result.reference = sim.run(duration, None, ramp=ramp)
    # the predicted change uses the pads' stiffness at the planned forces (mechanics.pad)
    S = force_sensitivity(at_forces(grasp, forces)) if sensitivity is None else sensitivity
    predicted = forces[None, :] + wrenches @ S.T
    alphas = {m: slip.alpha(predicted, grasp.contacts, model=m) for m in MODELS}
    for k, w in enumerate(wrenches):
        sim.restore(state)
        observed = sim.run(duration, w, ramp=ramp)
        f_k = [predicted[k][sl] for sl in grasp.slices]
        result.disturbances.append(Disturbance(
            labels[k], w, np.array([np.pad(f, (0, 4 - len(f))) for f in f_k]),
            {m: alphas[m][k] for m in MODELS}, observed))
    return result


__all__ = ["AXES", "DRIFT_TOL", "MOMENT_TOL", "ROTATION_TOL", "SIX_DIRECTIONS", "Disturbance",
           "SimulationResult", "held", "disturbance_set", "simulate"]
