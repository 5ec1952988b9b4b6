"""The observation likelihoods: values, derivatives against finite differences, stability."""

import numpy as np
import pytest
from scipy.special import expit

from gains_core.errors import InvalidConfiguration
from tuners.gp.likelihoods import (
    GaussianLikelihood,
    OrdinalLikelihood,
    PreferenceLikelihood,
    default_thresholds,
    log_sigmoid_diff,
)

Z = np.linspace(-3.0, 3.0, 13)
H = 1e-5


def _fd(lik, z, y):
    lp = lambda zz: lik.log_prob(zz, y)  # noqa: E731
    g_fd = (lp(z + H) - lp(z - H)) / (2 * H)
    w_fd = -(lp(z + H) - 2 * lp(z) + lp(z - H)) / H**2
    return g_fd, w_fd


@pytest.mark.parametrize("outcome", [1, -1, 0])
@pytest.mark.parametrize("noise", [0.05, 0.3])
def test_preference_derivatives_match_finite_differences(outcome, noise):
    lik = PreferenceLikelihood(noise)
    z = Z * noise
    y = np.full_like(z, outcome)
    logp, g, w = lik.derivatives(z, y)
    g_fd, w_fd = _fd(lik, z, y)
    np.testing.assert_allclose(g, g_fd, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(w, w_fd, rtol=1e-3, atol=1e-4)
    assert np.all(w >= 0)


def test_preference_probabilities_are_the_papers_sigmoid():
    lik = PreferenceLikelihood(0.2)
    z = np.array([-0.3, 0.0, 0.5])
    np.testing.assert_allclose(np.exp(lik.log_prob(z, np.ones(3))), expit(z / 0.2))
    np.testing.assert_allclose(
        np.exp(lik.log_prob(z, np.ones(3))) + np.exp(lik.log_prob(z, -np.ones(3))), 1.0
    )


def test_tie_is_half_a_win_each_way_and_peaks_at_equal_utilities():
    lik = PreferenceLikelihood(0.1)
    z = np.linspace(-1, 1, 201)
    tie = lik.log_prob(z, np.zeros_like(z))
    half = 0.5 * (lik.log_prob(z, np.ones_like(z)) + lik.log_prob(z, -np.ones_like(z)))
    np.testing.assert_allclose(tie, half)
    assert z[np.argmax(tie)] == pytest.approx(0.0)


@pytest.mark.parametrize("outcome", [1, -1, 0])
def test_lapse_derivatives_match_finite_differences_with_clipped_curvature(outcome):
    lik = PreferenceLikelihood(0.1, lapse=0.1)
    z = np.linspace(-1.0, 1.0, 41)
    y = np.full_like(z, outcome)
    logp, g, w = lik.derivatives(z, y)
    g_fd, w_fd = _fd(lik, z, y)
    np.testing.assert_allclose(g, g_fd, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(w, np.maximum(w_fd, 0.0), rtol=1e-3, atol=1e-3)
    assert np.all(w >= 0)
    if outcome != 0:
        # A lapse bounds how much one answer can say, and the curvature is negative (clipped)
        # where the answer is best explained as a lapse.
        assert np.all(logp >= np.log(0.1) - 1e-12)
        assert np.any(w_fd < 0) and np.all(w[w_fd < -1e-3] == 0)


def test_lapse_covariance_curvature_is_the_fisher_information():
    lik = PreferenceLikelihood(0.1, lapse=0.1)
    z = Z * 0.1
    q = 0.1 + 0.8 * expit(z / 0.1)
    dq = 0.8 * expit(z / 0.1) * (1 - expit(z / 0.1)) / 0.1
    for outcome in (1, -1, 0):
        info = lik.information(z, np.full_like(z, outcome))
        np.testing.assert_allclose(info, dq**2 / (q * (1 - q)), rtol=1e-10)
    plain = PreferenceLikelihood(0.1)
    np.testing.assert_allclose(plain.information(z, np.ones_like(z)), plain.derivatives(z, z)[2])


def test_lapse_zero_equals_the_plain_model():
    a = PreferenceLikelihood(0.2).derivatives(Z, np.ones_like(Z))
    b = PreferenceLikelihood(0.2, lapse=1e-300).derivatives(Z, np.ones_like(Z))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("level", [1, 2, 3, 4])
def test_ordinal_derivatives_match_finite_differences(level):
    lik = OrdinalLikelihood([-1.0, 0.0, 1.5], noise=0.3)
    f = np.linspace(-3, 3, 25)
    y = np.full(f.shape, level)
    logp, g, w = lik.derivatives(f, y)
    g_fd, w_fd = _fd(lik, f, y)
    np.testing.assert_allclose(g, g_fd, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(w, w_fd, rtol=1e-3, atol=1e-4)
    assert np.all(w >= 0)  # log-concave


@pytest.mark.parametrize("level", [1, 2, 3])
def test_ordinal_lapse_derivatives_and_fisher_information(level):
    lik = OrdinalLikelihood([-1.0, 1.0], noise=0.3, lapse=0.1)
    f = np.linspace(-4, 4, 41)
    y = np.full(f.shape, level)
    logp, g, w = lik.derivatives(f, y)
    g_fd, w_fd = _fd(lik, f, y)
    np.testing.assert_allclose(g, g_fd, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(w, np.maximum(w_fd, 0.0), rtol=1e-3, atol=1e-3)
    assert np.all(logp >= np.log(0.1 / 3) - 1e-12)
    # Fisher information by finite differences of the three category probabilities.
    probs = lambda x: np.stack(  # noqa: E731
        [np.exp(lik.log_prob(x, np.full(x.shape, r))) for r in (1, 2, 3)]
    )
    dp = (probs(f + H) - probs(f - H)) / (2 * H)
    np.testing.assert_allclose(lik.information(f, y), np.sum(dp**2 / probs(f), 0), rtol=1e-5)
    np.testing.assert_allclose(probs(f).sum(0), 1.0)


def test_ordinal_probabilities_sum_to_one_and_follow_the_paper():
    b = np.array([-1.0, 1.0])
    lik = OrdinalLikelihood(b, noise=0.5)
    f = np.linspace(-4, 4, 17)
    probs = np.stack([np.exp(lik.log_prob(f, np.full(f.shape, r))) for r in (1, 2, 3)])
    np.testing.assert_allclose(probs.sum(0), 1.0, atol=1e-12)
    np.testing.assert_allclose(probs[1], expit((b[1] - f) / 0.5) - expit((b[0] - f) / 0.5))


def test_ordinal_is_finite_far_outside_its_category():
    lik = OrdinalLikelihood([-1.0, 1.0], noise=0.01)
    f = np.array([-1e4, -50.0, 50.0, 1e4])
    for level in (1, 2, 3):
        logp, g, w = lik.derivatives(f, np.full(f.shape, level))
        assert np.all(np.isfinite(logp)) and np.all(np.isfinite(g)) and np.all(np.isfinite(w))
    # "neutral" at f = 50 with c_o = 0.01: log p ~ -(50 - 1) / 0.01
    assert lik.log_prob(np.array([50.0]), np.array([2]))[0] == pytest.approx(-4900, rel=1e-3)


def test_log_sigmoid_diff_is_accurate_where_naive_fails():
    a = np.array([1.0, 3.0, 40.0, -40.0, np.inf, 2.0])
    b = np.array([-1.0, 2.9, 39.0, -41.0, 0.0, -np.inf])
    naive = np.log(expit(a[:2]) - expit(b[:2]))
    out = log_sigmoid_diff(a, b)
    np.testing.assert_allclose(out[:2], naive, rtol=1e-12)
    # sigmoid(40) - sigmoid(39) ~ e^-39 (1 - e^-1): naive subtraction gives 0.
    assert out[2] == pytest.approx(-39 + np.log1p(-np.exp(-1.0)), rel=1e-10)
    assert out[3] == pytest.approx(-40 + np.log1p(-np.exp(-1.0)), rel=1e-10)
    assert out[4] == pytest.approx(np.log(0.5))
    assert out[5] == pytest.approx(np.log(expit(2.0)))


def test_gaussian_likelihood_derivatives():
    lik = GaussianLikelihood(0.04)
    y = np.linspace(-1, 1, 5)
    logp, g, w = lik.derivatives(Z[:5], y)
    g_fd, w_fd = _fd(lik, Z[:5], y)
    np.testing.assert_allclose(g, g_fd, rtol=1e-6)
    np.testing.assert_allclose(w, 25.0)


def test_bad_parameters_are_refused():
    with pytest.raises(InvalidConfiguration, match="c_p"):
        PreferenceLikelihood(0.0)
    with pytest.raises(InvalidConfiguration, match="lapse"):
        PreferenceLikelihood(0.1, lapse=0.5)
    with pytest.raises(InvalidConfiguration, match="increasing"):
        OrdinalLikelihood([1.0, 0.0])
    with pytest.raises(InvalidConfiguration, match="c_o"):
        OrdinalLikelihood([0.0], noise=-1)
    with pytest.raises(InvalidConfiguration, match="lapse"):
        OrdinalLikelihood([0.0], lapse=1.0)
    with pytest.raises(InvalidConfiguration, match="levels"):
        OrdinalLikelihood([0.0, 1.0]).derivatives(np.zeros(1), np.array([4]))
    with pytest.raises(InvalidConfiguration):
        GaussianLikelihood(0.0)


def test_default_thresholds():
    np.testing.assert_allclose(default_thresholds(3), [-1.0, 1.0])
    np.testing.assert_allclose(default_thresholds(5), [-1.0, -1 / 3, 1 / 3, 1.0])
    np.testing.assert_allclose(default_thresholds(2), [0.0])


@pytest.mark.parametrize(
    "lik",
    [
        PreferenceLikelihood(0.2, lapse=0.1),
        OrdinalLikelihood([-1.0, 1.0], 0.1, lapse=0.1, confusion="adjacent"),
        OrdinalLikelihood([-1.0, 1.0], 0.2, lapse=0.1),
    ],
    ids=["preference", "ordinal-adjacent", "ordinal-uniform"],
)
def test_exact_curvature_is_the_unclipped_second_derivative(lik):
    """``curvature`` is ``-d2 log p / dz2`` itself (negative where a lapse explains the
    answer), and ``derivatives``' ``w`` is it clipped at 0."""
    z = np.linspace(-3.0, 3.0, 61)
    y = np.full(z.shape, 1) if isinstance(lik, PreferenceLikelihood) else np.full(z.shape, 3)
    _, w_fd = _fd(lik, z, y)
    curvature = lik.curvature(z, y)
    np.testing.assert_allclose(curvature, w_fd, rtol=1e-3, atol=1e-3)
    assert np.min(curvature) < -0.01  # not log-concave on the wrong side
    np.testing.assert_allclose(lik.derivatives(z, y)[2], np.maximum(curvature, 0.0))
    logp, g, _ = lik.exact_derivatives(z, y)
    np.testing.assert_array_equal(logp, lik.log_prob(z, y))
    np.testing.assert_array_equal(g, lik.derivatives(z, y)[1])


def test_log_concave_likelihoods_have_their_clipped_curvature():
    z = np.linspace(-2.0, 2.0, 9)
    for lik, y in (
        (PreferenceLikelihood(0.2), np.ones(9)),
        (OrdinalLikelihood([-1.0, 1.0], 0.2), np.full(9, 2)),
        (GaussianLikelihood(0.1), np.zeros(9)),
    ):
        np.testing.assert_array_equal(lik.curvature(z, y), lik.derivatives(z, y)[2])
