"""What one simulated episode produced, as plain arrays.

Every robot returns a :class:`Trajectory` from its simulation; walking metrics
(``gains_gym.metrics``) read only these fields. Arrays are sampled at the control rate:
``N`` ticks, ``n_q`` configuration coordinates, ``n_v`` velocity coordinates, ``m``
actuators, ``p`` outputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Trajectory"]


@dataclass
class Trajectory:
    """Time series of one episode.

    Attributes:
        t: time [s], ``(N,)``.
        q: MuJoCo ``qpos`` [m, rad], ``(N, n_q)``.
        v: MuJoCo ``qvel`` [m/s, rad/s], ``(N, n_v)``.
        u: applied joint torques [N m], ``(N, m)``.
        u_ff: nominal (feed-forward) torques of the gait [N m], ``(N, m)``; NaN if unknown.
        y: output errors ``y_a - y_d`` [rad or m], ``(N, p)``.
        dy: output error rates [rad/s or m/s], ``(N, p)``.
        V: CLF value ``V(eta)``, ``(N,)``.
        Vdot: ``V_dot`` the QP planned, ``(N,)``.
        qp_ok: whether the QP solved at that tick, ``(N,)``.
        stance: index of the stance leg (0 or 1), ``(N,)``.
        base: floating-base position ``(x, y, z)`` [m], ``(N, 3)``.
        joint_velocity: actuated joint velocities [rad/s], ``(N, m)``.
        impacts: times of foot strikes that switched the stance leg [s].
        impact_velocity: swing-foot speed at each strike [m/s].
        output_names: names of the ``p`` outputs.
        torque_limit: per-actuator torque bound [N m], ``(m,)``.
        total_mass: robot mass [kg].
        fell: the robot fell (base too low, or a body other than a foot touched the ground).
        diverged: the simulation produced non-finite values and was stopped.
        timings: seconds spent per part (``{"dynamics": .., "qp": .., "simulation": ..}``).
        extra: robot-specific series (``{"tuned_y": ..}``, ...).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    u_ff: np.ndarray
    y: np.ndarray
    dy: np.ndarray
    V: np.ndarray
    Vdot: np.ndarray
    qp_ok: np.ndarray
    stance: np.ndarray
    base: np.ndarray
    joint_velocity: np.ndarray
    impacts: np.ndarray
    impact_velocity: np.ndarray
    output_names: tuple[str, ...]
    torque_limit: np.ndarray
    total_mass: float
    fell: bool = False
    diverged: bool = False
    timings: dict[str, float] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Simulated time covered [s]."""
        return float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0

    def as_dict(self) -> dict[str, Any]:
        """Arrays and flags as a dict (for ``info["trajectory"]`` and saving with ``np.savez``)."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__ if k not in ("extra",)}
        out.update({f"extra_{k}": v for k, v in self.extra.items()})
        return out
