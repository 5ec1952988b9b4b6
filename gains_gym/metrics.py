"""Walking metrics of one episode, and scores made of named, weighted terms.

:func:`walking_metrics` turns a :class:`robots.trajectory.Trajectory` into a flat
``{name: float}`` dict whose values are always finite (a fall truncates the time series;
metrics that need data use what is there or a documented worst value).
:class:`ScoreTerms` makes a score from metrics as a weighted sum whose terms share the
metrics' names, so ``score == sum(terms.values())`` holds by construction.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration, UnknownName
from robots.trajectory import Trajectory

__all__ = ["walking_metrics", "ScoreTerms", "GRAVITY", "OSCILLATION_CUTOFF", "STRIKE_TRANSIENT"]

GRAVITY = 9.81  # [m/s^2]
#: Torque content above this frequency counts as oscillation [Hz]: the gaits' own torques
#: (steps at about 2 Hz, their harmonics) lie below it.
OSCILLATION_CUTOFF = 10.0
#: The time after a foot strike during which the controller still answers the strike
#: (``sustained_saturation`` leaves it out) [s]: a fifth to a quarter of a step; on AMBER
#: the gear trains' ringing after a strike (25-80 Hz, damping ratio 0.1: 64 ms to fall by
#: e at 25 Hz) has mostly died out by then.
STRIKE_TRANSIENT = 0.1


def _oscillation(u: np.ndarray, dt: float) -> float:
    """RMS of the norm of ``u (N, m)``'s content above :data:`OSCILLATION_CUTOFF` [N m]."""
    from scipy.signal import butter, sosfiltfilt

    if dt <= 0 or len(u) < 64 or 0.5 / dt <= OSCILLATION_CUTOFF:
        return 0.0
    sos = butter(4, OSCILLATION_CUTOFF, btype="highpass", fs=1.0 / dt, output="sos")
    high = sosfiltfilt(sos, np.asarray(u, dtype=float), axis=0)
    return float(np.sqrt(np.mean(np.sum(high**2, axis=1))))


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else 0.0


def walking_metrics(
    traj: Trajectory, *, limit_margin: float = 0.99, strike_transient: float = STRIKE_TRANSIENT
) -> dict[str, float]:
    """Named metrics of an episode.

    Returns (units in brackets):
        ``rms_<output>``: RMS output error per output [rad or m];
        ``tracking_rms``: RMS over all outputs [rad or m];
        ``mean_V``: mean CLF value;
        ``torque_tv``: torque total variation per second, sum over joints [N m / s];
        ``torque_chatter``: RMS over time of the torques' second difference (tick to tick),
        summed over joints [N m] -- white-noise-like chatter scores high, smooth walking low;
        ``torque_oscillation``: RMS over time of the norm of the torques' content above
        :data:`OSCILLATION_CUTOFF` (a zero-phase fourth-order Butterworth high-pass) [N m]
        -- the shaking a person sees and hears (a gear train's resonance, bang-bang at
        the limits), which the tick-to-tick second difference misses at tens of hertz;
        ``peak_torque``: largest absolute torque [N m];
        ``saturation_fraction``: fraction of ticks with a joint at ``limit_margin`` of its bound;
        ``sustained_saturation``: the same, counting as saturated only the ticks more than
        ``strike_transient`` [s] after the last foot strike (the strike's transient, whose
        torques a person does not see, left out) [-];
        ``steps``: foot strikes that switched the stance leg;
        ``speed``: average forward speed of the base [m/s];
        ``cost_of_transport``: positive mechanical work / (m g distance) (large when no progress);
        ``step_time_std``: standard deviation of step durations [s];
        ``impact_velocity``: mean swing-foot speed at strike [m/s];
        ``walked_time``: time until the fall or the end [s];
        ``fell``, ``diverged``: 0 or 1;
        ``qp_failures``: ticks at which the QP failed.
    """
    n = len(traj.t)
    dt = float(np.median(np.diff(traj.t))) if n > 1 else 0.0
    duration = max(traj.duration, dt, 1e-9)
    out: dict[str, float] = {}
    for i, name in enumerate(traj.output_names):
        out[f"rms_{name}"] = _rms(traj.y[:, i]) if n else 0.0
    out["tracking_rms"] = _rms(traj.y) if n else 0.0
    out["mean_V"] = float(np.mean(traj.V)) if n else 0.0
    du = np.abs(np.diff(traj.u, axis=0)).sum() if n > 1 else 0.0
    out["torque_tv"] = float(du) / duration
    if n > 2:
        d2 = np.diff(traj.u, n=2, axis=0)
        out["torque_chatter"] = float(np.sqrt(np.mean(np.sum(d2**2, axis=1))))
    else:
        out["torque_chatter"] = 0.0
    out["torque_oscillation"] = _oscillation(traj.u, dt)
    out["peak_torque"] = float(np.max(np.abs(traj.u))) if n else 0.0
    at_limit = np.any(np.abs(traj.u) >= limit_margin * np.asarray(traj.torque_limit), axis=1)
    out["saturation_fraction"] = float(np.mean(at_limit)) if n else 0.0
    strikes = np.asarray(traj.impacts, dtype=float)
    last = np.searchsorted(strikes, traj.t, side="right") - 1  # the strike before each tick
    since = traj.t - strikes[np.clip(last, 0, None)] if strikes.size else np.full(n, np.inf)
    transient = (last >= 0) & (since < strike_transient)
    out["sustained_saturation"] = float(np.mean(at_limit & ~transient)) if n else 0.0
    out["steps"] = float(len(traj.impacts))
    distance = float(traj.base[-1, 0] - traj.base[0, 0]) if n else 0.0
    out["speed"] = distance / duration
    power = np.maximum(np.sum(traj.u * traj.joint_velocity, axis=1), 0.0) if n else np.zeros(0)
    work = float(np.sum(power) * dt)
    # No progress: report the work per 1 cm, a large but finite cost.
    out["cost_of_transport"] = work / (traj.total_mass * GRAVITY * max(abs(distance), 0.01))
    steps = np.diff(traj.impacts) if len(traj.impacts) > 1 else np.zeros(0)
    out["step_time_std"] = float(np.std(steps)) if steps.size else 0.0
    iv = np.asarray(traj.impact_velocity)
    out["impact_velocity"] = float(np.mean(iv)) if iv.size else 0.0
    out["walked_time"] = duration
    out["fell"] = float(bool(traj.fell))
    out["diverged"] = float(bool(traj.diverged))
    out["qp_failures"] = float(np.sum(~np.asarray(traj.qp_ok, dtype=bool)))
    for k, v in out.items():
        if not np.isfinite(v):
            out[k] = 1e6 if v > 0 else -1e6
    return out


@dataclass(frozen=True)
class ScoreTerms:
    """A score as a weighted sum of named metrics: ``score = sum_k w_k * metrics[k]``.

    Attributes:
        weights: ``{metric name: weight}``; negative weights penalize.
        offset: constant added to the score (e.g. so a good episode scores above 0).
    """

    weights: Mapping[str, float] = field(default_factory=dict)
    offset: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.weights, Mapping):
            raise InvalidConfiguration(
                f"Score weights must be a mapping {{metric name: weight}}, got {self.weights!r}."
            )
        weights = {k: values.real(f"Score weight of {k!r}", w) for k, w in self.weights.items()}
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "offset", values.real("Score offset", self.offset))

    def terms(self, metrics: Mapping[str, float]) -> dict[str, float]:
        """The weighted terms, keyed like the metrics (plus ``"offset"`` if nonzero)."""
        missing = [k for k in self.weights if k not in metrics]
        if missing:
            raise UnknownName("metric", missing[0], metrics)
        out = {k: float(w) * float(metrics[k]) for k, w in self.weights.items()}
        if self.offset:
            out["offset"] = float(self.offset)
        return out

    def score(self, metrics: Mapping[str, float]) -> float:
        """``sum(terms(metrics).values())``."""
        return float(sum(self.terms(metrics).values()))
