"""Cassie's walking controller: the paper's ID-CLF-QP+ on the 22-DOF compliant model.

Per tick (2 kHz) from the MuJoCo state:

1. Pinocchio gives ``M^-1`` (with armature) and ``H`` (Coriolis, gravity, springs,
   damping), and the kinematics for the contact Jacobians (:meth:`CassieDynamics.compute`).
2. Holonomic constraints ``J_h`` (11 rows in single support, soft costs): the stance line
   foot (force ``fx, fy, fz`` and the moments about the foot's lateral and the vertical
   axes at the sole centre: 5), the stance leg's shin and heel springs held (2: the
   paper's "two terms holding the stance springs", so the QP plans on a rigid stance leg
   while the simulated springs deflect), the achilles-rod closures of both legs (2,
   linear, ``Jdot = 0``; the paper's model has no such rows because its tree closes the
   rod differently), and the swing leg's springs held (2, beyond the paper:
   ``ControllerConfig.hold_swing_springs``, without which the rows are 9). So
   ``X = [qdd (22), u (10), lambda (11)]``: 43 variables, the paper's 39 plus the two
   closures and the two swing springs.
3. The nine outputs (``outputs.py``, left-stance form; a right-stance state is mirrored)
   and their desired values from the gait library, with Raibert-style foot placement
   added to the swing leg angle and swing hip roll.
4. The RES-CLF from ``Q = diag(Q_pos, Q_vel)`` (the paper's 12 tuned entries and fixed
   ones for stance hip yaw, swing hip yaw and swing foot), ``epsilon``; the QP
   (``robots.control.id_clf_qp``) condensed to its 14 bounded variables (``qdd`` through the
   dynamics, the passive toe, the held springs' and the rods' forces in closed form; the
   same optimum as the 43-variable QP) and solved by PIQP's dense solver, kept between
   ticks, without PIQP's Ruiz equilibration (``preconditioner_iter=0``: the condensed,
   shifted QP is scaled well enough; 9 interior-point iterations instead of 11 at the same
   accuracy). With a solver other than ``"piqp"`` the full QP goes through ``qpsolvers``.
5. Hard: dynamics, torque bounds, stance toe torque 0, friction pyramid ``mu = 0.6``
   (``|fx|, |fy| <= mu/sqrt(2) fz``, ``|m_lat| <= l fz``, ``|m_z| <= mu l fz``,
   ``fz >= 0``; ``l = 0.07`` m the half foot). A failed QP keeps the last torque and is
   counted.

After Pinocchio's passes, steps 2-4 and the condensed QP's build are one compiled call
(:func:`robots.cassie.controller_kernels.tick_qp`, on views of the controller's buffers),
where PIQP solves and the outputs are compiled; the first tick of each step (which latches
the post-impact correction) runs the same kernels one by one from Python, and a test holds
the two paths equal bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from gains_core.errors import InvalidConfiguration, InvalidGains
from robots.cassie import constants as C
from robots.cassie.controller_kernels import (
    TickBuffers,
    _desired_outputs,
    _sole_terms,
    filtered_shortening,
    tick_qp,
)
from robots.cassie.dynamics import CassieDynamics, _bias
from robots.cassie.gait_library import Gait, GaitLibrary, clamp
from robots.cassie.model import sole_geometry
from robots.cassie.outputs import N_OUTPUTS, state_output_function, state_output_kernels
from robots.control.bezier import BezierPolynomial
from robots.control.clf import ResClf
from robots.control.id_clf_qp import (
    CondensedIdClfQp,
    IdClfQpInput,
    IdClfQpWeights,
    build_id_clf_qp,
)
from robots.control.qp import DEFAULT_SOLVER, PiqpDense, solve

__all__ = ["ControllerConfig", "CassieController", "PAPER_GAINS", "FIXED_Q", "q_diagonal"]

#: The paper's learned Cassie gains (a1..a12).
PAPER_GAINS = np.array([2400, 1700, 4200, 5600, 1700, 1200, 27, 40, 120, 56, 17, 7], float)
#: Fixed Q entries (position, velocity) of stance hip yaw, swing hip yaw, swing foot.
FIXED_Q = ((1000.0, 10.0), (1000.0, 10.0), (400.0, 6.0))
#: Constraint forces: stance foot (5), stance springs held (2), rod closures (2); the swing
#: springs held add 2 (``ControllerConfig.hold_swing_springs``, ``CassieController.n_lambda``).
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
            remains (0.03 m/s sideways at 0.2 m/s; with the soft-landing gaits and no
            ``ki_x`` a 0.3 m/s command walks at 0.13 m/s); ``max_integral`` clamps the sum
            [m/s]. ``ki_x`` was 0.1 with the hard-landing gaits; with the soft-landing ones
            0.1 wound up (the step speed overshot a 0.3 m/s command by 42 %), 0.05 with
            ``command_blend = 0.3`` follows it (see ``command_blend``).
        max_step_offset: clamp of the sagittal / lateral foot placement offsets [rad].
        max_turn: clamp of the heading correction per step [rad]: the stance hip yaw
            turns the pelvis back to the commanded heading (0) over each step.
        solver: QP solver name.
        min_swing_phase: phase before which a swing-foot touch is not a strike [-].
        correction_phase: post-impact correction: at the start of each step the desired
            outputs are shifted to the actual ones (position and velocity), and the shift
            fades out (cubic Hermite) by this phase [-].
        command_blend: the next gait is interpolated at ``v + b (v_cmd - v)``, ``v`` the
            walked average velocity of the previous step (0: the paper's rule; 0.3 here).
            Chosen with ``ki_x`` on the default schedule (0 -> 0.3 -> 0 m/s) on seeds
            200-203, not those ``benchmarks/cassie_speed_response.py`` reports, from the
            step speeds of the learned gains and the all-low corner under ``lab``: the
            paper's rule with ``ki_x = 0.1`` overshot by 42 % and 60 % and went 0.11-0.12
            m/s backwards after the return to 0; ``b = 0.5, ki_x = 0.05``: 9.5 % and 19 %;
            ``b = 1``: 77 % and 103 % (the gait jumps to the command and the speed rings);
            ``b = 0.3, ki_x = 0.05``: 4-5 % for both, 0.03 m/s backwards, the command
            reached in three steps.
        strike_force: swing-foot normal force that counts as a strike [N].
        swing_extension: a late strike's reach: past phase 1 the swing leg keeps
            lengthening at the gait's touchdown rate plus this much per step time [m]
            (the other outputs hold their touchdown values, rates zero).
        spring_compensation, swing_compensation, spring_compensation_time: beyond the
            paper. The outputs take the legs rigid, but the stance springs shorten the
            stance leg by 10 to 35 mm over a step, so the pelvis rides lower than the gait
            and the swing foot strikes early. The stance springs' measured shortening (the
            rigid length minus the hip-to-foot distance the encoders give), low-passed with
            the time constant [s] and restarted at each strike, raises the desired stance
            leg length by ``spring_compensation`` times it (default 0) and shortens the
            desired swing leg length by ``swing_compensation`` times it (default 1: the
            foot's height over the ground follows the gait, so that the gait's slow final
            descent ends at touchdown instead of the foot meeting the floor where the
            descent begins). With the package library and ``hold_swing_springs`` (``python
            benchmarks/cassie_landing.py --duration 10``, learned gains and the all-low
            corner, three commands) the strikes come at phase 0.96 to 1.00 under ``lab``
            and ``ideal``; without the compensation at 0.87 to 0.94 under ``lab``. With the
            earlier, hard-landing library (0.8 m/s at touchdown only) ``spring_compensation
            = 0.5`` brought the strikes on time but landed harder (1.45 to 1.7 m/s against
            1.2 to 1.5), 1.0 made ``lab`` walks fall or chatter.
        hold_swing_springs: beyond the paper (on by default): the QP also holds the swing
            leg's shin and heel springs (two more free multipliers, as for the stance
            springs), so that it plans the swing leg rigid, as the gait was designed. The
            paper holds the stance springs only; the swing springs then enter the QP
            through their modelled torques, and just after a strike the leg that leaves the
            ground still carries its stance deflection (about 0.05 rad, some 100 N m of
            spring torque) that unloads within a few milliseconds. The QP answers that
            predicted motion of the light spring links with hip and knee torques at their
            bounds (+-195 N m) on both legs. With the soft-landing library the strikes then
            come early (phase 0.82 to 0.95) and every walk chatters under ``ideal`` (motors
            at a bound 9 to 15 % of the time; a controller that believes springs 13 % or
            more softer than the plant's, as ``lab`` does, is spared); held, both presets
            walk and land at 0.55 to 0.75 m/s. With the earlier hard-landing library holding
            them made ``lab`` saturate more (6.9 % against 1.8 %): the two go together.
        qp_interior_shortcut: take the condensed QP's unconstrained minimizer when it is
            feasible (then it is the QP's exact solution) and call the solver only
            otherwise (``CondensedIdClfQp``'s ``interior_shortcut``; PIQP only). Off by
            default; a speed option: in walking about nine ticks in ten are interior.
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
    ki_x: float = 0.05
    ki_y: float = 0.03
    max_integral: float = 1.0
    max_step_offset: tuple[float, float] = (0.25, 0.15)
    max_turn: float = 0.15
    solver: str = DEFAULT_SOLVER
    min_swing_phase: float = 0.5
    strike_force: float = 30.0
    swing_extension: float = 0.0
    correction_phase: float = 0.5
    command_blend: float = 0.3
    spring_compensation: float = 0.0
    spring_compensation_time: float = 0.2
    swing_compensation: float = 1.0
    hold_swing_springs: bool = True
    qp_interior_shortcut: bool = False


class CassieController:
    """ID-CLF-QP+ walking controller (see the module docstring).

    Args:
        gains: the 12 tuned Q entries (the paper's a1..a12).
        library: gait library.
        config: fixed settings.
        dynamics: Pinocchio model (shared if given).

    Attributes:
        qp: the condensed QP (:class:`robots.control.id_clf_qp.CondensedIdClfQp`) when
            ``config.solver`` is ``"piqp"``; None: the full QP through ``qpsolvers``.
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
        self.n_lambda = N_LAMBDA + (2 if self.cfg.hold_swing_springs else 0)
        rows = []
        for i in (0, 1):  # |fx|, |fy| <= k fz
            for s in (1.0, -1.0):
                r = np.zeros(self.n_lambda)
                r[i], r[2] = s, -k
                rows.append(r)
        for i, lim in ((3, ell), (4, mu * ell)):
            for s in (1.0, -1.0):
                r = np.zeros(self.n_lambda)
                r[i], r[2] = s, -lim
                rows.append(r)
        r = np.zeros(self.n_lambda)
        r[2] = -1.0
        rows.append(r)
        self.G_lam = np.array(rows)
        self._init_tick()
        self.reset()

    def _init_tick(self) -> None:
        """Buffers and per-stance constants of the tick."""
        self._stance_sole = None  # the last pass's stance, its sole's Jacobian, placement; v
        p = N_OUTPUTS
        nv, n_motors = self.dyn.model.nv, self.dyn.B.shape[1]
        legs_q = tuple(self.leg_q[leg] for leg in C.LEGS)
        legs_v = tuple(self.leg_v[leg] for leg in C.LEGS)
        # The outputs of a Pinocchio state, one CasADi function per stance, evaluated
        # through its buffer interface into [yaw, 0, y, ydot, Jdot_y v, vec(J_y)].
        # The compiled form of the same functions (robots/cassie/output_kernels.py, the
        # same floating-point operations) when it was generated for this model's joints.
        self._q_in, self._v_in = np.zeros(self.dyn.model.nq), np.zeros(nv)
        self._state_shapes = (self._q_in.shape, self._v_in.shape)
        kernels = state_output_kernels(legs_q, legs_v)
        functions = [state_output_function(st, legs_q, legs_v) for st in (0, 1)]
        # the node series' nominal torques (stance leg first) in the motors' order, per stance
        self._u_ff_nodes = (np.arange(2, 12), np.r_[7:12, 2:7])
        # the tick's arrays, views of one buffer (robots/cassie/controller_kernels.py)
        self._buffers = buf = TickBuffers(
            nv, self.n_lambda, p, n_motors, 17, functions[0].size1_out(0), self._u_ff_nodes
        )
        shared = buf.shared
        shared["damping"][:] = self.dyn.damping
        shared["stiffness"][:] = self.dyn.stiffness
        cfg = self.cfg
        # the foot placement's gains and clamps as _desired_outputs reads them
        shared["placement_gains"][:] = (
            cfg.kp_x, cfg.kd_x, cfg.ki_x, cfg.kp_y, cfg.kd_y, cfg.ki_y, *cfg.max_step_offset,
            cfg.swing_extension,
        )  # fmt: skip
        self._placement_gains = shared["placement_gains"]
        shared["compensation"][:] = (
            cfg.spring_compensation,
            cfg.swing_compensation,
            cfg.spring_compensation_time,
        )
        self._out = []
        for st in (0, 1):
            fn = functions[st]
            bufs, run = fn.buffer()
            res = buf.stance[st]["outputs"]
            bufs.set_arg(0, memoryview(self._q_in))
            bufs.set_arg(1, memoryview(self._v_in))
            bufs.set_res(0, memoryview(res))
            J = res[2 + 3 * p :].reshape(nv, p).T  # (9, 22) view
            self._out.append((fn, bufs, run, res, J, None if kernels is None else kernels[st]))
        # holonomic rows: stance foot (5, from the sole frame), springs (2), closures (2)
        self._J_h, self._Jdv_h = [], []
        for st, leg in enumerate(C.LEGS):
            J = buf.stance[st]["J_h"]
            J[5, self.spring_v[leg][0]] = 1.0
            J[6, self.spring_v[leg][1]] = 1.0
            J[7:N_LAMBDA] = self.dyn.closure
            if self.cfg.hold_swing_springs:
                other = C.LEGS[1 - C.LEGS.index(leg)]
                J[N_LAMBDA, self.spring_v[other][0]] = 1.0
                J[N_LAMBDA + 1, self.spring_v[other][1]] = 1.0
            self._J_h.append(J)
            self._Jdv_h.append(buf.stance[st]["Jdot_h_v"])
        # the stance sole's LOCAL_WORLD_ALIGNED Jacobian (6, nv) and placement (4, 4) of the
        # last pass (written by _sole_terms), and the views it reads
        self._sole_jacobian = shared["sole_jacobian"]
        self._sole_placement = shared["sole_placement"]
        self._sole_placement[:] = np.eye(4)
        self._views_of: pin.Data | None = None
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        # torque bounds with the passive stance toe, per stance
        self._toe = (4, 9)
        self._bounds = []
        for st, toe in enumerate(self._toe):
            lo, hi = buf.stance[st]["u_min"], buf.stance[st]["u_max"]
            lo[:], hi[:] = -self.u_max, self.u_max
            lo[toe] = hi[toe] = 0.0
            self._bounds.append((lo, hi))
        self._ydy = slice(2, 2 + 2 * p)
        m = self.dyn.model
        self._leg_ends = tuple(
            (m.getJointId(f"{leg}_hip_pitch"), m.getJointId(f"{leg}_foot")) for leg in C.LEGS
        )
        self._lam_ref = shared["lam_ref"]
        self._zero_qdd = shared["qdd_ref"]
        # per stance, the QP's input: views of the tick's buffers
        self._inputs = tuple(
            IdClfQpInput(
                M=None,  # type: ignore[arg-type]
                H=shared["h"],
                B=self.dyn.B,
                J_h=self._J_h[st],
                Jdot_h_v=self._Jdv_h[st],
                J_y=self._out[st][4],
                Jdot_y_v=self._out[st][3][2 + 2 * p : 2 + 3 * p],
                ydd_d=buf.stance[st]["ydd_d"],
                eta=buf.stance[st]["eta"],
                u_min=self._bounds[st][0],
                u_max=self._bounds[st][1],
                G_lam=self.G_lam,
                qdd_ref=self._zero_qdd,
                u_ref=buf.stance[st]["u_ref"],
                lam_ref=self._lam_ref,
            )
            for st in (0, 1)
        )
        self._gait_cache: tuple | None = None
        self._corr_curve = None
        if self.cfg.qp_interior_shortcut and self.cfg.solver != PiqpDense.name:
            raise InvalidConfiguration(
                "qp_interior_shortcut works on the condensed QP, which PIQP solves: use "
                f"solver={PiqpDense.name!r} or qp_interior_shortcut=False (got solver="
                f"{self.cfg.solver!r})."
            )
        self.qp = (
            CondensedIdClfQp(
                self.clf,
                self.cfg.weights,
                self.dyn.B,
                self.G_lam,
                self._P_eps,
                PiqpDense(preconditioner_iter=0),
                interior_shortcut=self.cfg.qp_interior_shortcut,
            )
            if self.cfg.solver == PiqpDense.name
            else None
        )
        # one compiled call from Pinocchio's passes to the condensed QP (compute) where the
        # outputs are compiled; compute also needs the condensed QP (self.qp), checked
        # per tick
        self._fused = kernels is not None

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
        self.offset = self._buffers.shared["offset"]  # overwritten by each tick
        self.offset[:] = 0.0
        self.turn = 0.0
        self.heading = 0.0
        self.integral = np.zeros(2)
        self.correction = None  # (dy, dydot) at the start of the step
        # the filtered stance-spring shortening (NaN: none yet), its time, its stance
        self._buffers.shared["shortening"][:] = (np.nan, t, stance)
        if self.qp is not None:
            self.qp.reset()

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
    def _evaluate_outputs(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Evaluate the outputs at ``(q, v)``: ``[yaw, 0, y, ydot, Jdot_y v, vec(J_y)]``
        (a view of the stance's buffer, overwritten by the next call)."""
        _, _, run, res, _, kernel = self._out[self.stance]
        if kernel is None:
            self._q_in[:] = q
            self._v_in[:] = v
            run()
        elif (q.shape, v.shape) == self._state_shapes:
            kernel(q, v, res)
        else:  # the compiled kernel does not check bounds
            raise InvalidConfiguration(
                f"Cassie's outputs need q {self._state_shapes[0]} and v "
                f"{self._state_shapes[1]}, got {q.shape} and {v.shape}."
            )
        return res

    def outputs(self, q: np.ndarray, v: np.ndarray):
        """Actual outputs ``y (9)``, ``ydot (9)``, ``J_y (9, 22)``, ``Jdot_y v (9)``, yaw."""
        res = self._evaluate_outputs(q, v).copy()
        p = N_OUTPUTS
        J = res[2 + 3 * p :].reshape(self.dyn.model.nv, p).T
        return res[2 : 2 + p], res[2 + p : 2 + 2 * p], J, res[2 + 2 * p : 2 + 3 * p], res[0]

    # ------------------------------------------------------------------ tick
    def _gait_tables(self):
        """Per-gait constants, rebuilt when :attr:`gait` changes: the Bézier curves as one
        polynomial ``[y_d, ydot_d, yddot_d]`` (27,) of the clamped phase (time rates), and
        the node series ``[pelvis velocity (2), u (10), f (5)]`` stacked (N + 1, 17) with
        their differences (N, 17)."""
        g = self.gait
        cache = self._gait_cache
        if cache is None or cache[0] is not g:
            T = g.step_time
            curve = BezierPolynomial(g.alpha, scale=(1.0 / T, 1.0 / T**2))
            nodes = np.hstack([g.pelvis_velocity, g.u, g.f])
            cache = self._gait_cache = (g, curve, nodes, np.diff(nodes, axis=0))
            self._corr_curve = None
        return cache

    def _correction_polynomial(self) -> np.ndarray:
        """The post-impact correction as a cubic in ``sg = tau / correction_phase``:
        coefficients (27, 4) of ``[y_d, ydot_d, yddot_d]`` over ``sg**0 .. sg**3``.

        ``y += e h0 + L edot h1`` (cubic Hermite bases, ``L`` the correction's duration
        [s]), with the bases' time derivatives for the rates.
        """
        e, ed = self.correction
        L = self.cfg.correction_phase * self.gait.step_time
        basis = np.array(
            [
                [[1.0, 0.0, -3.0, 2.0], [0.0, 1.0, -2.0, 1.0]],  # h0, h1
                [[0.0, -6.0 / L, 6.0 / L, 0.0], [1.0 / L, -4.0 / L, 3.0 / L, 0.0]],
                [[-6.0 / L**2, 12.0 / L**2, 0.0, 0.0], [-4.0 / L**2, 6.0 / L**2, 0.0, 0.0]],
            ]
        )
        ev = np.vstack([e, ed * L])  # (2, 9)
        return np.concatenate([ev.T.dot(basis[k]) for k in range(3)])  # (27, 4)

    def _latch_correction(self, e: np.ndarray, ed: np.ndarray) -> None:
        """Fix the step's post-impact correction ``(e, edot)`` (9,) each; while
        ``tau < correction_phase <= 1`` it is part of the desired polynomial (in ``s = tau``,
        ``sg**k = s**k / correction_phase**k``)."""
        self.correction = (e, ed)
        K = self._correction_polynomial()
        sb = self.cfg.correction_phase
        self._corr_curve = self._gait_tables()[1].plus(K * sb ** -np.arange(4.0))

    def _desired(
        self,
        tau: float,
        v_head: tuple[float, float],
        nodes: np.ndarray | None,
        corrected: bool,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``([y_d, ydot_d, yddot_d] (27,), nodes)`` with foot placement (and the
        post-impact correction when ``corrected``); sets :attr:`offset`. ``nodes``: the
        gait's node series at ``tau``, or None to interpolate them in the
        same compiled call."""
        _, curve, table, steps = self._gait_tables()
        sb = self.cfg.correction_phase
        active = corrected and self.correction is not None and tau < sb
        merged = active and tau <= 1.0
        if nodes is None:
            nodes = self._buffers.shared["nodes"]
            interpolate = True
        else:
            interpolate = False
        offset = self._buffers.shared["offset"]
        Y = _desired_outputs(
            (self._corr_curve if merged else curve).coefficients, tau, self.gait.step_time,
            1.0 if self.stance == 0 else -1.0, v_head[0], v_head[1], table, steps, nodes,
            interpolate, self.command, self.v_prev_step, self.integral, self.turn,
            self._placement_gains, offset,
        )  # fmt: skip
        self.offset = offset
        if active and not merged:  # a correction longer than the step, past tau = 1
            Y += self._correction_polynomial().dot((tau / sb) ** np.arange(4.0))
        return Y, nodes

    def desired(self, tau: float, v_pelvis: np.ndarray):
        """Desired outputs with foot placement: ``y_d, ydot_d, yddot_d`` (9,) each.

        ``v_pelvis``: pelvis velocity in the heading frame (2,) [m/s].
        """
        v_head = (float(v_pelvis[0]), float(v_pelvis[1]))
        Y, _ = self._desired(tau, v_head, None, corrected=False)
        p = N_OUTPUTS
        return Y[:p], Y[p : 2 * p], Y[2 * p :]

    def _sole_views(self) -> tuple[tuple[np.ndarray, ...], ...]:
        """Per leg, the arguments of :func:`_sole_terms` that view ``dyn.data`` (its joint
        Jacobians; the sole's joint's placement, velocity and gravity-free acceleration),
        then the sole's constants; rebuilt when ``dyn.data`` is a new object."""
        d = self.dyn.data
        if self._views_of is not d:
            m = self.dyn.model
            views = []
            for leg in C.LEGS:
                frame = m.frames[self.sole_frame[leg]]
                j = frame.parentJoint
                columns = np.zeros(m.nv)
                for k in m.supports[j]:
                    columns[m.joints[k].idx_v : m.joints[k].idx_v + m.joints[k].nv] = 1.0
                placement = frame.placement
                constants = np.concatenate(
                    [columns, placement.translation, placement.rotation.ravel(), m.gravity.linear]
                )
                views.append(
                    (
                        d.J,
                        d.oMi[j].rotation,
                        d.oMi[j].translation,
                        d.v[j].vector,
                        d.a_gf[j].vector,
                        constants,
                    )  # fmt: skip
                )
            self._views, self._views_of = tuple(views), d
            self._pinocchio_views = (d.nle, d.Minv)  # (the binding leaves Minv symmetric)
            self._leg_ends_views = tuple(
                (d.oMi[hp].translation, d.oMi[ft].translation) for hp, ft in self._leg_ends
            )
        return self._views

    def _leg_end_views(self) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        """Per leg, views of the hip-pitch and foot joints' world positions in ``dyn.data``
        (rebuilt with :meth:`_sole_views`)."""
        self._sole_views()
        return self._leg_ends_views

    def _holonomic_terms(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``J_h`` (9, 22) and ``Jdot_h v`` (9,) from the kinematics at ``(q, v)`` already
        in ``data`` (buffers of the stance, overwritten by the next call): the stance sole's
        rows from one compiled call (:func:`_sole_terms`) on views of Pinocchio's arrays."""
        st = self.stance
        J, Jdv = self._J_h[st], self._Jdv_h[st]
        J6, H = self._sole_jacobian, self._sole_placement
        _sole_terms(*self._sole_views()[st], J6, H, J, Jdv)
        self._stance_sole = (st, J6, H, v)
        return J, Jdv

    def holonomic(self, q: np.ndarray, v: np.ndarray):
        """Holonomic Jacobian ``(n_lambda, 22)`` and ``Jdot v`` ``(n_lambda,)``.

        Rows: stance foot (5), stance shin and heel springs held (2), achilles-rod
        closures of both legs (2), and with ``hold_swing_springs`` the swing leg's shin
        and heel springs held (2 more, ``(11, 22)``).
        """
        m, d = self.dyn.model, self.dyn.data
        pin.forwardKinematics(m, d, q, v, np.zeros(m.nv))  # placements, velocities
        pin.nonLinearEffects(m, d, q, v)  # the gravity-free accelerations, as dyn.compute
        pin.computeJointJacobians(m, d)
        J, Jdv = self._holonomic_terms(v)
        return J.copy(), Jdv.copy()

    @property
    def stance_sole(self) -> tuple[np.ndarray, np.ndarray]:
        """The stance sole centre at the state of the last :meth:`compute` or
        :meth:`holonomic`: its LOCAL_WORLD_ALIGNED Jacobian ``(6, 22)`` and its placement
        ``(4, 4)`` (homogeneous, world frame), the arrays the tick computed (no copies)."""
        if self._stance_sole is None:
            raise InvalidConfiguration("stance_sole reads the last compute(...): call it first.")
        return self._stance_sole[1], self._stance_sole[2]

    def sole_kinematics(self, legs: tuple[int, ...], out: np.ndarray) -> None:
        """The sole centres at the state of the last :meth:`compute` or :meth:`holonomic`
        (its Pinocchio pass, shared with a state estimator; valid until the next pass, even
        after a stance switch): ``out[leg] = (LOCAL_WORLD_ALIGNED linear velocity [m/s],
        world position [m])`` for each leg index in ``legs``; ``out`` is ``(2, 6)``."""
        if self._stance_sole is None:
            raise InvalidConfiguration(
                "sole_kinematics reads the last compute(...): call it first."
            )
        m, d = self.dyn.model, self.dyn.data
        for leg in legs:
            if leg == self._stance_sole[0]:  # that pass's Jacobian and placement
                _, J6, H, v = self._stance_sole
                np.dot(J6[:3], v, out=out[leg, :3])
                out[leg, 3:] = H[:3, 3]
            else:
                fid = self.sole_frame[C.LEGS[leg]]
                out[leg, 3:] = pin.updateFramePlacement(m, d, fid).translation
                out[leg, :3] = pin.getFrameVelocity(m, d, fid, self._lwa).linear

    def _stance_shortening(self, t: float, rigid_length: float) -> float:
        """How much the stance leg's springs shorten it [m], low-passed over
        ``spring_compensation_time``: the rigid leg length of the outputs (springs at rest)
        minus the hip-pitch-to-foot distance of the last Pinocchio pass (springs as the
        encoders read them). The filter restarts at each stance switch."""
        hip, foot = self._leg_end_views()[self.stance]
        return filtered_shortening(
            rigid_length, hip, foot, t, self.stance, self.cfg.spring_compensation_time,
            self._buffers.shared["shortening"],
        )  # fmt: skip

    def qp_input(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        v_world_xy: np.ndarray,
        tau: float | None = None,
    ) -> tuple[IdClfQpInput, np.ndarray]:
        """The ID-CLF-QP+'s input at one tick and ``M^-1`` (22, 22) (``inp.M`` is None).

        ``tau``: the step phase at ``t`` when the caller has it (:meth:`phase`).
        At the step's first call the post-impact correction is fixed. The arrays are
        buffers, overwritten by the next call.
        """
        if tau is None:
            tau = self.phase(t)
        st = self.stance
        self.dyn.run_passes(q, v)
        nle, M_inv = self._sole_views_and_pinocchio()
        H = self._buffers.shared["h"]
        _bias(nle, self._buffers.shared["damping"], self._buffers.shared["stiffness"], q, v, H)
        self._holonomic_terms(v)
        out = self._evaluate_outputs(q, v)
        p = N_OUTPUTS
        yaw = out.item(0)
        c, s = math.cos(yaw), math.sin(yaw)
        vx, vy = float(v_world_xy[0]), float(v_world_xy[1])
        v_head = (c * vx + s * vy, -s * vx + c * vy)
        Y, nodes = self._desired(tau, v_head, None, corrected=True)  # nodes: (17,) at tau
        ydy = out[self._ydy]
        k, ks = self.cfg.spring_compensation, self.cfg.swing_compensation
        if k or ks:
            shortening = self._stance_shortening(t, ydy.item(2))
            Y[2] += k * shortening
            Y[3] -= ks * shortening
        if self.correction is None:
            e = np.clip(ydy[:p] - Y[:p], -0.3, 0.3)
            ed = np.clip(ydy[p:] - Y[p : 2 * p], -3.0, 3.0)
            self._latch_correction(e, ed)
            Y, _ = self._desired(tau, v_head, nodes, corrected=True)
            if k or ks:
                Y[2] += k * shortening
                Y[3] -= ks * shortening
        # nominal torques of the gait, stance leg first -> actual legs; nominal foot force
        inp = self._inputs[st]  # the stance's buffers, written here
        np.take(nodes, self._u_ff_nodes[st], out=inp.u_ref)
        self._lam_ref[2] = nodes.item(14) + nodes.item(16)
        inp.M = None  # type: ignore[assignment]
        inp.H = H
        inp.ydd_d[:] = Y[2 * p :]
        np.subtract(ydy, Y[: 2 * p], out=inp.eta)
        return inp, M_inv

    def _sole_views_and_pinocchio(self) -> tuple[np.ndarray, np.ndarray]:
        """Views of Pinocchio's ``nle`` (nv,) and ``M^-1`` (nv, nv) in ``dyn.data``
        (rebuilt with :meth:`_sole_views`)."""
        self._sole_views()
        return self._pinocchio_views

    def _fused_qp(self, t: float, q: np.ndarray, v: np.ndarray, v_world_xy, tau: float):
        """:meth:`qp_input` and the condensed QP's build in one compiled call
        (:func:`robots.cassie.controller_kernels.tick_qp`); None (nothing computed) where
        it does not apply: a step's first tick (the post-impact correction is latched in
        Python), a correction longer than the step past phase 1."""
        sb = self.cfg.correction_phase
        if self.correction is None or (1.0 < tau < sb):
            return None
        _, curve, table, steps = self._gait_tables()
        st = self.stance
        self.dyn.run_passes(q, v)  # (refuses a state of the wrong shape)
        views = self._sole_views()[st]
        nle, M_inv = self._pinocchio_views
        hip, foot = self._leg_ends_views[st]
        fixed = (self._toe[st],)
        lay, qp_args = self.qp.kernel_arguments(fixed)  # type: ignore[union-attr]
        coeffs = (self._corr_curve if tau < sb else curve).coefficients
        V, vdot_const = tick_qp(
            st, q, v, nle, M_inv, *views, hip, foot, coeffs, table, steps, tau,
            self.gait.step_time, t, float(v_world_xy[0]), float(v_world_xy[1]), self.turn,
            self.command, self.v_prev_step, self.integral, self._buffers.floats,
            self._buffers.ints, *qp_args,
        )  # fmt: skip
        self._stance_sole = (st, self._sole_jacobian, self._sole_placement, v)
        inp = self._inputs[st]
        inp.H = self._buffers.shared["h"]
        return inp, self.qp.built(lay, inp.u_min, V, vdot_const)  # type: ignore[union-attr]

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, v_world_xy: np.ndarray):
        """One control tick in Pinocchio coordinates; returns torques and diagnostics.

        Returns:
            ``(u (10,), info)``; ``info`` has ``y, dy`` (errors), ``V``, ``Vdot``, ``ok``,
            ``u_ff`` (nominal torques), ``tau``, ``qp_time`` (the solver call [s]),
            ``lam``, ``qp`` (the QP solved: a :class:`robots.control.id_clf_qp.CondensedQp`,
            or an ``IdClfQp`` for a solver other than PIQP) and ``x`` (the solution
            ``[qdd, u, lambda]`` (43,; 41 without the swing springs held), None when the
            QP failed). The arrays of ``info`` but ``x`` are buffers, overwritten by the
            next tick.
        """
        tau = self.phase(t)
        qp_fused = self._fused and self.qp is not None
        fused = self._fused_qp(t, q, v, v_world_xy, tau) if qp_fused else None
        if fused is not None:
            inp, qp = fused
            res, x = self.qp.solve(qp)  # type: ignore[union-attr]
        elif self.qp is not None:
            inp, M_inv = self.qp_input(t, q, v, v_world_xy, tau)
            qp = self.qp.build(inp, M_inv, fixed=(self._toe[self.stance],))
            res, x = self.qp.solve(qp)
        else:  # another solver: the full QP through qpsolvers
            inp, _ = self.qp_input(t, q, v, v_world_xy, tau)
            inp.M, inp.H = self.dyn.mass_and_bias(q, v)
            qp = build_id_clf_qp(inp, self.clf, self.cfg.weights, P_eps=self._P_eps)
            res = solve(qp.problem, self.cfg.solver)
            x = res.x
        if res.found:
            u, lam = x[22:32], x[32:]  # (x = [qdd, u, lambda])
            self.u_last = u
            vdot = qp.vdot(x)
        else:
            self.qp_failures += 1
            u, lam, vdot = self.u_last, np.full(self.n_lambda, np.nan), np.nan
        eta = inp.eta
        p = N_OUTPUTS
        info = {
            "y": eta[:p],
            "dy": eta[p:],
            "V": qp.V,
            "Vdot": vdot,
            "ok": res.found,
            "u_ff": inp.u_ref,
            "tau": tau,
            "qp_time": res.solve_time,
            "lam": lam,
            "qp": qp,
            "x": x,
        }
        return u, info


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
