"""Cassie's floating-base state estimator: IMU + leg kinematics -> the pelvis state.

On the robot the controller does not see the pelvis's pose and velocity; it sees the IMU
(``robots.cassie.imu``) and the joint encoders, and an estimator rebuilds the rest. This
one is a contact-aided Kalman filter with fixed (steady-state) gains, in the spirit of
the leg-odometry/IMU fusion of Bloesch et al., *State Estimation for Legged Robots:
Consistent Fusion of Leg Kinematics and IMU* (RSS 2012) and of the contact-aided
invariant EKF run on Cassie by Hartley et al., *Contact-Aided Invariant Extended Kalman
Filtering for Robot State Estimation* (IJRR 2020):

* **process** (each tick, from the IMU): the orientation integrates the bias-corrected
  gyro (quaternion exponential); the velocity of the IMU point in the pelvis frame
  integrates the accelerometer, ``vdot = f - b_a + R' g - w x v`` (``R' g`` gravity seen
  from the pelvis); the position integrates ``R v``.
* **measurement** (each tick): the stance foot does not move (the gait schedule's stance
  leg; the controller holds it as a contact), so the pelvis moves as the leg's joints
  say: ``v_imu = -(J_leg qdot_leg + w x (p_foot - r_imu))`` in the pelvis frame, with the
  sole centre ``p_foot`` and its Jacobian from Pinocchio (base at the identity).
* **correction** (fixed gains): the velocity innovation corrects the velocity, the tilt
  (roll and pitch, through gravity: a tilt error of ``d`` makes the integrated velocity
  drift by ``g d`` per second), the gyro bias about the two horizontal pelvis axes and the
  accelerometer's vertical bias. The gains are the steady-state Kalman gains
  (``scipy.linalg.solve_discrete_are``) of the error dynamics linearized about standing
  upright, three decoupled channels (forward: velocity x, pitch, gyro bias y; lateral:
  velocity y, roll, gyro bias x; vertical: velocity z, accelerometer bias z), computed
  once from :class:`EstimatorConfig`.
* **yaw** is not observable from gravity or from a stationary foot: it integrates the
  gyro and drifts with the gyro's bias and noise, never corrected. That drift, and the
  position's, is the "wandering" of the estimated world frame that an operator recenters.
* **position**: integrated velocity, pulled toward the stance foot's anchor: when a foot
  starts serving as the contact, its estimated world position is frozen, and while it
  serves the pelvis position relaxes toward ``anchor - R p_foot`` with a time constant.
  The position error is frozen into the next anchor at every step, so the position drifts
  step by step (as the foot positions of Hartley et al.'s filter do).
* **touchdown**: the schedule's stance switch comes at the swing foot's strike, but the
  new stance foot may still slide or sink for a few tens of milliseconds while the old one
  is still planted (in this project's MuJoCo walk both, for about 25 ms). For a window
  after the switch the filter takes, per tick, the foot whose kinematic velocity agrees
  best with the IMU-only velocity since the switch, and skips the leg correction when
  neither is within a gate. (Comparing with the filter's own estimate instead locks onto
  the old foot as it lifts off.) Without it the velocity error RMS on the recorded walk
  is several times larger.

Timing: call :meth:`FloatingBaseEstimator.update` once per control tick with the IMU
sample of that tick; the MuJoCo sensors the project records come from the previous physics
step, i.e. they are the acceleration that carried the state from the previous tick to
this one, which is what the velocity propagation integrates.

``update`` is :meth:`~FloatingBaseEstimator.predict` (the process step), a Pinocchio pass
of the legs, then :meth:`~FloatingBaseEstimator.correct` (the measurement step). In the
control loop (``robots.cassie.simulate``) the filter runs in its prediction form instead
(the "prediction estimator" of Franklin, Powell & Workman, *Digital Control of Dynamic
Systems*, against their "current estimator"): the controller acts on the a priori estimate (this
tick's IMU, the legs' kinematics up to the last tick), and the measurement step reads the
stance sole from the controller's own Pinocchio pass at that estimate, folded into the
next tick's ``predict``. So one pass per tick serves the controller and the filter; the
corrected estimate is the same as ``update``'s to round-off (a test compares them), the
controller only sees it one tick later (the velocity gain is 1.4 % of the innovation
per tick).

The default gains (:class:`EstimatorConfig`, 2 kHz) give closed-loop time constants of
37 ms for the velocity, 1.1 s for the tilt, 2.8 s for the tilt-axis gyro bias and 3 s for
the vertical accelerometer bias: within a step the tilt follows the gyro and the velocity
the accelerometer, and the leg kinematics correct them slowly, which keeps the feet's
impact and roll motions out of roll and pitch (a faster tilt loop follows them; a slower
one recovers from an initial tilt error in many seconds instead of about one).

Assumptions (guesses): the stance foot's sole centre is fixed for the stance phase after
the touchdown window (no slip, no heel-toe roll); the noise settings are tuned on the
project's simulated walking (``benchmarks/cassie_estimator.py``), not on hardware logs.
In that simulation the stance foot sinks a few millimetres into MuJoCo's soft contact as
the weight comes on it, which the leg kinematics read as the pelvis going down: the
estimated height drifts by about -4 mm per step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import pinocchio as pin
import scipy.linalg

from gains_core.errors import InvalidConfiguration
from robots.cassie import constants as C
from robots.cassie.dynamics import CassieDynamics
from robots.cassie.model import IMU_POSITION, sole_geometry

__all__ = ["EstimatorConfig", "FloatingBaseEstimator", "steady_state_gains"]

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

# Layout of the filter's state vector (FloatingBaseEstimator._s): orientation (w, x, y, z);
# IMU-point velocity in the pelvis frame; pelvis position in the world; gyro bias (x, y);
# vertical accelerometer bias; the IMU-only reference velocity after a touchdown; this
# tick's bias-corrected angular velocity; w x r_imu; the world-frame horizontal velocity;
# each foot's anchor (world) and whether it is set.
_QUAT, _VEL, _POS, _BG, _BAZ, _REF, _W, _WXR, _VXY, _ANCHOR, _ANCHORED = (
    0, 4, 7, 10, 12, 13, 16, 19, 22, 24, 30,
)  # fmt: skip
_STATE_SIZE = 32
# Layout of the kernels' constants (FloatingBaseEstimator._c): the eight gains (forward
# v, tilt, bias; lateral v, tilt, bias; vertical v, bias); dt [s]; gravity [m/s^2]; the
# touchdown gate squared [m^2/s^2]; the anchor relaxation per tick [-]; the IMU's position.
_C_DT, _C_G, _C_GATE2, _C_ALPHA, _C_R = 8, 9, 10, 11, 12
_C_SIZE = 15
# Layout of the estimator's int buffer (FloatingBaseEstimator._ints): the model's nq and
# nv, then the flags the folded predict reads: the stance leg (-1 before the first
# predict), whether the touchdown window is open, whether the touchdown reference runs.
_I_STANCE, _I_IN_WINDOW, _I_WITH_REF = 2, 3, 4
_SHAPE_3 = (3,)


@dataclass(frozen=True)
class EstimatorConfig:
    """Noise settings of the estimator, from which its fixed gains are computed.

    The process noises are continuous-time densities of the filter's model, not the IMU's
    datasheet values: they also cover what the model leaves out (IMU samples held between
    outputs, the linearization about upright, the stance foot not being perfectly still).
    Only their ratios to ``leg_velocity_noise`` set the gains. The defaults are tuning
    choices (guesses checked in simulation, not identified on hardware): chosen on
    recorded 3 to 10 s walks (in place, 0.3 and 0.6 m/s forward, 0.2 m/s sideways) with
    the ideal IMU, the VN-100, and stand-in quantized, filtered joint measurements, for
    low roll / pitch and velocity errors with a tilt time constant near 1 s (see the
    module docstring). Lower ``accel_noise`` trusts the accelerometer longer (smoother
    velocity, slower to correct), higher ``gyro_noise`` corrects the tilt faster.

    Attributes:
        accel_noise: velocity process noise [m/s^2/sqrt(Hz)].
        gyro_noise: tilt process noise [rad/s/sqrt(Hz)].
        gyro_bias_walk: gyro bias random walk of the two tilt axes [rad/s/sqrt(s)].
        accel_bias_walk: vertical accelerometer bias random walk [m/s^2/sqrt(s)].
        leg_velocity_noise: standard deviation of the leg-kinematics velocity per tick,
            horizontal and vertical [m/s] (joint velocity noise times the leg's lever arm,
            stance foot motion: about 0.02 m/s RMS in the MuJoCo walk).
        position_time_constant: relaxation of the position toward the stance foot's
            anchor [s]; ``None``: position by integration only.
        touchdown_window: time after a stance switch during which the previous stance
            foot may serve instead of the new one, whichever agrees better with the
            IMU-propagated velocity [s]; 0: always the scheduled stance foot.
        touchdown_gate: in that window, a foot whose kinematic velocity differs from the
            IMU-only velocity since touchdown by more than this is taken to be moving [m/s];
            with neither foot within it the tick has no leg correction.
        gravity: gravity [m/s^2].
    """

    accel_noise: float = 0.03
    gyro_noise: float = 3e-3
    gyro_bias_walk: float = 1e-3
    accel_bias_walk: float = 1e-2
    leg_velocity_noise: tuple[float, float] = (0.05, 0.05)
    position_time_constant: float | None = 0.05
    touchdown_window: float = 0.1
    touchdown_gate: float = 0.1
    gravity: float = C.GRAVITY

    def __post_init__(self) -> None:
        for name in ("accel_noise", "gyro_noise", "gyro_bias_walk", "accel_bias_walk", "gravity"):
            x = getattr(self, name)
            if not isinstance(x, (int, float)) or not math.isfinite(x) or x <= 0:
                raise InvalidConfiguration(
                    f"EstimatorConfig.{name} must be a positive finite number, got {x!r}."
                )
        lv = self.leg_velocity_noise
        if (
            not isinstance(lv, tuple)
            or len(lv) != 2
            or not all(isinstance(x, (int, float)) and math.isfinite(x) and x > 0 for x in lv)
        ):
            raise InvalidConfiguration(
                "EstimatorConfig.leg_velocity_noise must be a (horizontal, vertical) pair of "
                f"positive numbers [m/s], got {lv!r}."
            )
        tw = self.touchdown_window
        if not isinstance(tw, (int, float)) or not math.isfinite(tw) or tw < 0:
            raise InvalidConfiguration(
                f"EstimatorConfig.touchdown_window must be >= 0 [s], got {tw!r}."
            )
        tg = self.touchdown_gate
        if not isinstance(tg, (int, float)) or not math.isfinite(tg) or tg <= 0:
            raise InvalidConfiguration(
                f"EstimatorConfig.touchdown_gate must be positive [m/s], got {tg!r}."
            )
        tc = self.position_time_constant
        if tc is not None and (
            not isinstance(tc, (int, float)) or not math.isfinite(tc) or tc <= 0
        ):
            raise InvalidConfiguration(
                f"EstimatorConfig.position_time_constant must be positive [s] or None, got {tc!r}."
            )


def _kalman_gain(F: np.ndarray, Q: np.ndarray, H: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Steady-state Kalman gain of ``x+ = F x + w (Q)``, ``z = H x + e (R)``."""
    P = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)  # a priori covariance
    S = H @ P @ H.T + R
    return np.linalg.solve(S, H @ P).T


def steady_state_gains(config: EstimatorConfig, dt: float) -> dict[str, np.ndarray]:
    """The fixed gains per channel: ``forward (3,)``, ``lateral (3,)``, ``vertical (2,)``.

    Error states (truth minus estimate): forward ``[v_x, pitch, gyro bias y]``, lateral
    ``[v_y, roll, gyro bias x]``, vertical ``[v_z, accelerometer bias z]``; each gain maps
    the velocity innovation [m/s] of its axis to the corrections.
    """
    g = config.gravity
    sh, sv = config.leg_velocity_noise
    q_tilt = [config.accel_noise**2 * dt, config.gyro_noise**2 * dt, config.gyro_bias_walk**2 * dt]
    H3 = np.array([[1.0, 0.0, 0.0]])
    out = {}
    # small tilt d (pelvis frame): gravity seen by the pelvis changes by (g d_y, -g d_x, 0)
    for name, sign in (("forward", 1.0), ("lateral", -1.0)):
        F = np.array([[1.0, sign * g * dt, 0.0], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]])
        out[name] = _kalman_gain(F, np.diag(q_tilt), H3, np.array([[sh**2]])).ravel()
    F = np.array([[1.0, -dt], [0.0, 1.0]])
    Q = np.diag([config.accel_noise**2 * dt, config.accel_bias_walk**2 * dt])
    out["vertical"] = _kalman_gain(F, Q, np.array([[1.0, 0.0]]), np.array([[sv**2]])).ravel()
    return out


def _as_vector(x, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise InvalidConfiguration(f"{name} must have shape ({n},), got shape {a.shape}.")
    if not np.all(np.isfinite(a)):
        raise InvalidConfiguration(f"{name} must be finite, got {a!r}.")
    return a


class FloatingBaseEstimator:
    """The pelvis state from the IMU and the joints, one :meth:`update` per control tick.

    Args:
        config: noise settings (default :class:`EstimatorConfig`).
        dt: control period [s] (2 kHz: 0.5 ms).
        dynamics: Pinocchio model to copy (default: a new ``CassieDynamics``); the
            estimator adds its sole frames to its own copy.

    Call :meth:`reset` with the true initial state (as after the home routine), then
    :meth:`update` every tick with that tick's IMU sample and joint measurements; or, to
    share a controller's Pinocchio pass, :meth:`predict` every tick and :meth:`correct`
    (or the next ``predict``) with the soles' kinematics at the predicted state.
    """

    def __init__(
        self,
        config: EstimatorConfig | None = None,
        dt: float = C.TIMESTEP,
        dynamics: CassieDynamics | None = None,
    ):
        self.config = config or EstimatorConfig()
        if not isinstance(self.config, EstimatorConfig):
            raise InvalidConfiguration(
                f"config must be an EstimatorConfig, got {type(self.config).__name__}."
            )
        if not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0:
            raise InvalidConfiguration(f"dt must be a positive period [s], got {dt!r}.")
        self.dt = float(dt)
        self.gains = steady_state_gains(self.config, self.dt)
        kf, kl, kv = self.gains["forward"], self.gains["lateral"], self.gains["vertical"]
        tc = self.config.position_time_constant
        self._window_ticks = int(round(self.config.touchdown_window / self.dt))
        self._r = np.array(IMU_POSITION, dtype=float)
        # the kernels' constants (layout: the gains, then _C_DT, _C_G, ...)
        constants = [
            *kf, *kl, *kv, self.dt, float(self.config.gravity),
            float(self.config.touchdown_gate) ** 2,
            0.0 if tc is None else 1.0 - math.exp(-self.dt / tc), *self._r,
        ]  # fmt: skip
        base = (dynamics or CassieDynamics()).model
        m = pin.Model(base)
        sole = sole_geometry()
        self._sole = []
        for leg in C.LEGS:
            parent = m.getFrameId(f"{leg}_foot", pin.FrameType.BODY)
            fr = m.frames[parent]
            self._sole.append(
                m.addFrame(
                    pin.Frame(
                        f"{leg}_sole_estimator",
                        fr.parentJoint,
                        parent,
                        pin.SE3(np.eye(3), sole["centre"]),
                        pin.FrameType.OP_FRAME,
                    )
                )
            )
        self.model = m
        self.data = m.createData()
        # the kernels' arrays as views of one float and one int buffer (_estimator_views):
        # the filter's state (layout: _QUAT, _VEL, ...), the constants (layout: the gains,
        # then _C_DT, _C_G, ...), the correction's scratch, the legs' kinematics input
        # (base at the identity: kinematics in the pelvis frame), the estimate
        self._floats = np.zeros(_STATE_SIZE + _C_SIZE + 12 + 2 * (m.nq + m.nv))
        self._ints = np.array([m.nq, m.nv, -1, 0, 0], dtype=np.int64)
        (self._s, self._c, self._scratch, self._qp, self._vp, self._q,
         self._v) = _estimator_views(self._floats, self._ints)  # fmt: skip
        self._c[:] = constants
        self._qp[:] = pin.neutral(m)
        self._buffers = (self._floats, self._ints)
        self._latest = (self._q, self._v, self._s[_VXY : _VXY + 2])
        self._feet = np.zeros((2, 6))  # per leg: sole velocity, sole position (pelvis frame)
        self._n = m.nv - 6
        self._joint_shape, self._jacobian_shape = (self._n,), (6, m.nv)
        self._no_jacobian, self._no_placement = np.zeros((6, m.nv)), np.zeros((4, 4))
        self._ready = False
        self._pending = False  # predict called, correct not yet
        self._in_window = self._with_ref = False
        #: The legs whose soles :meth:`correct` reads this tick: the stance leg, and the
        #: previous one in the touchdown window.
        self.legs: tuple[int, ...] = ()

    # ------------------------------------------------------------------ episode
    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Start from a known state: Pinocchio ``q (23,)``, ``v (22,)``.

        The biases start at 0 (the estimator does not know the IMU's).
        """
        q = _as_vector(q, self.model.nq, "q")
        v = _as_vector(v, self.model.nv, "v")
        x, y, z, w = q[3:7]
        n = math.sqrt(x * x + y * y + z * z + w * w)
        if n < 1e-6:
            raise InvalidConfiguration("q[3:7] must be a unit quaternion (x, y, z, w).")
        s = self._s
        s[:] = 0.0  # biases, reference, anchors: none yet
        s[_QUAT : _QUAT + 4] = (w / n, x / n, y / n, z / n)
        wx, wy, wz = (float(a) for a in v[3:6])
        rx, ry, rz = self._r.tolist()
        s[_VEL : _VEL + 3] = (
            float(v[0]) + wy * rz - wz * ry,
            float(v[1]) + wz * rx - wx * rz,
            float(v[2]) + wx * ry - wy * rx,
        )
        s[_POS : _POS + 3] = q[:3]
        self._stance = -1
        self._window = 0
        self._pending = False
        self._in_window = self._with_ref = False
        self.legs = ()
        self._ints[_I_STANCE : _I_WITH_REF + 1] = (-1, 0, 0)
        self._q[:] = q
        self._v[:] = v
        R = self.rotation()
        s[_VXY : _VXY + 2] = R[:2] @ v[:3]
        self._ready = True

    # ------------------------------------------------------------------ tick
    def update(
        self,
        gyro: np.ndarray,
        accel: np.ndarray,
        q_joints: np.ndarray,
        v_joints: np.ndarray,
        stance: int,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One tick on its own: :meth:`predict`, the legs' kinematics from the estimator's
        own Pinocchio pass, :meth:`correct`. Arguments as :meth:`predict`.

        Returns:
            the corrected (a posteriori) ``q (23,)``, ``v (22,)``, as :meth:`predict`'s.
        """
        self.predict(gyro, accel, q_joints, v_joints, stance)
        # leg kinematics (base at the identity): the soles relative to the pelvis
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, self._qp, self._vp)
        feet = self._feet
        for leg in self.legs:
            feet[leg, :3] = pin.getFrameVelocity(m, d, self._sole[leg], LWA).linear
            feet[leg, 3:] = pin.updateFramePlacement(m, d, self._sole[leg]).translation
        _correct(
            self._s, self._c, feet, False, self._no_jacobian, self._no_placement, False,
            self._stance, self._in_window, self._q, self._v, self._scratch,
        )  # fmt: skip
        self._pending = False
        return self._q.copy(), self._v.copy()

    def predict(
        self,
        gyro: np.ndarray,
        accel: np.ndarray,
        q_joints: np.ndarray,
        v_joints: np.ndarray,
        stance: int,
        soles: np.ndarray | None = None,
        stance_jacobian: np.ndarray | None = None,
        stance_placement: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The IMU step of one tick: the state propagated to this tick (a priori).

        Args:
            gyro: angular velocity in the IMU (pelvis) frame (3,) [rad/s].
            accel: specific force in the IMU frame (3,) [m/s^2] (+9.81 up when still).
            q_joints: joint positions ``q[7:]`` (16,) [rad].
            v_joints: joint velocities ``v[6:]`` (16,) [rad/s].
            stance: the stance leg, 0 left or 1 right (its foot is on the ground).
            soles, stance_jacobian, stance_placement: the last tick's :meth:`correct`,
                folded into this call (its arguments; the same result as calling it
                first, in one compiled call); required when the last predict has not been
                corrected yet, refused otherwise.

        Returns:
            ``q (23,)``, ``v (22,)`` as ``CassieController.compute`` reads them: position
            [m], quaternion ``(x, y, z, w)``, joints; pelvis linear velocity in the pelvis
            frame [m/s], angular velocity in the pelvis frame [rad/s], joint velocities.

        Then :meth:`correct` with the kinematics of the soles in :attr:`legs` at exactly
        this state (the controller's Pinocchio pass of this tick), or the next predict
        with them, or :meth:`update` instead of predict and correct.
        """
        if not self._ready:
            raise InvalidConfiguration("Call FloatingBaseEstimator.reset(q, v) first.")
        if (soles is not None) != self._pending:
            raise InvalidConfiguration(
                "FloatingBaseEstimator.predict takes the last tick's correction (soles, "
                "stance_jacobian, stance_placement) exactly when that predict was not "
                "corrected yet: call correct(...) after each predict, or pass its "
                "arguments to the next predict."
            )
        if (
            gyro.shape != _SHAPE_3
            or accel.shape != _SHAPE_3
            or q_joints.shape != self._joint_shape
            or v_joints.shape != self._joint_shape
            or stance not in (0, 1)
        ):
            n = self._n
            raise InvalidConfiguration(
                f"predict needs gyro (3,), accel (3,), q_joints ({n},), v_joints ({n},) and "
                f"stance 0 or 1; got {gyro.shape}, {accel.shape}, {q_joints.shape}, "
                f"{v_joints.shape}, {stance!r}."
            )
        if soles is None:
            _predict(
                self._s, self._c, gyro, accel, self._window > 0, q_joints, v_joints, self._qp,
                self._vp, self._q, self._v,
            )  # fmt: skip
        else:
            jac, place, from_jacobian = self._correction(soles, stance_jacobian, stance_placement)
            _folded_predict(
                self._floats, self._ints, soles, jac, place, from_jacobian, gyro, accel,
                q_joints, v_joints,
            )  # fmt: skip
        self.advance(stance)
        return self._q.copy(), self._v.copy()

    def fold_buffers(self) -> tuple[np.ndarray, np.ndarray]:
        """The estimator's float and int buffers, the first arguments of the compiled
        folded predict (:func:`_folded_predict`: the last tick's correction, then this
        tick's IMU step), for a caller that compiles its own tick around it and passes the
        correction's soles ``(2, 6)``, stance Jacobian ``(6, nv)`` and placement ``(4, 4)``
        (the shapes :meth:`predict` checks) after them. Call :meth:`advance` after the
        kernel."""
        if not self._ready or not self._pending:
            raise InvalidConfiguration(
                "fold_buffers folds the last predict's correction: call reset(q, v) and "
                "predict(...) first."
            )
        return self._buffers

    def advance(self, stance: int) -> None:
        """After a predict's kernel: the stance leg of this tick (0 or 1; a touchdown gives
        the new stance foot a new anchor and opens the touchdown window)."""
        if stance not in (0, 1):
            raise InvalidConfiguration(f"stance must be 0 or 1, got {stance!r}.")
        s, ints = self._s, self._ints  # ints: what the next folded predict reads
        if stance != self._stance:  # touchdown: the new stance foot gets a new anchor
            self._stance = stance
            ints[_I_STANCE] = stance
            s[_ANCHORED + stance] = 0.0
            self._window = self._window_ticks
            s[_REF : _REF + 3] = s[_VEL : _VEL + 3]
        in_window = self._window > 0
        if in_window:
            self._window -= 1
            self.legs = (stance, 1 - stance)
        else:
            self.legs = (stance,)
        if in_window != self._in_window:  # (an element write costs about 0.05 us)
            self._in_window = in_window
            ints[_I_IN_WINDOW] = in_window
        with_ref = self._window > 0
        if with_ref != self._with_ref:
            self._with_ref = with_ref
            ints[_I_WITH_REF] = with_ref
        self._pending = True

    def correct(
        self,
        soles: np.ndarray,
        stance_jacobian: np.ndarray | None = None,
        stance_placement: np.ndarray | None = None,
    ) -> None:
        """The leg step of the tick :meth:`predict` began, from the soles' kinematics at the
        state :meth:`predict` returned.

        Args:
            soles: ``(2, 6)``; ``soles[leg]`` = (LOCAL_WORLD_ALIGNED linear velocity [m/s],
                world position [m]) of the sole centre for each leg in :attr:`legs` (other
                rows are not read).
            stance_jacobian, stance_placement: instead of the stance leg's row, the stance
                sole centre's LOCAL_WORLD_ALIGNED Jacobian ``(6, 22)`` (its linear rows
                first) and placement ``(4, 4)`` at that state (the controller's own arrays;
                the velocity is the Jacobian times the predicted ``v``).
        """
        if not self._pending:
            raise InvalidConfiguration("Call FloatingBaseEstimator.predict(...) first.")
        jac, place, from_jacobian = self._correction(soles, stance_jacobian, stance_placement)
        _correct(
            self._s, self._c, soles, True, jac, place, from_jacobian, self._stance,
            self._in_window, self._q, self._v, self._scratch,
        )  # fmt: skip
        self._pending = False

    def _correction(self, soles, jac, place):
        """The kernels' ``(jac, place, from_jacobian)`` of a correction's arguments (stand-ins
        when the stance sole comes as a row); the wrong shapes refused."""
        if (jac is None) != (place is None) or (
            jac is not None and (jac.shape != self._jacobian_shape or place.shape != (4, 4))
        ):
            raise InvalidConfiguration(
                f"the correction needs both or neither of stance_jacobian (6, {self._n + 6}) "
                f"and stance_placement (4, 4); got {None if jac is None else jac.shape}, "
                f"{None if place is None else place.shape}."
            )
        if soles.shape != (2, 6):
            raise InvalidConfiguration(
                f"the correction needs the soles' kinematics of shape (2, 6), got {soles.shape}."
            )
        if jac is None:
            return self._no_jacobian, self._no_placement, False
        return jac, place, True

    # ------------------------------------------------------------------ read-outs
    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """The latest estimate ``q (23,)``, ``v (22,)`` (copies): a priori after
        :meth:`predict`, corrected after :meth:`correct` or :meth:`update`."""
        return self._q.copy(), self._v.copy()

    @property
    def quaternion(self) -> np.ndarray:
        """Pelvis orientation ``(x, y, z, w)`` (4,)."""
        w, x, y, z = self._s[_QUAT : _QUAT + 4].tolist()
        return np.array([x, y, z, w])

    def rotation(self) -> np.ndarray:
        """Pelvis -> world rotation (3, 3)."""
        w, x, y, z = self._s[_QUAT : _QUAT + 4].tolist()
        return pin.Quaternion(w, x, y, z).toRotationMatrix()

    def yaw(self) -> float:
        """Estimated pelvis yaw (ZYX) [rad]; it drifts with the gyro bias."""
        w, x, y, z = self._s[_QUAT : _QUAT + 4].tolist()
        return math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))

    def velocity_world_xy(self) -> np.ndarray:
        """World-frame horizontal pelvis velocity (2,) [m/s] (for foot placement)."""
        return self._s[_VXY : _VXY + 2].copy()

    def latest_views(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The latest estimate as views of the estimator's buffers, which the next
        predict, correct or update overwrites: ``q (23,)``, ``v (22,)`` (as
        :meth:`estimate`) and the world-frame horizontal pelvis velocity (2,) [m/s] (as
        :meth:`velocity_world_xy`), for a tick loop that reads them before the next
        step; copies cost about 0.1 us each."""
        return self._latest

    @property
    def gyro_bias(self) -> np.ndarray:
        """Estimated gyro bias (3,) [rad/s] (the yaw axis is not estimated: 0)."""
        return np.array([self._s[_BG], self._s[_BG + 1], 0.0])

    @property
    def accel_bias(self) -> np.ndarray:
        """Estimated accelerometer bias (3,) [m/s^2] (vertical only)."""
        return np.array([0.0, 0.0, self._s[_BAZ]])


@numba.njit(cache=True)
def _quaternion_step(qw, qx, qy, qz, px, py, pz):  # pragma: no cover - compiled
    """``q (x) exp(p / 2)`` normalized, for the unit quaternion ``(w, x, y, z)`` and the
    rotation vector ``p`` (pelvis frame) [rad]."""
    ang = math.sqrt(px * px + py * py + pz * pz)
    if ang > 1e-12:
        sh = math.sin(0.5 * ang) / ang
        cw = math.cos(0.5 * ang)
    else:
        sh, cw = 0.5, 1.0
    dx, dy, dz = sh * px, sh * py, sh * pz
    nw = qw * cw - qx * dx - qy * dy - qz * dz
    nx = qw * dx + qx * cw + qy * dz - qz * dy
    ny = qw * dy - qx * dz + qy * cw + qz * dx
    nz = qw * dz + qx * dy - qy * dx + qz * cw
    n = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    return nw * n, nx * n, ny * n, nz * n


@numba.njit(cache=True)
def _rotation(qw, qx, qy, qz):  # pragma: no cover - compiled
    """The rotation matrix (pelvis -> world) of a unit quaternion, row by row."""
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    return (
        1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy),
        2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx),
        2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy),
    )  # fmt: skip


@numba.njit(cache=True)
def _write_base(s, q_out, v_out):  # pragma: no cover - compiled
    """The pelvis's world xy velocity into ``s``; the floating base in Pinocchio's
    coordinates into ``q_out[:7]``, ``v_out[:6]`` (the joints are :func:`_predict`'s)."""
    qw, qx, qy, qz = s[_QUAT], s[_QUAT + 1], s[_QUAT + 2], s[_QUAT + 3]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(qw, qx, qy, qz)
    ox, oy, oz = s[_VEL] - s[_WXR], s[_VEL + 1] - s[_WXR + 1], s[_VEL + 2] - s[_WXR + 2]
    s[_VXY] = r00 * ox + r01 * oy + r02 * oz
    s[_VXY + 1] = r10 * ox + r11 * oy + r12 * oz
    q_out[0], q_out[1], q_out[2] = s[_POS], s[_POS + 1], s[_POS + 2]
    q_out[3], q_out[4], q_out[5], q_out[6] = qx, qy, qz, qw
    v_out[0], v_out[1], v_out[2] = ox, oy, oz
    v_out[3], v_out[4], v_out[5] = s[_W], s[_W + 1], s[_W + 2]


@numba.njit(cache=True)
def _predict(
    s, c, gyro, accel, with_ref, q_joints, v_joints, q_kin, v_kin, q_out, v_out
):  # pragma: no cover - compiled
    """The IMU step of :meth:`FloatingBaseEstimator.predict`, in place on the state ``s``:
    the bias-corrected rate; the velocity of the IMU point (and the touchdown reference
    when ``with_ref``) integrated from the accelerometer with gravity from last tick's
    attitude, ``w x r``; the attitude from the rate; the position from the pelvis origin's
    velocity. Writes the a priori state into ``q_out``, ``v_out`` and the legs' kinematics
    input (base at the identity) into ``q_kin``, ``v_kin``; ``c``: the constants."""
    dt, G = c[_C_DT], c[_C_G]
    g0, g1, g2 = gyro[0], gyro[1], gyro[2]
    a0, a1, a2 = accel[0], accel[1], accel[2]
    wx, wy, wz = g0 - s[_BG], g1 - s[_BG + 1], g2
    qw, qx, qy, qz = s[_QUAT], s[_QUAT + 1], s[_QUAT + 2], s[_QUAT + 3]
    vx, vy, vz = s[_VEL], s[_VEL + 1], s[_VEL + 2]
    baz = s[_BAZ]
    gx = -G * 2.0 * (qx * qz - qw * qy)
    gy = -G * 2.0 * (qy * qz + qw * qx)
    gz = -G * (1.0 - 2.0 * (qx * qx + qy * qy))
    vx, vy, vz = (
        vx + dt * (a0 + gx - (wy * vz - wz * vy)),
        vy + dt * (a1 + gy - (wz * vx - wx * vz)),
        vz + dt * (a2 - baz + gz - (wx * vy - wy * vx)),
    )
    s[_VEL], s[_VEL + 1], s[_VEL + 2] = vx, vy, vz
    if with_ref:  # the IMU-only reference velocity since touchdown
        tx, ty, tz = s[_REF], s[_REF + 1], s[_REF + 2]
        s[_REF] = tx + dt * (a0 + gx - (wy * tz - wz * ty))
        s[_REF + 1] = ty + dt * (a1 + gy - (wz * tx - wx * tz))
        s[_REF + 2] = tz + dt * (a2 - baz + gz - (wx * ty - wy * tx))
    s[_W], s[_W + 1], s[_W + 2] = wx, wy, wz
    rx, ry, rz = c[_C_R], c[_C_R + 1], c[_C_R + 2]
    cx, cy, cz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
    s[_WXR], s[_WXR + 1], s[_WXR + 2] = cx, cy, cz
    # attitude: q <- q (x) exp(w dt / 2); position: the pelvis origin's velocity, R (v - w x r)
    qw, qx, qy, qz = _quaternion_step(qw, qx, qy, qz, wx * dt, wy * dt, wz * dt)
    s[_QUAT], s[_QUAT + 1], s[_QUAT + 2], s[_QUAT + 3] = qw, qx, qy, qz
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(qw, qx, qy, qz)
    ox, oy, oz = vx - cx, vy - cy, vz - cz
    s[_POS] += dt * (r00 * ox + r01 * oy + r02 * oz)
    s[_POS + 1] += dt * (r10 * ox + r11 * oy + r12 * oz)
    s[_POS + 2] += dt * (r20 * ox + r21 * oy + r22 * oz)
    _write_base(s, q_out, v_out)
    v_kin[3], v_kin[4], v_kin[5] = wx, wy, wz
    for i in range(q_joints.shape[0]):
        q_kin[7 + i] = q_out[7 + i] = q_joints[i]
        v_kin[6 + i] = v_out[6 + i] = v_joints[i]


@numba.njit(cache=True)
def _correct(
    s, c, soles, world, jac, place, from_jacobian, stance, in_window, q_out, v_out, feet
):  # pragma: no cover - compiled
    """The leg step of :meth:`FloatingBaseEstimator.correct`, in place on ``s``: the
    velocity innovation corrects the velocity, the biases and the tilt; the position
    integrates the velocity's correction and relaxes toward the stance foot's anchor.
    Reads the a priori state from ``q_out``, ``v_out`` and writes the corrected one.

    ``soles[leg] = (sole velocity (3,), sole position (3,))``: with ``world`` the sole
    centre's LOCAL_WORLD_ALIGNED velocity and world position at the a priori state;
    otherwise relative to the pelvis in its frame (base at the identity, the rate ``w``).
    Only the stance leg's row is read outside the touchdown window; with ``from_jacobian``
    not even that: the stance sole's world velocity is ``jac[:3] @ v_out`` (the a priori
    ``v``) and its position ``place[:3, 3]``. ``feet`` (2, 6): scratch."""
    k_vx, k_ty, k_by, k_vy, k_tx, k_bx, k_vz, k_az = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]
    dt, gate2, alpha = c[_C_DT], c[_C_GATE2], c[_C_ALPHA]
    cx, cy, cz = s[_WXR], s[_WXR + 1], s[_WXR + 2]
    vx, vy, vz = s[_VEL], s[_VEL + 1], s[_VEL + 2]
    if world:  # relative to the pelvis at the a priori state: R' (p - p_pelvis), R' v - v_o
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(
            q_out[6], q_out[3], q_out[4], q_out[5]
        )
        for i in range(2 if in_window else 1):
            leg = stance if i == 0 else 1 - stance
            if i == 0 and from_jacobian:
                a0 = a1 = a2 = 0.0
                for j in range(v_out.shape[0]):
                    a0 += jac[0, j] * v_out[j]
                    a1 += jac[1, j] * v_out[j]
                    a2 += jac[2, j] * v_out[j]
                b0, b1, b2 = place[0, 3], place[1, 3], place[2, 3]
            else:
                a0, a1, a2 = soles[leg, 0], soles[leg, 1], soles[leg, 2]
                b0, b1, b2 = soles[leg, 3], soles[leg, 4], soles[leg, 5]
            b0, b1, b2 = b0 - q_out[0], b1 - q_out[1], b2 - q_out[2]
            feet[leg, 0] = r00 * a0 + r10 * a1 + r20 * a2 - v_out[0]
            feet[leg, 1] = r01 * a0 + r11 * a1 + r21 * a2 - v_out[1]
            feet[leg, 2] = r02 * a0 + r12 * a1 + r22 * a2 - v_out[2]
            feet[leg, 3] = r00 * b0 + r10 * b1 + r20 * b2
            feet[leg, 4] = r01 * b0 + r11 * b1 + r21 * b2
            feet[leg, 5] = r02 * b0 + r12 * b1 + r22 * b2
    else:
        feet[:, :] = soles
    ex = ey = ez = 0.0
    if in_window:
        # Just after touchdown the new stance foot may still slide or sink while the old
        # one is still planted: take the foot whose kinematics agree best with the IMU
        # alone since touchdown, none if neither is within the gate.
        tx, ty, tz = s[_REF], s[_REF + 1], s[_REF + 2]
        foot, best = -1, gate2
        for i in range(2):
            leg = stance if i == 0 else 1 - stance
            mx, my, mz = cx - feet[leg, 0], cy - feet[leg, 1], cz - feet[leg, 2]
            dd = (mx - tx) ** 2 + (my - ty) ** 2 + (mz - tz) ** 2
            if dd < best:
                foot, best = leg, dd
                ex, ey, ez = mx - vx, my - vy, mz - vz
    else:
        foot = stance
        ex = cx - feet[stance, 0] - vx
        ey = cy - feet[stance, 1] - vy
        ez = cz - feet[stance, 2] - vz
    dvx, dvy, dvz = k_vx * ex, k_vy * ey, k_vz * ez
    s[_VEL], s[_VEL + 1], s[_VEL + 2] = vx + dvx, vy + dvy, vz + dvz
    s[_BG] += k_bx * ey
    s[_BG + 1] += k_by * ex
    s[_BAZ] += k_az * ez
    # tilt: q <- q (x) exp(tilt correction / 2)
    qw, qx, qy, qz = _quaternion_step(
        s[_QUAT], s[_QUAT + 1], s[_QUAT + 2], s[_QUAT + 3], k_tx * ey, k_ty * ex, 0.0
    )
    s[_QUAT], s[_QUAT + 1], s[_QUAT + 2], s[_QUAT + 3] = qw, qx, qy, qz
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(qw, qx, qy, qz)
    px = s[_POS] + dt * (r00 * dvx + r01 * dvy + r02 * dvz)
    py = s[_POS + 1] + dt * (r10 * dvx + r11 * dvy + r12 * dvz)
    pz = s[_POS + 2] + dt * (r20 * dvx + r21 * dvy + r22 * dvz)
    if foot >= 0:  # the planted foot's anchor in the world
        f0, f1, f2 = feet[foot, 3], feet[foot, 4], feet[foot, 5]
        fx = r00 * f0 + r01 * f1 + r02 * f2
        fy = r10 * f0 + r11 * f1 + r12 * f2
        fz = r20 * f0 + r21 * f1 + r22 * f2
        a = _ANCHOR + 3 * foot
        if s[_ANCHORED + foot] == 0.0:
            s[a], s[a + 1], s[a + 2] = px + fx, py + fy, pz + fz
            s[_ANCHORED + foot] = 1.0
        elif alpha > 0.0:
            px += alpha * (s[a] - fx - px)
            py += alpha * (s[a + 1] - fy - py)
            pz += alpha * (s[a + 2] - fz - pz)
    s[_POS], s[_POS + 1], s[_POS + 2] = px, py, pz
    _write_base(s, q_out, v_out)


@numba.njit(cache=True)
def _estimator_views(floats, ints):  # pragma: no cover - compiled (and called as Python)
    """The arrays of :class:`FloatingBaseEstimator` as views of its buffers: ``floats``
    holds the state (``_STATE_SIZE``), the constants (``_C_SIZE``), the correction's
    scratch (2, 6), the legs' kinematics input ``q_kin`` (nq), ``v_kin`` (nv) and the
    estimate ``q_out`` (nq), ``v_out`` (nv); ``ints`` starts with ``(nq, nv)``."""
    nq, nv = ints[0], ints[1]
    a = _STATE_SIZE + _C_SIZE
    b = a + 12
    return (
        floats[:_STATE_SIZE], floats[_STATE_SIZE:a], floats[a:b].reshape((2, 6)),
        floats[b : b + nq], floats[b + nq : b + nq + nv],
        floats[b + nq + nv : b + 2 * nq + nv], floats[b + 2 * nq + nv : b + 2 * (nq + nv)],
    )  # fmt: skip


# fmt: off
@numba.njit(cache=True)
def _folded_predict(
    floats, ints, soles, jac, place, from_jacobian, gyro, accel, q_joints, v_joints,
):  # pragma: no cover - compiled
    # fmt: on
    """The last tick's :func:`_correct` (world soles; the stance sole from ``jac`` and
    ``place`` when ``from_jacobian``) then this tick's :func:`_predict`, in one call on
    the estimator's buffers (:func:`_estimator_views`; the flags at ``_I_STANCE``,
    ``_I_IN_WINDOW``, ``_I_WITH_REF`` of ``ints``, written by ``advance``)."""
    s, c, feet, q_kin, v_kin, q_out, v_out = _estimator_views(floats, ints)
    stance, in_window = ints[_I_STANCE], ints[_I_IN_WINDOW] != 0
    _correct(
        s, c, soles, True, jac, place, from_jacobian, stance, in_window, q_out, v_out, feet
    )
    _predict(
        s, c, gyro, accel, ints[_I_WITH_REF] != 0, q_joints, v_joints, q_kin, v_kin, q_out,
        v_out,
    )  # fmt: skip
