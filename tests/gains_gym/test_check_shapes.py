"""The check's hidden utilities of several shapes: each stated optimum is the maximum and a
grid action, the normalisation puts the median random action near -1, instances are
reproducible from their generator, the labels fall as documented, and the ``check-*``
problems keep the paper's numbers."""

from __future__ import annotations

import numpy as np
import pytest

from gains_core.errors import UnknownName
from gains_core.spaces import make_space
from gains_gym.check_shapes import (
    CHECK_SHAPES,
    IrrelevantShape,
    MultimodalShape,
    NarrowShape,
    label_fractions,
    make_check_shape,
    relevant_count,
)
from gains_gym.operators.synthetic import DEFAULT_THRESHOLDS, SyntheticOperator
from gains_gym.problems import PROBLEMS, CheckProblem, make_problem
from gains_gym.utilities import DistanceUtility

SPACES = {"cassie": make_space("cassie"), "amber": make_space("amber")}
SEEDS = (0, 1, 2)


def _shape(name, space="cassie", seed=0):
    return make_check_shape(name, SPACES[space], np.random.default_rng([seed, 0x0C4EC]))


def _random_units(space, n, seed=12345):
    return space.index_to_unit(space.sample_index(np.random.default_rng(seed), n))


def _neighbours(space, index):
    """Grid indices one step away from ``index`` along one gain ``(m, v)``, with the gain."""
    rows, gains = [], []
    for i in range(space.dim):
        for step in (-1, 1):
            j = np.array(index)
            j[i] += step
            if 0 <= j[i] < space.levels[i]:
                rows.append(j)
                gains.append(i)
    return np.array(rows), np.array(gains)


@pytest.mark.parametrize("space", list(SPACES))
@pytest.mark.parametrize("name", CHECK_SHAPES)
def test_the_stated_optimum_is_a_grid_action_and_the_maximum(name, space):
    sp = SPACES[space]
    for seed in SEEDS:
        shape = _shape(name, space, seed)
        index = sp.value_to_index(shape.optimum)  # raises if off the grid
        assert sp.validate(shape.optimum, on_grid=True).tolist() == shape.optimum.tolist()
        assert shape(shape.optimum) == pytest.approx(shape.optimum_value, abs=1e-12) == 0.0
        others = shape.values(_random_units(sp, 3000, seed))
        assert np.all(others <= shape.optimum_value + 1e-12)
        rows, gains = _neighbours(sp, index)
        near = shape.values(sp.index_to_unit(rows))
        if isinstance(shape, IrrelevantShape):  # flat along the unused gains
            used = np.isin(gains, shape.relevant)
            assert np.all(near[used] < -1e-9)
            assert np.allclose(near[~used], 0.0)
        else:
            assert np.all(near < -1e-9), name
        assert shape.needs_metrics is False


@pytest.mark.parametrize("space", list(SPACES))
@pytest.mark.parametrize("name", CHECK_SHAPES)
def test_the_median_random_action_is_near_minus_one(name, space):
    # the 6-gain irrelevant (2 gains) and scales (heavy gains dominate) are coarse
    coarse = space == "amber" and name in ("irrelevant", "scales")
    tolerance = 0.4 if coarse else (0.15 if name == "irrelevant" else 0.06)
    for seed in SEEDS:
        shape = _shape(name, space, seed)
        median = float(np.median(shape.values(_random_units(SPACES[space], 4096, seed + 7))))
        assert median == pytest.approx(-1.0, abs=tolerance), (name, seed)
        assert shape.normaliser > 0
        assert shape.describe()["normaliser"] == shape.normaliser


@pytest.mark.parametrize("name", CHECK_SHAPES)
def test_an_instance_is_a_function_of_its_generator(name):
    a, b = _shape(name, seed=3), _shape(name, seed=3)
    assert a.describe() == b.describe()
    units = _random_units(SPACES["cassie"], 50)
    assert np.array_equal(a.values(units), b.values(units))
    optima = {tuple(_shape(name, seed=s).optimum) for s in range(4)}
    assert len(optima) > 1


@pytest.mark.parametrize("space", list(SPACES))
def test_one_label_gives_nearly_every_random_action_the_same_label(space):
    for seed in SEEDS:
        fractions = label_fractions(_shape("one-label", space, seed), np.random.default_rng(9))
        assert fractions.sum() == pytest.approx(1.0)
        assert fractions[2] > 0.85, fractions  # "very good"
        assert fractions[0] < 0.05


@pytest.mark.parametrize("space", list(SPACES))
def test_the_other_shapes_use_all_three_labels_as_documented(space):
    for name in ("multimodal", "irrelevant", "scales", "narrow"):
        fractions = label_fractions(_shape(name, space), np.random.default_rng(9))
        assert fractions[0] == pytest.approx(0.5, abs=0.08), (name, fractions)
    for name in ("irrelevant", "scales"):  # the best 5 % are "very good"
        fractions = label_fractions(_shape(name, space), np.random.default_rng(9))
        assert 0.01 < fractions[2] < 0.09, (name, fractions)


def test_distance_labels_are_the_papers():
    shape = _shape("distance", seed=4)
    paper = SyntheticOperator(shape.distance)
    normalised = SyntheticOperator(shape)
    assert paper.thresholds.tolist() == list(DEFAULT_THRESHOLDS)
    assert np.allclose(normalised.thresholds * shape.normaliser, DEFAULT_THRESHOLDS)
    no_draws, no_jitter = np.ones(2), np.zeros(2)
    for unit in _random_units(shape.space, 200):
        gains = shape.space.from_unit(unit)
        assert paper.ordinal_level(
            shape.distance(gains), no_jitter, no_draws
        ) == normalised.ordinal_level(shape(gains), no_jitter, no_draws)


@pytest.mark.parametrize("space", list(SPACES))
def test_irrelevant_gains_have_no_effect(space):
    sp = SPACES[space]
    shape = _shape("irrelevant", space, seed=5)
    assert len(shape.relevant) == relevant_count(sp.dim) == (3 if sp.dim == 12 else 2)
    rng = np.random.default_rng(1)
    base = _random_units(sp, 100)
    moved = base.copy()
    unused = list(shape.irrelevant)
    moved[:, unused] = sp.index_to_unit(sp.sample_index(rng, 100))[:, unused]
    assert np.array_equal(shape.values(base), shape.values(moved))
    moved[:, list(shape.relevant)] = sp.index_to_unit(sp.sample_index(rng, 100))[
        :, list(shape.relevant)
    ]
    assert not np.array_equal(shape.values(base), shape.values(moved))


def test_multimodal_has_strict_local_optima_below_the_global_one():
    sp = SPACES["cassie"]
    shape = _shape("multimodal", seed=6)
    assert isinstance(shape, MultimodalShape) and len(shape.centres) == 4
    assert np.allclose(shape.centres[0], shape.optimum_unit)
    for centre, top in zip(shape.centres[1:], shape.trap_values, strict=True):
        assert top == pytest.approx(float(shape.values(centre[None])[0]))
        assert -1.0 < top < shape.label_thresholds[1] < 0.0  # a trap is "neutral"
        rows, _ = _neighbours(sp, sp.unit_to_index(centre))
        assert np.all(shape.values(sp.index_to_unit(rows)) < top)


def test_narrow_is_very_good_only_on_its_peak():
    shape = _shape("narrow", "amber", seed=2)
    assert isinstance(shape, NarrowShape)
    assert shape.value_at_distance(0.0) == 0.0
    assert shape.value_at_distance(shape.width) == pytest.approx(shape.label_thresholds[1])
    assert shape.value_at_distance(3 * shape.width) < -0.6  # just off the peak
    assert shape.value_at_distance(3 * shape.width) > shape.value_at_distance(1.0)  # a slope


def test_an_unknown_shape_is_refused_with_the_valid_names():
    for build in (
        lambda: make_check_shape("bumpy", SPACES["cassie"], np.random.default_rng(0)),
        lambda: CheckProblem("cassie", shape="bumpy"),
    ):
        with pytest.raises(UnknownName, match="Unknown check shape 'bumpy'") as info:
            build()
        assert all(name in str(info.value) for name in CHECK_SHAPES)


# -------------------------------------------------------------------------- problems
#: Grid indices of ``x*`` of check-12 / check-6 for seeds 0 and 7 before shapes existed.
PAPER_OPTIMA = {
    ("check-12", 0): [7, 4, 1, 6, 1, 0, 5, 7, 2, 6, 5, 6],
    ("check-12", 7): [3, 3, 4, 0, 2, 5, 1, 7, 1, 6, 7, 4],
    ("check-6", 0): [3, 2, 1, 4, 0, 0],
    ("check-6", 7): [1, 1, 2, 0, 1, 3],
}
#: The ``distance`` metric of the lowest gains at iteration 3 for those, likewise.
PAPER_METRICS = {
    ("check-12", 0): 2.3940263578954584,
    ("check-12", 7): 2.0839000398709673,
    ("check-6", 0): 1.5954551197240683,
    ("check-6", 7): 1.0596391882908929,
}


@pytest.mark.parametrize("key", list(PAPER_OPTIMA))
def test_the_papers_check_problems_are_unchanged(key):
    name, seed = key
    problem = make_problem(name, seed=seed)
    assert type(problem.utility) is DistanceUtility
    assert problem.name == name and problem.shape == "distance"
    assert problem.space.value_to_index(problem.utility.optimum).tolist() == PAPER_OPTIMA[key]
    drawn = DistanceUtility.random(problem.space, np.random.default_rng([seed, 0x0C4EC]))
    assert np.array_equal(drawn.optimum, problem.utility.optimum)
    low = problem.space.low
    assert problem.evaluate(low, iteration=3).metrics["distance"] == PAPER_METRICS[key]
    assert problem.utility(low) == drawn(low)
    assert SyntheticOperator(problem.utility).thresholds.tolist() == list(DEFAULT_THRESHOLDS)
    assert problem.regret_normaliser == problem.check_shape.normaliser


@pytest.mark.parametrize("dim", [12, 6])
def test_every_shape_is_a_registered_check_problem(dim):
    for shape in CHECK_SHAPES:
        name = f"check-{dim}" if shape == "distance" else f"check-{dim}-{shape}"
        assert name in PROBLEMS
        problem = make_problem(name, seed=1, metric_noise=0.0)
        assert problem.space.dim == dim and problem.name == name
        described = problem.describe()
        assert described["shape"] == shape == described["check_shape"]["shape"]
        gains = problem.space.index_to_value(problem.space.sample_index(np.random.default_rng(2)))
        measured = problem.evaluate(gains, iteration=0).metrics["distance"]
        assert measured == pytest.approx(-problem.utility(gains))
        if shape != "distance":
            assert problem.utility is problem.check_shape and problem.regret_normaliser == 1.0
            operator = SyntheticOperator(problem.utility)
            assert operator.thresholds.tolist() == list(problem.check_shape.label_thresholds)


def test_one_label_keeps_the_papers_optimum_and_its_metric_is_noisy():
    paper, lenient = make_problem("check-12", seed=3), make_problem("check-12-one-label", seed=3)
    assert np.array_equal(paper.utility.optimum, lenient.check_shape.optimum)
    gains = paper.space.low
    assert lenient.utility(gains) == pytest.approx(paper.utility(gains) / paper.regret_normaliser)
    noisy = make_problem("check-12-scales", seed=3, metric_noise=0.1)
    exact = -noisy.utility(gains)
    measured = [noisy.evaluate(gains, iteration=i).metrics["distance"] for i in range(5)]
    assert measured != [exact] * 5 and np.mean(np.abs(np.array(measured) - exact)) < 0.3
    assert noisy.evaluate(gains).metrics["distance"] == exact  # the reference episode
