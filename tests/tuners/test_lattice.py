"""Adaptive granularity: lattices, the refining rule, and GP tuners that ask on them."""

import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration
from gains_core.spaces import GainSpace, amber_space
from gains_gym.experiment import run_experiment
from gains_gym.operators.synthetic import SyntheticOperator
from gains_gym.problems import make_problem
from tuners import make_tuner
from tuners.gp.lattice import Lattice, coarse_lattice, refined_focus


def test_a_refined_space_keeps_every_coarse_level():
    space = amber_space()
    fine = space.refined(4)
    assert fine.levels.tolist() == [13, 13, 17, 17, 13, 17]
    np.testing.assert_allclose(fine.low, space.low)
    np.testing.assert_allclose(fine.high, space.high)
    coarse = coarse_lattice(fine, 4)
    np.testing.assert_allclose(coarse.grid.index_to_value(space.levels - 1), space.high)
    for i in range(space.dim):
        np.testing.assert_allclose(fine.grid(i)[::4], space.grid(i))
    with pytest.raises(InvalidConfiguration, match="refined"):
        coarse_lattice(fine, 5)  # 5 does not divide 12 and 16


def test_lattice_coordinates_round_trip():
    space = GainSpace.box([0, 0], [1, 1], [9, 17])
    lat = Lattice(space, [2, 4], [2, 4], [3, 4])
    k = np.array([[0, 0], [2, 3], [1, 2]])
    idx = lat.to_space(k)
    assert idx.tolist() == [[2, 4], [6, 16], [4, 12]]
    assert lat.contains(idx).all()
    assert not lat.contains(np.array([[3, 4], [2, 6], [8, 4]])).any()
    np.testing.assert_array_equal(lat.from_space(idx), k)
    np.testing.assert_array_equal(lat.nearest(np.array([5, 15])), [2, 3])  # ties round to even
    b = lat.bounds()
    np.testing.assert_allclose(b["low"], [0.25, 0.25])
    np.testing.assert_allclose(b["step"], [0.25, 0.25])
    with pytest.raises(InvalidConfiguration):
        Lattice(space, [2, 4], [2, 4], [5, 4])  # runs past the grid


def _peak_at(center, space):
    """A posterior whose mean peaks at ``center`` with tiny, independent noise."""

    def predict(index):
        d = np.asarray(index, dtype=float) - center
        return -np.sum(d**2, axis=1), 1e-6 * np.eye(len(index))

    return predict


def test_the_focus_narrows_to_where_the_optimum_is():
    space = GainSpace.box([0, 0], [1, 1], [17, 17])
    # the optimum 1 fine level from the best guess: coarse (4) and 2 pass, 1 fails
    focus = refined_focus(space, 4, np.array([8, 8]), _peak_at(np.array([8.0, 9.0]), space))
    assert focus is not None and focus.step.tolist() == [1, 1]
    assert focus.offset.tolist() == [6, 6] and focus.count.tolist() == [5, 5]  # +-2 steps
    # the best guess is the optimum: every step passes; the focus is its +-1 neighbourhood
    exact = refined_focus(space, 4, np.array([8, 8]), _peak_at(np.array([8.0, 8.0]), space))
    assert exact.step.tolist() == [1, 1] and exact.count.tolist() == [3, 3]
    # a better action a coarse step away: no focus
    assert refined_focus(space, 4, np.array([8, 8]), _peak_at(np.array([12.0, 8.0]), space)) is None
    # at a face the focus is clipped to the grid
    edge = refined_focus(space, 4, np.array([0, 16]), _peak_at(np.array([0.0, 15.0]), space))
    assert edge.offset.tolist() == [0, 14] and edge.count.tolist() == [3, 3]


def test_bad_granularity_options_are_refused():
    fine = amber_space().refined(4)
    with pytest.raises(InvalidConfiguration, match="coarse_step >= 2"):
        make_tuner("ordinal", fine, refine=True)
    with pytest.raises(InvalidConfiguration, match="refined"):
        make_tuner("ordinal", amber_space(), coarse_step=4)
    with pytest.raises(InvalidConfiguration, match="true or false"):
        make_tuner("ordinal", fine, coarse_step=4, refine="yes")
    for bad in (0, 2.5, True):
        with pytest.raises(InvalidConfiguration, match="coarse_step"):
            make_tuner("ordinal", fine, coarse_step=bad)
    box = {"low": fine.low.tolist(), "high": fine.high.tolist()}
    with pytest.raises(InvalidConfiguration, match="box"):
        make_tuner("ordinal", fine, coarse_step=4, box=box)


def _on_focus(gains, focus) -> bool:
    """Whether physical ``gains`` lie on the recorded focus ``{"low", "high", "step"}``."""
    low, high, step = (np.asarray(focus[k]) for k in ("low", "high", "step"))
    steps = (gains - low) / step
    inside = np.all(gains >= low - 1e-9) and np.all(gains <= high + 1e-9)
    return bool(inside and np.allclose(steps, np.rint(steps), atol=1e-6))


@pytest.mark.parametrize("name", ["ordinal", "preference", "metric-bo", "hybrid"])
def test_every_gp_tuner_asks_on_its_lattices_and_replays_its_focus(name):
    """Every ask is on the coarse lattice, on the focus of the moment, or an action asked
    before (visited actions are always candidates)."""
    problem = make_problem("fine-6", seed=3)
    tuner = make_tuner(name, problem.space, seed=1, coarse_step=4, refine=True)
    coarse = coarse_lattice(problem.space, 4)
    operator = SyntheticOperator(problem.utility, seed=2, flip_probability=0.1)
    history = run_experiment(tuner, operator, 35, evaluate=problem)
    asked = np.array([r.gains for r in history.records])
    refined = 0
    for k in range(1, len(asked)):
        focus = history.records[k - 1].box  # where it asked after the previous answer
        on_coarse = coarse.contains(problem.space.value_to_index(asked[k]))
        on_focus = focus is not None and _on_focus(asked[k], focus)
        visited = np.any(np.all(np.isclose(asked[:k], asked[k]), axis=1))
        assert on_coarse or on_focus or visited, f"ask {k} is on neither lattice, and new"
        refined += bool(on_focus and not on_coarse)
    assert tuner.search_box is not None  # it refined: the checks below mean something
    assert refined > 0  # and asked off the coarse grid
    rebuilt = type(tuner).from_state(tuner.get_state())
    assert rebuilt.search_box == tuner.search_box
    assert np.array_equal(rebuilt.ask(), tuner.ask())


def test_a_fixed_coarse_grid_never_leaves_it():
    problem = make_problem("fine-6", seed=3)
    tuner = make_tuner("ordinal", problem.space, seed=1, coarse_step=4)
    operator = SyntheticOperator(problem.utility, seed=2, flip_probability=0.1)
    history = run_experiment(tuner, operator, 25, evaluate=problem)
    asked = problem.space.value_to_index(np.array([r.gains for r in history.records]))
    assert coarse_lattice(problem.space, 4).contains(asked).all()
    assert tuner.search_box is None
