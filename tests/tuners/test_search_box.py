"""Moving search boxes (tuner options ``box`` and ``move_box``) and the box checks."""

import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration, StoreError, UnknownName
from gains_core.feedback import Feedback, OrdinalLabel, Preference
from gains_gym.box_checks import BoxCheckProblem, box_check_space, initial_box
from gains_gym.experiment import Experiment, run_experiment
from gains_gym.operators.synthetic import SyntheticOperator
from gains_gym.problems import make_problem
from gains_gym.store import ExperimentStore
from tuners import make_tuner
from tuners.gp.box import MOVE_AFTER, box_from_option

SPACE = box_check_space(6)
BOX = initial_box(6)


def _tuner(name="ordinal", **options):
    return make_tuner(name, SPACE, seed=3, box=BOX, **options)


def _feedback(gains, previous, outcome, level=2):
    preference = None if previous is None else Preference(gains, previous, outcome)
    return Feedback(gains, preference, OrdinalLabel(gains, level))


def test_box_option_is_validated():
    with pytest.raises(InvalidConfiguration, match="low < high"):
        box_from_option(SPACE, {"low": [1.0] * 6, "high": [0.0] * 6})
    with pytest.raises(InvalidConfiguration, match="grid gains"):
        box_from_option(SPACE, {"low": [0.1] * 6, "high": [1.0] * 6})
    with pytest.raises(InvalidConfiguration, match="low"):
        box_from_option(SPACE, {"high": [1.0] * 6})
    with pytest.raises(InvalidConfiguration, match="needs a box"):
        make_tuner("ordinal", SPACE, seed=0, move_box=True)
    with pytest.raises(InvalidConfiguration, match="true or false"):
        make_tuner("ordinal", SPACE, seed=0, box=BOX, move_box="yes")


def test_unit_coordinates_are_the_initial_box():
    box = box_from_option(SPACE, BOX)
    assert np.allclose(box.index_to_unit(box.low), 0.0)
    assert np.allclose(box.index_to_unit(box.high), 1.0)
    assert np.allclose(box.index_to_unit(np.zeros(6)), -1.0)  # the hard limit -1
    assert box.bounds() == BOX
    assert np.allclose(box.from_space_unit(SPACE.index_to_unit(box.high)), 1.0)


def test_a_fixed_box_asks_only_inside_it():
    tuner = _tuner()
    box = box_from_option(SPACE, BOX)
    previous = None
    for k in range(25):
        gains = tuner.ask()
        assert box.contains(SPACE.value_to_index(gains))
        tuner.tell(_feedback(gains, previous, k % 3 - 1, k % 3 + 1))
        previous = gains
    assert tuner.search_box == BOX


def test_the_box_grows_towards_better_gains_and_never_past_the_hard_limits():
    """Every answer prefers the larger first gain: the box grows up along gain 0 to the
    hard limit (2.0), and nowhere else by more than the noise of a symmetric answer."""
    tuner = _tuner(move_box=True)
    previous = None
    for k in range(70):
        gains = tuner.ask()
        outcome = 0 if previous is None else int(np.sign(gains[0] - previous[0]))
        tuner.tell(_feedback(gains, previous, outcome))
        previous = gains
        box = tuner.search_box
        assert np.all(np.array(box["low"]) >= SPACE.low)
        assert np.all(np.array(box["high"]) <= SPACE.high)
        if k + 1 < MOVE_AFTER:
            assert box == BOX
    assert tuner.search_box["high"][0] == pytest.approx(2.0)
    assert tuner.best()[0] > 1.0  # beyond the initial box


def test_moved_grows_one_step_past_a_face_where_better_lies_beyond():
    box = box_from_option(SPACE, BOX)
    incumbent = box.high.copy()
    incumbent[1:] = (box.low[1:] + box.high[1:]) // 2

    def better_up(index):  # utility rising along gain 0 only
        index = np.asarray(index, dtype=float)
        return index[:, 0], 1e-4 * np.eye(len(index))

    grown = box.moved(incumbent, better_up)
    assert grown.high[0] == box.high[0] + 1
    assert np.array_equal(grown.high[1:], box.high[1:])
    assert np.array_equal(grown.low, box.low)
    assert np.array_equal(grown.origin, box.origin)  # the GP's frame does not move

    def worse_up(index):
        mean, var = better_up(index)
        return -mean, var

    assert box.moved(incumbent, worse_up) is box
    top = box.space.levels - 1
    at_limit = box.moved(top, better_up)  # the best guess at the hard limits: no further
    assert np.array_equal(at_limit.high, top) and np.array_equal(at_limit.low, box.low)
    back = at_limit.moved(incumbent, worse_up)  # the best guess back inside: the box follows
    assert back.bounds() == box.bounds()


@pytest.mark.parametrize("name", ["ordinal", "preference", "metric-bo", "hybrid"])
def test_every_gp_tuner_moves_its_box_and_replays_it_from_its_log(name):
    problem = BoxCheckProblem(6, "outside", seed=5)
    tuner = make_tuner(name, problem.space, seed=1, box=problem.initial_box, move_box=True)
    operator = SyntheticOperator(
        problem.utility, seed=2, flip_probability=0.1, thresholds=problem.utility.label_thresholds
    )
    run_experiment(tuner, operator, 40, evaluate=problem)
    assert tuner.search_box != problem.initial_box  # it moved: the check below means something
    rebuilt = type(tuner).from_state(tuner.get_state())
    assert rebuilt.search_box == tuner.search_box
    assert np.array_equal(rebuilt.ask(), tuner.ask())


def test_resume_checks_the_recorded_box(tmp_path):
    problem = make_problem("box-6-outside", seed=5)
    path = tmp_path / "run.sqlite"

    def experiment(store, **options):
        tuner = make_tuner("ordinal", problem.space, seed=1, box=problem.initial_box, **options)
        operator = SyntheticOperator(
            problem.utility,
            seed=2,
            flip_probability=0.1,
            thresholds=problem.utility.label_thresholds,
        )
        return Experiment(tuner, operator, problem=problem, store=store)

    first = experiment(ExperimentStore.create(path, {}), move_box=True)
    first.run(35)
    boxes = [r.box for r in first.history.records]
    assert boxes[-1] != problem.initial_box
    first.close()
    again = experiment(ExperimentStore.open(path), move_box=True)
    assert [r.box for r in again.history.records] == boxes
    again.close()
    with pytest.raises(StoreError, match="search box"):
        experiment(
            ExperimentStore.open(path), move_box=False
        )  # the same asks until the box would have moved


def test_without_a_box_nothing_is_recorded_or_stored():
    problem = make_problem("check-6", seed=0)
    tuner = make_tuner("ordinal", problem.space, seed=0)
    history = run_experiment(tuner, SyntheticOperator(problem.utility, seed=0), 3)
    assert all(r.box is None and "box" not in r.to_dict() for r in history.records)
    assert tuner.get_state()["config"]["box"] is None


@pytest.mark.parametrize("dim", [6, 12])
@pytest.mark.parametrize("where", ["outside", "inside"])
def test_box_checks_place_the_optimum_where_they_say(dim, where):
    problem = make_problem(f"box-{dim}-{where}", seed=4)
    box = box_from_option(problem.space, problem.initial_box)
    optimum = problem.space.value_to_index(problem.utility.optimum)
    assert bool(box.contains(optimum)) == (where == "inside")
    assert problem.utility(problem.utility.optimum) == 0.0
    assert problem.evaluate(problem.utility.optimum).metrics["distance"] == 0.0
    same = make_problem(f"box-{dim}-{where}", seed=4)
    assert np.array_equal(same.utility.optimum, problem.utility.optimum)


def test_box_check_names_are_checked():
    with pytest.raises(UnknownName):
        box_check_space(7)
    with pytest.raises(UnknownName):
        BoxCheckProblem(6, "nowhere")
