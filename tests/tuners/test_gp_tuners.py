"""Behaviour of the GP tuners beyond the shared conformance suite."""

import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration, InvalidFeedback, InvalidGains, UnknownName
from gains_core.feedback import Feedback, MetricReport, OrdinalLabel, Preference
from gains_core.spaces import GainSpace
from gains_gym.experiment import run_experiment
from gains_gym.operators.synthetic import SyntheticOperator
from gains_gym.problems import CheckProblem
from gains_gym.tuner_conformance import (
    check_same_seed_same_asks,
    check_state_round_trip,
    feedback_stream,
    small_space,
)
from tuners import make_tuner

VARIANTS = {
    "preference-eubo": ("preference", {"acquisition": "eubo"}),
    "ordinal-eubo-learn": (
        "ordinal",
        {
            "acquisition": "eubo",
            "learn": ["lengthscale", "preference_noise"],
            "learn_after": 3,
            "learn_every": 2,
        },
    ),
    "ordinal-thompson-lapse": ("ordinal", {"acquisition": "thompson", "preference_lapse": 0.1}),
    "hybrid-learn-everything": (
        "hybrid",
        {
            "learn": ["metric_weight", "metric_noise", "metric_discrepancy", "lengthscales"],
            "learn_after": 3,
            "learn_every": 2,
        },
    ),
    "metric-bo-ucb": (
        "metric-bo",
        {"acquisition": "ucb", "learn": ["noise_variance"], "learn_after": 4},
    ),
}


@pytest.mark.parametrize("variant", VARIANTS)
def test_configured_variants_are_reproducible_and_restorable(variant):
    name, options = VARIANTS[variant]

    def factory(space, seed=None):
        return make_tuner(name, space, seed=seed, **options)

    check_same_seed_same_asks(factory)
    check_state_round_trip(factory)


def _grid_point(space, index):
    return tuple(space.index_to_value(np.asarray(index)))


def test_preferences_and_ties_move_the_posterior_as_documented():
    space = GainSpace.box([0, 0], [1, 1], [5, 5])
    a, b, c = _grid_point(space, [0, 0]), _grid_point(space, [4, 4]), _grid_point(space, [2, 2])
    t = make_tuner("preference", space, seed=0)
    t.tell(Feedback(a))
    t.tell(Feedback(b, preference=Preference(b, a, 1)))  # b preferred over a
    mean = t.posterior_mean(np.array([a, b]))
    assert mean[1] > mean[0]
    np.testing.assert_allclose(t.best(), b)
    # A tie between b and c pulls their utilities together.
    before = np.abs(np.diff(t.posterior_mean(np.array([b, c]))))[0]
    t.tell(Feedback(c, preference=Preference(c, b, 0)))
    after = np.abs(np.diff(t.posterior_mean(np.array([b, c]))))[0]
    assert after < before
    m, v = t.predict(np.array([a, b, c]))
    assert m.shape == v.shape == (3,) and np.all(v > 0)


def test_posterior_mean_validates_gains():
    t = make_tuner("ordinal", small_space(), seed=0)
    for fb in feedback_stream(small_space(), 0, 4):
        t.tell(fb)
    assert t.posterior_mean(small_space().low).shape == (1,)
    with pytest.raises(InvalidGains, match="shape"):
        t.posterior_mean(np.zeros((2, 5)))
    with pytest.raises(InvalidGains, match="out of bounds"):
        t.posterior_mean(small_space().high + 10)


def test_ordinal_labels_must_match_the_thresholds_and_each_other():
    space = small_space()
    g = _grid_point(space, [0, 0, 0])
    t = make_tuner("ordinal", space, seed=0, thresholds=[-1.0, 0.0, 1.0])
    with pytest.raises(InvalidFeedback, match="are for 4"):
        t.tell(Feedback(g, ordinal=OrdinalLabel(g, 2, n_levels=3)))
    assert t.n_told == 0 and len(t.visited) == 0
    t.tell(Feedback(g, ordinal=OrdinalLabel(g, 4, n_levels=4)))
    free = make_tuner("ordinal", space, seed=0)
    free.tell(Feedback(g, ordinal=OrdinalLabel(g, 5, n_levels=5)))
    assert free.ordinal_likelihood.n_levels == 5
    with pytest.raises(InvalidFeedback, match="same scale"):
        free.tell(Feedback(g, ordinal=OrdinalLabel(g, 1, n_levels=3)))
    with pytest.raises(InvalidConfiguration, match="increasing"):
        make_tuner("ordinal", space, thresholds=[1.0, -1.0])
    with pytest.raises(InvalidConfiguration, match="c_o"):
        make_tuner("ordinal", space, ordinal_noise=0.0)


def test_ordinal_labels_order_the_posterior():
    space = small_space()
    t = make_tuner("ordinal", space, seed=0)
    points = [_grid_point(space, [i, 0, 0]) for i in range(3)]
    for level, g in zip((1, 2, 3), points, strict=True):
        t.tell(Feedback(g, ordinal=OrdinalLabel(g, level)))
    mean = t.posterior_mean(np.array(points))
    assert mean[0] < mean[1] < mean[2]
    np.testing.assert_allclose(t.best(), points[2])


def test_bad_configuration_is_refused_with_the_choices():
    space = small_space()
    with pytest.raises(UnknownName, match="eubo"):
        make_tuner("preference", space, acquisition="ebuo")
    with pytest.raises(UnknownName, match="matern52"):
        make_tuner("preference", space, kernel="matern")
    with pytest.raises(UnknownName, match="lengthscale"):
        make_tuner("preference", space, learn=["lenghtscale"])
    with pytest.raises(InvalidConfiguration, match="local_steps"):
        make_tuner("metric-bo", space, local_steps=-1)
    with pytest.raises(InvalidConfiguration, match="lapse"):
        make_tuner("preference", space, preference_lapse=0.7)


def test_metric_bo_learns_from_scores_only():
    space = small_space()
    t = make_tuner("metric-bo", space, seed=0)
    g = _grid_point(space, [1, 1, 1])
    t.tell(Feedback(g, ordinal=OrdinalLabel(g, 3)))  # nothing it uses: no data
    assert t.posterior().A.shape[0] == 0
    t.tell(Feedback(g, metrics=MetricReport(g, {}, -0.5)))
    assert t.posterior().A.shape[0] == 1


def test_learning_keeps_hyperparameters_in_range_and_raises_the_map_objective():
    space = small_space()
    spread = 0.5
    t = make_tuner(
        "ordinal",
        space,
        seed=0,
        learn=["lengthscales", "ordinal_noise", "thresholds"],
        learn_after=2,
        learn_every=1,
        prior_spread=spread,
    )
    start = t.hyperparameters
    stream = feedback_stream(space, 1, 12)
    for fb in stream:
        t.tell(fb)
    learned = t.hyperparameters
    assert learned != start
    ratio = np.array(learned["lengthscales"]) / np.array(start["lengthscales"])
    assert np.all(np.abs(np.log(ratio)) <= 3 * spread + 1e-9)
    assert abs(np.log(learned["ordinal_noise"] / start["ordinal_noise"])) <= 3 * spread + 1e-9
    assert len(learned["thresholds"]) == 2 and np.all(np.diff(learned["thresholds"]) > 0)
    # The last tell learned: the evidence plus the log prior beats the configured values'
    # (whose log prior is 0, the prior's centre).
    centre = np.concatenate(
        [np.log(start["lengthscales"]), [np.log(start["ordinal_noise"])], [-1.0, np.log(2.0)]]
    )
    theta = np.concatenate(
        [
            np.log(learned["lengthscales"]),
            [np.log(learned["ordinal_noise"])],
            [learned["thresholds"][0], np.log(np.diff(learned["thresholds"]))[0]],
        ]
    )
    log_prior = -0.5 * np.sum(((theta - centre) / spread) ** 2)
    fixed = make_tuner("ordinal", space, seed=0, learn=[])
    for fb in stream:
        fixed.tell(fb)
    assert t.posterior().log_evidence + log_prior > fixed.posterior().log_evidence


def test_eubo_finds_the_optimum_of_a_small_noise_free_check():
    space = GainSpace.box([0] * 4, [1] * 4, [6] * 4, name="four")
    found = []
    for seed in range(3):
        problem = CheckProblem(space, seed=seed)
        operator = SyntheticOperator(problem.utility, seed=seed)
        tuner = make_tuner("preference", space, seed=seed, acquisition="eubo")
        found.append(run_experiment(tuner, operator, 40).best_utilities()[-1])
    assert np.mean(found) > -0.1, found


def test_newton_converges_at_every_tell_with_noisy_feedback():
    """Regression: with the lapse likelihoods Newton once stalled at rounding level, and
    on the clipped curvature it then converged only linearly (40-100 iterations with the
    default's learned, steep label likelihood). Newton steps on the exact Hessian where it
    is negative definite bring that to at most 14 (measured over 100 tells, seeds 1-3).
    """
    from gains_core.spaces import cassie_space
    from gains_gym.experiment import Experiment

    for options, limit in (({"learn": [], "ordinal_lapse": 0.0}, 20), ({}, 20)):
        problem = CheckProblem(cassie_space(), seed=1)
        operator = SyntheticOperator(problem.utility, seed=1, flip_probability=0.1)
        tuner = make_tuner("ordinal", problem.space, seed=1, **options)
        experiment = Experiment(tuner, operator)
        for _ in range(40):
            experiment.step()
            post = tuner.posterior()
            assert post.converged and post.n_iter < limit, (post.n_iter, experiment.iteration)


def test_default_preference_noise_is_scaled_to_the_grid():
    """``c_p`` defaults to 0.85 x one grid step's prior spread: 0.2 on the 12-gain grid of 8
    levels, 0.4 on AMBER's 4-5 levels; a finer grid or a longer lengthscale lowers it, and
    a given value is kept."""
    from gains_core.spaces import GainSpace, amber_space, cassie_space
    from tuners.preference import grid_preference_noise

    for name in ("preference", "ordinal"):
        assert make_tuner(name, cassie_space()).preference_likelihood.noise == pytest.approx(
            0.2, abs=0.005
        )
        assert make_tuner(name, amber_space()).preference_likelihood.noise == pytest.approx(
            0.4, abs=0.005
        )
        given = make_tuner(name, amber_space(), preference_noise=0.3)
        assert given.preference_likelihood.noise == 0.3
    coarse = GainSpace.box([0.0, 0.0], [1.0, 1.0], 3)
    fine = GainSpace.box([0.0, 0.0], [1.0, 1.0], 9)
    tuner = make_tuner("preference", coarse)
    assert grid_preference_noise(fine, tuner.kernel) < grid_preference_noise(coarse, tuner.kernel)
    longer = make_tuner("preference", coarse, lengthscale=1.2)
    assert longer.preference_likelihood.noise < tuner.preference_likelihood.noise
