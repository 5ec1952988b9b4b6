"""Maps between the pinned gait coordinates and MuJoCo's ``qpos``/``qvel``.

Pinned ``q = [q_sf, q_sk, q_sh, q_nsh, q_nsk]`` (see :mod:`robots.amber.symbolic`);
MuJoCo ``qpos = [x, z, pitch, left_hip, left_knee, right_hip, right_knee]`` with the hip
at ``(x, z)``. ``stance`` is the stance leg index (0 left, 1 right).
"""

from __future__ import annotations

import numpy as np

from robots.amber.constants import DEFAULT_PARAMETERS, AmberParameters
from robots.amber.model import HIP_QPOS, KNEE_QPOS, QPOS_PITCH, QPOS_X, QPOS_Z

__all__ = ["pinned_to_mujoco", "mujoco_to_pinned", "actuated_indices"]


def actuated_indices(stance: int) -> np.ndarray:
    """qpos/qvel indices of ``[stance knee, stance hip, swing hip, swing knee]`` (4,)."""
    sw = 1 - stance
    return np.array([KNEE_QPOS[stance], HIP_QPOS[stance], HIP_QPOS[sw], KNEE_QPOS[sw]])


def pinned_to_mujoco(
    q: np.ndarray,
    qd: np.ndarray,
    stance: int,
    foot_x: float = 0.0,
    params: AmberParameters = DEFAULT_PARAMETERS,
) -> tuple[np.ndarray, np.ndarray]:
    """Pinned state (5,), (5,), stance foot on the floor at ``foot_x`` -> qpos, qvel (7,)."""
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    th1, th2 = q[0], q[0] + q[1]
    w1, w2 = qd[0], qd[0] + qd[1]
    ls, lt = params.shank_length, params.thigh_length
    hip = np.array([-ls * np.sin(th1) - lt * np.sin(th2), ls * np.cos(th1) + lt * np.cos(th2)])
    hip_v = np.array(
        [
            -ls * np.cos(th1) * w1 - lt * np.cos(th2) * w2,
            -ls * np.sin(th1) * w1 - lt * np.sin(th2) * w2,
        ]
    )
    qpos = np.zeros(7)
    qvel = np.zeros(7)
    qpos[QPOS_X] = foot_x + hip[0]
    qpos[QPOS_Z] = params.foot_radius + hip[1]
    qpos[QPOS_PITCH] = -(q[0] + q[1] + q[2])
    qvel[QPOS_X], qvel[QPOS_Z] = hip_v
    qvel[QPOS_PITCH] = -(qd[0] + qd[1] + qd[2])
    idx = actuated_indices(stance)
    qpos[idx] = q[1:]
    qvel[idx] = qd[1:]
    return qpos, qvel


def mujoco_to_pinned(
    qpos: np.ndarray, qvel: np.ndarray, stance: int
) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo qpos, qvel (7,) -> pinned q, qd (5,) for stance leg ``stance``.

    Only angles are used (the foot position does not enter the pinned coordinates).
    """
    idx = actuated_indices(stance)
    q = np.empty(5)
    qd = np.empty(5)
    q[1:] = np.asarray(qpos)[idx]
    qd[1:] = np.asarray(qvel)[idx]
    q[0] = -qpos[QPOS_PITCH] - q[1] - q[2]
    qd[0] = -qvel[QPOS_PITCH] - qd[1] - qd[2]
    return q, qd
