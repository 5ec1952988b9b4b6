"""Kernels, decision subsets, grid search and acquisitions."""

import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration, UnknownName
from gains_core.spaces import GainSpace, cassie_space
from tuners.gp.acquisitions import (
    ACQUISITIONS,
    AcquisitionContext,
    make_acquisition,
)
from tuners.gp.kernels import make_kernel
from tuners.gp.laplace import LaplacePosterior, Observations, pair_design
from tuners.gp.likelihoods import PreferenceLikelihood
from tuners.gp.search import hill_climb
from tuners.gp.subsets import SubsetRule, coordinate_neighbours, line_through, unique_rows


# ---------------------------------------------------------------------- kernels
@pytest.mark.parametrize("name", ["rbf", "matern52"])
def test_kernels_are_symmetric_psd_with_the_prior_variance_on_the_diagonal(name):
    X = np.random.default_rng(0).random((40, 3))
    k = make_kernel(name, 3, [0.2, 0.5, 1.0], variance=2.0, bias=0.5)
    K = k(X)
    np.testing.assert_allclose(K, K.T)
    np.testing.assert_allclose(np.diag(K), 2.5)
    np.testing.assert_allclose(k.diag(X), 2.5)
    assert np.linalg.eigvalsh(K).min() > -1e-9
    # Correlation decays with distance and lengthscales are per gain (ARD).
    a, b1, b3 = np.zeros((1, 3)), np.array([[0.3, 0, 0]]), np.array([[0, 0, 0.3]])
    assert k(a, b1)[0, 0] < k(a, b3)[0, 0] < k(a, a)[0, 0]


def test_rbf_and_matern_profiles():
    x, y = np.zeros((1, 1)), np.array([[0.5]])
    assert make_kernel("rbf", 1, 0.5)(x, y)[0, 0] == pytest.approx(np.exp(-0.5))
    s = np.sqrt(5.0)
    expected = (1 + s + s * s / 3) * np.exp(-s)
    assert make_kernel("matern52", 1, 0.5)(x, y)[0, 0] == pytest.approx(expected)


@pytest.mark.parametrize("name", ["rbf", "matern52"])
def test_step_spread_is_the_prior_sd_of_a_one_gain_move(name):
    k = make_kernel(name, 3, [0.2, 0.5, 1.0], variance=2.0, bias=0.7)
    steps = np.array([0.1, 0.25, 0.5])
    sds = []
    for i, step in enumerate(steps):
        X = np.zeros((2, 3))
        X[1, i] = step
        K = k(X)
        sds.append(np.sqrt(K[0, 0] + K[1, 1] - 2 * K[0, 1]))
    assert k.step_spread(steps) == pytest.approx(np.mean(sds))
    assert k.step_spread(0.0) == 0.0
    # Larger steps, larger differences; the bias does not enter.
    assert k.step_spread(0.2) < k.step_spread(0.4)
    assert k.with_params(bias=0.0).step_spread(steps) == pytest.approx(k.step_spread(steps))


def test_kernel_errors_and_copies():
    with pytest.raises(UnknownName, match="rbf"):
        make_kernel("rbff", 2)
    with pytest.raises(InvalidConfiguration, match="lengthscale"):
        make_kernel("rbf", 3, [0.1, 0.2])
    with pytest.raises(InvalidConfiguration, match="positive"):
        make_kernel("rbf", 2, -1.0)
    with pytest.raises(InvalidConfiguration, match="variance"):
        make_kernel("rbf", 2, 0.5, variance=0.0)
    with pytest.raises(InvalidConfiguration, match="shape"):
        make_kernel("rbf", 2)(np.zeros((3, 4)))
    k = make_kernel("matern52", 2, 0.5, bias=1.0).with_params(lengthscales=0.25)
    np.testing.assert_allclose(k.lengthscales, [0.25, 0.25])
    assert k.bias == 1.0 and k.name == "matern52"


# ---------------------------------------------------------------------- subsets
def test_line_through_the_centre_is_on_grid_ordered_and_distinct():
    space = cassie_space()
    rng = np.random.default_rng(1)
    centre = space.sample_index(rng)
    line = line_through(space, centre, rng)
    assert line.shape[1] == 12 and len(line) >= 8
    assert any(np.array_equal(row, centre) for row in line)
    assert len(unique_rows([line], 12)) == len(line)
    assert np.all((line >= 0) & (line < space.levels))
    # The points lie near one straight line in unit coordinates.
    U = space.index_to_unit(line)
    centred = U - U.mean(0)
    s = np.linalg.svd(centred, compute_uv=False)
    assert s[1] < 0.35 * s[0]


def test_axis_aligned_line_covers_the_whole_gain():
    space = GainSpace.box([0, 0], [1, 1], [5, 9])
    direction = np.array([0.0, 1.0])
    line = line_through(space, np.array([2, 4]), np.random.default_rng(0), direction=direction)
    np.testing.assert_array_equal(line[:, 0], 2)
    np.testing.assert_array_equal(line[:, 1], np.arange(9))
    with pytest.raises(InvalidConfiguration, match="non-zero"):
        line_through(space, np.array([2, 4]), np.random.default_rng(0), direction=[0.0, 0.0])


def test_coordinate_neighbours_stay_inside_the_grid():
    space = GainSpace.box([0, 0, 0], [1, 1, 1], [3, 4, 5])
    nb = coordinate_neighbours(space, np.array([0, 1, 4]), radius=2)
    assert np.all(np.sum(nb != np.array([0, 1, 4]), axis=1) == 1)
    # gain 0: +1, +2; gain 1: -1, +1, +2; gain 2: -1, -2
    assert len(nb) == 7


def test_subset_rule_puts_visited_first_and_adds_the_parts():
    space = cassie_space()
    rng = np.random.default_rng(2)
    visited = space.sample_index(rng, 5)
    rule = SubsetRule(lines=1, neighbour_radius=1, n_random=10)
    subset = rule(space, visited, visited[2], rng)
    np.testing.assert_array_equal(subset[:5], visited)
    assert len(subset) >= 5 + 24 and len(unique_rows([subset], 12)) == len(subset)
    with pytest.raises(InvalidConfiguration, match="n_random"):
        SubsetRule(n_random=-1)


def test_hill_climb_finds_the_maximum_of_a_concave_grid_score():
    space = GainSpace.box([0] * 4, [1] * 4, [8] * 4)
    target = np.array([6, 1, 3, 7])

    def score(idx):
        return -np.sum((np.atleast_2d(idx) - target) ** 2, axis=1).astype(float)

    starts = np.array([[0, 0, 0, 0], [7, 7, 7, 7]])
    best, value = hill_climb(space, score, starts, score(starts), max_steps=40)
    np.testing.assert_array_equal(best, target)
    assert value == 0.0


# ---------------------------------------------------------------------- acquisitions
def _posterior():
    rng = np.random.default_rng(3)
    X = rng.random((10, 2))
    truth = -np.linalg.norm(X - 0.5, axis=1)
    i, j = rng.integers(0, 10, 20), rng.integers(0, 10, 20)
    keep = i != j
    y = np.sign(truth[i[keep]] - truth[j[keep]]).astype(int)
    obs = [Observations(PreferenceLikelihood(0.1), pair_design(i[keep], j[keep], 10), y)]
    return LaplacePosterior(X, make_kernel("rbf", 2, 0.4), obs), X


def test_eubo_matches_monte_carlo():
    post, X = _posterior()
    C = np.random.default_rng(4).random((5, 2))
    ref = X[0]
    scores = make_acquisition("eubo").scores(post, C, AcquisitionContext(reference=ref))
    draws = post.sample(np.vstack([C, ref[None]]), np.random.default_rng(5), 100_000)
    mc = np.maximum(draws[:, :5], draws[:, 5:6]).mean(0)
    np.testing.assert_allclose(scores, mc, atol=0.01)


def test_ei_and_ucb_match_their_formulas():
    post, _ = _posterior()
    C = np.random.default_rng(6).random((5, 2))
    mean, var = post.predict(C)
    best = float(np.max(post.f_hat))
    ei = make_acquisition("ei").scores(post, C, AcquisitionContext(best_value=best))
    draws = post.sample(C, np.random.default_rng(7), 100_000)
    np.testing.assert_allclose(ei, np.maximum(draws - best, 0).mean(0), atol=0.01)
    ucb = make_acquisition("ucb", beta=1.5).scores(post, C, AcquisitionContext())
    np.testing.assert_allclose(ucb, mean + 1.5 * np.sqrt(var))


def test_thompson_picks_the_argmax_of_one_joint_draw():
    post, _ = _posterior()
    C = np.random.default_rng(8).random((50, 2))
    ts = make_acquisition("thompson")
    pick = ts.select(post, C, AcquisitionContext(), np.random.default_rng(9))
    draw = post.sample(C, np.random.default_rng(9), 1)[0]
    assert pick == int(np.argmax(draw))
    picks = {ts.select(post, C, AcquisitionContext(), np.random.default_rng(s)) for s in range(30)}
    assert len(picks) > 1  # it explores


def test_acquisition_registry():
    assert set(ACQUISITIONS) == {"thompson", "eubo", "ei", "ucb"}
    with pytest.raises(UnknownName, match="eubo"):
        make_acquisition("ebuo")
    with pytest.raises(InvalidConfiguration, match="options"):
        make_acquisition("ucb", gamma=1.0)
    with pytest.raises(InvalidConfiguration, match="beta"):
        make_acquisition("ucb", beta=-1.0)
