"""What separates the simulated Cassie from the controller's model: sensing, actuation, plant.

The controller never reads MuJoCo's state: :class:`Encoders` turn the true joint angles
into what Cassie's encoders report (and velocities into filtered differences of them),
the IMU (:mod:`robots.cassie.imu`) and the floating-base estimator
(:mod:`robots.cassie.estimator`) rebuild the pelvis state, :class:`Actuators` carry the
torque command to the motors (latency, the motors' torque-speed limits, saturation), and
:func:`apply_plant` makes the simulated robot differ from the controller's Pinocchio
model. Every effect is a field of :class:`HardwareModel` and is switched off on its own
(``None``, ``0`` or ``False``); ``PRESETS["ideal"]`` switches all of them off and gives back
the exact-state controller of earlier versions.

Where each number of the default (``lab``) comes from:

* **encoders** (Oregon State's public Cassie simulator ``cassie-mujoco-sim``, which
  mirrors Agility Robotics' hardware interface): absolute encoders of 13 bits on the
  hip-roll, hip-yaw, hip-pitch and knee motors, read through their gears (a joint-side
  resolution of ``2 pi / 2**13 / gear``: 3.1e-5 rad at the hips, 4.8e-5 rad at the knee),
  18 bits on the foot motor and on the shin and tarsus joints. The heel spring has no
  encoder: its deflection follows from the achilles-rod closure (``model.py``), as the
  real robot's software computes it;
* **velocities**: the motors' from the difference of the quantized angle over two ticks
  (``(q[k] - q[k-2]) / 2 dt``, 0.5 ms of lag: the response of that simulator's 9-tap drive
  velocity filter, within 1 % of a differentiator up to 100 Hz with 0.52 ms of lag); the
  shin's and tarsus's from the one-tick difference through a second-order Butterworth
  low-pass at 53 Hz (the poles of its joint-velocity filter: 0.889 at +-0.118 rad per
  tick; 4.3 ms of lag);
* **IMU**: the VectorNav VN-100's datasheet noise, bias and 800 Hz rate
  (:data:`robots.cassie.imu.VN100`);
* **estimator**: the controller reads the pelvis orientation and velocity from
  :class:`robots.cassie.estimator.FloatingBaseEstimator` (IMU + stance-leg kinematics),
  foot placement uses its velocity and its drifting heading; the fall detector and every
  metric use the true state;
* **latency**: a torque reaches the motors 6 ticks (3 ms) after the state it was computed
  from (the torque delay line of the same simulator, "configured to emulate delay on the
  physical robot");
* **motor torque-speed limits**: the motor-side torque bound falls linearly from twice
  the rated torque at rest to 0 at the no-load speed, capped at the rated torque (the
  same simulator's motor model), with no-load speeds 2900 rpm (hip roll, yaw), 1300 rpm
  (hip pitch, knee), 5500 rpm (foot); at the knee the full 195 N m is available only below
  4.3 rad/s of joint speed;
* **springs**: the published stiffnesses differ (1500 / 1250 N m/rad for the shin and heel
  springs in one source, 2300 / 2000 in another). The plant keeps the stiffer set
  (``constants.py``); the controller's model believes the softer one: a model error of the
  size the published figures disagree by. (The other way round, a plant 7 % softer than
  the controller believes already costs the paper's gains most of their tracking and 13 %
  softer makes them fall within a second: planning on springs stiffer than the real ones
  lets the stance leg collapse. A controller that believes softer springs than the robot's
  walks.)
* **joint friction** (*modelling guess*): 1 N m of unmodeled Coulomb friction at each
  motor joint (gearboxes of 16:1 to 50:1; under 1 % of the rated torques);
* **pelvis mass** (*modelling guess*): 5 % heavier than the model (cabling, battery).

Everything random (IMU noise and bias) comes from the episode's seed.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace

import mujoco
import numba
import numpy as np
from scipy.signal import butter

from gains_core.errors import InvalidConfiguration, UnknownName
from robots.cassie import constants as C
from robots.cassie.dynamics import CassieDynamics
from robots.cassie.imu import IDEAL as IDEAL_IMU
from robots.cassie.imu import VN100, ImuModel
from robots.cassie.model import joint_name

__all__ = [
    "HardwareModel",
    "Encoders",
    "Actuators",
    "apply_plant",
    "controller_dynamics",
    "PRESETS",
    "IDEAL",
    "LAB",
    "HARSH",
    "preset",
    "NO_LOAD_SPEED_RPM",
]

#: Motor no-load speeds [rpm] (motor side).
NO_LOAD_SPEED_RPM = {
    "hip_roll": 2900.0,
    "hip_yaw": 2900.0,
    "hip_pitch": 1300.0,
    "knee": 1300.0,
    "foot": 5500.0,
}
#: Encoder bits of each measured joint of one leg (heel spring: computed).
LAB_ENCODER_BITS = {
    "hip_roll": 13,
    "hip_yaw": 13,
    "hip_pitch": 13,
    "knee": 13,
    "foot": 18,
    "shin": 18,
    "tarsus": 18,
}
#: Motor-side encoders: their resolution is divided by the gear.
_THROUGH_GEAR = {"hip_roll", "hip_yaw", "hip_pitch", "knee", "foot"}


@dataclass(frozen=True)
class HardwareModel:
    """Sensing, actuation and plant deviations (see the module docstring for the values).

    Attributes:
        encoder_bits: bits of each joint's absolute encoder (``{joint: bits}``, joints of
            ``constants.LEG_JOINTS`` but the heel spring); motor encoders read through
            their gears. ``None``: exact angles.
        velocity_cutoff: cutoff of the second-order Butterworth low-pass on the shin's and
            tarsus's finite differences [Hz]; the motors' velocities are two-tick
            differences; ``None``: exact velocities everywhere.
        imu: the IMU model (``robots.cassie.imu``).
        estimator: the controller reads the estimated pelvis state (True) or the true one.
        delay_ticks: control ticks between reading the state and applying its torque.
        torque_speed_limit: apply the motors' torque-speed limits.
        model_spring_stiffness: the ``(shin, heel)`` spring stiffness the controller's model
            believes [N m/rad] (the plant's is ``constants.SPRING_STIFFNESS``); ``None``:
            the plant's.
        joint_friction: unmodeled Coulomb friction of each motor joint [N m].
        pelvis_mass_error: relative error of the controller's pelvis mass and inertia [-].
    """

    encoder_bits: dict[str, int] | None = field(default_factory=lambda: dict(LAB_ENCODER_BITS))
    velocity_cutoff: float | None = 53.0
    imu: ImuModel = VN100
    estimator: bool = True
    delay_ticks: int = 6
    torque_speed_limit: bool = True
    model_spring_stiffness: tuple[float, float] | None = (1500.0, 1250.0)
    joint_friction: float = 1.0
    pelvis_mass_error: float = 0.05

    def __post_init__(self) -> None:
        if self.encoder_bits is not None:
            if not isinstance(self.encoder_bits, dict):
                raise InvalidConfiguration("encoder_bits must be {joint: bits} or None.")
            for j, b in self.encoder_bits.items():
                if j not in LAB_ENCODER_BITS:
                    raise UnknownName("encoder joint", j, LAB_ENCODER_BITS)
                if int(b) != b or not 4 <= b <= 32:
                    raise InvalidConfiguration(f"encoder_bits[{j!r}] must be in [4, 32], got {b}.")
        if self.velocity_cutoff is not None and not (0 < self.velocity_cutoff < 1000):
            raise InvalidConfiguration("velocity_cutoff must be in (0, 1000) Hz or None.")
        if not isinstance(self.imu, ImuModel):
            raise InvalidConfiguration(f"imu must be an ImuModel, got {self.imu!r}.")
        if int(self.delay_ticks) != self.delay_ticks or self.delay_ticks < 0:
            raise InvalidConfiguration("delay_ticks must be a non-negative integer.")
        if self.model_spring_stiffness is not None:
            k = np.asarray(self.model_spring_stiffness, dtype=float)
            if k.shape != (2,) or not np.all(np.isfinite(k)) or np.any(k <= 0):
                raise InvalidConfiguration(
                    "model_spring_stiffness must be (shin, heel) > 0 N m/rad or None."
                )
        if not (np.isfinite(self.joint_friction) and self.joint_friction >= 0):
            raise InvalidConfiguration("joint_friction must be non-negative [N m].")
        if not (np.isfinite(self.pelvis_mass_error) and self.pelvis_mass_error > -1):
            raise InvalidConfiguration("pelvis_mass_error must be > -1 (a relative error).")


#: No gap: the controller reads the exact state and its torques act at once on its model.
IDEAL = HardwareModel(
    encoder_bits=None,
    velocity_cutoff=None,
    imu=IDEAL_IMU,
    estimator=False,
    delay_ticks=0,
    torque_speed_limit=False,
    model_spring_stiffness=None,
    joint_friction=0.0,
    pelvis_mass_error=0.0,
)
#: The default: Cassie as its published hardware figures describe it.
LAB = HardwareModel()
#: Worse: 12-bit motor encoders, a 25 Hz velocity filter, 5 ms latency, more friction and
#: mass error.
HARSH = replace(
    LAB,
    encoder_bits={
        **LAB_ENCODER_BITS,
        **{j: 12 for j in ("hip_roll", "hip_yaw", "hip_pitch", "knee")},
    },
    velocity_cutoff=25.0,
    delay_ticks=10,
    joint_friction=3.0,
    pelvis_mass_error=0.1,
)
PRESETS: dict[str, HardwareModel] = {"ideal": IDEAL, "lab": LAB, "harsh": HARSH}


def preset(name: str) -> HardwareModel:
    """The hardware model of a preset name (``"ideal"``, ``"lab"``, ``"harsh"``)."""
    if name not in PRESETS:
        raise UnknownName("Cassie hardware preset", name, PRESETS)
    return PRESETS[name]


def apply_plant(model: mujoco.MjModel, hw: HardwareModel) -> None:
    """Make the MuJoCo plant deviate from the controller's model, in place."""
    pelvis = model.body("pelvis").id
    model.body_mass[pelvis] *= 1.0 + hw.pelvis_mass_error
    model.body_inertia[pelvis] *= 1.0 + hw.pelvis_mass_error
    for leg in C.LEGS:
        for j in C.MOTOR_JOINTS:
            model.dof_frictionloss[model.joint(joint_name(leg, j)).dofadr[0]] = hw.joint_friction


def controller_dynamics(dynamics: CassieDynamics, hw: HardwareModel) -> CassieDynamics:
    """The controller's Pinocchio model under ``hw``: ``dynamics`` itself, or a shallow copy
    (sharing its Pinocchio model and data) whose spring stiffness is what ``hw`` says the
    controller believes."""
    if hw.model_spring_stiffness is None:
        return dynamics
    out = copy.copy(dynamics)
    out.stiffness = dynamics.stiffness.copy()
    for leg in C.LEGS:
        for j, k in zip(C.SPRING_JOINTS, hw.model_spring_stiffness, strict=True):
            out.stiffness[dynamics.v_index(leg, j)] = k
    return out


class Encoders:
    """Measured joint angles and velocities ``(16,)`` in Pinocchio's joint order.

    Args:
        hw: the hardware model.
        dt: control period [s].
        joint_order: the name (``constants.LEG_JOINTS``) of each of the 16 joints, in the
            order of ``q[7:]`` of the Pinocchio model, left leg first.

    Per tick (one compiled kernel, :func:`_measure`): the angles quantized, the heel
    springs from the rod closure, every velocity as a two-tick difference, then the shin's
    and tarsus's replaced by their Butterworth-filtered one-tick differences (four scalar
    filters).
    """

    def __init__(self, hw: HardwareModel, dt: float, joint_order: list[str]):
        self.hw = hw
        self.dt = float(dt)
        n = len(joint_order)
        step = np.zeros(n)
        if hw.encoder_bits is not None:
            for i, j in enumerate(joint_order):
                if j in hw.encoder_bits:
                    res = 2 * np.pi / 2 ** int(hw.encoder_bits[j])
                    step[i] = res / C.GEAR[j] if j in _THROUGH_GEAR else res
        quantized = bool(np.any(step > 0))

        def index(name: str, i: int) -> int:
            return joint_order.index(name, 8 * (i // 8))

        # the heel spring from the rod closure: heel = knee + shin + tarsus - offset; rows
        # (heel, knee, shin, tarsus)
        heel = [
            (i, index("knee", i), index("shin", i), index("tarsus", i))
            for i, j in enumerate(joint_order)
            if j == "heel_spring"
        ]
        heel_rows = np.array(heel, dtype=np.int64).reshape(-1, 4)
        self._filtered = hw.velocity_cutoff is not None
        passive = np.array(
            [i for i, j in enumerate(joint_order) if j in ("shin", "tarsus")], dtype=np.int64
        )
        # the kernel's arrays as views of one float and one int buffer (_encoder_views)
        n_p, n_h = len(passive), len(heel_rows)
        self._floats = np.zeros(6 * n + 4 * n_p + 7)
        header = np.array([n, n_p, n_h, int(quantized)], dtype=np.int64)
        measured = (step > 0).astype(np.int64)  # joints with an encoder (the rest: exact
        self._ints = np.concatenate([header, measured, passive, heel_rows.ravel()])  # or not)
        (self._q, self._v, self._step, self._inv, self._q_prev, self._q_prev2, self._state,
         self._ba, scalars, self._measured, self._passive,
         self._heel_rows) = _encoder_views(self._floats, self._ints)  # fmt: skip
        self._step[:] = np.where(step > 0, step, 1.0)
        self._inv[:] = 1.0 / self._step
        if self._filtered:  # the filter's b0, b1, b2, a1, a2
            b, a = butter(2, hw.velocity_cutoff, fs=1.0 / dt)
            b = b / dt  # the difference quotient folded into the numerator
            self._ba[:] = (b[0], b[1], b[2], a[1], a[2])
        scalars[:] = (C.TARSUS_OFFSET, 0.5 / self.dt)  # (tarsus offset [rad], half rate)
        self._started = False

    def reset(self) -> None:
        self._started = False

    def measure(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured ``(q, v)`` (16,) from the true joint ``q``, ``v``; arrays are reused."""
        out, vel = self._q, self._v
        if q.shape != out.shape or v.shape != out.shape:
            raise InvalidConfiguration(
                f"Encoders.measure needs q and v of shape {out.shape}, got {q.shape}, {v.shape}."
            )
        filtered = self._filtered
        _measure(q, v, self._floats, self._ints, filtered and self._started)
        if filtered and not self._started:
            # the filters start settled on the initial motion: q_prev = q, q_prev2 = q -
            # dt v
            np.copyto(vel, v)
            dt = self.dt
            np.copyto(self._q_prev2, out)
            self._q_prev2 -= dt * v
            for st, i in zip(self._state, self._passive, strict=True):
                st[:] = [float(v[i]) * dt, float(v[i]) * dt, float(v[i]), float(v[i])]
            np.copyto(self._q_prev, out)
        self._started = True  # settled above, or unfiltered (no settling needed)
        return out, vel

    def kernel_arguments(self) -> tuple:
        """The arguments of the compiled :func:`_measure` after the true ``q, v``: the
        buffers (the measured ``q, v`` are their first views, :func:`_encoder_views`,
        overwritten in place) and whether the filters run, for a caller that compiles
        its own tick around it; only after the first :meth:`measure` of an episode (which
        settles the filters)."""
        if not self._started:
            raise InvalidConfiguration(
                "Encoders.kernel_arguments: call measure(q, v) once first (it starts the filters)."
            )
        return self._floats, self._ints, self._filtered


@numba.njit(cache=True)
def _encoder_views(floats, ints):  # pragma: no cover - compiled (and called as Python)
    """The arrays of :class:`Encoders` as views of its buffers: ``floats`` holds the
    measured ``q``, ``v`` (n,), the quantization ``step``, its inverse, the previous two
    angles (n,) each, the filters' states (n_passive, 4), their coefficients (5,) and
    ``(tarsus offset [rad], half the tick rate [1/s])``; ``ints`` the sizes ``(n,
    n_passive, n_heel, quantized)``, then ``measured`` (n,: 1 where an encoder reads the
    joint), ``passive`` (n_passive,) and the heel rows (n_heel, 4)."""
    n, n_p, n_h = ints[0], ints[1], ints[2]
    f = 6 * n + 4 * n_p
    return (
        floats[:n], floats[n : 2 * n], floats[2 * n : 3 * n], floats[3 * n : 4 * n],
        floats[4 * n : 5 * n], floats[5 * n : 6 * n], floats[6 * n : f].reshape((n_p, 4)),
        floats[f : f + 5], floats[f + 5 : f + 7], ints[4 : 4 + n],
        ints[4 + n : 4 + n + n_p], ints[4 + n + n_p : 4 + n + n_p + 4 * n_h].reshape((n_h, 4)),
    )  # fmt: skip


@numba.njit(cache=True)
def _measure(q, v, floats, ints, steady):  # pragma: no cover - compiled
    """The arithmetic of :meth:`Encoders.measure`, in place in the buffers
    (:func:`_encoder_views`): quantized angles into ``out``; with ``steady`` (the filters
    running), the velocities into ``vel`` and the previous angles shifted; otherwise
    ``vel`` is the true ``v``."""
    (out, vel, step, inv, q_prev, q_prev2, state, ba, scalars, measured, passive,
     heel_rows) = _encoder_views(floats, ints)  # fmt: skip
    quantized = ints[3] != 0
    tarsus_offset, half_rate = scalars[0], scalars[1]
    n = q.shape[0]
    for i in range(n):
        out[i] = q[i]
    if quantized:
        for i in range(n):
            if measured[i]:
                out[i] = np.rint(out[i] * inv[i]) * step[i]
        # no heel encoder: its angle follows from the rod closure
        for r in range(heel_rows.shape[0]):
            h, k, s, t = heel_rows[r, 0], heel_rows[r, 1], heel_rows[r, 2], heel_rows[r, 3]
            out[h] = out[k] + out[s] + out[t] - tarsus_offset
    if not steady:
        for i in range(n):
            vel[i] = v[i]
        return
    for i in range(n):  # two-tick differences
        vel[i] = (out[i] - q_prev2[i]) * half_rate
    b0, b1, b2, a1, a2 = ba[0], ba[1], ba[2], ba[3], ba[4]
    for j in range(passive.shape[0]):  # the shin's and tarsus's Butterworth filters
        i = passive[j]
        x = out[i] - q_prev[i]
        y = b0 * x + b1 * state[j, 0] + b2 * state[j, 1] - a1 * state[j, 2] - a2 * state[j, 3]
        state[j, 1], state[j, 0], state[j, 3], state[j, 2] = state[j, 0], x, state[j, 2], y
        vel[i] = y
    for r in range(heel_rows.shape[0]):
        h, k, s, t = heel_rows[r, 0], heel_rows[r, 1], heel_rows[r, 2], heel_rows[r, 3]
        vel[h] = vel[k] + vel[s] + vel[t]
    for i in range(n):
        q_prev2[i] = q_prev[i]
        q_prev[i] = out[i]


class Actuators:
    """The torque path from the controller to MuJoCo's motors.

    Args:
        model: the MuJoCo plant.
        hw: the hardware model.
        actuators: MuJoCo actuator ids of the 10 motors, in the controller's order.
        motor_dofs: MuJoCo dof of each motor's joint (10,).
    """

    def __init__(self, model: mujoco.MjModel, hw: HardwareModel, actuators, motor_dofs):
        self.hw = hw
        joints = [j for _ in C.LEGS for j in C.MOTOR_JOINTS]
        # the kernel's constants: rows gear, speed ratio, twice the rated torque, the rated
        # torque (motor side [N m]); and the MuJoCo dof and actuator of each motor
        self._constants = np.zeros((4, 10))
        self._indices = np.array([motor_dofs, actuators], dtype=np.int64)
        self.gear, self._speed_ratio, self._twice_rated, self.rated = self._constants
        self.dofs, self.act = self._indices
        self.gear[:] = [C.GEAR[j] for j in joints]
        self.rated[:] = [C.MOTOR_TORQUE_LIMIT[j] for j in joints]
        w_max = np.array([NO_LOAD_SPEED_RPM[j] * 2 * np.pi / 60 for j in joints])
        self._speed_ratio[:] = self.gear / w_max  # joint speed -> fraction of no-load speed
        self._twice_rated[:] = 2.0 * self.rated
        self._buffer = np.zeros((hw.delay_ticks, 10))  # a ring of pending commands
        self._slot = 0
        self._tau = np.zeros(10)
        self._applied = np.zeros(10)
        self._data: mujoco.MjData | None = None  # whose qvel and ctrl views are kept

    def apply(self, data: mujoco.MjData, u: np.ndarray) -> np.ndarray:
        """Send joint-side torques ``u`` (10,) [N m]; return the joint-side torques applied
        now (10,) (an array reused by the next call)."""
        u = np.asarray(u, dtype=float)
        if u.shape != self._tau.shape:
            raise InvalidConfiguration(f"Actuators.apply needs u of shape (10,), got {u.shape}.")
        if data is not self._data:  # (fetching MjData's arrays costs about 0.2 us each)
            self._data, self._qvel, self._ctrl = data, data.qvel, data.ctrl
        _actuate(
            u, self._buffer, self._slot, self._constants, self._indices,
            self.hw.torque_speed_limit, self._qvel, self._ctrl, self._tau, self._applied,
        )  # fmt: skip
        if len(self._buffer):
            self._slot = (self._slot + 1) % len(self._buffer)
        return self._applied


# fmt: off
@numba.njit(cache=True)
def _actuate(
    u, buffer, slot, constants, indices, speed_limited, qvel, ctrl, tau, applied,
):  # pragma: no cover - compiled
    # fmt: on
    """The arithmetic of :meth:`Actuators.apply`: the command of ``len(buffer)`` ticks ago
    (``buffer[slot]``, replaced by ``u``) to the motor side, limited by the torque-speed
    line, into ``ctrl[act]``; the joint-side torques into ``applied``. ``constants`` (4,
    n): the gear ratios, the speed ratios, twice the rated and the rated torques;
    ``indices`` (2, n): the motors' MuJoCo dofs and actuators."""
    gear, speed_ratio, twice_rated, rated = constants[0], constants[1], constants[2], constants[3]
    dofs, act = indices[0], indices[1]
    n = u.shape[0]
    delayed = buffer.shape[0] > 0
    for i in range(n):
        if delayed:
            tau[i] = buffer[slot, i] / gear[i]
            buffer[slot, i] = u[i]
        else:
            tau[i] = u[i] / gear[i]
        if speed_limited:
            lim = (1.0 - np.abs(qvel[dofs[i]]) * speed_ratio[i]) * twice_rated[i]
            lim = np.maximum(np.minimum(lim, rated[i]), 0.0)
        else:
            lim = rated[i]
        t = np.maximum(np.minimum(tau[i], lim), -lim)
        tau[i] = t
        ctrl[act[i]] = t
        applied[i] = t * gear[i]
