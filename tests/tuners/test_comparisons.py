"""What each new action is compared with: the previous action (the paper) or the incumbent."""

import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration
from gains_gym.experiment import Experiment
from gains_gym.operators.synthetic import SyntheticOperator
from gains_gym.problems import make_problem
from gains_gym.store import ExperimentStore
from tuners import make_tuner


def _experiment(problem, store=None, **options):
    tuner = make_tuner("ordinal", problem.space, seed=2, **options)
    operator = SyntheticOperator(problem.utility, seed=3, flip_probability=0.1)
    return Experiment(tuner, operator, problem=problem, store=store)


def test_compare_with_is_validated():
    problem = make_problem("check-6", seed=0)
    with pytest.raises(InvalidConfiguration, match="compare_with"):
        make_tuner("ordinal", problem.space, seed=0, compare_with="last")


def test_each_action_is_compared_with_the_best_guess_before_it(tmp_path):
    problem = make_problem("check-6", seed=1)
    path = tmp_path / "run.sqlite"
    experiment = _experiment(problem, ExperimentStore.create(path, {}), compare_with="best")
    records = experiment.run(30).records
    compared = 0
    for before, record in zip(records, records[1:], strict=False):
        preference = record.feedback.get("preference")
        if np.allclose(record.gains, before.best):
            assert preference is None  # the incumbent again: a label only
            continue
        assert np.allclose(preference["second"], before.best)
        compared += 1
    assert compared >= 20
    experiment.close()
    again = _experiment(problem, ExperimentStore.open(path), compare_with="best")
    assert [r.best for r in again.history.records] == [r.best for r in records]
    again.close()


def test_the_paper_protocol_compares_with_the_previous_action():
    problem = make_problem("check-6", seed=1)
    records = _experiment(problem).run(10).records
    for before, record in zip(records, records[1:], strict=False):
        assert np.allclose(record.feedback["preference"]["second"], before.gains)
