"""Cassie's IMU (a VectorNav VN-100 on the pelvis) as a seeded measurement model.

The IMU reads the angular velocity (gyro) [rad/s] and the specific force (accelerometer,
``a - g``: +9.81 m/s^2 up when still) [m/s^2] of the IMU site, in the IMU frame (the site's
axes are the pelvis axes; it sits at ``robots.cassie.model.IMU_POSITION``). MuJoCo gives
the exact values (sensors ``model.IMU_SENSORS``); :class:`Imu` adds what a real sensor does:

* **white noise** of noise density ``N``: per sample ``N sqrt(rate)``. The density is read
  as the random-walk coefficient of the integrated signal (angle random walk [rad/sqrt(s)]
  and velocity random walk [m/s/sqrt(s)], the Allan-variance slope -1/2 of IEEE Std
  952-1997), so the integrated noise grows as ``N sqrt(t)`` whatever the output rate.
* **bias**: a constant drawn per episode at :meth:`Imu.reset` (standard deviation
  ``*_bias_initial``) plus a random walk (rate random walk ``K`` [unit/sqrt(s)]).
* **sample and hold** at the output rate: a new sample when the tick's time reaches the
  next sample instant, the value held until then. A sample is the true value at that tick
  (no anti-aliasing average: a guess; the VN-100's onboard filtering is configurable).
* **saturation** at the measurement range.

The VN-100 figures (:data:`VN100`, from the VectorNav VN-100 product datasheet, IMU
specifications):

* gyro noise density 0.0035 deg/s/sqrt(Hz) (6.1e-5 rad/s/sqrt(Hz)), in-run bias stability
  10 deg/h (4.8e-5 rad/s), range +-2000 deg/s;
* accelerometer noise density 0.14 mg/sqrt(Hz) (1.37e-3 m/s^2/sqrt(Hz)), in-run bias
  stability 0.04 mg (3.9e-4 m/s^2), range +-16 g;
* IMU output rate up to 800 Hz.

Modelling guesses (the datasheet does not give them):

* the initial bias's standard deviation equals the in-run bias stability: the robot stands
  still after its home routine, where the gyro and accelerometer biases can be averaged
  out down to about the stability floor;
* the bias random walk ``K = B sqrt(3 / tau_B)`` with ``tau_B = 100 s``: its Allan
  deviation ``K sqrt(tau / 3)`` reaches the bias stability ``B`` at 100 s, where MEMS
  gyros of this class have their Allan minimum.

The public Oregon State simulation of Cassie (``osudrl/cassie-mujoco-sim``, ``cassie.xml``)
adds white noise of 5e-4 rad/s to the gyro and 1e-2 m/s^2 to the accelerometer per 2 kHz
sample, with no bias and the same ranges (34.9 rad/s, 157 m/s^2). In density terms that is
1.1e-5 rad/s/sqrt(Hz) and 2.2e-4 m/s^2/sqrt(Hz), five to six times below the datasheet;
the repository gives no source for its numbers. :data:`VN100` uses the datasheet
(published, in units that do not depend on the rate, with the biases that make yaw drift);
:data:`OSU_SIM` reproduces the Oregon State noise for comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from gains_core.errors import InvalidConfiguration

__all__ = ["ImuModel", "Imu", "IDEAL", "VN100", "OSU_SIM", "G0"]

#: Standard gravity, for the datasheet's mg and g [m/s^2].
G0 = 9.80665
_DEG = math.pi / 180.0
#: Time at which the bias random walk's Allan deviation reaches the bias stability [s]
#: (a guess, see the module docstring).
BIAS_TIME = 100.0
#: Noise samples drawn from the generator at once (the readings do not depend on it).
_BLOCK = 1024
# Layout of the sample clock's int buffer (Imu._ints): ticks so far, the latest sample's
# number, the next row of the offsets, the offsets' rows, then the flags per_tick (a
# sample every tick), noisy, clip.
_I_TICK, _I_SAMPLE, _I_ROW, _I_ROWS, _I_PER_TICK, _I_NOISY, _I_CLIP = range(7)


@dataclass(frozen=True)
class ImuModel:
    """Noise, bias, rate and range of a 6-axis IMU (see the module docstring).

    Attributes:
        gyro_noise_density: gyro white noise (angle random walk) [rad/s/sqrt(Hz)].
        gyro_bias_initial: standard deviation of the per-axis gyro bias at reset [rad/s].
        gyro_bias_walk: gyro bias random walk (rate random walk) [rad/s/sqrt(s)].
        accel_noise_density: accelerometer white noise (velocity random walk)
            [m/s^2/sqrt(Hz)].
        accel_bias_initial: standard deviation of the per-axis accelerometer bias at
            reset [m/s^2].
        accel_bias_walk: accelerometer bias random walk [m/s^2/sqrt(s)].
        rate: output rate [Hz], samples held between; ``None``: a new sample every tick.
        gyro_range: gyro saturation [rad/s]; ``None``: unbounded.
        accel_range: accelerometer saturation [m/s^2]; ``None``: unbounded.
    """

    gyro_noise_density: float = 0.0
    gyro_bias_initial: float = 0.0
    gyro_bias_walk: float = 0.0
    accel_noise_density: float = 0.0
    accel_bias_initial: float = 0.0
    accel_bias_walk: float = 0.0
    rate: float | None = None
    gyro_range: float | None = None
    accel_range: float | None = None

    def __post_init__(self) -> None:
        for name in (
            "gyro_noise_density",
            "gyro_bias_initial",
            "gyro_bias_walk",
            "accel_noise_density",
            "accel_bias_initial",
            "accel_bias_walk",
        ):
            x = getattr(self, name)
            if not isinstance(x, (int, float)) or not math.isfinite(x) or x < 0:
                raise InvalidConfiguration(
                    f"ImuModel.{name} must be a finite number >= 0 (0 turns it off), got {x!r}."
                )
        for name in ("rate", "gyro_range", "accel_range"):
            x = getattr(self, name)
            if x is not None and (
                not isinstance(x, (int, float)) or not math.isfinite(x) or x <= 0
            ):
                raise InvalidConfiguration(
                    f"ImuModel.{name} must be a positive finite number or None, got {x!r}."
                )

    @property
    def noisy(self) -> bool:
        """Whether any noise or bias is on."""
        return any(
            getattr(self, n) > 0
            for n in (
                "gyro_noise_density",
                "gyro_bias_initial",
                "gyro_bias_walk",
                "accel_noise_density",
                "accel_bias_initial",
                "accel_bias_walk",
            )
        )


#: No noise, no bias, a sample every tick, no saturation: the readings are the inputs.
IDEAL = ImuModel()

_VN100_GYRO_BIAS = 10.0 * _DEG / 3600.0  # 10 deg/h [rad/s]
_VN100_ACCEL_BIAS = 0.04e-3 * G0  # 0.04 mg [m/s^2]
#: The VN-100 from its datasheet (see the module docstring for the figures and guesses).
VN100 = ImuModel(
    gyro_noise_density=0.0035 * _DEG,
    gyro_bias_initial=_VN100_GYRO_BIAS,
    gyro_bias_walk=_VN100_GYRO_BIAS * math.sqrt(3.0 / BIAS_TIME),
    accel_noise_density=0.14e-3 * G0,
    accel_bias_initial=_VN100_ACCEL_BIAS,
    accel_bias_walk=_VN100_ACCEL_BIAS * math.sqrt(3.0 / BIAS_TIME),
    rate=800.0,
    gyro_range=2000.0 * _DEG,
    accel_range=16.0 * G0,
)
#: The Oregon State ``cassie-mujoco-sim`` IMU: white noise 5e-4 rad/s and 1e-2 m/s^2 per
#: 2 kHz sample (as densities), no bias, every tick, its ranges 34.9 rad/s and 157 m/s^2.
OSU_SIM = ImuModel(
    gyro_noise_density=5e-4 / math.sqrt(2000.0),
    accel_noise_density=1e-2 / math.sqrt(2000.0),
    rate=2000.0,
    gyro_range=34.9,
    accel_range=157.0,
)


class Imu:
    """The IMU's readings from the exact ones, one call per control tick.

    Args:
        model: noise, bias, rate and range.
        dt: control period [s]; the output rate must not exceed ``1 / dt``.
        rng: the only source of randomness (same seed, same readings).
    """

    def __init__(self, model: ImuModel, dt: float, rng: np.random.Generator):
        if not isinstance(model, ImuModel):
            raise InvalidConfiguration(f"Imu needs an ImuModel, got {type(model).__name__}.")
        if not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0:
            raise InvalidConfiguration(f"Imu dt must be a positive period [s], got {dt!r}.")
        if not isinstance(rng, np.random.Generator):
            raise InvalidConfiguration(
                "Imu needs a numpy.random.Generator (e.g. numpy.random.default_rng(seed)), "
                f"got {type(rng).__name__}."
            )
        if model.rate is not None and model.rate * dt > 1.0 + 1e-9:
            raise InvalidConfiguration(
                f"IMU rate {model.rate} Hz is above the tick rate {1.0 / dt:g} Hz; use "
                "rate=None for a sample every tick."
            )
        self.model = model
        self.dt = float(dt)
        self.rng = rng
        rate = 1.0 / self.dt if model.rate is None else float(model.rate)
        m = model
        self._white = np.repeat(
            [m.gyro_noise_density * math.sqrt(rate), m.accel_noise_density * math.sqrt(rate)], 3
        )
        self._walk = np.repeat(
            [m.gyro_bias_walk / math.sqrt(rate), m.accel_bias_walk / math.sqrt(rate)], 3
        )
        self._initial = np.repeat([m.gyro_bias_initial, m.accel_bias_initial], 3)
        self._noisy = m.noisy
        # the kernel's arrays: the reading (6,), the range's lower and upper ends (2, 6),
        # the samples per tick (_imu_views); the sample clock (layout: _I_TICK, ...)
        self._floats = np.zeros(19)
        self._out, self._bounds = _imu_views(self._floats)
        lo = np.array([-(m.gyro_range or np.inf)] * 3 + [-(m.accel_range or np.inf)] * 3)
        self._bounds[:] = (lo, -lo)
        self._lo, self._hi = self._bounds
        self._floats[18] = rate * self.dt
        self._ints = np.zeros(7, dtype=np.int64)
        self._ints[_I_PER_TICK] = model.rate is None
        self._ints[_I_NOISY] = self._noisy
        self._ints[_I_CLIP] = m.gyro_range is not None or m.accel_range is not None
        self.reset()

    def reset(self) -> None:
        """Start an episode: draw the initial biases (and the first block of offsets),
        restart the sample clock."""
        self._bias = self._initial * self.rng.standard_normal(6) if self._noisy else np.zeros(6)
        self._offsets = np.zeros((0, 6))
        self._bias_block = np.zeros((0, 6))
        self._bias_before = self._bias  # the bias before the block's first sample
        self._ints[_I_TICK : _I_ROWS + 1] = (0, -1, 0, 0)
        self._arguments = (self._floats, self._ints, self._offsets)
        if self._noisy:
            self.next_block()

    @property
    def bias(self) -> tuple[np.ndarray, np.ndarray]:
        """The bias of the latest sample: gyro (3,) [rad/s], accelerometer (3,) [m/s^2]."""
        i = self._ints[_I_ROW]
        b = self._bias_before if i == 0 else self._bias_block[i - 1]
        return b[:3].copy(), b[3:].copy()

    def next_block(self) -> None:
        """Offsets (white noise + bias) of the next block of samples: after a compiled
        caller's :func:`_sample_tick` said the block is used up (:meth:`measure` and
        :meth:`reset` call it themselves)."""
        z = self.rng.standard_normal((_BLOCK, 12))
        last = self._bias if len(self._bias_block) == 0 else self._bias_block[-1]
        self._bias_before = last
        self._bias_block = last + np.cumsum(z[:, 6:] * self._walk, axis=0)
        self._offsets = self._bias_block + z[:, :6] * self._white
        self._ints[_I_ROW] = 0
        self._ints[_I_ROWS] = len(self._offsets)
        self._arguments = (self._floats, self._ints, self._offsets)

    def measure(self, gyro_true: np.ndarray, accel_true: np.ndarray):
        """Readings of one tick from the exact gyro (3,) [rad/s] and accelerometer (3,)
        [m/s^2] in the IMU frame.

        Returns:
            ``(gyro (3,), accel (3,))``: views of one buffer that the next call rewrites.
        """
        gyro_true = np.asarray(gyro_true, dtype=float)
        accel_true = np.asarray(accel_true, dtype=float)
        if gyro_true.shape != (3,) or accel_true.shape != (3,):
            raise InvalidConfiguration(
                f"Imu.measure needs gyro and accel of shape (3,), got {gyro_true.shape}, "
                f"{accel_true.shape}."
            )
        if _sample_tick(gyro_true, accel_true, *self._arguments):
            self.next_block()
        out = self._out
        return out[:3], out[3:]

    def kernel_arguments(self) -> tuple:
        """The arguments of the compiled :func:`_sample_tick` after the exact readings,
        ``(floats, ints, offsets)`` (the reading is the first 6 of ``floats``), for a
        caller that compiles its own tick around it: the kernel advances the sample clock
        one tick, as :meth:`measure` does (call one or the other per tick), and when it
        returns True the caller calls :meth:`next_block` before the next tick."""
        return self._arguments


@numba.njit(cache=True)
def _imu_views(floats):  # pragma: no cover - compiled (and called as Python)
    """The reading ``out`` (6,) and the range's ``bounds`` (2, 6) in :class:`Imu`'s float
    buffer (the samples per tick follow them)."""
    return floats[:6], floats[6:18].reshape((2, 6))


@numba.njit(cache=True)
def _sample_tick(gyro, accel, floats, ints, offsets):  # pragma: no cover - compiled
    """One tick of :meth:`Imu.measure` on its buffers: the sample clock advances; at a
    new sample the reading (:func:`_sample`) with the next row of ``offsets`` (when
    noisy), else the last reading held. Returns whether that row was the block's last
    (the caller draws the next block before the next tick)."""
    k = ints[_I_TICK]
    ints[_I_TICK] = k + 1
    if ints[_I_PER_TICK] == 0:
        n = int(k * floats[18] + 1e-9)
        if n == ints[_I_SAMPLE]:
            return False
        ints[_I_SAMPLE] = n
    row = -1
    if ints[_I_NOISY] != 0:
        row = ints[_I_ROW]
        ints[_I_ROW] = row + 1
    out, bounds = _imu_views(floats)
    _sample(gyro, accel, out, row, offsets, bounds, ints[_I_CLIP] != 0)
    return row >= 0 and row + 1 >= ints[_I_ROWS]


@numba.njit(cache=True)
def _sample(gyro, accel, out, row, offsets, bounds, clip):  # pragma: no cover - compiled
    """The arithmetic of a new sample, into ``out`` (6,): the exact gyro (3,) and
    accelerometer (3,) readings, plus ``offsets[row]`` (6,) when ``row >= 0``, then
    limited to ``bounds`` (2, 6) when ``clip`` (a NaN stays NaN)."""
    for j in range(3):
        out[j] = gyro[j]
        out[3 + j] = accel[j]
    if row >= 0:
        for j in range(6):
            out[j] += offsets[row, j]
    if clip:
        for j in range(6):
            out[j] = np.minimum(np.maximum(out[j], bounds[0, j]), bounds[1, j])
