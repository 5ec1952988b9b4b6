"""Saturation during a strike's transient and sustained saturation."""

import numpy as np
import pytest

from gains_gym.metrics import STRIKE_TRANSIENT, walking_metrics
from robots.trajectory import Trajectory


def _trajectory(u, t, impacts):
    n, m = u.shape
    return Trajectory(
        t=t, q=np.zeros((n, 7)), v=np.zeros((n, 7)), u=u, u_ff=u, y=np.zeros((n, 4)),
        dy=np.zeros((n, 4)), V=np.zeros(n), Vdot=np.zeros(n), qp_ok=np.ones(n, bool),
        stance=np.zeros(n, int), base=np.zeros((n, 3)), joint_velocity=np.zeros((n, m)),
        impacts=np.asarray(impacts, float), impact_velocity=np.ones(len(impacts)),
        output_names=("a", "b", "c", "d"), torque_limit=np.full(m, 22.0), total_mass=21.6,
    )  # fmt: skip


def test_saturation_in_a_strikes_transient_is_not_sustained():
    t = np.arange(2000) * 5e-4  # 1 s at 2 kHz
    u = np.zeros((2000, 4))
    strikes = [0.2, 0.6]
    for s in strikes:  # at the limit during the first half of each transient
        u[(t >= s) & (t < s + STRIKE_TRANSIENT / 2), 1] = -22.0
    u[(t >= 0.9) & (t < 0.95), 2] = 22.0  # and once far from any strike
    m = walking_metrics(_trajectory(u, t, strikes))
    assert m["saturation_fraction"] == pytest.approx(0.15, abs=2e-3)
    assert m["sustained_saturation"] == pytest.approx(0.05, abs=2e-3)
    no_strikes = walking_metrics(_trajectory(u, t, []))
    assert no_strikes["sustained_saturation"] == no_strikes["saturation_fraction"]
