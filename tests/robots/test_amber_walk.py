"""AMBER-3M walks in MuJoCo under the CLF-QP+ with its own gait (and bad gains do not)."""

import numpy as np
import pytest

from gains_gym.metrics import walking_metrics
from robots.amber.gait import OUTPUT_NAMES, load_gait
from robots.amber.hardware import IDEAL, HardwareModel
from robots.amber.simulate import InitialState, SimulationConfig, simulate

LEARNED = np.array([750.0, 100.0, 300.0, 100.0, 0.125, 2.0])
SOFT = np.array([100.0, 100.0, 10.0, 10.0, 0.2, 1.0])  # every gain at its softest
STIFF = np.array([1500.0, 1500.0, 300.0, 300.0, 0.08, 5.0])  # every gain at its stiffest


def chatter(traj):
    d2 = np.diff(traj.u, n=2, axis=0)
    return float(np.sqrt(np.mean(np.sum(d2**2, axis=1))))


@pytest.fixture(scope="module")
def learned_walk():
    return simulate(LEARNED, SimulationConfig(duration=3.0))


def test_learned_gains_walk_three_seconds(learned_walk):
    tr = learned_walk
    assert not tr.fell and not tr.diverged
    assert len(tr.impacts) >= 4
    m = walking_metrics(tr)
    gait = load_gait()
    assert m["speed"] == pytest.approx(gait.speed, rel=0.25)
    assert m["tracking_rms"] < 0.03
    assert m["qp_failures"] == 0
    # The robot carries itself: the hip moved forward by about speed * time.
    assert tr.base[-1, 0] - tr.base[0, 0] > 0.4 * gait.speed * 3.0
    # Steps alternate legs.
    switches = np.flatnonzero(np.diff(tr.stance))
    assert len(switches) == len(tr.impacts)


def test_trajectory_fields_are_filled(learned_walk):
    tr = learned_walk
    n = len(tr.t)
    assert n == 6000
    assert tr.q.shape == (n, 7) and tr.v.shape == (n, 7)
    assert tr.u.shape == tr.u_ff.shape == (n, 4)
    assert tr.y.shape == tr.dy.shape == (n, 4)
    assert tr.V.shape == tr.Vdot.shape == tr.qp_ok.shape == tr.stance.shape == (n,)
    assert tr.base.shape == (n, 3) and tr.joint_velocity.shape == (n, 4)
    assert tr.output_names == OUTPUT_NAMES
    assert len(tr.impact_velocity) == len(tr.impacts)
    assert np.all(np.abs(tr.u) <= tr.torque_limit + 1e-12)
    assert set(tr.timings) >= {"dynamics", "qp", "simulation"}
    assert np.all(np.isfinite(tr.u_ff)) and np.all(tr.V >= 0)
    assert tr.total_mass > 21.5  # the plant's torso is heavier than the model's


def test_ideal_hardware_tracks_almost_perfectly():
    tr = simulate(LEARNED, SimulationConfig(duration=1.2, hardware=IDEAL))
    assert not tr.fell and len(tr.impacts) >= 2
    assert walking_metrics(tr)["tracking_rms"] < 0.003


def test_soft_gains_trip_and_stiff_gains_chatter(learned_walk):
    soft = simulate(SOFT, SimulationConfig(duration=4.0))
    assert soft.fell
    stiff = simulate(STIFF, SimulationConfig(duration=1.5))
    assert chatter(stiff) > 2.5 * chatter(learned_walk)


def test_episodes_are_reproducible():
    hw = HardwareModel(angle_noise=2e-4)
    init = InitialState(position_noise=0.01)
    a = simulate(LEARNED, SimulationConfig(duration=0.3, hardware=hw), init=init, seed=3)
    b = simulate(LEARNED, SimulationConfig(duration=0.3, hardware=hw), init=init, seed=3)
    c = simulate(LEARNED, SimulationConfig(duration=0.3, hardware=hw), init=init, seed=4)
    np.testing.assert_array_equal(a.u, b.u)
    assert not np.array_equal(a.u, c.u)


def test_divergence_is_recorded_not_raised():
    qpos, qvel = load_gait().initial_state()
    qvel = qvel.copy()
    qvel[3] = np.nan
    tr = simulate(
        LEARNED,
        SimulationConfig(duration=0.5),
        init=InitialState(qpos=tuple(qpos), qvel=tuple(qvel)),
    )
    assert tr.diverged and len(tr.t) >= 1
    assert np.isfinite(walking_metrics(tr)["tracking_rms"])


@pytest.mark.slow
def test_learned_gains_walk_ten_seconds():
    tr = simulate(LEARNED, SimulationConfig(duration=10.0))
    assert not tr.fell and not tr.diverged
    assert len(tr.impacts) >= 15
