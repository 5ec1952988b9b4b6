"""``gym:ID`` problems: an environment defined here, and AmberGains-v0 equal to amber."""

import gymnasium as gym
import numpy as np
import pytest

from gains_core.errors import UnknownOption
from gains_gym.experiment import Experiment, ExperimentConfig
from gains_gym.problems import PROBLEMS, make_problem


class Bowl(gym.Env):
    """One step: reward ``-||a - (0.5, -1)||``."""

    action_space = gym.spaces.Box(np.array([0.0, -2.0]), np.array([1.0, 2.0]), dtype=np.float64)
    observation_space = gym.spaces.Box(-1.0, 1.0, (1,))

    def __init__(self, offset: float = 0.0):
        self.offset = offset

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        reward = -float(np.linalg.norm(np.asarray(action) - [0.5, -1.0])) + self.offset
        return np.zeros(1, dtype=np.float32), reward, True, False, {}


gym.register("test/Bowl-v0", entry_point=Bowl)


def test_an_environment_defined_here():
    assert "gym:test/Bowl-v0" in PROBLEMS
    problem = make_problem("gym:test/Bowl-v0", seed=0, levels=3, offset=1.0)
    assert problem.space.names == ("a0", "a1") and problem.space.levels.tolist() == [3, 3]
    assert problem.space.low.tolist() == [0.0, -2.0]
    ev = problem.evaluate(np.array([0.5, -1.0]), iteration=0)
    assert ev.score == 1.0 and ev.metrics == {"reward": 1.0}
    config = ExperimentConfig(problem="gym:test/Bowl-v0", tuner="random", iterations=6)
    history = Experiment.from_config(config).run()
    assert np.isfinite(history.best_utilities()).all()
    with pytest.raises(UnknownOption, match="levls"):
        make_problem("gym:test/Bowl-v0", levls=3)


def test_amber_through_gym_equals_amber():
    config = {"tuner": "random", "iterations": 2, "seed": 0, "problem_options": {"duration": 0.3}}
    a = Experiment.from_config(ExperimentConfig(problem="amber", **config)).run()
    b = Experiment.from_config(
        ExperimentConfig(problem="gym:gains_gym/AmberGains-v0", **config)
    ).run()
    for ra, rb in zip(a.records, b.records, strict=True):
        assert ra.gains == rb.gains and ra.metrics == rb.metrics and ra.score == rb.score
        assert ra.feedback == rb.feedback and ra.best_utility == rb.best_utility
