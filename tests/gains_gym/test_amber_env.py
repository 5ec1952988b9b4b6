"""gains_gym/AmberGains-v0: Gymnasium conformance, bad input, reward terms, utility."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gains_gym  # noqa: F401
from gains_core.errors import InvalidConfiguration, InvalidGains, UnknownName
from gains_gym.envs.amber import DEFAULT_UTILITY_WEIGHTS, PAPER_GAINS, AmberGainsEnv
from gains_gym.utilities import MetricUtility


@pytest.fixture(scope="module")
def env():
    return AmberGainsEnv(duration=0.3, return_trajectory=True)


def test_env_checker_passes():
    env = gym.make("gains_gym/AmberGains-v0", duration=0.15)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize(
    "gains",
    [
        [750, 100, 300, 100, 0.125],  # too short
        [750, 100, 300, 100, 0.125, np.nan],
        [750, 100, 300, 100, 0.5, 2.0],  # epsilon above its bound
        [50, 100, 300, 100, 0.125, 2.0],  # a1 below its bound
        "fast",
    ],
)
def test_bad_gains_are_rejected(env, gains):
    env.reset(seed=0)
    with pytest.raises(InvalidGains):
        env.step(gains)


def test_bad_options_are_rejected():
    with pytest.raises(UnknownName):
        AmberGainsEnv(hardware="perfect")
    with pytest.raises(UnknownName):
        AmberGainsEnv(initial_state={"speed": 1.0})
    with pytest.raises(UnknownName):
        AmberGainsEnv(solver="nope")
    with pytest.raises(InvalidConfiguration):
        AmberGainsEnv(duration=-1.0)
    with pytest.raises(InvalidConfiguration):
        AmberGainsEnv(initial_state={"position_noise": -0.1})
    with pytest.raises(InvalidConfiguration):
        AmberGainsEnv(hardware={"encoder_bits": 2})
    with pytest.raises(InvalidConfiguration, match="true or false"):
        AmberGainsEnv(qp_interior_shortcut="false")  # bool("false") would be True
    with pytest.raises(InvalidConfiguration, match="timings_in_info"):
        AmberGainsEnv(timings_in_info="no")
    with pytest.raises(InvalidConfiguration, match="return_trajectory"):
        AmberGainsEnv(return_trajectory=None)


def test_step_returns_metrics_reward_terms_and_trajectory(env):
    obs, _ = env.reset(seed=1)
    obs, reward, terminated, truncated, info = env.step(PAPER_GAINS)
    assert terminated and not truncated
    assert obs.shape == (len(env.metric_names),)
    assert env.observation_space.contains(obs)
    for i, name in enumerate(env.metric_names):
        assert obs[i] == info["metrics"][name]
    assert reward == pytest.approx(sum(info["reward_terms"].values()))
    assert set(info["reward_terms"]) - {"offset"} == set(env.score.weights)
    traj = info["trajectory"]
    for key in ("t", "q", "v", "u", "y", "dy", "V", "Vdot", "stance", "qp_ok"):
        assert len(traj[key]) == 600
    assert "timings" not in info
    assert set(env.last_trajectory.timings) >= {"dynamics", "qp", "simulation"}
    assert info["gains"]["epsilon"] == 0.125


def test_same_seed_same_episode():
    env = AmberGainsEnv(duration=0.2, hardware={"angle_noise": 1e-4})
    env.reset(seed=5)
    a = env.step(PAPER_GAINS)[0]
    env.reset(seed=5)
    b = env.step(PAPER_GAINS)[0]
    np.testing.assert_array_equal(a, b)


def test_default_utility_prefers_the_learned_gains():
    env = AmberGainsEnv(duration=3.0)
    utility = MetricUtility(env.default_utility_weights)
    assert env.default_utility_weights is DEFAULT_UTILITY_WEIGHTS
    env.reset(seed=0)
    learned = env.step(PAPER_GAINS)[4]["metrics"]
    env.reset(seed=0)
    stiff = env.step(env.space.high * [1, 1, 1, 1, 0, 1] + [0, 0, 0, 0, 0.08, 0])[4]["metrics"]
    env.reset(seed=0)
    soft = env.step(env.space.low * [1, 1, 1, 1, 0, 1] + [0, 0, 0, 0, 0.2, 0])[4]["metrics"]
    u_learned = utility(PAPER_GAINS, learned)
    assert u_learned > utility(None, stiff) + 0.5
    assert u_learned > utility(None, soft) + 1.0
    assert u_learned > -0.6  # "very good" under the synthetic operator's default thresholds


def test_rgb_array_render():
    env = AmberGainsEnv(duration=0.1, render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render() is None
    env.step(PAPER_GAINS)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not a blank image
