"""Running the MuJoCo scene: settle, hold, disturb, and what the contacts do.

Measurements per contact (MuJoCo's ``mj_contactForce`` gives the force of the pad on
the object in the contact frame [normal, t1, t2, spin], normal from pad to object):

- force: [f_l, f_m, f_n, m_n] in the planned contact frame (columns t1, t2, n), the
  same coordinates as the planner's forces, time-averaged over the last part of a phase;
- slip: the net tangential displacement [m] between the material points of pad and
  object that were together at the start of the phase (a contact that sticks moves
  only by the contact's elastic softness), and the peak tangential sliding speed [m/s];
- spin: the net relative rotation of object and pad about the contact normal [rad] and
  its peak rate [rad/s]. Torsional slip shows here, not in the tangential speed at the
  contact point (a patch spinning about its centre has no speed there);
- the object's drift [m] and rotation [rad] from the start of the phase.

Two verdicts per contact: the *onset* of slip, when the force reaches MuJoCo's friction
cone (peak cone use ≥ :data:`ONSET_CONE`; by MuJoCo's complementarity a contact on its
cone slides, a stuck one stays inside) — the event the planner's α ≥ 1 predicts — and
*gross* slip, when the net slip exceeds ``slip_tol`` or the net spin ``spin_tol``. A
contact that separates (no MuJoCo contact at the end of the phase) counts as both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp_planner.sim.scene import OBJECT_BODY, SimOptions, build_scene

SLIP_TOL = 1e-3  # [m] net tangential slip that counts as slipping
# [rad] net relative spin that counts as slipping: MuJoCo's soft torsion lets a stuck
# fingertip turn by up to ≈ 0.065 rad on the Allegro ball (cone use 0.9, slow ramp)
SPIN_TOL = 0.1
ONSET_CONE = 0.99  # cone use at which a contact is sliding (MuJoCo sits inside it when stuck)


@dataclass
class PhaseResult:
    """What one phase (hold, or one disturbance) showed; arrays have one row per contact."""

    force: np.ndarray  # (n, 4) mean [f_l, f_m, f_n, m_n], last third [N, N·m]
    cone: np.ndarray  # (n,) peak use of MuJoCo's friction cone (1 = on the cone: sliding)
    slip: np.ndarray  # (n,) net tangential slip [m]
    spin: np.ndarray  # (n,) net relative spin [rad]
    slip_speed: np.ndarray  # (n,) peak tangential sliding speed [m/s]
    spin_speed: np.ndarray  # (n,) peak relative spin rate [rad/s]
    in_contact: np.ndarray  # (n,) bool, at the end of the phase
    drift: float  # object translation [m]
    rotation: float  # object rotation angle [rad]

    def slipping(self, slip_tol: float = SLIP_TOL, spin_tol: float = SPIN_TOL) -> np.ndarray:
        """(n,) bool, gross slip: the contact slipped, spun or separated."""
        return (self.slip > slip_tol) | (self.spin > spin_tol) | ~self.in_contact

    def onset(self, cone: float = ONSET_CONE) -> np.ndarray:
        """(n,) bool, onset of slip: the force reached MuJoCo's friction cone, or separated."""
        return (self.cone >= cone) | ~self.in_contact

    def to_dict(self, frames) -> dict:
        """JSON form, per contact by frame name."""
        return {
            "contacts": {f: {"force": self.force[i].tolist(), "cone": float(self.cone[i]),
                             "slip": float(self.slip[i]),
                             "spin": float(self.spin[i]),
                             "slip_speed": float(self.slip_speed[i]),
                             "spin_speed": float(self.spin_speed[i]),
                             "in_contact": bool(self.in_contact[i])}
                         for i, f in enumerate(frames)},
            "drift": self.drift, "rotation": self.rotation,
        }


def phase_result(R_plan: np.ndarray, points, start, end, force: np.ndarray, cone, slip_speed,
                 spin_speed, in_contact) -> PhaseResult:
    """The :class:`PhaseResult` of a phase from its end poses (either simulator).

    ``R_plan`` (n, 3, 3): the planned contact frames (columns t1, t2, n); ``points``: the
    contact point on the object (3,) and on each pad (n, 3) in their bodies' frames;
    ``start``/``end``: (positions (n+1, 3), rotations (n+1, 3, 3)) of the object then the
    pads. Slip: the relative tangential displacement of the two points [m]; spin: the
    relative rotation about the normal [rad] (torsional slip shows there, not as
    tangential motion of the point).
    """
    p_obj, p_pad = points
    (pos0, rot0), (pos1, rot1) = start, end
    a = p_obj @ rot1[0].T + pos1[0]
    b = np.einsum("kij,kj->ki", rot1[1:], p_pad) + pos1[1:]
    normals = R_plan[:, :, 2]
    gap = a - b
    slip = np.linalg.norm(gap - np.sum(gap * normals, axis=1)[:, None] * normals, axis=1)
    R_o = rot1[0] @ rot0[0].T
    spin = np.array([abs(_rotation_vector((rot1[k + 1] @ rot0[k + 1].T).T @ R_o) @ normals[k])
                     for k in range(len(normals))])
    return PhaseResult(force=force, cone=cone, slip=slip, spin=spin, slip_speed=slip_speed,
                       spin_speed=spin_speed, in_contact=in_contact,
                       drift=float(np.linalg.norm(pos1[0] - pos0[0])),
                       rotation=_rotation_angle(R_o))


def _rotation_vector(R: np.ndarray) -> np.ndarray:
    """The rotation vector (axis × angle [rad]) of R: Pinocchio's log3."""
    import pinocchio as pin

    return np.asarray(pin.log3(np.asarray(R, dtype=float)))


def _rotation_angle(R: np.ndarray) -> float:
    return float(np.linalg.norm(_rotation_vector(R)))


class Simulation:
    """A compiled scene of ``grasp`` holding ``forces``, with the file's load applied.

    ``w_ext_extra``: the object file's external wrench (gravity is MuJoCo's); it stays
    on through every phase. Disturbances add to it through ``xfrc_applied``.
    """

    def __init__(self, grasp, forces, options: SimOptions | None = None):
        import mujoco

        self.grasp = grasp
        self.options = options or SimOptions()
        self.scene = build_scene(grasp, forces, self.options)
        self.model = self.scene.spec.compile()  # type: ignore[attr-defined]
        self.data = mujoco.MjData(self.model)
        self.body = self.model.body(OBJECT_BODY).id
        self.pads = np.array([self.model.geom(g).id for g in self.scene.pad_geoms])
        self.pad_bodies = self.model.geom_bodyid[self.pads]
        self.frames = [c.frame for c in grasp.contacts]
        self.R_plan = np.array([c.rotation for c in grasp.contacts])  # (n, 3, 3)
        self.load = np.asarray(grasp.scene.external_wrench, dtype=float)
        self.reset()

    @property
    def n(self) -> int:
        return len(self.frames)

    @property
    def params(self):
        """The contacts' MuJoCo parameters (:class:`~grasp_planner.sim.params.ContactParams`)."""
        return self.scene.params

    def reset(self) -> None:
        """Back to the keyframe ``planned`` with the file's external wrench on."""
        import mujoco

        mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        self.data.xfrc_applied[self.body] = self.load
        mujoco.mj_forward(self.model, self.data)

    def save(self) -> np.ndarray:
        import mujoco

        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state, spec)
        return state

    def restore(self, state: np.ndarray) -> None:
        import mujoco

        mujoco.mj_setState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)

    def _contacts(self):
        """Per pad: index into data.contact or −1."""
        d = self.data
        idx = np.full(self.n, -1)
        for i in range(d.ncon):
            hit = np.flatnonzero(self.pads == d.contact[i].geom1)
            if hit.size:
                idx[hit[0]] = i
        return idx

    def forces(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Contact forces now: [f_l, f_m, f_n, m_n] (n, 4) in the planned frames, in-contact
        (n,) and the use of MuJoCo's cone (n,): √((‖f_t‖/μf_n)² + (m_n/μ_spin f_n)²) for the
        elliptic cone, (|f_1| + |f_2|)/(μ f_n) + |m_n|/(μ_spin f_n) for the pyramidal one
        (MuJoCo's tangent axes), 0 where out of contact."""
        import mujoco

        out = np.zeros((self.n, 4))
        use = np.zeros(self.n)
        idx = self._contacts()
        r = np.zeros(6)
        for k, i in enumerate(idx):
            if i < 0:
                continue
            mujoco.mj_contactForce(self.model, self.data, int(i), r)
            frame = self.data.contact[i].frame.reshape(3, 3)  # rows: normal, t1, t2
            f_world = frame.T @ r[:3]
            out[k, :3] = self.R_plan[k].T @ f_world
            out[k, 3] = r[3] * float(frame[0] @ self.R_plan[k][:, 2])
            p = self.scene.params[k]
            fn = max(r[0], 1e-12)
            spin = abs(r[3]) / (p.mu_spin * fn) if p.condim >= 4 and p.mu_spin > 0 else 0.0
            if self.options.cone == "elliptic":
                use[k] = np.hypot(np.hypot(r[1], r[2]) / (p.mu * fn), spin)
            else:
                use[k] = (abs(r[1]) + abs(r[2])) / (p.mu * fn) + spin
        return out, idx >= 0, use

    def _velocities(self, points: np.ndarray):
        """Relative tangential speed (n,) and spin rate (n,) of object vs pad at ``points``."""
        import mujoco

        res = np.zeros(6)
        speeds, spins = np.zeros(self.n), np.zeros(self.n)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self.body,
                                 res, 0)
        w_o, v_o = res[:3].copy(), res[3:].copy()
        c_o = self.data.xipos[self.body]
        for k in range(self.n):
            b = int(self.pad_bodies[k])
            mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, b, res, 0)
            c_b = self.data.xipos[b]
            v = (v_o + np.cross(w_o, points[k] - c_o)) - (res[3:] + np.cross(res[:3],
                                                                              points[k] - c_b))
            n = self.R_plan[k][:, 2]
            speeds[k] = np.linalg.norm(v - (v @ n) * n)
            spins[k] = abs((w_o - res[:3]) @ n)
        return speeds, spins

    def _poses(self):
        d = self.data
        bodies = np.concatenate([[self.body], self.pad_bodies])
        return d.xpos[bodies].copy(), d.xmat[bodies].reshape(-1, 3, 3).copy()

    def run(self, duration: float, wrench=None, ramp: float = 0.0,
            sample_every: int = 5) -> PhaseResult:
        """Step ``duration`` [s] with an extra wrench (6,) on the object, ramped over ``ramp``.

        The wrench [F; T] (hand frame, at the COM) grows linearly over ``ramp`` seconds
        (a quasi-static push, as the stiffness model assumes) and then stays.
        """
        import mujoco

        m, d = self.model, self.data
        dt = float(m.opt.timestep)
        steps = max(int(round(duration / dt)), 1)
        extra = np.zeros(6) if wrench is None else np.asarray(wrench, dtype=float)
        pos0, rot0 = self._poses()
        points = np.array([c.position for c in self.grasp.contacts])
        idx = self._contacts()
        for k, i in enumerate(idx):
            if i >= 0:
                points[k] = d.contact[i].pos
        # contact points in the object's and each pad body's frame at the start
        p_obj = (points - pos0[0]) @ rot0[0]
        p_pad = np.einsum("kji,kj->ki", rot0[1:], points - pos0[1:])
        peak_v, peak_w, peak_c = np.zeros(self.n), np.zeros(self.n), np.zeros(self.n)
        tail = steps - max(steps // 3, 1)
        acc, n_acc = np.zeros((self.n, 4)), 0
        ramp_steps = int(round(ramp / dt)) if ramp > 0 else 0
        for s in range(steps):
            if s <= ramp_steps:
                scale = min((s + 1) / ramp_steps, 1.0) if ramp_steps else 1.0
                d.xfrc_applied[self.body] = self.load + scale * extra
            mujoco.mj_step(m, d)
            if s % sample_every == 0 or s == steps - 1:
                v, w = self._velocities(points)
                peak_v, peak_w = np.maximum(peak_v, v), np.maximum(peak_w, w)
                f_now, _, use = self.forces()
                peak_c = np.maximum(peak_c, use)
                if s >= tail:
                    acc += f_now
                    n_acc += 1
        force, in_contact, _ = self.forces()
        pos1, rot1 = self._poses()
        return phase_result(self.R_plan, (p_obj, p_pad), (pos0, rot0), (pos1, rot1),
                            acc / max(n_acc, 1), peak_c, peak_v, peak_w, in_contact)


__all__ = ["SLIP_TOL", "SPIN_TOL", "PhaseResult", "Simulation"]
