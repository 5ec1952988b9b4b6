"""k-way questions (issue 17): the choice feedback, its likelihood, the question rule, the
EUBO over several references, the synthetic person's choices and the loop around them."""

import numpy as np
import pytest
from scipy.special import softmax

from gains_core.errors import InvalidConfiguration, InvalidFeedback
from gains_core.feedback import (
    Choice,
    Feedback,
    OrdinalLabel,
    Preference,
    feedback_from_dict,
    feedback_to_dict,
)
from gains_core.questions import QuestionRule
from gains_gym.experiment import Experiment, ExperimentConfig
from gains_gym.operators.base import Shown
from gains_gym.operators.synthetic import SyntheticOperator
from gains_gym.problems import make_problem
from tuners import make_tuner
from tuners.gp.acquisitions import AcquisitionContext, make_acquisition
from tuners.gp.kernels import make_kernel
from tuners.gp.laplace import LaplacePosterior, Observations, choice_design, pair_design
from tuners.gp.likelihoods import ChoiceLikelihood, PreferenceLikelihood

A, B, C = (1.0, 2.0), (1.0, 3.0), (2.0, 3.0)


# ---------------------------------------------------------------------- feedback
def test_a_choice_is_validated_and_round_trips():
    choice = Choice((A, B, C), 2)
    fb = Feedback(A, choice=choice, ordinal=OrdinalLabel(A, 2))
    assert feedback_from_dict(feedback_to_dict(fb)) == fb
    assert choice.size == 3 and choice.winner == C and not choice.is_tie
    assert Choice((A, B), None).is_tie
    for bad, match in (
        (lambda: Choice((A,), 0), "at least 2"),
        (lambda: Choice((A, A, B), 0), "distinct"),
        (lambda: Choice((A, B), 2), "position 0..1"),
        (lambda: Choice((A, B), True), "position"),
        (lambda: Choice((A, (1.0,)), 0), "same length"),
        (lambda: Feedback(B, choice=Choice((A, B), 0)), "current action"),
        (lambda: Feedback(A, preference=Preference(A, B, 1), choice=Choice((A, B), 0)), "not both"),
    ):
        with pytest.raises(InvalidFeedback, match=match):
            bad()
    with pytest.raises(InvalidFeedback):
        feedback_from_dict({"gains": list(A), "choice": {"options": [list(A)], "chosen": 0}})


# ---------------------------------------------------------------------- likelihood
@pytest.mark.parametrize("k", [2, 3, 4])
def test_the_choice_likelihood_is_the_softmax_with_its_exact_gradient_and_hessian(k):
    rng = np.random.default_rng(k)
    n, noise = 7, 0.3
    f = rng.normal(size=n)
    shown = np.array([rng.choice(n, k, replace=False) for _ in range(4)])
    picked = np.array([0, k - 1, -1, 1])
    lik = ChoiceLikelihood(noise, k)
    A_ = choice_design(shown, n)
    y = np.repeat(picked, k * (k - 1) // 2)

    def total(x):
        return float(np.sum(lik.derivatives(A_ @ x, y)[0]))

    logp, g, w = lik.derivatives(A_ @ f, y)
    expected = 0.0
    for rows, j in zip(shown, picked, strict=True):
        p = softmax(f[rows] / noise)
        expected += np.mean(np.log(p)) if j < 0 else np.log(p[j])
    assert total(f) == pytest.approx(expected, rel=1e-12)
    eye = np.eye(n)
    grad = [(total(f + 1e-6 * e) - total(f - 1e-6 * e)) / 2e-6 for e in eye]
    np.testing.assert_allclose(A_.T @ g, grad, atol=1e-7)
    h = 1e-4
    hess = [
        [(total(f + h * (a + b)) - total(f + h * (a - b)) - total(f - h * (a - b))
          + total(f - h * (a + b))) / (4 * h * h) for b in eye]
        for a in eye
    ]  # fmt: skip
    np.testing.assert_allclose(-(A_.T * w) @ A_, hess, atol=1e-5)


def test_a_two_way_choice_is_the_pairwise_preference():
    z = np.linspace(-2, 2, 9)
    pref = PreferenceLikelihood(0.4).derivatives(z, np.ones(9))
    choice = ChoiceLikelihood(0.4, 2).derivatives(z, np.zeros(9))
    for a, b in zip(pref, choice, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12)
    tie = PreferenceLikelihood(0.4).derivatives(z, np.zeros(9))
    no_pick = ChoiceLikelihood(0.4, 2).derivatives(z, -np.ones(9))
    for a, b in zip(tie, no_pick, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12)
    with pytest.raises(InvalidConfiguration):
        ChoiceLikelihood(0.4, 1)


def test_the_evidence_gradient_holds_with_choices():
    """Learning c_p and the cut-points differentiates the choice block's information along
    the mode's change (the block's rows move together)."""
    space = make_problem("check-6", seed=0).space
    tuner = make_tuner(
        "ordinal", space, seed=0, question_size=3, learn=["preference_noise", "thresholds"],
        learn_after=1000,
    )  # fmt: skip
    operator = SyntheticOperator(make_problem("check-6", seed=0).utility, seed=0)
    Experiment(tuner, operator).run(12)
    from tuners.gp.evidence import log_evidence_gradient

    names = ["preference_noise", "thresholds"]
    theta = np.concatenate([tuner._get_unconstrained(n) for n in names])
    sizes = np.cumsum([0] + [tuner._get_unconstrained(n).size for n in names])

    def set_all(t):
        for k, name in enumerate(names):
            tuner._set_unconstrained(name, t[sizes[k] : sizes[k + 1]])

    def evidence(t):
        set_all(t)
        return tuner._fit(None).log_evidence

    def perturbed(i, delta):
        moved = theta.copy()
        moved[i] += delta
        set_all(moved)
        out = (None, tuner._observations(len(tuner._points)))
        set_all(theta)
        return out

    set_all(theta)
    post = tuner._fit(None)
    assert any(isinstance(o.likelihood, ChoiceLikelihood) for o in post.blocks)
    grad = log_evidence_gradient(post, perturbed, theta.size)
    numeric = [
        (evidence(theta + 1e-4 * e) - evidence(theta - 1e-4 * e)) / 2e-4 for e in np.eye(theta.size)
    ]
    np.testing.assert_allclose(grad, numeric, rtol=2e-3, atol=2e-4)


# ---------------------------------------------------------------------- the rule
class _Told:
    def __init__(self, gains):
        self.gains = gains


def test_the_question_rule_names_what_is_shown_and_when():
    told = [_Told(g) for g in (A, B, A, C, (3.0, 3.0))]
    assert QuestionRule(3).shown_with(told) == ([(3.0, 3.0), C], True)
    assert QuestionRule(4).shown_with(told) == ([(3.0, 3.0), C, A], True)  # A once
    best = QuestionRule(3, compare_with="best").shown_with(told, best=np.array(C))
    assert best == ([C, (3.0, 3.0)], True)
    rounds = QuestionRule(3, rounds=True)
    assert rounds.shown_with(told[:3]) == ([], False)  # a new round begins
    assert rounds.shown_with(told[:4]) == ([C], False)  # its second episode next
    assert rounds.shown_with(told[:5]) == ([C, (3.0, 3.0)], True)  # its third episode next
    assert not QuestionRule().is_choice and QuestionRule(2, rounds=True).is_choice
    for bad in ({"size": 1}, {"size": 2.5}, {"rounds": "yes"}, {"compare_with": "last"},
                {"rounds": True, "compare_with": "best"}):  # fmt: skip
        with pytest.raises(InvalidConfiguration):
            QuestionRule(**bad)


# ---------------------------------------------------------------------- acquisition
def test_the_eubo_of_several_references_is_the_expected_best_of_all():
    rng = np.random.default_rng(3)
    kernel = make_kernel("rbf", 2, 0.5, 1.0, 0.0)
    X = rng.random((6, 2))
    design = pair_design([0, 1, 2], [3, 4, 5], 6)
    obs = [Observations(PreferenceLikelihood(0.2), design, np.ones(3))]
    post = LaplacePosterior(X, kernel, obs)
    R, cand = X[[0, 3]], rng.random((5, 2))
    eubo = make_acquisition("eubo")
    scores = eubo.scores(post, cand, AcquisitionContext(reference=R[0], references=R))
    draws = post.sample(np.vstack([cand, R]), np.random.default_rng(0), 200_000)
    expected = [np.mean(np.maximum(draws[:, c], draws[:, 5:].max(1))) for c in range(5)]
    np.testing.assert_allclose(scores, expected, atol=0.02)
    pair = eubo.scores(post, cand, AcquisitionContext(reference=R[0], references=R[:1]))
    np.testing.assert_allclose(pair, eubo.scores(post, cand, AcquisitionContext(reference=R[0])))


# ---------------------------------------------------------------------- the person
def test_the_synthetic_person_picks_by_the_softmax_then_flips_to_another():
    def utility(gains, metrics=None):
        return float(gains[0])

    noisy = SyntheticOperator(utility, seed=0, preference_noise=0.5)
    f = np.array([1.0, 0.6, 0.0])
    picks = [noisy.choice_outcome(f, np.random.default_rng(i).random(5)) for i in range(6000)]
    freq = np.bincount(picks, minlength=3) / len(picks)
    np.testing.assert_allclose(freq, softmax(f / 0.5), atol=0.02)
    flips = SyntheticOperator(utility, seed=0, flip_probability=0.1)
    picks = [flips.choice_outcome(f, np.random.default_rng(i).random(5)) for i in range(6000)]
    freq = np.bincount(picks, minlength=3) / len(picks)
    np.testing.assert_allclose(freq, [0.9, 0.05, 0.05], atol=0.015)
    tie = SyntheticOperator(utility, tie_margin=0.5)
    assert tie.choice_outcome(np.array([1.0, 0.6, 0.0]), np.zeros(5)) is None
    answer = flips.respond(np.array(C), iteration=4, shown=[Shown(np.array(A)), Shown(np.array(B))])
    assert answer.feedback.choice.options == (C, A, B) and answer.previous_utility == 1.0
    with pytest.raises(InvalidConfiguration, match="not both"):
        flips.respond(np.array(C), np.array(A), iteration=4, shown=[Shown(np.array(B))])


# ---------------------------------------------------------------------- tuners and loop
def test_a_tuner_learns_the_pick_above_the_others_and_replays_its_choices():
    space = make_problem("check-6", seed=0).space
    tuner = make_tuner("preference", space, seed=1, question_size=3)
    a, b, c = (space.index_to_value(np.array([i] * 6)) for i in (0, 1, 2))
    tuner.tell(Feedback(tuple(a)))
    tuner.tell(Feedback(tuple(b)))
    tuner.tell(Feedback(tuple(c), choice=Choice((tuple(c), tuple(b), tuple(a)), 1)))
    mean = tuner.posterior_mean(np.stack([a, b, c]))
    assert mean[1] > mean[0] and mean[1] > mean[2]
    assert np.array_equal(tuner.best(), b)
    twin = type(tuner).from_state(tuner.get_state())
    assert np.array_equal(twin.ask(), tuner.ask())
    with pytest.raises(InvalidConfiguration, match="preference_lapse=0"):
        make_tuner("ordinal", space, question_size=3, preference_lapse=0.1)
    lapse = make_tuner("ordinal", space, preference_lapse=0.1)
    with pytest.raises(InvalidFeedback, match="preference_lapse=0"):
        lapse.tell(Feedback(tuple(a), choice=Choice((tuple(a), tuple(b)), 0)))
    assert lapse.n_told == 0 and lapse.ordinal_likelihood is None  # nothing changed
    rand = make_tuner("random", space, seed=0)
    for g in (a, b):
        rand.tell(Feedback(tuple(g)))
    rand.tell(Feedback(tuple(c), choice=Choice((tuple(c), tuple(b), tuple(a)), 1)))
    assert np.array_equal(rand.best(), b)


@pytest.mark.parametrize(
    "options, asked",
    [
        ({"question_size": 3}, lambda i: i >= 1),
        ({"question_size": 3, "question_rounds": True}, lambda i: i % 3 == 2),
    ],
)
def test_the_experiment_shows_the_rules_episodes_and_records_the_pick(options, asked):
    config = ExperimentConfig(
        problem="check-6", tuner="ordinal", iterations=12, seed=2, tuner_options=options,
        operator_options={"flip_probability": 0.1},
    )  # fmt: skip
    history = Experiment.from_config(config).run()
    gains = [tuple(r.gains) for r in history.records]
    for i, record in enumerate(history.records):
        choice = record.feedback.get("choice")
        assert "preference" not in record.feedback
        if not asked(i):
            assert choice is None
            continue
        rule = QuestionRule(3, options.get("question_rounds", False))
        told = [_Told(g) for g in gains[:i]]
        expected = [g for g in rule.shown_with(told)[0] if g != gains[i]]
        assert [tuple(o) for o in choice["options"]] == [gains[i], *expected]
        assert choice["chosen"] is None or choice["chosen"] in range(len(expected) + 1)


def test_k_way_questions_need_an_operator_that_answers_them_one_at_a_time():
    space = make_problem("check-6", seed=0).space

    class PairsOnly:
        def respond(self, gains, previous=None, metrics=None, *, iteration=None,
                    previous_metrics=None):  # fmt: skip
            return None

    with pytest.raises(InvalidConfiguration, match="cannot answer k-way"):
        Experiment(make_tuner("ordinal", space, question_size=3), PairsOnly())
    operator = SyntheticOperator(make_problem("check-6", seed=0).utility)
    with pytest.raises(InvalidConfiguration, match="batch_size 1"):
        Experiment(make_tuner("ordinal", space, question_size=3), operator, batch_size=2)
