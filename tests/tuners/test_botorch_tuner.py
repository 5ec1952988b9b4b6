"""The ``botorch`` tuner: BoTorch's PairwiseGP + analytic EUBO behind ask/tell."""

import builtins
import json

import numpy as np
import pytest
import torch

from gains_core.errors import InvalidConfiguration, MissingDependency, UnknownName
from gains_core.feedback import Feedback, Preference
from gains_core.spaces import GainSpace, make_space
from gains_gym.operators.synthetic import SyntheticOperator
from gains_gym.utilities import DistanceUtility
from tuners import make_tuner
from tuners.base import Tuner

torch.set_num_threads(1)


def small_space() -> GainSpace:
    return GainSpace.box([0.0, 10.0, -1.0], [1.0, 200.0, 1.0], [5, 4, 6], name="small")


def drive(tuner, utility, n, seed=0):
    """Ask/tell ``n`` times against a noise-free operator; the asked actions ``(n, v)``."""
    operator = SyntheticOperator(utility, seed=seed)
    asked, previous = [], None
    for i in range(n):
        gains = tuner.ask()
        tuner.tell(operator.respond(gains, previous, iteration=i).feedback)
        asked.append(gains)
        previous = gains
    return np.array(asked)


def preference(first, second, outcome):
    first, second = tuple(map(float, first)), tuple(map(float, second))
    return Feedback(first, preference=Preference(first, second, outcome))


@pytest.fixture(scope="module")
def learned():
    """25 noise-free preferences on the 6-gain AMBER space."""
    space = make_space("amber")
    utility = DistanceUtility.random(space, np.random.default_rng(3))
    tuner = make_tuner("botorch", space, seed=4)
    asked = drive(tuner, utility, 25, seed=4)
    return space, utility, tuner, asked


def test_it_learns_the_optimum_from_preferences(learned):
    space, utility, tuner, asked = learned
    random_actions = space.index_to_value(space.sample_index(np.random.default_rng(0), 2000))
    median_random = np.median([-utility(g) for g in random_actions])
    distance = -utility(tuner.best())
    assert distance < 0.5 * median_random, (distance, median_random)
    assert distance < -utility(asked[0])  # better than where it started
    assert tuner.posterior().fitted
    mean, var = tuner.predict(np.stack([tuner.best(), utility.optimum, asked[0]]))
    assert mean.shape == var.shape == (3,) and np.all(var > 0)
    assert mean[1] > mean[2]  # the optimum is believed better than the first action


def test_asks_maximize_eubo_against_the_previous_action(learned):
    space, _, tuner, _ = learned
    state = tuner.rng.bit_generator.state
    tuner.local_steps = 0  # the best of the candidates, no hill climbing
    try:
        asked = tuner.ask_index()
        tuner.rng.bit_generator.state = state  # the same candidates again
        tuner.local_steps = 10
        climbed = tuner.ask_index()
    finally:
        tuner.local_steps = tuner.config["local_steps"]
        tuner.rng.bit_generator.state = state
    previous = space.value_to_index(np.asarray(tuner.feedback[-1].gains))
    others = [v for v in tuner.visited if not np.array_equal(v, previous)]
    assert not np.array_equal(asked, previous) and not np.array_equal(climbed, previous)
    eubo = tuner.posterior().eubo
    reference = space.index_to_unit(previous)
    values = eubo(space.index_to_unit(np.vstack([asked, climbed, *others])), reference)
    assert np.all(values[0] >= values[2:])  # the visited actions are candidates
    assert values[1] >= values[0]  # the hill climbing never does worse


def test_same_seed_same_asks_and_other_seed_other_asks():
    space = small_space()
    utility = DistanceUtility.random(space, np.random.default_rng(1))
    a = drive(make_tuner("botorch", space, seed=7), utility, 6)
    # the global generators of torch and numpy neither drive nor are disturbed by it
    torch.manual_seed(123)
    np.random.seed(123)
    outside = (torch.get_rng_state(), np.random.get_state()[1].copy())
    b = drive(make_tuner("botorch", space, seed=7), utility, 6)
    assert torch.equal(torch.get_rng_state(), outside[0])
    assert np.array_equal(np.random.get_state()[1], outside[1])
    c = drive(make_tuner("botorch", space, seed=8), utility, 6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_a_restored_state_asks_the_same_next_action():
    space = small_space()
    utility = DistanceUtility.random(space, np.random.default_rng(2))
    tuner = make_tuner("botorch", space, seed=5)
    drive(tuner, utility, 6, seed=5)
    grid = space.index_to_value(np.array([[1, 1, 1], [3, 2, 4]]))
    tuner.tell(preference(grid[0], tuner.feedback[-1].gains, 0))  # a tie in the log
    tuner.tell(preference(grid[1], grid[0], -1))
    tuner.ask()  # the generator has moved on since the last tell
    restored = Tuner.from_state(json.loads(json.dumps(tuner.get_state())))
    assert type(restored) is type(tuner)
    np.testing.assert_array_equal(restored.comparisons, tuner.comparisons)
    np.testing.assert_array_equal(restored.best(), tuner.best())
    gains = space.index_to_value(space.unravel(np.arange(space.size)))
    for a, b in zip(restored.predict(gains), tuner.predict(gains), strict=True):
        np.testing.assert_array_equal(a, b)
    for _ in range(2):
        np.testing.assert_array_equal(restored.ask(), tuner.ask())


def test_a_tie_is_one_comparison_each_way_which_pulls_the_utilities_together():
    space = small_space()
    tuner = make_tuner("botorch", space, seed=0)
    drive(tuner, DistanceUtility.random(space, np.random.default_rng(0)), 8)
    visited = space.index_to_value(tuner.visited)
    mean, _ = tuner.predict(visited)
    best, worst = np.argmax(mean), np.argmin(mean)
    n = len(tuner.comparisons)
    tuner.tell(preference(visited[best], visited[worst], 0))
    assert tuner.comparisons[n:].tolist() == [[best, worst], [worst, best]]
    after, _ = tuner.predict(visited[[best, worst]])
    assert 0 < after[0] - after[1] < 0.5 * (mean[best] - mean[worst])


def test_skipped_ties_and_self_comparisons_teach_nothing():
    space = small_space()
    grid = space.index_to_value(np.array([[0, 0, 0], [4, 3, 5], [2, 1, 3]]))
    tuner = make_tuner("botorch", space, seed=0, ties="skip")
    tuner.tell(Feedback(tuple(grid[0])))
    tuner.tell(preference(grid[1], grid[0], 0))
    assert len(tuner.visited) == 2  # the actions are still visited
    # nothing learned: a uniform grid action from its generator; the centre as best guess
    assert tuner.posterior() is None and len(tuner.comparisons) == 0
    np.testing.assert_array_equal(tuner.best_index(), (space.levels - 1) // 2)
    np.testing.assert_array_equal(tuner.predict(grid)[1], np.ones(3))
    expected = space.sample_index(_generator_at(tuner.rng, tuner.rng.bit_generator.state))
    np.testing.assert_array_equal(tuner.ask_index(), expected)
    tuner.tell(preference(grid[2], grid[1], 1))
    posterior = tuner.posterior()
    assert posterior is not None and tuner.comparisons.tolist() == [[2, 1]]
    tuner.tell(preference(grid[0], grid[2], 0))  # a tie: no refit
    assert tuner.posterior() is posterior and len(tuner.comparisons) == 1
    tuner.tell(preference(grid[0], grid[0], 1))  # an action against itself: nothing
    assert tuner.posterior() is posterior
    mean, _ = tuner.predict(grid)
    assert mean[2] > mean[1]
    np.testing.assert_array_equal(tuner.best(), grid[2])


def _generator_at(rng, state):
    copy = np.random.Generator(type(rng.bit_generator)())
    copy.bit_generator.state = state
    return copy


def test_options_are_checked():
    space = small_space()
    for bad in ({"n_candidates": -1}, {"local_steps": 1.5}, {"n_candidates": True}):
        with pytest.raises(InvalidConfiguration, match=next(iter(bad))):
            make_tuner("botorch", space, **bad)
    with pytest.raises(UnknownName, match="'half'"):
        make_tuner("botorch", space, ties="half")
    tuner = make_tuner("botorch", space, seed=0, n_candidates=0, local_steps=0, ties="skip")
    assert tuner.config == {"n_candidates": 0, "local_steps": 0, "ties": "skip"}


def test_a_failed_fit_keeps_botorch_initial_hyperparameters(monkeypatch):
    import botorch.fit
    from botorch.exceptions.errors import ModelFittingError

    def fail(mll, **kwargs):
        raise ModelFittingError("every attempt failed")

    monkeypatch.setattr(botorch.fit, "fit_gpytorch_mll", fail)
    space = small_space()
    tuner = make_tuner("botorch", space, seed=0)
    grid = space.index_to_value(np.array([[0, 0, 0], [4, 3, 5]]))
    tuner.tell(preference(grid[1], grid[0], 1))
    post = tuner.posterior()
    assert not post.fitted
    assert post.hyperparameters["outputscale"] == pytest.approx(1.0)
    space.validate(tuner.ask(), on_grid=True)


def test_missing_botorch_names_the_install_command(monkeypatch):
    real_import = builtins.__import__

    def no_botorch(name, *args, **kwargs):
        if name == "botorch" or name.startswith("botorch."):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_botorch)
    with pytest.raises(MissingDependency, match=r'pip install -e "\.\[botorch\]"'):
        make_tuner("botorch", small_space(), seed=0)
