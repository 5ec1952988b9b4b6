"""The evidence gradient, the MAP fit of hyperparameters, and the adjacent label-noise model."""

import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration, UnknownName
from tuners.gp.evidence import log_evidence_gradient
from tuners.gp.hyperparameters import GaussianPrior, fit_map
from tuners.gp.kernels import make_kernel
from tuners.gp.laplace import LaplacePosterior, Observations, pair_design, point_design
from tuners.gp.likelihoods import OrdinalLikelihood, PreferenceLikelihood

N, V = 15, 3


def _data(seed=0):
    rng = np.random.default_rng(seed)
    X = rng.random((N, V))
    truth = -3.0 * np.linalg.norm(X - 0.5, axis=1)
    first = rng.integers(0, N, 30)
    second = (first + rng.integers(1, N, 30)) % N
    outcome = np.where(truth[first] > truth[second], 1, -1)
    outcome[:3] *= -1  # three flipped answers
    points = rng.integers(0, N, 12)
    levels = 1 + np.searchsorted([-2.0, -1.0], truth[points])
    return X, first, second, outcome, points, levels


def _model(theta, data, lapse, confusion="uniform", kernel="rbf"):
    """theta: log lengthscales (V), log variance, log c_p, log c_o, b_1, log gap."""
    X, first, second, outcome, points, levels = data
    k = make_kernel(kernel, V, np.exp(theta[:V]), np.exp(theta[V]), 1.0)
    b1 = theta[V + 3]
    blocks = [
        Observations(
            PreferenceLikelihood(np.exp(theta[V + 1]), lapse),
            pair_design(first, second, N),
            outcome,
        ),
        Observations(
            OrdinalLikelihood(
                [b1, b1 + np.exp(theta[V + 4])], np.exp(theta[V + 2]), lapse, confusion
            ),
            point_design(points, N),
            levels,
        ),
    ]
    return k, blocks


THETA = np.array([np.log(0.5)] * V + [0.0, np.log(0.2), np.log(0.3), -1.0, np.log(2.0)])


@pytest.mark.parametrize(
    "lapse, confusion, kernel",
    [(0.0, "uniform", "rbf"), (0.1, "uniform", "rbf"), (0.1, "adjacent", "matern52")],
)
def test_the_evidence_gradient_matches_finite_differences_of_refits(lapse, confusion, kernel):
    data = _data()

    def posterior(theta):
        k, blocks = _model(theta, data, lapse, confusion, kernel)
        return LaplacePosterior(data[0], k, blocks, tol=1e-12, max_iter=200)

    post = posterior(THETA)
    assert post.converged

    def perturbed(i, delta):
        moved = THETA.copy()
        moved[i] += delta
        return _model(moved, data, lapse, confusion, kernel)

    grad = log_evidence_gradient(post, perturbed, THETA.size)
    h = 1e-5
    numeric = np.array(
        [
            (posterior(THETA + h * e).log_evidence - posterior(THETA - h * e).log_evidence)
            / (2 * h)
            for e in np.eye(THETA.size)
        ]
    )
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-6)
    # Dropping the implicit term (the mode's move) would be visibly wrong: the test can fail.
    assert np.max(np.abs(grad)) > 0.1


def test_the_gradient_is_zero_without_observations_and_refuses_an_unconverged_mode():
    data = _data()
    k, _ = _model(THETA, data, 0.0)
    prior = LaplacePosterior(data[0], k, [])
    assert np.all(log_evidence_gradient(prior, lambda i, d: (k, []), 3) == 0.0)
    k, blocks = _model(THETA, data, 0.0)
    stalled = LaplacePosterior(data[0], k, blocks, max_iter=1)
    assert not stalled.converged
    with pytest.raises(InvalidConfiguration, match="converged"):
        log_evidence_gradient(stalled, lambda i, d: _model(THETA, data, 0.0), THETA.size)


def test_the_map_fit_raises_the_objective_and_stays_within_the_prior_bounds():
    data = _data(1)

    def posterior_at(theta, alpha0):
        k, blocks = _model(theta, data, 0.1)
        return LaplacePosterior(data[0], k, blocks, alpha0=alpha0)

    def perturbed_at(theta):
        def perturbed(i, delta):
            moved = theta.copy()
            moved[i] += delta
            return _model(moved, data, 0.1)

        return perturbed

    prior = GaussianPrior(THETA, 0.5, bound_spreads=2.0)
    start = posterior_at(THETA, None).log_evidence + prior.log_density(THETA)[0]
    fit = fit_map(THETA, posterior_at, perturbed_at, prior)
    assert fit.objective > start + 1e-3
    lo, hi = np.array(prior.bounds()).T
    assert np.all(fit.theta >= lo - 1e-12) and np.all(fit.theta <= hi + 1e-12)
    again = fit_map(THETA, posterior_at, perturbed_at, prior)
    np.testing.assert_array_equal(fit.theta, again.theta)  # deterministic
    # The optimum is a stationary point of the objective (or on a bound).
    grad = log_evidence_gradient(fit.posterior, perturbed_at(fit.theta), THETA.size)
    grad += prior.log_density(fit.theta)[1]
    inside = (fit.theta > lo + 1e-6) & (fit.theta < hi - 1e-6)
    assert np.max(np.abs(grad[inside])) < 0.05


def test_priors_refuse_bad_spreads():
    with pytest.raises(InvalidConfiguration, match="spreads"):
        GaussianPrior(np.zeros(2), 0.0)


def test_adjacent_label_noise_is_a_distribution_that_keeps_far_categories_unlikely():
    f = np.linspace(-5.0, 5.0, 41)
    adjacent = OrdinalLikelihood([-1.0, 1.0], 0.3, 0.1, "adjacent")
    uniform = OrdinalLikelihood([-1.0, 1.0], 0.3, 0.1)
    total = sum(np.exp(adjacent.derivatives(f, np.full(f.shape, r))[0]) for r in (1, 2, 3))
    np.testing.assert_allclose(total, 1.0, atol=1e-12)
    # A "very good" label of a very bad action: a lapse to a neighbour cannot explain it.
    very_bad, good = np.array([-5.0]), np.array([3])
    assert np.exp(adjacent.derivatives(very_bad, good)[0][0]) < 1e-4
    assert np.exp(uniform.derivatives(very_bad, good)[0][0]) > 0.03
    # A "neutral" label of a very bad action is a lapse's: probability close to eps.
    assert np.exp(adjacent.derivatives(very_bad, np.array([2]))[0][0]) == pytest.approx(
        0.1, rel=1e-3
    )
    # Gradient and curvature agree with finite differences.
    for r in (1, 2, 3):
        y = np.full(f.shape, r)
        logp, g, w = adjacent.derivatives(f, y)
        h = 1e-5
        up, down = adjacent.derivatives(f + h, y), adjacent.derivatives(f - h, y)
        np.testing.assert_allclose(g, (up[0] - down[0]) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(w, np.maximum(-(up[1] - down[1]) / (2 * h), 0.0), atol=1e-6)
    with pytest.raises(UnknownName, match="adjacent"):
        OrdinalLikelihood([-1.0, 1.0], 0.3, 0.1, "sideways")
