"""Walk Cassie in MuJoCo under the ID-CLF-QP+ for a while -> a Trajectory.

Control at 2 kHz against 0.5 ms MuJoCo steps (one control tick per physics step). Each
tick: the encoders, the IMU and the floating-base estimator turn the true state into the
controller's view of it (:mod:`robots.cassie.hardware`), the controller computes torques,
they reach the motors through the latency and the motors' torque-speed limits, pushes
(:mod:`robots.pushes`) act on the pelvis, MuJoCo steps. The episode starts from the
initial state of the commanded gait (left stance, springs at rest), switches stance when
the swing foot strikes the ground (after half the step), and stops early on a fall (the
pelvis below 0.6 m, a tilt above 0.7 rad, a body other than a foot on the floor, or no
strike for 2.5 step times) or a divergence (non-finite state). Falls and metrics read the
true state; the controller never does (unless the hardware model is ``ideal``).
"""

from __future__ import annotations

import bisect
import copy
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from gains_core.errors import InvalidConfiguration
from robots.arenas import FLAT, Arena, compile_model, ground_geoms
from robots.cassie import constants as C
from robots.cassie.controller import CassieController, ControllerConfig
from robots.cassie.dynamics import CassieDynamics, _to_pinocchio, mujoco_to_pinocchio
from robots.cassie.estimator import FloatingBaseEstimator, _folded_predict
from robots.cassie.gait_library import GaitLibrary, clamp
from robots.cassie.hardware import (
    LAB,
    Actuators,
    Encoders,
    HardwareModel,
    _encoder_views,
    apply_plant,
    controller_dynamics,
)
from robots.cassie.hardware import _measure as _encoders
from robots.cassie.imu import Imu, _imu_views
from robots.cassie.imu import _sample_tick as _imu_sample_tick
from robots.cassie.model import IMU_SENSORS, actuator_name, joint_name, load_mujoco
from robots.cassie.outputs import OUTPUT_NAMES, TUNED
from robots.cassie.rigid_model import euler_rates_to_body, euler_zyx_to_matrix
from robots.plant_steps import record as record_step
from robots.pushes import PushSchedule
from robots.trajectory import Trajectory

__all__ = [
    "VelocitySchedule",
    "simulate",
    "plant_model",
    "rigid_to_mujoco",
    "FALL_HEIGHT",
    "FALL_TILT",
]

FALL_HEIGHT = 0.6  # [m]
FALL_TILT = 0.7  # [rad]


@dataclass(frozen=True)
class VelocitySchedule:
    """Piecewise-constant velocity command, like an operator's joystick.

    Attributes:
        times: start time of each segment ``(k,)`` [s], increasing, first 0.
        velocities: ``(vx, vy)`` of each segment ``(k, 2)`` [m/s].
    """

    times: tuple[float, ...] = (0.0,)
    velocities: tuple[tuple[float, float], ...] = ((0.0, 0.0),)

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        v = np.asarray(self.velocities, dtype=float)
        if t.ndim != 1 or v.shape != (len(t), 2) or len(t) == 0:
            raise InvalidConfiguration(
                f"A velocity schedule needs k start times and k (vx, vy) pairs; got "
                f"times {self.times!r}, velocities {self.velocities!r}."
            )
        if t[0] != 0.0 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(v)):
            raise InvalidConfiguration(
                "Velocity schedule times must start at 0 and increase; velocities finite."
            )

    @classmethod
    def constant(cls, vx: float, vy: float = 0.0) -> VelocitySchedule:
        return cls((0.0,), ((float(vx), float(vy)),))

    @classmethod
    def of(cls, command) -> VelocitySchedule:
        """A schedule from a schedule, a constant ``(vx, vy)`` [m/s] or rows of
        ``(t_start [s], vx, vy)`` (the environments' form)."""
        if isinstance(command, cls):
            return command
        if isinstance(command, Mapping) or isinstance(command, str):
            raise InvalidConfiguration(
                f"A velocity command is (vx, vy), rows of (t_start, vx, vy) or a "
                f"VelocitySchedule; got {command!r}."
            )
        try:
            arr = np.asarray(command, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidConfiguration(
                f"A velocity command is (vx, vy) or rows of (t_start, vx, vy); got {command!r}."
            ) from exc
        if arr.shape == (2,):
            return cls.constant(float(arr[0]), float(arr[1]))
        if arr.ndim == 2 and arr.shape[1] == 3:
            return cls(tuple(arr[:, 0]), tuple(map(tuple, arr[:, 1:])))
        raise InvalidConfiguration(
            f"A velocity command is (vx, vy) or rows of (t_start, vx, vy); got shape {arr.shape}."
        )

    def check_within(self, library: GaitLibrary) -> None:
        """Refuse a velocity outside ``library``'s grid of gaits: the controller would clamp
        it to the nearest gait without saying so."""
        v = np.asarray(self.velocities, dtype=float)
        lo = np.array([library.vx[0], library.vy[0]])
        hi = np.array([library.vx[-1], library.vy[-1]])
        bad = np.any((v < lo - 1e-9) | (v > hi + 1e-9), axis=1)
        if np.any(bad):
            vx, vy = v[np.argmax(bad)]
            raise InvalidConfiguration(
                f"command ({vx:g}, {vy:g}) m/s lies outside the gait library's velocities "
                f"(vx {lo[0]:g}..{hi[0]:g}, vy {lo[1]:g}..{hi[1]:g} m/s); the controller "
                f"would clamp it to the nearest gait. Command a velocity in that range."
            )

    def __call__(self, t: float) -> np.ndarray:
        """The command at time ``t`` [s]: ``(vx, vy)`` (2,) [m/s], a new array (the
        segment that started last at or before ``t``; the first one before 0)."""
        i = bisect.bisect_right(self.times, t) - 1  # once per tick: no array conversion
        return np.array(self.velocities[max(i, 0)], dtype=float)


def rigid_to_mujoco(dyn: CassieDynamics, q16: np.ndarray, v16: np.ndarray):
    """Rigid gait state (16 + 16) -> MuJoCo ``(qpos (23,), qvel (22,))`` (springs at rest)."""
    yaw, pitch, roll = q16[3:6]
    R = np.array(euler_zyx_to_matrix(yaw, pitch, roll))
    qpos = np.zeros(23)
    qvel = np.zeros(22)
    qpos[:3] = q16[:3]
    w = np.sqrt(max(1.0 + np.trace(R), 1e-12)) / 2.0
    qpos[3:7] = [
        w,
        (R[2, 1] - R[1, 2]) / (4 * w),
        (R[0, 2] - R[2, 0]) / (4 * w),
        (R[1, 0] - R[0, 1]) / (4 * w),
    ]
    qvel[:3] = v16[:3]
    qvel[3:6] = euler_rates_to_body(pitch, roll) @ v16[3:6]
    for i, leg in enumerate(C.LEGS):
        for k, j in enumerate(C.MOTOR_JOINTS):
            qpos[dyn.q_index(leg, j)] = q16[6 + 5 * i + k]
            qvel[dyn.v_index(leg, j)] = v16[6 + 5 * i + k]
        qpos[dyn.q_index(leg, "tarsus")] = C.TARSUS_OFFSET - q16[6 + 5 * i + 3]
        qvel[dyn.v_index(leg, "tarsus")] = -v16[6 + 5 * i + 3]
    return qpos, qvel


class _Sensing:
    """The controller's view of the robot: encoders, IMU and estimator (or the truth).

    ``read(qpos, qvel, sensordata, ctrl)`` returns Pinocchio ``(q (23,), v (22,))`` and
    the pelvis's horizontal world velocity (2,); ``pose(qpos)`` the pelvis's xy (2,) and
    heading [rad] as the controller knows them now (the estimate's latest, or the truth).

    With the estimator, ``read(..., ctrl)`` gives the controller the estimator's a priori
    estimate (this tick's IMU, the legs up to the last tick: the prediction form of the
    filter), after the last tick's leg step from the kinematics the controller computed
    at the last estimate: one Pinocchio pass per tick serves both (the estimator's own
    ``update`` makes a pass of its own and returns the corrected state instead).
    """

    def __init__(self, hw: HardwareModel, dyn: CassieDynamics, dt: float, rng, gyro, accel):
        self.hw = hw
        # Pinocchio's joints after the free flyer, e.g. "left_knee" -> "knee"
        order = [name.split("_", 1)[1] for name in list(dyn.model.names)[2:]]
        self.encoders = Encoders(hw, dt, order)
        self.imu = Imu(hw.imu, dt, rng)
        self.estimator = FloatingBaseEstimator(dt=dt, dynamics=dyn) if hw.estimator else None
        self._gyro, self._accel = gyro, accel
        self._imu_at = np.array([gyro.start, accel.start], dtype=np.int64)  # in sensordata
        self._started = False
        self._predicted = False  # the estimator's last predict awaits its leg step
        self._soles = np.zeros((2, 6))
        self._q, self._v = np.zeros(dyn.model.nq), np.zeros(dyn.model.nv)  # _sense's buffers

    def read(
        self, qpos: np.ndarray, qvel: np.ndarray, sensordata: np.ndarray, ctrl: CassieController
    ):
        if self._predicted:
            return self._read_folded(qpos, qvel, sensordata, ctrl)
        q, v = mujoco_to_pinocchio(qpos, qvel)
        qj, vj = self.encoders.measure(q[7:], v[6:])
        est = self.estimator
        if est is None:
            q[7:] = qj
            v[6:] = vj
            return q, v, qvel[:2]
        gyro, accel = self.imu.measure(sensordata[self._gyro], sensordata[self._accel])
        if not self._started:
            est.reset(q, v)  # a known start, as after the robot's home routine
            self._started = True
            q[7:] = qj
            v[6:] = vj
            out_q, out_v = q, v
        else:
            out_q, out_v = est.predict(gyro, accel, qj, vj, ctrl.stance)
            self._predicted = True
        self._q_est = out_q  # a fresh array per tick that nothing writes to
        return out_q, out_v, est.velocity_world_xy()

    def _read_folded(self, qpos, qvel, sensordata, ctrl: CassieController):
        """The steady tick of :meth:`read` with the estimator: the last tick's leg step
        (from the controller's pass of that tick, its Pinocchio data holding it until this
        tick's compute) folded into this tick's predict, the state conversion and the
        encoders before it, in one compiled call (:func:`_sense`; the same arithmetic as
        ``mujoco_to_pinocchio``, ``Encoders.measure`` and ``predict`` one after another)."""
        est = self.estimator
        if len(est.legs) > 1:  # the touchdown window: the other sole as well
            ctrl.sole_kinematics(est.legs[1:], self._soles)
        jacobian, placement = ctrl.stance_sole  # the controller's (6, 22) and (4, 4)
        block_used = _sense(
            qpos, qvel, self._q, self._v, sensordata, self._imu_at,
            *self.imu.kernel_arguments(), *self.encoders.kernel_arguments(),
            *est.fold_buffers(), self._soles, jacobian, placement,
        )  # fmt: skip
        if block_used:
            self.imu.next_block()
        est.advance(ctrl.stance)
        out_q, out_v, v_xy = est.latest_views()  # read by this tick, before the next
        self._q_est = out_q
        return out_q, out_v, v_xy

    def pose(self, qpos: np.ndarray) -> tuple[np.ndarray, float]:
        if self.estimator is None or not self._started:
            R = quaternion_rotation(qpos[3:7])
            return np.array(qpos[:2], dtype=float), float(np.arctan2(R[1, 0], R[0, 0]))
        return self._q_est[:2].copy(), self.estimator.yaw()


# fmt: off
@numba.njit(cache=True)
def _sense(
    qpos, qvel, q, v, sensordata, imu_at, imu_floats, imu_ints, imu_offsets, encoder_floats,
    encoder_ints, steady, estimator_floats, estimator_ints, soles, jac, place,
):  # pragma: no cover - compiled
    # fmt: on
    """The IMU's reading of the exact gyro and accelerometer (``sensordata`` from
    ``imu_at[0]`` and ``imu_at[1]``, 3 each) into its buffer, MuJoCo's state into
    Pinocchio's (``q``, ``v``), the encoders' readings of its joints (``q_meas``,
    ``v_meas``), then the estimator's folded predict from them and the IMU's reading into
    its estimate: the kernels of ``Imu.measure``, ``mujoco_to_pinocchio``,
    ``Encoders.measure`` and ``FloatingBaseEstimator.predict`` (their arguments after the
    readings, in their order; the last correction's stance sole from ``jac`` and
    ``place``), one after another. Returns whether the IMU's block of offsets is used up
    (``Imu.next_block`` before the next tick)."""
    g, a = imu_at[0], imu_at[1]
    block_used = _imu_sample_tick(
        sensordata[g : g + 3], sensordata[a : a + 3], imu_floats, imu_ints, imu_offsets
    )
    imu_out = _imu_views(imu_floats)[0]
    for i in range(q.shape[0]):
        q[i] = qpos[i]
    for i in range(v.shape[0]):
        v[i] = qvel[i]
    _to_pinocchio(q, v)
    _encoders(q[7:], v[6:], encoder_floats, encoder_ints, steady)
    views = _encoder_views(encoder_floats, encoder_ints)
    q_meas, v_meas = views[0], views[1]
    _folded_predict(
        estimator_floats, estimator_ints, soles, jac, place, True, imu_out[:3], imu_out[3:],
        q_meas, v_meas,
    )  # fmt: skip
    return block_used


def plant_model(arena: Arena) -> mujoco.MjModel:
    """The MuJoCo model on ``arena``: the package file on flat ground, else built."""
    if arena == FLAT:
        return load_mujoco()
    from robots.cassie.model import build_model

    return compile_model(build_model(arena=arena), arena)


def quaternion_rotation(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a MuJoCo quaternion ``(w, x, y, z)``."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=float))
    return R.reshape(3, 3)


def _foot_force(m: mujoco.MjModel, d: mujoco.MjData, geom: int) -> float:
    """The normal force [N] of ``geom``'s contacts, summed in contact order (the geom pairs
    read as one array: a ``d.contact[i]`` struct per contact costs a microsecond)."""
    total = 0.0
    if d.ncon == 0:
        return total
    f = np.zeros(6)
    for i, (g1, g2) in enumerate(d.contact.geom[: d.ncon].tolist()):
        if g1 == geom or g2 == geom:
            mujoco.mj_contactForce(m, d, i, f)
            total += f[0]
    return total


def _ground_contacts(d: mujoco.MjData, ground: frozenset, soles, swing_sole: int):
    """``(id of a geom other than a sole that touches the ground or -1, whether the swing
    sole touches it)`` after a step."""
    other_id, swing = -1, False
    for g1, g2 in d.contact.geom[: d.ncon].tolist():
        other = g2 if g1 in ground else g1
        if other == swing_sole:
            swing = True
        elif other not in soles and other not in ground:
            other_id = other
    return other_id, swing


class _Recorder:
    """Preallocated per-tick records of an episode of at most ``n_ticks`` ticks.

    The loop writes tick ``k``'s rows in place (:meth:`tick`, and :attr:`imu` when it reads
    the sensors); :meth:`arrays` gives the first :attr:`n` rows of each record.
    """

    #: record -> shape of one tick's entry (the scalars go into one row, ``_SCALARS``)
    ROWS = {
        "q": 23, "v": 22, "u": 10, "u_ff": 10, "y": 9, "dy": 9, "cmd": 2, "offset": 2,
        "imu": 6, "q_ctrl": 23, "v_ctrl": 22, "stance_foot": 2,
    }  # fmt: skip
    _SCALARS = ("t", "V", "Vdot", "ok", "stance", "tick_time")

    def __init__(self, n_ticks: int):
        self.rows = {k: np.zeros((n_ticks, w)) for k, w in self.ROWS.items()}
        self.imu = self.rows["imu"]
        self.scalars = np.zeros((n_ticks, len(self._SCALARS)))
        self.n = 0

    def tick(self, k, t, qpos, qvel, u, info, stance, cmd, offset, q_ctrl, v_ctrl, tick_time,
             stance_foot) -> None:  # fmt: skip
        """Tick ``k``'s records (copied: the arguments may be buffers the next tick reuses)."""
        r = self.rows
        r["q"][k] = qpos
        r["v"][k] = qvel
        r["u"][k] = u
        r["u_ff"][k] = info["u_ff"]
        r["y"][k] = info["y"]
        r["dy"][k] = info["dy"]
        r["cmd"][k] = cmd
        r["offset"][k] = offset
        r["q_ctrl"][k] = q_ctrl
        r["v_ctrl"][k] = v_ctrl
        r["stance_foot"][k] = stance_foot
        self.scalars[k] = (t, info["V"], info["Vdot"], info["ok"], stance, tick_time)
        self.n = k + 1

    def arrays(self) -> dict[str, np.ndarray]:
        """The recorded ticks: each row record ``(n, width)``, ``t``, ``V``, ``Vdot``,
        ``tick_time`` ``(n,)`` floats, ``ok`` ``(n,)`` bool, ``stance`` ``(n,)`` int."""
        n = self.n
        full = n == len(self.scalars)  # an episode that ended early keeps no unused rows
        out = {k: a if full else a[:n].copy() for k, a in self.rows.items()}
        sc = self.scalars[:n]
        for i, key in enumerate(self._SCALARS):
            out[key] = sc[:, i].copy()
        out["ok"] = out["ok"] > 0.5
        out["stance"] = out["stance"].astype(np.int64)
        return out


class _Plant:
    """The MuJoCo plant of one episode, started on the controller's gait, and the ids the
    loop reads (actuators, motor dofs, soles and their sites, IMU sensors, the pelvis)."""

    def __init__(
        self,
        model: mujoco.MjModel | None,
        arena: Arena,
        hw: HardwareModel,
        dyn: CassieDynamics,
        ctrl: CassieController,
    ):
        m = copy.deepcopy(model) if model is not None else plant_model(arena)
        apply_plant(m, hw)
        d = mujoco.MjData(m)
        qpos, qvel = rigid_to_mujoco(dyn, ctrl.gait.q0, ctrl.gait.v0)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_forward(m, d)
        self.m, self.d = m, d
        self.act = [m.actuator(actuator_name(leg, j)).id for leg in C.LEGS for j in C.MOTOR_JOINTS]
        self.motor_dof = [
            m.joint(joint_name(leg, j)).dofadr[0] for leg in C.LEGS for j in C.MOTOR_JOINTS
        ]
        self.sole = [m.geom(f"{leg}_foot_sole").id for leg in C.LEGS]
        self.sole_site = [(m.site(f"{leg}_toe").id, m.site(f"{leg}_heel").id) for leg in C.LEGS]
        self.gyro, self.accel = (
            slice(m.sensor_adr[m.sensor(s).id], m.sensor_adr[m.sensor(s).id] + 3)
            for s in IMU_SENSORS[:2]
        )
        self.pelvis = m.body("pelvis").id


class _StepEvents:
    """What the walk did after each step: strikes (the stance switches), scuffs, falls and
    divergence, with their times.

    Attributes:
        impacts: strike times [s]; ``impact_v`` the swing toe's speed before each [m/s],
            ``impact_vz`` its vertical velocity [m/s] (negative: down), ``impact_pelvis_vz``
            the pelvis's vertical velocity then [m/s], ``impact_phase``
            the step phase of each [-]; ``step_v`` the controller's step velocity at each
            (2,) [m/s].
        scuffs: times a swing sole touched the ground before ``min_swing_phase`` [s].
        fell, diverged, reason: whether and why the episode ended early.
    """

    def __init__(self, plant: _Plant, arena: Arena):
        self.plant = plant
        self.arena = arena
        self.highest = arena.highest_height()
        self.ground = ground_geoms(plant.m)
        self.soles = frozenset(plant.sole)
        self.impacts: list[float] = []
        self.impact_v: list[float] = []
        self.impact_vz: list[float] = []
        self.impact_phase: list[float] = []
        self.impact_pelvis_vz: list[float] = []
        self._pelvis_vz = 0.0
        self.step_v: list[np.ndarray] = []
        self.scuffs: list[float] = []
        self.swing_touching = True  # the episode starts with both soles down
        self.fell = self.diverged = False
        self.reason = ""
        self._vel6 = np.zeros(6)

    def before_step(self, swing: int) -> None:
        """Keep the swing toe's velocity before the step (the impact's, if it strikes)."""
        p = self.plant
        mujoco.mj_objectVelocity(
            p.m, p.d, mujoco.mjtObj.mjOBJ_SITE, p.sole_site[swing][0], self._vel6, 0
        )
        self._pelvis_vz = p.d.qvel[2]  # the free joint's world linear velocity

    def after_step(
        self,
        t_next: float,
        tau: float,
        swing: int,
        striking: bool,
        ctrl: CassieController,
        sensing: _Sensing,
    ) -> bool:
        """Read the step that ended at ``t_next`` [s] (``tau``: the step phase then);
        switch the controller's stance on a strike; ``True`` when the episode ends."""
        p = self.plant
        m, d = p.m, p.d
        qpos, qvel = d.qpos, d.qvel
        if not math.isfinite(qvel.dot(qvel) + qpos[2]):  # NaN and inf propagate
            self.diverged, self.reason = True, "non-finite state"
            return True
        tilt = math.acos(clamp(d.xmat[p.pelvis, 8], -1.0, 1.0))  # R[2, 2] of the pelvis
        touched, swing_touch = (
            _ground_contacts(d, self.ground, self.soles, p.sole[swing]) if d.ncon else (-1, False)
        )
        if swing_touch and not self.swing_touching and tau <= ctrl.cfg.min_swing_phase:
            self.scuffs.append(t_next)
        self.swing_touching = swing_touch
        touched = m.geom(touched).name if touched >= 0 else ""
        low = qpos[2] < FALL_HEIGHT + self.highest and (
            qpos[2] - self.arena.ground_height(qpos[0], qpos[1]) < FALL_HEIGHT
        )
        if low or tilt > FALL_TILT or touched:
            self.fell = True
            self.reason = f"{touched} touched the floor" if touched else "pelvis too low or tilted"
            return True
        if striking and _foot_force(m, d, p.sole[swing]) > ctrl.cfg.strike_force:
            vel6 = self._vel6
            self.impacts.append(t_next)
            self.impact_v.append(math.sqrt(vel6[3] ** 2 + vel6[4] ** 2 + vel6[5] ** 2))
            self.impact_vz.append(float(vel6[5]))
            self.impact_phase.append(float(tau))
            self.impact_pelvis_vz.append(float(self._pelvis_vz))
            ctrl.switch_stance(t_next, *sensing.pose(qpos))
            self.step_v.append(ctrl.v_prev_step.copy())
            self.swing_touching = True  # the new swing sole leaves the ground from here
        if tau > 2.5:
            self.fell, self.reason = True, "no foot strike for 2.5 step times"
            return True
        return False


def simulate(
    gains: np.ndarray,
    *,
    duration: float = 10.0,
    command: VelocitySchedule | Sequence | None = None,
    library: GaitLibrary | None = None,
    config: ControllerConfig | None = None,
    model: mujoco.MjModel | None = None,
    dynamics: CassieDynamics | None = None,
    hardware: HardwareModel | None = None,
    seed: int = 0,
    pushes: PushSchedule | None = None,
    arena: Arena | None = None,
    frame_callback=None,
) -> Trajectory:
    """Walk Cassie for ``duration`` seconds under ``gains`` (12 tuned Q entries).

    Args:
        command: velocity schedule, (vx, vy) [m/s] or rows of (t_start [s], vx, vy) (default:
            walk in place).
        model: a MuJoCo model to copy (the plant's deviations are applied to the copy).
        hardware: sensing, actuation and plant deviations (default
            :data:`robots.cassie.hardware.LAB`; ``IDEAL``: the exact-state controller).
        seed: seeds the IMU's noise and bias.
        pushes: pushes during the episode (on the pelvis by default).
        arena: the ground (:mod:`robots.arenas`; default flat); the controller is not told.
        frame_callback: ``f(model, data)`` called every 1/30 s (rendering).
    """
    if not np.isfinite(duration) or duration <= 0:
        raise InvalidConfiguration(f"duration must be positive, got {duration}.")
    command = VelocitySchedule() if command is None else VelocitySchedule.of(command)
    hw = LAB if hardware is None else hardware
    lib = library or GaitLibrary.load()
    command.check_within(lib)
    terrain = arena or FLAT
    dyn = controller_dynamics(dynamics or CassieDynamics(), hw)
    ctrl = CassieController(gains, lib, config, dyn)
    ctrl.reset(0, 0.0, command(0.0))
    plant = _Plant(model, terrain, hw, dyn, ctrl)
    m, d = plant.m, plant.d
    ctrl.step_start_xy = d.qpos[:2].copy()
    dt = m.opt.timestep
    n = int(round(duration / dt))
    sensing = _Sensing(hw, dyn, dt, np.random.default_rng(seed), plant.gyro, plant.accel)
    actuators = Actuators(m, hw, plant.act, plant.motor_dof)
    push = pushes.applier(m) if pushes is not None and pushes.pushes else None
    events = _StepEvents(plant, terrain)
    rec = _Recorder(n)
    timing = {"dynamics": 0.0, "qp": 0.0, "simulation": 0.0}
    frame_every = max(1, int(round(1.0 / 30.0 / dt)))
    qpos, qvel, sensordata, site_xpos = d.qpos, d.qvel, d.sensordata, d.site_xpos
    for k in range(n):
        t = k * dt
        ctrl.command = command(t)
        # bookkeeping before the tick (nothing in it changes the state it reads): the
        # exact IMU of the previous step; whether a strike can end this tick, and then
        # the swing toe's velocity before it
        rec.imu[k] = sensordata[:6]
        sw = 1 - ctrl.stance
        t_next = t + dt
        tau = (t_next - ctrl.t_step) / ctrl.gait.step_time
        striking = tau > ctrl.cfg.min_swing_phase
        if striking:
            events.before_step(sw)
        t0 = time.perf_counter()
        q, v, v_xy = sensing.read(qpos, qvel, sensordata, ctrl)
        u, info = ctrl.compute(t, q, v, v_xy)
        t1 = time.perf_counter()
        if push is not None:
            push(d, t)
        u_applied = actuators.apply(d, u)
        record_step(m, d)  # for bare-step timings; nothing unless recording
        t2 = time.perf_counter()
        mujoco.mj_step(m, d)
        t3 = time.perf_counter()
        timing["qp"] += info["qp_time"]
        timing["dynamics"] += (t1 - t0) - info["qp_time"]
        timing["simulation"] += t3 - t2
        rec.tick(
            k, t, qpos, qvel, u_applied, info, ctrl.stance, ctrl.command, ctrl.offset, q, v,
            t3 - t0, site_xpos[plant.sole_site[ctrl.stance][0], :2],
        )  # fmt: skip
        if frame_callback is not None and k % frame_every == 0:
            frame_callback(m, d)
        if events.after_step(t_next, tau, sw, striking, ctrl, sensing):
            break
    return _trajectory(
        rec.arrays(), m, ctrl, duration, plant.motor_dof,
        impacts=events.impacts, impact_v=events.impact_v, impact_vz=events.impact_vz,
        impact_phase=events.impact_phase, impact_pelvis_vz=events.impact_pelvis_vz,
        step_v=events.step_v,
        fell=events.fell, diverged=events.diverged, reason=events.reason, timing=timing,
        pushes=pushes, hw=hw, scuffs=events.scuffs, arena=terrain,
    )  # fmt: skip


def _trajectory(arr, m, ctrl, duration, motor_dof, **ep) -> Trajectory:
    """The :class:`Trajectory` of the recorded arrays."""
    qpos_arr = arr["q"]
    y = arr["y"]
    n = len(qpos_arr)
    extra = {
        "command": arr["cmd"],
        "foot_placement_offset": arr["offset"],
        "step_velocity": np.asarray(ep["step_v"]).reshape(-1, 2),
        "tuned_y": y[:, TUNED] if n else np.zeros((0, 6)),
        "untuned_y": y[:, 6:] if n else np.zeros((0, 3)),
        "qp_failures": ctrl.qp_failures,
        "tuned_outputs": OUTPUT_NAMES[TUNED],
        "duration": float(duration),
        "end_reason": ep["reason"],
        "pushes": ep["pushes"].as_dict() if ep["pushes"] is not None else [],
        "estimator": bool(ep["hw"].estimator),
        # what the controller read at each tick: Pinocchio (q, v) (the estimate, or the
        # truth without an estimator) and the exact IMU (gyro [rad/s], accelerometer
        # [m/s^2] in the IMU frame, from the previous step)
        "controller_q": arr["q_ctrl"],
        "controller_v": arr["v_ctrl"],
        "imu_gyro": arr["imu"][:, :3] if n else np.zeros((0, 3)),
        "imu_accel": arr["imu"][:, 3:6] if n else np.zeros((0, 3)),
        # wall time of each tick, from reading the state to the end of the MuJoCo step [s]
        "tick_time": arr["tick_time"],
        # the stance sole's toe after each step, xy [m] (slips), and the scuffs' times [s]
        "stance_foot_xy": arr["stance_foot"].reshape(-1, 2),
        "scuff_times": np.asarray(ep["scuffs"]),
        # each strike's swing-toe vertical velocity before it [m/s], step phase [-] and
        # pelvis vertical velocity before it [m/s]
        "impact_vertical_velocity": np.asarray(ep["impact_vz"]),
        "impact_phase": np.asarray(ep["impact_phase"]),
        "impact_pelvis_vertical_velocity": np.asarray(ep["impact_pelvis_vz"]),
        "arena": ep["arena"].as_dict(),
    }
    return Trajectory(
        t=arr["t"],
        q=qpos_arr,
        v=arr["v"],
        u=arr["u"],
        u_ff=arr["u_ff"],
        y=y,
        dy=arr["dy"],
        V=arr["V"],
        Vdot=arr["Vdot"],
        qp_ok=arr["ok"].astype(bool),
        stance=arr["stance"],
        base=qpos_arr[:, :3] if n else np.zeros((0, 3)),
        joint_velocity=arr["v"][:, motor_dof] if n else np.zeros((0, 10)),
        impacts=np.asarray(ep["impacts"]),
        impact_velocity=np.asarray(ep["impact_v"]),
        output_names=OUTPUT_NAMES,
        torque_limit=np.array([C.JOINT_TORQUE_LIMIT[j] for _ in C.LEGS for j in C.MOTOR_JOINTS]),
        total_mass=float(np.sum(m.body_mass)),
        fell=ep["fell"],
        diverged=ep["diverged"],
        timings=ep["timing"],
        extra=extra,
    )
