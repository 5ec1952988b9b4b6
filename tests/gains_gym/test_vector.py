"""Every registered gains environment under the checkers, gymnasium.vector and batches."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import gains_gym  # noqa: F401  (registers the environments)
from gains_gym.experiment import Experiment, ExperimentConfig
from gains_gym.problems import EnvProblem

GAINS_ENVS = sorted(env_id for env_id in gym.registry if env_id.startswith("gains_gym/"))
SHORT = {"duration": 0.3}


def test_both_robots_are_registered():
    assert GAINS_ENVS == ["gains_gym/AmberGains-v0", "gains_gym/CassieGains-v0"]


@pytest.mark.parametrize("env_id", GAINS_ENVS)
def test_gymnasium_and_sb3_checkers_pass(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, **SHORT)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=False)
    env.close()


@pytest.mark.parametrize("env_id", GAINS_ENVS)
def test_a_misspelled_option_is_refused_with_the_valid_ones(env_id):
    from gains_core.errors import UnknownOption

    with pytest.raises(UnknownOption, match=r"'hardwre'.*Did you mean 'hardware'.*duration"):
        gym.make(env_id, hardwre="lab")
    with pytest.raises(UnknownOption, match="no name"):
        gym.make(env_id, **{"": 1})


@pytest.mark.parametrize("env_id", GAINS_ENVS)
def test_reset_options_are_refused_not_ignored(env_id):
    from gains_core.errors import InvalidConfiguration

    env = gym.make(env_id, **SHORT)
    env.reset(seed=0, options={})  # empty: allowed (Gymnasium's checker passes {})
    with pytest.raises(InvalidConfiguration, match=r"gym\.make\(env_id, hardware="):
        env.reset(seed=0, options={"hardware": "harsh"})
    env.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_gives_the_single_env_episodes(mode):
    env_id = "gains_gym/AmberGains-v0"
    single = gym.make(env_id, **SHORT)
    single.action_space.seed(0)
    actions = np.stack([single.action_space.sample() for _ in range(2)])
    expected = []
    for seed, a in zip([11, 12], actions, strict=True):
        single.reset(seed=seed)
        expected.append(single.step(a)[1])
    vec = gym.make_vec(
        env_id,
        num_envs=2,
        vectorization_mode=mode,
        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
        **SHORT,
    )
    vec.reset(seed=[11, 12])
    _, rewards, terminated, _, info = vec.step(actions)
    vec.close()
    assert terminated.all()
    np.testing.assert_array_equal(rewards, expected)
    assert set(info["final_info"]["metrics"]) >= set(single.unwrapped.metric_names)


def test_parallel_episodes_give_the_serial_experiment():
    base = dict(problem="amber", tuner="random", iterations=4, seed=3, batch_size=2)
    serial = Experiment.from_config(
        ExperimentConfig(**base, problem_options={**SHORT, "workers": 1})
    ).run()
    parallel_exp = Experiment.from_config(
        ExperimentConfig(**base, problem_options={**SHORT, "workers": 2})
    )
    parallel = parallel_exp.run()
    parallel_exp.close()
    assert [r.metrics for r in serial.records] == [r.metrics for r in parallel.records]
    assert [r.feedback for r in serial.records] == [r.feedback for r in parallel.records]


def test_bad_gains_are_refused_before_reaching_the_workers():
    from gains_core.errors import InvalidGains

    problem = EnvProblem("gains_gym/AmberGains-v0", workers=2, **SHORT)
    with pytest.raises(InvalidGains):
        problem.evaluate_batch(np.array([[1e9] * 6, [1e9] * 6]), [0, 1])
    problem.close()
