"""What separates the simulated AMBER-3M from its ideal model: sensing, actuation, plant.

The controller never reads MuJoCo's state directly: :class:`Sensors` turns the true
``qpos``/``qvel`` into what AMBER's real-time PC gets, :class:`Actuators` carries its torque
command to the joints, and :func:`apply_plant` makes the simulated robot differ from the
controller's Pinocchio model. Every effect is a field of :class:`HardwareModel` and can be
switched off on its own (0 or ``None``); :data:`PRESETS` names three gaps, easiest first:
``ideal`` (none of them: the old hardware-free behaviour), ``lab`` (the default) and
``harsh``.

Where each number of the ``lab`` preset comes from. Published figures about AMBER-3M
itself are few: the paper (control at 2 kHz from an off-board PC to ELMO drives), and
``shared/reference/robot-facts.md`` (a 91.4286:1 transmission, 5.1e-5 kg m^2 rotors, a
22 N m continuous rating, mu = 0.6). The rest are figures of the class of parts AMBER is
built from, each marked *class figure* or *modelling guess*:

* **latency** ``delay_ticks = 2`` (1 ms): the paper's off-board PC reads the drives'
  encoders over the bus in one 0.5 ms cycle and sends the torque back in the next, so a
  torque reaches the motors two cycles after the state it was computed from
  (*class figure* of a 2 kHz EtherCAT-style loop; the paper does not state it);
* **encoders** of 2**16 counts per revolution (9.6e-5 rad) on the joints and the boom's
  pitch, 0.1 mm on the boom's ``x, z`` (*class figure*: 16-bit absolute joint encoders of
  research bipeds); quantization noise in the velocity estimate is what makes high gains
  chatter;
* **velocity** from finite differences of the quantized positions through a first-order
  100 Hz low-pass filter, the usual estimator without tachometers (*class figure*);
* **torque saturation** at the 22 N m rating (MuJoCo ``ctrlrange``, the QP's bounds);
* **compliant gear trains** (*class figure*): each actuated joint is a motor joint (the
  reflected rotor inertia, 0.426 kg m^2, where the torque acts) coupled to its link by a
  torsional spring of 1.1e4 N m/rad, the mid-load stiffness of a size-17, 100:1 harmonic
  drive (Harmonic Drive catalogue figures for that size: about 0.7-1.4e4 N m/rad; a size 17
  is the one whose rated torque matches AMBER's 22 N m). AMBER-3M's own transmission
  stiffness is not published. Damping 13.7 N m s/rad (a damping ratio of 0.1 on the rotor:
  *modelling guess*). With the rotor's inertia behind it, the spring puts a resonance at
  about 25 Hz (stance hip, torso loaded) to 80 Hz (swing knee): stiff gains excite it,
  the reason joint-side bandwidth is limited on geared robots;
* **transmission friction** (*class figure* of 91:1 harmonic drives, whose catalogue
  efficiency at rated load is 70-85 %): a no-load Coulomb torque of 1 N m, a loss of 20 %
  of the transmitted torque (``friction_load_fraction``, applied as MuJoCo dry friction
  updated every tick) and viscous 0.2 N m s/rad. The controller does not compensate it;
* **torso 10 % heavier** than the controller believes (cabling, the boom's attachment:
  *modelling guess*);
* **the planarizing boom** (*modelling guess*: no published figure): the boom the robot
  walks on adds inertia to the hip's horizontal and vertical motion, 1.5 kg along each
  (a 2 m aluminium boom of about 3 kg and its counterweight, pivoting at the far end),
  and bearing drag of 2 N s/m; the controller's planar model has no boom;
* **the operator's launch** (*modelling guess*): an experiment starts when a person
  releases the robot on its gait, never exactly on the designed orbit: joint angles off by
  ``start_angle_noise`` (0.01 rad) and rates by ``start_rate_noise`` (0.1 rad/s), seeded
  per episode.

``harsh`` takes the worse end of each class range: 1.5 ms latency, 15-bit encoders, the
softest gear trains of the size (0.7e4 N m/rad, damping ratio 0.05), 30 % transmission
loss and 2 N m no-load friction, a 20 % heavier torso, 10 % heavier legs and 10 % more
rotor inertia than the controller's model, a heavier boom, a rougher launch.

Everything random (launch, sensor noise) comes from the episode's seed.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numba
import numpy as np

from gains_core.errors import InvalidConfiguration, UnknownName
from robots.amber.model import QPOS_X, QPOS_Z, PlantLayout

__all__ = [
    "HardwareModel",
    "Sensors",
    "Actuators",
    "apply_plant",
    "IDEAL",
    "LAB",
    "HARSH",
    "PRESETS",
    "preset",
]


@dataclass(frozen=True)
class HardwareModel:
    """Sensing, actuation and plant deviations (see the module docstring for the values).

    Attributes:
        encoder_bits: angle resolution ``2 pi / 2**bits`` [rad]; ``None``: exact angles.
        position_resolution: boom ``x, z`` resolution [m]; ``None``: exact.
        velocity_cutoff: low-pass cutoff of the finite-difference velocity [Hz]; ``None``:
            the true velocity is used.
        angle_noise: standard deviation of white noise on angles [rad] (seeded).
        delay_ticks: control ticks between reading the state and applying its torque.
        joint_damping: unmodeled viscous friction of each actuated joint [N m s/rad].
        joint_friction: unmodeled no-load Coulomb friction of each actuated joint [N m].
        friction_load_fraction: load-dependent Coulomb friction of each actuated joint, as
            a fraction of its applied torque (the transmission's efficiency loss) [-].
        torso_mass_error: relative error of the controller's torso mass and inertia (the
            plant's is ``1 + error`` times the model's) [-].
        leg_mass_error: relative error of the thigh and shank masses and inertias [-].
        armature_error: relative error of the reflected rotor inertia [-].
        boom_mass: inertia the boom adds to the hip's horizontal and vertical motion [kg].
        boom_drag: viscous drag of the boom's bearings on the hip's horizontal motion
            [N s/m].
        start_angle_noise: standard deviation of the joint angles' offset from the orbit at
            the start of an episode [rad] (the operator's launch; seeded).
        start_rate_noise: the same for the joint rates [rad/s].
        transmission_stiffness: torsional stiffness of each actuated joint's gear train
            between its motor and its link [N m/rad] (the plant gets a motor joint per
            actuated joint, :func:`robots.amber.model.flexible_mjcf`); ``None``: rigid.
        transmission_damping: its damping [N m s/rad].
    """

    encoder_bits: int | None = 16
    position_resolution: float | None = 1e-4
    velocity_cutoff: float | None = 100.0
    angle_noise: float = 0.0
    delay_ticks: int = 2
    joint_damping: float = 0.2
    joint_friction: float = 1.0
    friction_load_fraction: float = 0.2
    torso_mass_error: float = 0.1
    leg_mass_error: float = 0.0
    armature_error: float = 0.0
    boom_mass: float = 1.5
    boom_drag: float = 2.0
    start_angle_noise: float = 0.01
    start_rate_noise: float = 0.1
    transmission_stiffness: float | None = 1.1e4
    transmission_damping: float = 13.7

    def __post_init__(self) -> None:
        if self.encoder_bits is not None and not 4 <= int(self.encoder_bits) <= 32:
            raise InvalidConfiguration(f"encoder_bits must be in [4, 32], got {self.encoder_bits}.")
        if self.velocity_cutoff is not None and not self.velocity_cutoff > 0:
            raise InvalidConfiguration("velocity_cutoff must be positive [Hz] or None.")
        if self.position_resolution is not None and not self.position_resolution > 0:
            raise InvalidConfiguration("position_resolution must be positive [m] or None.")
        if self.delay_ticks < 0 or int(self.delay_ticks) != self.delay_ticks:
            raise InvalidConfiguration("delay_ticks must be a non-negative integer.")
        for name in (
            "angle_noise",
            "joint_damping",
            "joint_friction",
            "friction_load_fraction",
            "boom_mass",
            "boom_drag",
            "start_angle_noise",
            "start_rate_noise",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidConfiguration(f"{name} must be a non-negative number, got {value}.")
        k = self.transmission_stiffness
        if k is not None and not (np.isfinite(k) and k > 0):
            raise InvalidConfiguration("transmission_stiffness must be positive [N m/rad] or None.")
        if not (np.isfinite(self.transmission_damping) and self.transmission_damping >= 0):
            raise InvalidConfiguration("transmission_damping must be non-negative [N m s/rad].")
        for name in ("torso_mass_error", "leg_mass_error", "armature_error"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > -1):
                raise InvalidConfiguration(f"{name} must be > -1 (a relative error), got {value}.")


#: No gap: exact sensing, no delay, the plant is the controller's model, exact starts.
IDEAL = HardwareModel(
    encoder_bits=None,
    position_resolution=None,
    velocity_cutoff=None,
    delay_ticks=0,
    joint_damping=0.0,
    joint_friction=0.0,
    friction_load_fraction=0.0,
    torso_mass_error=0.0,
    boom_mass=0.0,
    boom_drag=0.0,
    start_angle_noise=0.0,
    start_rate_noise=0.0,
    transmission_stiffness=None,
    transmission_damping=0.0,
)
#: The default: AMBER-3M as the paper's lab had it (see the module docstring).
LAB = HardwareModel()
#: The worse end of each figure's range.
HARSH = replace(
    LAB,
    encoder_bits=15,
    delay_ticks=3,
    joint_friction=2.0,
    friction_load_fraction=0.3,
    joint_damping=0.5,
    torso_mass_error=0.2,
    leg_mass_error=0.1,
    armature_error=0.1,
    boom_mass=3.0,
    boom_drag=4.0,
    start_angle_noise=0.02,
    start_rate_noise=0.2,
    transmission_stiffness=0.7e4,
    transmission_damping=5.5,
)
#: Named presets of the sim-to-real gap, easiest first.
PRESETS: dict[str, HardwareModel] = {"ideal": IDEAL, "lab": LAB, "harsh": HARSH}


def preset(name: str) -> HardwareModel:
    """The hardware model of a preset name (``"ideal"``, ``"lab"``, ``"harsh"``)."""
    if name not in PRESETS:
        raise UnknownName("AMBER hardware preset", name, PRESETS)
    return PRESETS[name]


def apply_plant(
    model: mujoco.MjModel, hw: HardwareModel, layout: PlantLayout | None = None
) -> None:
    """Make the MuJoCo plant deviate from the controller's model, in place.

    The transmission's friction, damping and rotor inertia act on the motor joints
    (``layout.motor_v``: the actuated links' own dofs in a rigid plant).
    """
    motors = (layout or PlantLayout(model)).motor_v

    def scale(body: str, factor: float) -> None:
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        model.body_mass[b] *= factor
        model.body_inertia[b] *= factor

    scale("torso", 1.0 + hw.torso_mass_error)
    for leg in ("left", "right"):
        for link in ("thigh", "shank"):
            scale(f"{leg}_{link}", 1.0 + hw.leg_mass_error)
    model.dof_armature[motors] *= 1.0 + hw.armature_error
    model.dof_damping[motors] = hw.joint_damping
    model.dof_frictionloss[motors] = hw.joint_friction
    # the boom: inertia without weight on the hip's x and z slides (MuJoCo armature on a
    # slide joint is added mass), drag on x
    model.dof_armature[QPOS_X] += hw.boom_mass
    model.dof_armature[QPOS_Z] += hw.boom_mass
    model.dof_damping[QPOS_X] += hw.boom_drag


class Sensors:
    """Measured ``(qpos, qvel)`` from the true state, one call per control tick.

    Args:
        hw: the hardware model.
        dt: control period [s].
        rng: generator for sensor noise.
    """

    #: ticks of angle noise drawn in one call
    NOISE_BLOCK = 256

    def __init__(self, hw: HardwareModel, dt: float, rng: np.random.Generator):
        self.hw = hw
        self.dt = dt
        self.rng = rng
        self._angle_step = (
            None if hw.encoder_bits is None else 2 * np.pi / 2 ** int(hw.encoder_bits)
        )
        self._alpha = (
            None
            if hw.velocity_cutoff is None
            else 1.0 - np.exp(-2 * np.pi * hw.velocity_cutoff * dt)
        )
        # Quantization step of each coordinate (0: exact, kept to 1e-12 when others are
        # quantized, far below any physical resolution).
        step = np.zeros(7)
        if self._angle_step is not None:
            step[[i for i in range(7) if i not in (QPOS_X, QPOS_Z)]] = self._angle_step
        if hw.position_resolution is not None:
            step[[QPOS_X, QPOS_Z]] = hw.position_resolution
        self._quantized = bool(np.any(step > 0))
        self._step = np.where(step > 0, step, 1e-12)
        self._inv_step = 1.0 / self._step
        self._keep = self._gain = 0.0
        if self._alpha is not None:
            self._keep = 1.0 - self._alpha
            self._gain = self._alpha / dt
        self._noisy = np.array([i for i in range(7) if i not in (QPOS_X, QPOS_Z)])
        # the angle noise of NOISE_BLOCK ticks at a time, one row a tick: the same numbers
        # as one draw of the noisy angles a tick (a Generator draws normals one by one in
        # order), for one NumPy call in NOISE_BLOCK ticks instead of two a tick
        self._noise_block = np.zeros((self.NOISE_BLOCK, 7))
        self._noise_row = self.NOISE_BLOCK
        self._q = np.zeros(7)
        self._q_prev = np.zeros(7)
        self._v = np.zeros(7)
        self._started = False

    def reset(self) -> None:
        self._started = False

    def measure(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured ``(q, v)`` (7,), (7,); the returned arrays are reused by the next call."""
        if qpos.shape != (7,) or qvel.shape != (7,):
            raise InvalidConfiguration(
                f"Sensors.measure needs qpos and qvel of shape (7,), got {qpos.shape}, "
                f"{qvel.shape}."
            )
        noise = self.hw.angle_noise
        noisy = noise > 0
        block = self._noise_block
        if noisy:
            if self._noise_row == len(block):
                block[:, self._noisy] = self.rng.normal(0.0, noise, (len(block), len(self._noisy)))
                self._noise_row = 0
            row = block[self._noise_row]
            self._noise_row += 1
        else:
            row = block[0]
        # Exact velocity, or the filter has settled on the initial motion, until started.
        filtered = self._alpha is not None and self._started
        _measure(
            qpos, qvel, self._q, self._v, self._q_prev, row, noisy, self._quantized,
            self._step, self._inv_step, filtered, self._keep, self._gain,
        )  # fmt: skip
        self._started = True
        return self._q, self._v


@numba.njit(cache=True)
def _measure(
    qpos, qvel, q, v, q_prev, noise, noisy, quantized, step, inv_step, filtered, keep, gain
):  # pragma: no cover - compiled
    """The arithmetic of :meth:`Sensors.measure`, in place: noisy, quantized angles into
    ``q``; the filtered finite-difference velocity ``v <- v + alpha ((q - q_prev) / dt - v)``
    (or the true one when not ``filtered``); ``q_prev <- q``."""
    for i in range(q.shape[0]):
        x = qpos[i]
        if noisy:
            x += noise[i]
        if quantized:
            x = np.rint(x * inv_step[i]) * step[i]
        q[i] = x
        if filtered:
            v[i] = v[i] * keep + (x - q_prev[i]) * gain
        else:
            v[i] = qvel[i]
        q_prev[i] = x


class Actuators:
    """The torque path from the controller to MuJoCo: latency, saturation, friction.

    Args:
        model: the MuJoCo plant (its ``dof_frictionloss`` carries the load-dependent
            friction, updated every tick).
        hw: the hardware model.
        torque_limit: actuator bound [N m].
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        hw: HardwareModel,
        torque_limit: float,
        layout: PlantLayout | None = None,
    ):
        self.model = model
        self._motors = (layout or PlantLayout(model)).motor_v
        self.hw = hw
        self.torque_limit = float(torque_limit)
        self._pending = np.zeros((hw.delay_ticks, 4))  # a ring of the commands in flight
        self._slot = 0
        self._data: mujoco.MjData | None = None
        self._ctrl = np.zeros(4)
        # _actuate's arguments after the ctrl (the model's frictionloss a view of it)
        self._constants = (
            self.torque_limit, hw.friction_load_fraction, hw.joint_friction,
            model.dof_frictionloss, self._motors,
        )  # fmt: skip

    def apply(self, data: mujoco.MjData, u: np.ndarray) -> np.ndarray:
        """Send the command ``u`` (4,) [N m]; set and return the torque applied now (4,)."""
        u = np.asarray(u, dtype=float)
        if u.shape != (4,):
            raise InvalidConfiguration(f"Actuators.apply needs u of shape (4,), got {u.shape}.")
        if data is not self._data:  # (each attribute access of MjData makes a new view)
            self._data, self._ctrl = data, data.ctrl
        ctrl = self._ctrl
        _actuate(u, self._pending, self._slot, ctrl, *self._constants)
        if len(self._pending):
            self._slot = (self._slot + 1) % len(self._pending)
        return ctrl


@numba.njit(cache=True)
def _actuate(
    u, pending, slot, ctrl, limit, load_fraction, friction, frictionloss, motors
):  # pragma: no cover - compiled
    """The arithmetic of :meth:`Actuators.apply`: the command of ``len(pending)`` ticks
    ago (``pending[slot]``, replaced by ``u``) saturated into ``ctrl``; with a load
    fraction, each motor's dry friction ``friction + load_fraction |ctrl|``."""
    delayed = pending.shape[0] > 0
    for i in range(u.shape[0]):
        if delayed:
            x = pending[slot, i]
            pending[slot, i] = u[i]
        else:
            x = u[i]
        c = np.minimum(np.maximum(x, -limit), limit)
        ctrl[i] = c
        if load_fraction:
            frictionloss[motors[i]] = np.abs(c) * load_fraction + friction
