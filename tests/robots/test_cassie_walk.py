"""What must hold: Cassie walks under the paper's learned gains (issue 4)."""

from __future__ import annotations

import numpy as np
import pytest

from gains_gym.envs.cassie import BAD_GAINS, cassie_metrics
from robots.cassie.controller import PAPER_GAINS
from robots.cassie.simulate import simulate


def test_walks_in_place_for_two_seconds():
    traj = simulate(PAPER_GAINS, duration=2.0, command=(0.0, 0.0))
    m = cassie_metrics(traj)
    assert not traj.fell and not traj.diverged
    assert m["walked_time"] > 1.99 and m["steps"] >= 4
    assert m["qp_failures"] == 0
    assert 0.85 < np.min(traj.base[:, 2]) and np.max(np.abs(traj.base[:, 1])) < 0.3


@pytest.mark.parametrize("preset", ["lab", "ideal"])
def test_the_swing_foot_lands_softly_and_on_time(preset):
    """Issue 11's soft landing: over a 3 s walk in place (the strikes after the first two),
    the swing toe comes down well below the earlier 1.2-1.5 m/s, at the gait's touchdown
    phase, with no motor at a bound for long, under both presets."""
    from robots.cassie.hardware import preset as hardware_preset

    hw = hardware_preset(preset)
    traj = simulate(PAPER_GAINS, duration=3.0, command=(0.0, 0.0), hardware=hw)
    m = cassie_metrics(traj)
    assert not traj.fell and m["steps"] >= 6
    assert 0.2 < m["landing_speed"] < 0.8  # [m/s]
    assert 0.95 < m["strike_phase"] < 1.05
    assert m["saturation_fraction"] < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("command", [(0.0, 0.0), (0.5, 0.0), (0.0, 0.2)], ids=str)
def test_paper_gains_walk_ten_seconds(command):
    traj = simulate(PAPER_GAINS, duration=10.0, command=command)
    m = cassie_metrics(traj)
    assert not traj.fell and m["walked_time"] > 9.99
    # the last steps walk at the commanded velocity
    v = traj.extra["step_velocity"][-6:]
    assert np.allclose(v.mean(axis=0), command, atol=0.1)


@pytest.mark.slow
def test_paper_gains_track_better_than_a_bad_corner():
    good = cassie_metrics(simulate(PAPER_GAINS, duration=5.0, command=(0.3, 0.0)))
    bad = cassie_metrics(simulate(BAD_GAINS, duration=5.0, command=(0.3, 0.0)))
    assert good["tuned_rms"] < bad["tuned_rms"]
