"""How a walk coped with the ground: slips, scuffs and the speed it kept.

Read from a :class:`robots.trajectory.Trajectory` whose ``extra`` holds the stance foot's
position at every tick (``stance_foot_xz`` for AMBER, ``stance_foot_xy`` for Cassie) and
the times of the swing foot's early touches (``scuff_times``); both simulators record them
on every arena (:mod:`robots.arenas`).
"""

from __future__ import annotations

import numpy as np

from robots.trajectory import Trajectory

__all__ = ["ground_metrics", "SLIP_THRESHOLD"]

#: A stance foot that moves farther than this over the ground during its stance slipped [m].
SLIP_THRESHOLD = 0.02


def _stance_runs(stance: np.ndarray) -> list[slice]:
    """Slices of the ticks with the same stance leg, in order."""
    if len(stance) == 0:
        return []
    cuts = np.flatnonzero(np.diff(stance)) + 1
    edges = [0, *cuts.tolist(), len(stance)]
    return [slice(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


def ground_metrics(
    traj: Trajectory, *, horizontal: np.ndarray, distance: float, expected_distance: float
) -> dict[str, float]:
    """Slips, scuffs and speed kept of one episode.

    Args:
        traj: the episode.
        horizontal: the stance foot's horizontal position at each tick ``(N, k)`` [m]
            (``k = 1`` for a planar robot, 2 otherwise).
        distance: how far the base went along its direction of travel [m].
        expected_distance: how far the walk should have taken the base along its
            direction of travel in the time it walked [m] (its gait's or its command's).

    Returns:
        ``slips``: stance phases in which the stance foot moved more than
        :data:`SLIP_THRESHOLD` from where it landed; ``slip_distance``: the largest such
        movement of any stance phase [m]; ``scuffs``: early touches of the swing foot;
        ``speed_kept``: distance made along the expected direction / ``expected_distance``
        (1 when there was nowhere to go: an expected distance under 0.1 m).
    """
    p = np.asarray(horizontal, dtype=float).reshape(len(traj.t), -1)
    slips, worst = 0, 0.0
    for run in _stance_runs(np.asarray(traj.stance)):
        seg = p[run]
        moved = float(np.max(np.linalg.norm(seg - seg[0], axis=1))) if len(seg) else 0.0
        slips += moved > SLIP_THRESHOLD
        worst = max(worst, moved)
    out = {
        "slips": float(slips),
        "slip_distance": worst,
        "scuffs": float(np.asarray(traj.extra.get("scuff_times", ())).size),
    }
    if abs(expected_distance) < 0.1 or len(traj.t) < 2:
        out["speed_kept"] = 1.0
    else:
        out["speed_kept"] = float(distance) / float(expected_distance)
    return out
