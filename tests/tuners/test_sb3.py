"""Stable-baselines3 agents as tuners, and PPO on a gains environment."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import gains_gym  # noqa: F401
from gains_core.errors import InvalidFeedback, UnknownName
from gains_core.feedback import Feedback
from gains_gym.experiment import run_experiment
from gains_gym.operators import SyntheticOperator
from gains_gym.problems import make_problem
from tuners import make_tuner

torch.set_num_threads(1)


@pytest.mark.parametrize("algorithm", ["PPO", "A2C", "SAC", "TD3"])
def test_every_algorithm_learns_through_ask_tell_deterministically(algorithm):
    def run():
        problem = make_problem("check-6", seed=1)
        op = SyntheticOperator(problem.utility, seed=1)
        tuner = make_tuner(
            "sb3", problem.space, seed=2, algorithm=algorithm, n_steps=5, learning_starts=5
        )
        return run_experiment(tuner, op, 20, evaluate=problem)

    a, b = run(), run()
    assert [r.gains for r in a.records] == [r.gains for r in b.records]
    assert len({tuple(r.gains) for r in a.records}) > 1


def test_preference_reward_uses_the_preference_model():
    problem = make_problem("check-6", seed=0)
    op = SyntheticOperator(problem.utility, seed=0)
    tuner = make_tuner("sb3", problem.space, seed=0, reward="preference", n_steps=5)
    history = run_experiment(tuner, op, 12, evaluate=None)
    rewards = tuner._rewards([k for k, _, _ in tuner._samples], [None] * len(tuner._samples))
    expected = tuner._preference.posterior_mean(
        problem.space.index_to_value(np.array([k for k, _, _ in tuner._samples]))
    )
    np.testing.assert_allclose(rewards, expected)
    assert len(history) == 12


def test_an_agent_leaves_nothing_in_the_temporary_directory(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    problem = make_problem("check-6", seed=0)
    op = SyntheticOperator(problem.utility, seed=0)
    tuner = make_tuner("sb3", problem.space, seed=0, n_steps=5)
    run_experiment(tuner, op, 6, evaluate=problem)  # one rollout and an update
    assert list(tmp_path.iterdir()) == []


def test_metric_reward_needs_metrics_and_bad_names_are_refused():
    space = make_problem("check-6").space
    tuner = make_tuner("sb3", space, seed=0)
    gains = tuner.ask()
    with pytest.raises(InvalidFeedback, match="needs the episode's metrics"):
        tuner.tell(Feedback(tuple(gains)))
    with pytest.raises(UnknownName):
        make_tuner("sb3", space, algorithm="DQN")
    with pytest.raises(UnknownName):
        make_tuner("sb3", space, reward="joy")


def test_two_agents_in_one_process_do_not_disturb_each_other():
    problem = make_problem("check-6", seed=3)
    alone = make_tuner("sb3", problem.space, seed=5)
    expected = [alone.ask().tolist() for _ in range(5)]
    first = make_tuner("sb3", problem.space, seed=5)
    other = make_tuner("sb3", problem.space, seed=6)
    got = []
    for _ in range(5):
        other.ask()
        torch.rand(3)  # somebody else using the global generator
        got.append(first.ask().tolist())
    assert got == expected


def test_ppo_runs_a_rollout_and_an_update_on_amber():
    from stable_baselines3 import PPO

    env = gym.make("gains_gym/AmberGains-v0", duration=0.3)
    model = PPO("MlpPolicy", env, n_steps=4, batch_size=4, n_epochs=1, seed=0, device="cpu")
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=4)
    after = list(model.policy.parameters())
    assert model.num_timesteps == 4
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
    env.close()
