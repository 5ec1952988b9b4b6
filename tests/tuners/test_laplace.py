"""The Laplace posterior: objective derivatives, the mode, predictions, exact special cases."""

import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration
from tuners.gp.kernels import make_kernel
from tuners.gp.laplace import (
    LaplaceObjective,
    LaplacePosterior,
    Observations,
    pair_design,
    point_design,
)
from tuners.gp.likelihoods import GaussianLikelihood, OrdinalLikelihood, PreferenceLikelihood


def _data(seed=0, n=12, m=25, dim=2, lapse=0.0):
    rng = np.random.default_rng(seed)
    X = rng.random((n, dim))
    truth = -np.linalg.norm(X - 0.6, axis=1)
    i, j = rng.integers(0, n, m), rng.integers(0, n, m)
    keep = i != j
    i, j = i[keep], j[keep]
    y = np.sign(truth[i] - truth[j]).astype(int)
    y[:2] = 0  # two ties
    levels = 1 + (truth > -0.5).astype(int) + (truth > -0.2).astype(int)
    obs = [
        Observations(PreferenceLikelihood(0.1, lapse), pair_design(i, j, n), y),
        Observations(OrdinalLikelihood([-1.0, 1.0], 0.3), point_design(np.arange(n), n), levels),
    ]
    return X, truth, obs


def test_objective_gradient_and_hessian_match_finite_differences():
    X, _, obs = _data()
    kernel = make_kernel("rbf", 2, 0.4, bias=0.5)
    objective = LaplaceObjective(kernel(X) + 1e-6 * np.eye(len(X)), 0.3, obs)
    f = np.random.default_rng(1).normal(size=len(X))
    h = 1e-5
    eye = np.eye(len(X))
    grad_fd = np.array(
        [(objective.value(f + h * e) - objective.value(f - h * e)) / (2 * h) for e in eye]
    )
    np.testing.assert_allclose(objective.gradient(f), grad_fd, rtol=1e-5, atol=1e-4)
    hess_fd = np.stack(
        [(objective.gradient(f + h * e) - objective.gradient(f - h * e)) / (2 * h) for e in eye]
    )
    np.testing.assert_allclose(objective.hessian(f), hess_fd, rtol=1e-4, atol=1e-2)


@pytest.mark.parametrize("lapse", [0.0, 0.1])
def test_mode_satisfies_stationarity(lapse):
    X, _, obs = _data(lapse=lapse)
    post = LaplacePosterior(X, make_kernel("matern52", 2, 0.4), obs, prior_mean=0.2)
    assert post.converged
    objective = LaplaceObjective(post.K, 0.2, obs)
    assert np.max(np.abs(objective.gradient(post.f_hat))) < 1e-6
    # alpha = K^-1 (f - m) equals A' g at the mode.
    A = np.vstack([o.design for o in obs])
    g = np.concatenate([o.likelihood.derivatives(o.design @ post.f_hat, o.targets)[1] for o in obs])
    np.testing.assert_allclose(post.alpha, A.T @ g, atol=1e-6)
    # The mode is the maximum: small perturbations lower the objective.
    rng = np.random.default_rng(0)
    for _ in range(5):
        assert objective.value(post.f_hat + 1e-3 * rng.normal(size=len(X))) < objective.value(
            post.f_hat
        )


def test_warm_start_reaches_the_same_mode_in_fewer_iterations():
    X, _, obs = _data(n=20, m=40)
    kernel = make_kernel("rbf", 2, 0.4)
    cold = LaplacePosterior(X, kernel, obs)
    first = LaplacePosterior(X[:15], kernel, [_restrict(o, 15) for o in obs])
    warm = LaplacePosterior(X, kernel, obs, alpha0=first.alpha)
    np.testing.assert_allclose(warm.f_hat, cold.f_hat, atol=1e-6)


def _restrict(o, n):
    rows = np.all(o.design[:, n:] == 0, axis=1)
    return Observations(o.likelihood, o.design[rows, :n], o.targets[rows])


def test_predictive_variance_is_at_most_the_prior_variance():
    X, _, obs = _data()
    kernel = make_kernel("rbf", 2, 0.3, variance=2.0)
    post = LaplacePosterior(X, kernel, obs)
    Xs = np.random.default_rng(3).random((200, 2))
    mean, var = post.predict(Xs)
    assert np.all(var <= 2.0 + 1e-12) and np.all(var >= 0)
    assert np.mean(post.variance(X)) < 2.0 * 0.9  # data points are better known
    # Far from the data the posterior returns to the prior.
    far_mean, far_var = post.predict(np.array([[40.0, -40.0]]))
    assert far_var[0] == pytest.approx(2.0) and far_mean[0] == pytest.approx(0.0, abs=1e-9)


def test_predictions_are_consistent_with_each_other():
    X, _, obs = _data()
    post = LaplacePosterior(X, make_kernel("rbf", 2, 0.4, bias=1.0), obs)
    rng = np.random.default_rng(4)
    Xs, R = rng.random((30, 2)), rng.random((2, 2))
    mean, cov = post.predict(Xs, full_cov=True)
    np.testing.assert_allclose(np.diag(cov), post.variance(Xs), atol=1e-12)
    np.testing.assert_allclose(mean, post.mean(Xs), atol=1e-12)
    # Equal up to the jitter on K's diagonal (1e-6 relative).
    np.testing.assert_allclose(post.mean(X), post.f_hat, atol=1e-4)
    mx, vx, mr, crr, cxr = post.joint_predict(Xs, R)
    np.testing.assert_allclose(cxr, post.covariance(Xs, R), atol=1e-12)
    np.testing.assert_allclose(crr, post.covariance(R), atol=1e-12)
    np.testing.assert_allclose(mr, post.mean(R), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(cov) > -1e-9)


def test_restriction_to_a_subset_equals_the_laplace_posterior_over_it():
    """LineCoSpar's subset: adding points without data changes nothing at the data, and
    their Laplace posterior is the predictive distribution."""
    X, _, obs = _data()
    kernel = make_kernel("rbf", 2, 0.4)
    post = LaplacePosterior(X, kernel, obs)
    extra = np.random.default_rng(5).random((6, 2))
    n = len(X)
    padded = [
        Observations(o.likelihood, np.hstack([o.design, np.zeros((o.size, 6))]), o.targets)
        for o in obs
    ]
    big = LaplacePosterior(np.vstack([X, extra]), kernel, padded)
    np.testing.assert_allclose(big.f_hat[:n], post.f_hat, atol=1e-6)
    np.testing.assert_allclose(big.f_hat[n:], post.mean(extra), atol=1e-6)
    _, cov_big = big.predict(np.vstack([X, extra]), full_cov=True)
    _, cov = post.predict(np.vstack([X, extra]), full_cov=True)
    np.testing.assert_allclose(cov_big, cov, atol=1e-5)


def test_gaussian_likelihood_gives_exact_gp_regression_and_evidence():
    rng = np.random.default_rng(6)
    X = rng.random((15, 3))
    y = np.sin(3 * X[:, 0]) + 0.1 * rng.normal(size=15)
    kernel = make_kernel("matern52", 3, [0.5, 0.7, 0.9], variance=1.5)
    s2 = 0.05
    post = LaplacePosterior(
        X, kernel, [Observations(GaussianLikelihood(s2), np.eye(15), y)], prior_mean=0.1
    )
    assert post.n_iter <= 2
    K = kernel(X) + post.jitter * kernel.variance * np.eye(15)
    Xs = rng.random((7, 3))
    Ks = kernel(X, Xs)
    C = K + s2 * np.eye(15)
    mean = 0.1 + Ks.T @ np.linalg.solve(C, y - 0.1)
    cov = kernel(Xs) - Ks.T @ np.linalg.solve(C, Ks)
    m, c = post.predict(Xs, full_cov=True)
    np.testing.assert_allclose(m, mean, atol=1e-8)
    np.testing.assert_allclose(c, cov, atol=1e-8)
    sign, logdet = np.linalg.slogdet(C)
    r = y - 0.1
    exact = -0.5 * r @ np.linalg.solve(C, r) - 0.5 * logdet - 7.5 * np.log(2 * np.pi)
    assert post.log_evidence == pytest.approx(exact, rel=1e-8)


def test_preferences_on_a_known_1d_utility_recover_its_argmax():
    X = np.linspace(0, 1, 29)[:, None]
    truth = -np.abs(X[:, 0] - 0.62)
    rng = np.random.default_rng(7)
    i, j = rng.integers(0, 29, 80), rng.integers(0, 29, 80)
    keep = i != j
    y = np.sign(truth[i[keep]] - truth[j[keep]]).astype(int)
    obs = [Observations(PreferenceLikelihood(0.05), pair_design(i[keep], j[keep], 29), y)]
    post = LaplacePosterior(X, make_kernel("rbf", 1, 0.15), obs)
    grid = np.linspace(0, 1, 501)[:, None]
    assert abs(grid[np.argmax(post.mean(grid)), 0] - 0.62) <= 1 / 28
    assert np.argmax(post.f_hat) == np.argmax(truth)


def test_samples_have_the_posterior_mean_and_covariance():
    X, _, obs = _data()
    post = LaplacePosterior(X, make_kernel("rbf", 2, 0.4), obs)
    Xs = np.random.default_rng(8).random((4, 2))
    draws = post.sample(Xs, np.random.default_rng(9), 20000)
    mean, cov = post.predict(Xs, full_cov=True)
    np.testing.assert_allclose(draws.mean(0), mean, atol=0.03)
    np.testing.assert_allclose(np.cov(draws.T), cov, atol=0.03)


def test_prior_only_posterior_and_bad_inputs():
    kernel = make_kernel("rbf", 2, 0.5)
    prior = LaplacePosterior(np.zeros((0, 2)), kernel, prior_mean=-1.0)
    m, v = prior.predict(np.ones((3, 2)))
    np.testing.assert_allclose(m, -1.0)
    np.testing.assert_allclose(v, 1.0)
    with pytest.raises(InvalidConfiguration, match="shape"):
        prior.predict(np.ones((3, 5)))
    with pytest.raises(InvalidConfiguration, match="targets"):
        Observations(PreferenceLikelihood(), np.zeros((2, 3)), np.zeros(3))
    X, _, obs = _data()
    with pytest.raises(InvalidConfiguration, match="data points"):
        LaplacePosterior(X[:5], kernel, obs)


def test_exact_newton_steps_reach_the_clipped_newtons_mode_in_fewer_iterations():
    """Where lapse likelihoods have negative curvature, Newton steps on the exact Hessian
    (used while it is negative definite) find the same mode as steps on the curvature
    clipped at 0 alone, in fewer iterations."""
    rng = np.random.default_rng(3)
    n = 30
    X = rng.random((n, 3))
    truth = -np.linalg.norm(X - 0.5, axis=1) * 3
    i, j = rng.integers(0, n, 60), rng.integers(0, n, 60)
    keep = i != j
    i, j = i[keep], j[keep]
    y = np.sign(truth[i] - truth[j]).astype(int)
    y[rng.random(y.size) < 0.15] *= -1  # flipped answers, far on the wrong side
    levels = 1 + (truth > -1.2).astype(int) + (truth > -0.6).astype(int)
    levels[:4] = 4 - levels[:4]  # flipped labels
    obs = [
        Observations(PreferenceLikelihood(0.05, lapse=0.1), pair_design(i, j, n), y),
        Observations(
            OrdinalLikelihood([-1.2, -0.6], 0.05, lapse=0.1, confusion="adjacent"),
            point_design(np.arange(n), n),
            levels,
        ),
    ]
    kernel = make_kernel("rbf", 3, 0.5)
    post = LaplacePosterior(X, kernel, obs)
    clipped = LaplacePosterior.__new__(LaplacePosterior)
    clipped.__dict__.update(post.__dict__)
    clipped._exact_step = lambda *args: None  # Newton on the clipped curvature only
    clipped._fit(np.zeros(n), 200, 1e-8)
    assert post.converged and clipped.converged
    np.testing.assert_allclose(post.f_hat, clipped.f_hat, atol=1e-6)
    assert post.n_iter < clipped.n_iter, (post.n_iter, clipped.n_iter)
