"""Cassie's walking controller: the paper's ID-CLF-QP+ on the 22-DOF compliant model.

Per tick (2 kHz) from the MuJoCo state:

1. Pinocchio gives ``M`` (with armature) and ``H`` (Coriolis, gravity, springs, damping).
2. Holonomic constraints ``J_h`` (9 rows in single support, soft costs): the stance line
   foot (force ``fx, fy, fz`` and the moments about the foot's lateral and the vertical
   axes at the sole centre: 5), the stance leg's shin and heel springs held (2: the
   paper's "two terms holding the stance springs", so the QP plans on a rigid stance leg
   while the simulated springs deflect), and the achilles-rod closures of both legs (2,
   linear, ``Jdot = 0``; the paper's model has no such rows because its tree closes the
   rod differently). So ``X = [qdd (22), u (10), lambda (9)]``: 41 variables, the paper's
   39 plus the two closures.
3. The nine outputs (``outputs.py``, left-stance form; a right-stance state is mirrored)
   and their desired values from the gait library, with Raibert-style foot placement
   added to the swing leg angle and swing hip roll.
4. The RES-CLF from ``Q = diag(Q_pos, Q_vel)`` (the paper's 12 tuned entries and fixed
   ones for stance hip yaw, swing hip yaw and swing foot), ``epsilon``; the QP
   (``robots.control.id_clf_qp``) solved by PIQP through ``robots.control.qp``.
5. Hard: dynamics, torque bounds, stance toe torque 0, friction pyramid ``mu = 0.6``
   (``|fx|, |fy| <= mu/sqrt(2) fz``, ``|m_lat| <= l fz``, ``|m_z| <= mu l fz``,
   ``fz >= 0``; ``l = 0.07`` m the half foot). A failed QP keeps the last torque and is
   counted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from gains_gym.errors import InvalidGains
from robots.cassie import constants as C
from robots.cassie.dynamics import CassieDynamics
from robots.cassie.gait_library import Gait, GaitLibrary, clamp
from robots.cassie.model import sole_geometry
from robots.cassie.outputs import N_OUTPUTS, output_functions
from robots.control.clf import ResClf
from robots.control.id_clf_qp import (
    IdClfQpInput,
    IdClfQpWeights,
    build_id_clf_qp,
    split_solution,
)
from robots.control.qp import DEFAULT_SOLVER, solve

__all__ = ["ControllerConfig", "CassieController", "PAPER_GAINS", "FIXED_Q", "q_diagonal"]

#: The paper's learned Cassie gains (a1..a12).
PAPER_GAINS = np.array([2400, 1700, 4200, 5600, 1700, 1200, 27, 40, 120, 56, 17, 7], float)
#: Fixed Q entries (position, velocity) of stance hip yaw, swing hip yaw, swing foot.
FIXED_Q = ((1000.0, 10.0), (1000.0, 10.0), (400.0, 6.0))
#: Constraint forces: stance foot (5), stance springs held (2), rod closures (2).
N_LAMBDA = 9


def q_diagonal(gains: np.ndarray) -> np.ndarray:
    """The 18 Q entries (9 positions, 9 velocities) from the 12 tuned gains."""
    g = np.asarray(gains, dtype=float)
    if g.shape != (12,) or not np.all(np.isfinite(g)) or np.any(g <= 0):
        raise InvalidGains(f"Cassie needs 12 positive finite gains, got {g!r}.")
    pos = np.concatenate([g[:6], [f[0] for f in FIXED_Q]])
    vel = np.concatenate([g[6:], [f[1] for f in FIXED_Q]])
    return np.concatenate([pos, vel])


@dataclass(frozen=True)
class ControllerConfig:
    """Fixed (not tuned) controller settings.

    Attributes:
        epsilon: RES-CLF convergence parameter [s].
        weights: QP cost weights: the published holonomic (1), output (1.4) and
            V-dot (1.4) weights; the regularization toward the gait's nominal ``qdd``,
            ``u``, ``lambda`` is weaker than the published (0.001, 0.01, 1), which in this
            model's units pinned the torques and forces to the rigid gait's nominal ones and
            made Cassie fall within 1.5 s; (1e-4, 1e-4, 1e-6) walks.
        kp_x, kd_x, kp_y, kd_y: foot placement gains [rad / (m/s)]: ``kp`` on the
            previous step's average velocity error to the command, ``kd`` on the
            instantaneous velocity error to the gait's nominal one. The published sagittal
            ``kp_x = 0.09, kd_x = 0.18`` let the speed decay step by step, a larger
            ``kp_x`` alone (0.3) made a growing 8-step oscillation; ``kp_x = 0.15``,
            ``kd_x = 0.45`` holds it. Lateral: the published ``kp_y = 0.085`` left a slow
            (8 to 10 step) growing oscillation of the lateral speed; ``kp_y = 0.15``,
            ``kd_y = 0.3`` damps it.
        ki_x, ki_y: integral of the step-average velocity error (per step) [rad/(m/s)]:
            the gait follows the walked velocity, so without it a steady speed error
            remains (0.03 m/s sideways at 0.2 m/s); ``max_integral`` clamps the sum [m/s].
        max_step_offset: clamp of the sagittal / lateral foot placement offsets [rad].
        max_turn: clamp of the heading correction per step [rad]: the stance hip yaw
            turns the pelvis back to the commanded heading (0) over each step.
        solver: QP solver name.
        min_swing_phase: phase before which a swing-foot touch is not a strike [-].
        correction_phase: post-impact correction: at the start of each step the desired
            outputs are shifted to the actual ones (position and velocity), and the shift
            fades out (cubic Hermite) by this phase [-].
        command_blend: the next gait is interpolated at ``v + b (v_cmd - v)``, ``v`` the
            walked average velocity of the previous step (0: the paper's rule).
        strike_force: swing-foot normal force that counts as a strike [N].
    """

    epsilon: float = 0.1
    weights: IdClfQpWeights = field(
        default_factory=lambda: IdClfQpWeights(
            holonomic=1.0, output=1.4, vdot=1.4, qdd=1e-4, u=1e-4, lam=1e-6
        )
    )
    kp_x: float = 0.15
    kd_x: float = 0.45
    kp_y: float = 0.15
    kd_y: float = 0.3
    ki_x: float = 0.1
    ki_y: float = 0.03
    max_integral: float = 1.0
    max_step_offset: tuple[float, float] = (0.25, 0.15)
    max_turn: float = 0.15
    solver: str = DEFAULT_SOLVER
    min_swing_phase: float = 0.5
    strike_force: float = 30.0
    swing_extension: float = 0.3
    correction_phase: float = 0.5
    command_blend: float = 0.0


class CassieController:
    """ID-CLF-QP+ walking controller (see the module docstring).

    Args:
        gains: the 12 tuned Q entries (the paper's a1..a12).
        library: gait library.
        config: fixed settings.
        dynamics: Pinocchio model (shared if given).
    """

    def __init__(
        self,
        gains: np.ndarray,
        library: GaitLibrary,
        config: ControllerConfig | None = None,
        dynamics: CassieDynamics | None = None,
    ):
        self.cfg = config or ControllerConfig()
        self.clf = ResClf.from_gains(q_diagonal(gains), self.cfg.epsilon)
        self._P_eps = self.clf.P_eps
        self.lib = library
        self.dyn = dynamics or CassieDynamics()
        self.out_fn = output_functions()["all"]
        # low-overhead evaluation of the outputs through CasADi's buffer interface
        self._z = np.zeros(12)
        self._zd = np.zeros(12)
        self._y = np.zeros(N_OUTPUTS)
        self._Jz = np.zeros(N_OUTPUTS * 12)
        self._jd = np.zeros(N_OUTPUTS)
        self._out_buf, self._out_eval = self.out_fn.buffer()
        for i, a in enumerate((self._z, self._zd)):
            self._out_buf.set_arg(i, memoryview(a))
        for i, a in enumerate((self._y, self._Jz, self._jd)):
            self._out_buf.set_res(i, memoryview(a))
        m = self.dyn.model
        sole = sole_geometry()
        R_sole = np.column_stack(
            [sole["forward"], [0.0, 1.0, 0.0], np.cross(sole["forward"], [0.0, 1.0, 0.0])]
        )
        self.sole_frame = {}
        for leg in C.LEGS:
            fid = self.dyn.frame_id(f"{leg}_foot")
            fr = m.frames[fid]
            name = f"{leg}_sole"
            if not m.existFrame(name):
                m.addFrame(
                    pin.Frame(
                        name,
                        fr.parentJoint,
                        fid,
                        pin.SE3(R_sole, sole["centre"]),
                        pin.FrameType.OP_FRAME,
                    )
                )
            self.sole_frame[leg] = m.getFrameId(name)
        self.dyn.data = m.createData()
        self.leg_q = {
            leg: np.array([self.dyn.q_index(leg, j) for j in C.MOTOR_JOINTS]) for leg in C.LEGS
        }
        self.leg_v = {
            leg: np.array([self.dyn.v_index(leg, j) for j in C.MOTOR_JOINTS]) for leg in C.LEGS
        }
        self.spring_v = {
            leg: (self.dyn.v_index(leg, "shin"), self.dyn.v_index(leg, "heel_spring"))
            for leg in C.LEGS
        }
        self.u_max = np.array([C.JOINT_TORQUE_LIMIT[j] for _ in C.LEGS for j in C.MOTOR_JOINTS])
        mu, ell = C.CONTROL_FRICTION, C.FOOT_HALF_LENGTH
        k = mu / np.sqrt(2.0)
        rows = []
        for i in (0, 1):  # |fx|, |fy| <= k fz
            for s in (1.0, -1.0):
                r = np.zeros(N_LAMBDA)
                r[i], r[2] = s, -k
                rows.append(r)
        for i, lim in ((3, ell), (4, mu * ell)):
            for s in (1.0, -1.0):
                r = np.zeros(N_LAMBDA)
                r[i], r[2] = s, -lim
                rows.append(r)
        r = np.zeros(N_LAMBDA)
        r[2] = -1.0
        rows.append(r)
        self.G_lam = np.array(rows)
        self.reset()

    # ------------------------------------------------------------------ episode state
    def reset(self, stance: int = 0, t: float = 0.0, velocity=(0.0, 0.0)) -> None:
        """Start a step with ``stance`` (0 left, 1 right) at time ``t``."""
        self.stance = stance
        self.t_step = t
        self.v_prev_step = np.asarray(velocity, dtype=float)
        self.command = np.asarray(velocity, dtype=float)
        self.gait = self._gait_for(self.v_prev_step)
        self.u_last = np.zeros(10)
        self.qp_failures = 0
        self.step_start_xy = None
        self.offset = np.zeros(2)
        self.turn = 0.0
        self.heading = 0.0
        self.integral = np.zeros(2)
        self.correction = None  # (dy, dydot) at the start of the step

    def _gait_for(self, v: np.ndarray) -> Gait:
        s = 1.0 if self.stance == 0 else -1.0
        return self.lib.gait(float(v[0]), s * float(v[1]))

    def switch_stance(self, t: float, pelvis_xy: np.ndarray, yaw: float) -> None:
        """Foot strike: the swing leg becomes the stance leg; pick the next gait."""
        if self.step_start_xy is not None and t > self.t_step:
            d = pelvis_xy - self.step_start_xy
            c, s = np.cos(yaw), np.sin(yaw)
            self.v_prev_step = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]]) / (
                t - self.t_step
            )
            lim = self.cfg.max_integral
            self.integral = np.clip(self.integral + self.v_prev_step - self.command, -lim, lim)
        self.step_start_xy = np.array(pelvis_xy, dtype=float)
        self.stance = 1 - self.stance
        s = 1.0 if self.stance == 0 else -1.0
        err = float(np.arctan2(np.sin(yaw - self.heading), np.cos(yaw - self.heading)))
        self.turn = clamp(s * err, -self.cfg.max_turn, self.cfg.max_turn)
        self.t_step = t
        b = self.cfg.command_blend
        self.gait = self._gait_for(self.v_prev_step + b * (self.command - self.v_prev_step))
        self.correction = None

    def phase(self, t: float) -> float:
        """``tau = (t - t_step) / T`` clamped to [0, 1.25]."""
        return clamp((t - self.t_step) / self.gait.step_time, 0.0, 1.25)

    # ------------------------------------------------------------------ outputs
    def _reduced(self, q: np.ndarray, v: np.ndarray):
        """``z, zdot, A, Adot v`` of the left-stance-form output coordinates."""
        x, y, zq, w = q[3:7]
        R = pin.Quaternion(w, x, y, zq).toRotationMatrix()
        pitch = float(np.arcsin(clamp(-R[2, 0], -1.0, 1.0)))
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
        rates, rates_dot, Einv = euler_rates(pitch, roll, v[3:6])
        s = 1.0 if self.stance == 0 else -1.0
        st, sw = (C.LEGS[0], C.LEGS[1]) if self.stance == 0 else (C.LEGS[1], C.LEGS[0])
        z = np.concatenate([[s * roll, pitch], q[self.leg_q[st]], q[self.leg_q[sw]]])
        A = np.zeros((12, 22))
        A[0, 3:6] = s * Einv[2]
        A[1, 3:6] = Einv[1]
        A[np.arange(2, 7), self.leg_v[st]] = 1.0
        A[np.arange(7, 12), self.leg_v[sw]] = 1.0
        Adv = np.zeros(12)
        Adv[0] = s * rates_dot[2]
        Adv[1] = rates_dot[1]
        return z, A @ v, A, Adv, yaw

    def outputs(self, q: np.ndarray, v: np.ndarray):
        """Actual outputs ``y (9)``, ``ydot (9)``, ``J_y (9, 22)``, ``Jdot_y v (9)``, yaw."""
        z, zd, A, Adv, yaw = self._reduced(q, v)
        self._z[:] = z
        self._zd[:] = zd
        self._out_eval()
        y, jd = self._y.copy(), self._jd.copy()
        Jz = self._Jz.reshape(N_OUTPUTS, 12, order="F")
        J = Jz @ A
        return y, J @ v, J, Jz @ Adv + jd, yaw

    # ------------------------------------------------------------------ tick
    def desired(self, tau: float, v_pelvis: np.ndarray):
        """Desired outputs with foot placement: ``y_d, ydot_d, yddot_d`` (9,) each."""
        g = self.gait
        y, dy, ddy = g.desired(tau)
        y, dy, ddy = y.copy(), dy.copy(), ddy.copy()
        s = 1.0 if self.stance == 0 else -1.0
        v_nom = g.at_nodes(g.pelvis_velocity, tau)
        err_prev = self.v_prev_step - self.command
        err_now = np.array([v_pelvis[0] - v_nom[0], s * v_pelvis[1] - v_nom[1]])
        cfg = self.cfg
        dx = cfg.kp_x * err_prev[0] + cfg.kd_x * err_now[0] + cfg.ki_x * self.integral[0]
        dyl = s * (cfg.kp_y * err_prev[1] + cfg.ki_y * self.integral[1]) + cfg.kd_y * err_now[1]
        self.offset = np.array(
            [
                clamp(-dx, -cfg.max_step_offset[0], cfg.max_step_offset[0]),
                clamp(-dyl, -cfg.max_step_offset[1], cfg.max_step_offset[1]),
            ]
        )
        # blend the offsets in over the step (smoothstep), derivatives from the blend only
        T = g.step_time
        ts = clamp(tau, 0.0, 1.0)
        b = 3 * ts**2 - 2 * ts**3
        db = (6 * ts - 6 * ts**2) / T
        ddb = (6 - 12 * ts) / T**2
        for idx, off in ((4, self.offset[0]), (5, self.offset[1]), (6, self.turn)):
            y[idx] += b * off
            dy[idx] += db * off
            ddy[idx] += ddb * off
        if tau > 1.0:  # late strike: keep reaching for the ground
            y[3] += cfg.swing_extension * (tau - 1.0)
            dy[3] += cfg.swing_extension / T
            dy[:3] = 0.0
            ddy[:] = 0.0
        return y, dy, ddy

    def _corrected(self, tau: float, y_d, dy_d, ddy_d):
        """Add the fading post-impact correction to the desired outputs."""
        sb = self.cfg.correction_phase
        if self.correction is None or tau >= sb:
            return y_d, dy_d, ddy_d
        T = self.gait.step_time
        L = sb * T  # correction duration [s]
        sg = tau / sb
        h0, h1 = 1 - 3 * sg**2 + 2 * sg**3, sg - 2 * sg**2 + sg**3
        d_h0, d_h1 = (-6 * sg + 6 * sg**2) / L, (1 - 4 * sg + 3 * sg**2) / L
        dd_h0, dd_h1 = (-6 + 12 * sg) / L**2, (-4 + 6 * sg) / L**2
        e, ed = self.correction
        return (
            y_d + e * h0 + ed * L * h1,
            dy_d + e * d_h0 + ed * L * d_h1,
            ddy_d + e * dd_h0 + ed * L * dd_h1,
        )

    def holonomic(self, q: np.ndarray, v: np.ndarray):
        """Holonomic Jacobian ``(9, 22)`` and ``Jdot v`` ``(9,)``.

        Rows: stance foot (5), stance shin and heel springs held (2), achilles-rod
        closures of both legs (2).
        """
        m, d = self.dyn.model, self.dyn.data
        leg = C.LEGS[self.stance]
        fid = self.sole_frame[leg]
        pin.forwardKinematics(m, d, q, v, np.zeros(m.nv))
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacement(m, d, fid)
        J6 = pin.getFrameJacobian(m, d, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        acc = pin.getFrameClassicalAcceleration(m, d, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        R = d.oMf[fid].rotation
        lat = R[:, 1]
        J = np.zeros((N_LAMBDA, m.nv))
        Jdv = np.zeros(N_LAMBDA)
        J[:3] = J6[:3]
        J[3] = lat @ J6[3:]
        J[4] = J6[5]
        Jdv[:3] = acc.linear
        Jdv[3] = lat @ acc.angular
        Jdv[4] = acc.angular[2]
        J[5, self.spring_v[leg][0]] = 1.0
        J[6, self.spring_v[leg][1]] = 1.0
        J[7:] = self.dyn.closure
        return J, Jdv

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, v_world_xy: np.ndarray):
        """One control tick in Pinocchio coordinates; returns torques and diagnostics.

        Returns:
            ``(u (10,), info)``; ``info`` has ``y, dy`` (errors), ``V``, ``Vdot``, ``ok``,
            ``u_ff`` (nominal torques), ``tau``, ``qp_time``, ``lam``.
        """
        tau = self.phase(t)
        M, H = self.dyn.mass_and_bias(q, v)
        J_h, Jdv_h = self.holonomic(q, v)
        y, dy, J_y, Jdv_y, yaw = self.outputs(q, v)
        c, s = np.cos(yaw), np.sin(yaw)
        v_head = np.array(
            [c * v_world_xy[0] + s * v_world_xy[1], -s * v_world_xy[0] + c * v_world_xy[1]]
        )
        y_d, dy_d, ddy_d = self.desired(tau, v_head)
        if self.correction is None:
            self.correction = (np.clip(y - y_d, -0.3, 0.3), np.clip(dy - dy_d, -3.0, 3.0))
        y_d, dy_d, ddy_d = self._corrected(tau, y_d, dy_d, ddy_d)
        eta = np.concatenate([y - y_d, dy - dy_d])
        # nominal torques of the gait, stance leg first -> actual legs
        u_ff_gait = self.gait.at_nodes(self.gait.u, tau)
        u_ff = u_ff_gait if self.stance == 0 else np.concatenate([u_ff_gait[5:], u_ff_gait[:5]])
        f_nom = self.gait.at_nodes(self.gait.f, tau)
        lam_ref = np.zeros(N_LAMBDA)
        lam_ref[2] = f_nom[2] + f_nom[4]
        u_min, u_max = -self.u_max.copy(), self.u_max.copy()
        toe = 5 * self.stance + 4
        u_min[toe] = u_max[toe] = 0.0  # passive stance ankle
        inp = IdClfQpInput(
            M=M,
            H=H,
            B=self.dyn.B,
            J_h=J_h,
            Jdot_h_v=Jdv_h,
            J_y=J_y,
            Jdot_y_v=Jdv_y,
            ydd_d=ddy_d,
            eta=eta,
            u_min=u_min,
            u_max=u_max,
            G_lam=self.G_lam,
            qdd_ref=np.zeros(22),
            u_ref=u_ff,
            lam_ref=lam_ref,
        )
        qp = build_id_clf_qp(inp, self.clf, self.cfg.weights, P_eps=self._P_eps)
        res = solve(qp.problem, self.cfg.solver)
        if res.found:
            qdd, u, lam = split_solution(qp, res.x)
            self.u_last = u
            vdot = qp.vdot(res.x)
        else:
            self.qp_failures += 1
            u, lam, vdot = self.u_last, np.full(N_LAMBDA, np.nan), np.nan
        info = {
            "y": eta[:N_OUTPUTS],
            "dy": eta[N_OUTPUTS:],
            "V": qp.V,
            "Vdot": vdot,
            "ok": res.found,
            "u_ff": u_ff,
            "tau": tau,
            "qp_time": res.solve_time,
            "lam": lam,
            "qp": qp,
            "x": res.x,
        }
        return np.asarray(u, dtype=float), info


def euler_rates(pitch: float, roll: float, w: np.ndarray):
    """ZYX Euler rates from the body angular velocity ``w`` (3,).

    Returns ``(rates, rates_dot, Einv)``: ``rates = [yaw, pitch, roll]_dot = Einv w``,
    ``rates_dot = d/dt(Einv) w`` (the part of the Euler accelerations that does not
    depend on ``w_dot``), and ``Einv`` (3, 3).
    """
    sp, cp = np.sin(pitch), np.cos(pitch)
    sr, cr = np.sin(roll), np.cos(roll)
    tp = sp / cp
    Einv = np.array([[0.0, sr / cp, cr / cp], [0.0, cr, -sr], [1.0, sr * tp, cr * tp]])
    rates = Einv @ w
    pd, rd = rates[1], rates[2]
    sec2 = 1.0 / cp**2
    dE_dp = np.array(
        [[0.0, sr * tp / cp, cr * tp / cp], [0.0, 0.0, 0.0], [0.0, sr * sec2, cr * sec2]]
    )
    dE_dr = np.array([[0.0, cr / cp, -sr / cp], [0.0, -sr, -cr], [0.0, cr * tp, -sr * tp]])
    return rates, (dE_dp * pd + dE_dr * rd) @ w, Einv
