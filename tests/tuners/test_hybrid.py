"""The hybrid tuner: preferences, labels and the episode's score on one utility."""

import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration, InvalidFeedback, UnknownName
from gains_core.feedback import Feedback, MetricReport, Preference
from gains_gym.experiment import run_experiment
from gains_gym.metric_checks import MetricCheckProblem
from gains_gym.operators.synthetic import SyntheticOperator
from gains_gym.problems import make_problem
from gains_gym.tuner_conformance import small_space
from tuners import make_tuner


def _scored(space, index, score, previous=None, outcome=1):
    gains = tuple(space.index_to_value(np.asarray(index)))
    pref = None if previous is None else Preference(gains, previous, outcome)
    return gains, Feedback(gains, preference=pref, metrics=MetricReport(gains, {}, score))


def test_bad_options_and_scores_are_refused():
    space = small_space()
    for name in ("metric_weight", "metric_noise", "metric_discrepancy"):
        for bad in (0.0, -1.0, float("nan"), True):
            with pytest.raises(InvalidConfiguration, match=name):
                make_tuner("hybrid", space, **{name: bad})
    with pytest.raises(UnknownName):
        make_tuner("hybrid", space, learn=["metric_wieght"])
    tuner = make_tuner("hybrid", space, seed=0)
    gains = tuple(space.low)
    with pytest.raises(InvalidFeedback, match="finite score"):
        tuner.tell(Feedback(gains, metrics=MetricReport(gains, {}, float("inf"))))
    assert tuner.n_told == 0  # nothing was kept


def test_scores_alone_rank_actions_and_only_their_differences_count():
    space = small_space()
    grid = [[0] * space.dim, [1] * space.dim, [2] * space.dim]

    def means(offset):
        t = make_tuner("hybrid", space, seed=0, learn=[])
        for index, score in zip(grid, (1.0, 3.0, 2.0), strict=True):
            t.tell(_scored(space, index, score + offset)[1])
        return t.posterior_mean(space.index_to_value(np.array(grid)))

    m = means(0.0)
    assert m[1] > m[2] > m[0]  # the scores' order
    np.testing.assert_allclose(means(100.0), m, atol=1e-9)  # an offset of the score changes nothing


def test_the_answers_outweigh_a_score_that_contradicts_them():
    """Ten answers that b beats a, against scores that say a is better: once the score's
    weight and discrepancy are learned, b is the best guess; with the score trusted
    (nothing learned, a small discrepancy) a is."""
    space = small_space()
    a = tuple(space.index_to_value(np.zeros(space.dim, dtype=int)))
    b = tuple(space.index_to_value(np.full(space.dim, 2)))

    def run(**options):
        t = make_tuner("hybrid", space, seed=0, **options)
        for k in range(20):
            x, y = (b, a) if k % 2 else (a, b)
            score = 1.0 if x == a else 0.0
            pref = Preference(x, y, -1 if x == a else 1) if k else None
            t.tell(Feedback(x, preference=pref, metrics=MetricReport(x, {}, score)))
        return t

    trusting = run(learn=[], metric_noise=0.01, metric_discrepancy=0.01, metric_weight=3.0)
    assert np.allclose(trusting.best(), a)
    learned = run()
    assert np.allclose(learned.best(), b)
    assert learned.metric_summary()["scores"] == 20


@pytest.mark.parametrize("kind", ["blind", "misleading"])
def test_metric_checks_score_what_their_docstring_says(kind):
    problem = make_problem(f"metric-6-{kind}", seed=4)
    assert isinstance(problem, MetricCheckProblem)
    space, best = problem.space, problem.utility.optimum
    assert problem.utility(best) == 0.0
    assert problem.evaluate(problem.score_optimum).score == pytest.approx(0.0)
    noisy = [problem.evaluate(best, iteration=i).score for i in range(3)]
    assert noisy == [problem.evaluate(best, iteration=i).score for i in range(3)]  # seeded
    if kind == "blind":  # the score cannot see the other gains
        assert len(problem.measured_gains) == 3
        hidden = np.setdiff1d(np.arange(6), problem.measured_gains)
        moved = best.copy()
        far_end = np.where(best == space.low, space.high, space.low)
        moved[hidden] = far_end[hidden]
        assert problem.measured(moved) == pytest.approx(problem.measured(best))
        assert problem.utility(moved) < 0
    else:  # the score's best is far from the person's
        apart = np.linalg.norm(space.to_unit(problem.score_optimum) - space.to_unit(best))
        assert apart >= 0.5 * 6**0.5
    assert problem.describe()["kind"] == kind


def test_on_a_misleading_score_the_hybrid_ends_where_the_person_wants():
    problem = make_problem("metric-6-misleading", seed=102)
    operator = SyntheticOperator(problem.utility, seed=3, flip_probability=0.1)
    finals = {}
    for name in ("hybrid", "metric-bo"):
        tuner = make_tuner(name, problem.space, seed=1)
        history = run_experiment(tuner, operator, 50, evaluate=problem)
        finals[name] = -history.records[-1].best_utility / problem.regret_normaliser
    assert finals["hybrid"] < 0.3 < finals["metric-bo"]


def test_the_evidence_gradient_holds_for_the_score_model_whose_design_moves():
    """The score block's design and targets move with its weight, noise and discrepancy;
    the evidence gradient follows them (against central differences of refits)."""
    from tuners.gp.evidence import log_evidence_gradient

    problem = make_problem("metric-6-misleading", seed=7)
    operator = SyntheticOperator(problem.utility, seed=1, flip_probability=0.1)
    tuner = make_tuner("hybrid", problem.space, seed=2, learn=[])
    run_experiment(tuner, operator, 20, evaluate=problem)
    names = ("metric_weight", "metric_noise", "metric_discrepancy")
    theta0 = np.concatenate([tuner._get_unconstrained(n) for n in names])

    def set_all(theta):
        for k, name in enumerate(names):
            tuner._set_unconstrained(name, theta[k : k + 1])

    def evidence(theta):
        set_all(theta)
        return tuner._fit(None).log_evidence

    set_all(theta0)
    post = tuner._fit(None)
    n = len(tuner.visited)

    def perturbed(i, delta):
        moved = theta0.copy()
        moved[i] += delta
        set_all(moved)
        blocks = tuner._observations(n)
        set_all(theta0)
        return None, blocks

    grad = log_evidence_gradient(post, perturbed, theta0.size)
    h = 1e-4
    numeric = [(evidence(theta0 + h * e) - evidence(theta0 - h * e)) / (2 * h) for e in np.eye(3)]
    np.testing.assert_allclose(grad, numeric, rtol=2e-3, atol=1e-4)
    assert np.max(np.abs(grad)) > 0.1  # a gradient that is not flat: the check means something
