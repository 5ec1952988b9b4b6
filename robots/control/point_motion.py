"""Compiled (numba) motion of a point fixed to a Pinocchio joint, from the joint's terms.

A controller's tick reads a contact point's position and classical acceleration from the
views it keeps of Pinocchio's per-joint arrays (placement, spatial velocity and
acceleration), instead of Pinocchio's frame functions (about 1 us a call from Python).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["point_motion"]


@numba.njit(cache=True)
def point_motion(
    rotation, translation, velocity, acceleration, offset, position, classical
):  # pragma: no cover - compiled
    """The world position ``position`` (3,) [m] of the point at ``offset`` (3,) [m] in a
    joint's frame, and its classical acceleration ``classical`` (3,) [m/s^2] in the world's
    axes, in place.

    ``rotation`` (3, 3), ``translation`` (3,): the joint's placement; ``velocity``,
    ``acceleration`` (6,): its spatial velocity and spatial acceleration (Pinocchio's
    ``data.v`` and ``data.a``: linear, angular, in its own frame). ``p = t + R r`` and
    ``a = R (a_lin + alpha x r + w x (v_lin + w x r))``."""
    r = offset
    w = velocity[3:]
    alpha = acceleration[3:]
    vr = np.empty(3)  # the point's velocity in the joint's frame: v + w x r
    vr[0] = velocity[0] + w[1] * r[2] - w[2] * r[1]
    vr[1] = velocity[1] + w[2] * r[0] - w[0] * r[2]
    vr[2] = velocity[2] + w[0] * r[1] - w[1] * r[0]
    ar = np.empty(3)  # its classical acceleration there: a + alpha x r + w x vr
    ar[0] = acceleration[0] + alpha[1] * r[2] - alpha[2] * r[1] + w[1] * vr[2] - w[2] * vr[1]
    ar[1] = acceleration[1] + alpha[2] * r[0] - alpha[0] * r[2] + w[2] * vr[0] - w[0] * vr[2]
    ar[2] = acceleration[2] + alpha[0] * r[1] - alpha[1] * r[0] + w[0] * vr[1] - w[1] * vr[0]
    for i in range(3):
        acc_p = translation[i]
        acc_a = 0.0
        for j in range(3):
            acc_p += rotation[i, j] * r[j]
            acc_a += rotation[i, j] * ar[j]
        position[i] = acc_p
        classical[i] = acc_a
