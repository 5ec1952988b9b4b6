"""gains_gym/CassieGains-v0: checker, bad gains, reward terms, and Cassie walking."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gains_gym  # noqa: F401
from gains_core.errors import InvalidConfiguration, InvalidGains
from gains_gym.envs.cassie import (
    DEFAULT_COMMAND,
    DEFAULT_UTILITY_WEIGHTS,
    PAPER_GAINS_IN_BOX,
    CassieGainsEnv,
)
from gains_gym.utilities import MetricUtility
from robots.cassie.controller import PAPER_GAINS
from robots.cassie.simulate import VelocitySchedule


def test_env_checker_passes():
    env = gym.make("gains_gym/CassieGains-v0", duration=0.05).unwrapped
    check_env(env, skip_render_check=True)


def test_bad_gains_are_rejected_with_a_clear_error():
    env = CassieGainsEnv(duration=0.05)
    env.reset(seed=0)
    bad = PAPER_GAINS_IN_BOX.copy()
    bad[0] = 1e6
    with pytest.raises(InvalidGains, match="q_pelvis_roll_pos"):
        env.step(bad)
    with pytest.raises(InvalidGains):
        env.step(np.r_[PAPER_GAINS_IN_BOX[:11], np.nan])
    with pytest.raises(InvalidGains):
        env.step(PAPER_GAINS_IN_BOX[:6])
    with pytest.raises(InvalidGains, match="q_pelvis_pitch_pos=1700"):
        env.step(PAPER_GAINS)  # the paper's a2 lies outside the paper's own box
    with pytest.raises(InvalidConfiguration):
        CassieGainsEnv(duration=-1.0)
    with pytest.raises(InvalidConfiguration):
        CassieGainsEnv(command=(1.0, 2.0, 3.0, 4.0))
    # beyond the gait library's grid (vx -0.6..1.2, vy -0.4..0.4 m/s) the controller clamps
    for command in ((9.0, 0.0), (0.0, -0.5), [(0.0, 0.3, 0.0), (2.0, 1.5, 0.0)]):
        with pytest.raises(InvalidConfiguration, match="outside the gait library's velocities"):
            CassieGainsEnv(command=command)
    CassieGainsEnv(command=(1.2, 0.4))  # its corner is fine
    # and simulate() itself, called without the environment, refuses it the same way
    from robots.cassie.simulate import simulate

    with pytest.raises(InvalidConfiguration, match="outside the gait library's velocities"):
        simulate(PAPER_GAINS_IN_BOX, duration=0.01, command=(9.0, 0.0))


def test_short_walk_reward_terms_and_utility():
    env = CassieGainsEnv(duration=1.5, return_trajectory=True, timings_in_info=True)
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(PAPER_GAINS_IN_BOX)
    assert terminated and not truncated
    m = info["metrics"]
    assert obs.shape == (len(env.metric_names),)
    assert np.allclose(obs, [m[k] for k in env.metric_names])
    assert reward == pytest.approx(sum(info["reward_terms"].values()))
    assert m["fell"] == 0.0 and m["steps"] >= 3 and m["qp_failures"] == 0
    assert m["tuned_rms"] < 0.05
    assert set(info["timings"]) == {"dynamics", "qp", "simulation"}
    assert info["trajectory"]["u"].shape[1] == 10
    u = MetricUtility(DEFAULT_UTILITY_WEIGHTS)(PAPER_GAINS_IN_BOX, m)
    assert np.isfinite(u)


def test_velocity_schedule_validation():
    s = VelocitySchedule((0.0, 2.0), ((0.0, 0.0), (0.5, 0.0)))
    assert np.allclose(s(1.0), [0, 0]) and np.allclose(s(3.0), [0.5, 0])
    with pytest.raises(InvalidConfiguration):
        VelocitySchedule((1.0,), ((0.0, 0.0),))


def test_a_velocity_schedule_of_segments_constants_and_bad_input():
    """``VelocitySchedule.of`` (what the environment and ``simulate`` accept): rows of
    ``(t_start, vx, vy)``, a constant ``(vx, vy)``, a schedule; anything else refused with
    the forms in the message."""
    s = VelocitySchedule.of(DEFAULT_COMMAND)
    assert s.times == (0.0, 2.0, 6.0) and np.allclose(s(3.0), [0.3, 0.0])
    assert np.allclose(VelocitySchedule.of((0.5, 0.1))(9.0), [0.5, 0.1])
    assert VelocitySchedule.of(s) is s
    for bad in ({"vx": 0.5}, "fast", (1.0, 2.0, 3.0), [[0.0, 1.0]], [("a", 1, 2)]):
        with pytest.raises(InvalidConfiguration, match="t_start, vx, vy"):
            VelocitySchedule.of(bad)


@pytest.mark.slow
def test_render_rgb_array():
    env = CassieGainsEnv(duration=0.2, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(PAPER_GAINS_IN_BOX)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8


def test_problem_utility_carries_the_calibrated_label_thresholds():
    from gains_gym.envs.cassie import DEFAULT_LABEL_THRESHOLDS
    from gains_gym.operators import make_operator
    from gains_gym.problems import make_problem

    problem = make_problem("cassie", duration=0.5)
    assert problem.utility.label_thresholds == DEFAULT_LABEL_THRESHOLDS
    op = make_operator("synthetic", problem.utility, seed=0, flip_probability=0.1)
    assert tuple(op.thresholds) == DEFAULT_LABEL_THRESHOLDS
    problem.close()
    # Other weights are not calibrated with these thresholds: the operator's defaults.
    other = make_problem("cassie", duration=0.5, utility_weights={"speed": 1.0})
    assert other.utility.label_thresholds is None
    other.close()


def test_hardware_presets_and_pushes_are_options():
    from gains_core.errors import UnknownName
    from robots.cassie.hardware import IDEAL, LAB

    assert CassieGainsEnv(duration=0.05).hardware == LAB  # the default
    assert CassieGainsEnv(duration=0.05, hardware="ideal").hardware == IDEAL
    assert CassieGainsEnv(duration=0.05, hardware={"delay_ticks": 2}).hardware.delay_ticks == 2
    with pytest.raises(UnknownName, match="lab"):
        CassieGainsEnv(hardware="labb")
    with pytest.raises(UnknownName, match="impulse"):
        CassieGainsEnv(pushes={"impluse": 10})
    with pytest.raises(InvalidConfiguration, match="true or false"):
        CassieGainsEnv(qp_interior_shortcut="yes")
    env = CassieGainsEnv(duration=1.0, pushes={"impulse": 12.0, "window": [0.4, 0.4]})
    env.reset(seed=3)
    _, _, _, _, a = env.step(PAPER_GAINS_IN_BOX)
    pushes = env.last_trajectory.extra["pushes"]
    env.reset(seed=3)
    _, _, _, _, b = env.step(PAPER_GAINS_IN_BOX)
    assert pushes == env.last_trajectory.extra["pushes"] and a["metrics"] == b["metrics"]
    assert len(pushes) == 1 and pushes[0]["time"] == 0.4
    assert np.linalg.norm(pushes[0]["force"]) == pytest.approx(120.0)
    assert a["metrics"]["pushes"] == 1.0


def test_recentering_counts_wandering_and_the_outcome_names_it():
    from gains_gym.envs.cassie import cassie_outcome, recenter_count

    t = np.arange(0, 10, 0.01)
    still = np.zeros((len(t), 2))
    cmd = np.zeros((len(t), 2))
    assert recenter_count(t, still, np.zeros(len(t)), cmd) == 0
    drift = np.column_stack([0.12 * t, np.zeros_like(t)])  # walks off at 0.12 m/s
    assert recenter_count(t, drift, np.zeros(len(t)), cmd) == 2  # at 0.5 m and 1.0 m
    # the same motion commanded by the joystick is no wandering
    assert recenter_count(t, drift, np.zeros(len(t)), np.tile([0.12, 0.0], (len(t), 1))) == 0
    turning = 0.05 * t  # 0.05 rad/s: 20 degrees after 7 s
    assert recenter_count(t, still, turning, cmd) == 1
    base = {"fell": 0.0, "diverged": 0.0, "torque_chatter": 5.0, "saturation_fraction": 0.0,
            "recenters": 0.0}  # fmt: skip
    assert cassie_outcome(base) == "walk"
    assert cassie_outcome({**base, "recenters": 1.0}) == "wander"
    assert cassie_outcome({**base, "saturation_fraction": 0.2}) == "chatter"
    assert cassie_outcome({**base, "torque_chatter": 20.0, "fell": 1.0}) == "fall"


def test_the_interior_shortcut_is_an_option_of_the_same_walk():
    """``qp_interior_shortcut=True`` walks the same episode up to the solver's tolerance
    (exact sensing; under ``lab`` a quantized reading flips where round-off differs)."""
    a = CassieGainsEnv(duration=0.5, hardware="ideal")
    b = CassieGainsEnv(duration=0.5, hardware="ideal", qp_interior_shortcut=True)
    out = []
    for env in (a, b):
        env.reset(seed=4)
        env.step(PAPER_GAINS_IN_BOX)
        out.append(env.last_trajectory)
    np.testing.assert_allclose(out[1].q, out[0].q, atol=1e-7)
    assert not out[1].fell
