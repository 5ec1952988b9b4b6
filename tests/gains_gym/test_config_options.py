"""Operator, problem and experiment options are checked by name before anything runs, and
the command line refuses a bad option with exit status 2 and the valid names (issue 14)."""

import gymnasium as gym
import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration, UnknownOption
from gains_gym.cli import EXIT_OK, EXIT_USAGE, STORE_NAME, main
from gains_gym.experiment import Experiment, ExperimentConfig
from gains_gym.operators import OPERATORS, make_operator, operator_options
from gains_gym.problems import PROBLEMS, EnvProblem, make_problem, problem_options
from gains_gym.tuner_conformance import small_space
from gains_gym.utilities import DistanceUtility


@pytest.fixture
def no_env(monkeypatch):
    """Fails the test if an environment is made (options must be refused before)."""

    def refuse(*args, **kwargs):
        raise AssertionError("an environment was made before the options were checked")

    monkeypatch.setattr(gym, "make", refuse)
    monkeypatch.setattr(gym, "make_vec", refuse)


def _typo(valid):
    option = max(valid, key=len)
    return option, option[:-2] + option[-1]


@pytest.mark.parametrize("name", OPERATORS.names())
def test_every_operator_refuses_a_misspelled_option(name):
    utility = DistanceUtility.random(small_space(), np.random.default_rng(0))
    valid = operator_options(name)
    assert valid, name
    option, typo = _typo(valid)
    with pytest.raises(UnknownOption) as info:
        make_operator(name, utility, seed=0, **{typo: 1})
    message = str(info.value)
    assert f"Unknown option {typo!r} for operator {name!r}" in message
    assert f"Did you mean {option!r}?" in message
    assert all(v in message.split("Valid options:")[1] for v in valid)
    with pytest.raises(UnknownOption, match="has no name"):
        make_operator(name, utility, seed=0, **{"": 1})


@pytest.mark.parametrize("name", PROBLEMS.names())
def test_every_problem_refuses_a_misspelled_option_before_making_anything(name, no_env):
    valid = problem_options(name)
    assert valid, name
    option, typo = _typo(valid)
    with pytest.raises(UnknownOption) as info:
        make_problem(name, seed=0, **{typo: 1})
    message = str(info.value)
    assert f"Unknown option {typo!r} for problem {name!r}. Did you mean {option!r}?" in message
    assert message.endswith(f"Valid options: {', '.join(valid)}.")
    with pytest.raises(UnknownOption, match="has no name"):
        make_problem(name, **{"": 1})


def test_robot_problems_take_their_environment_options():
    assert {"duration", "terrain", "hardware", "workers", "utility_weights"} <= set(
        problem_options("amber")
    )
    assert {"duration", "command", "terrain"} <= set(problem_options("cassie"))
    assert problem_options("check-6") == ["metric_noise"]
    assert make_problem("check-6", metric_noise=0.2).metric_noise == 0.2


def test_an_environment_problem_built_directly_refuses_an_unknown_option(no_env):
    # gym.make would raise a bare TypeError from the environment's constructor.
    with pytest.raises(UnknownOption, match="'durration' for environment .*'duration'"):
        EnvProblem("gains_gym/AmberGains-v0", durration=2.0)


def _config(**overrides):
    base = dict(problem="check-6", tuner="ordinal", iterations=2, seed=1)
    return ExperimentConfig(**{**base, **overrides})


@pytest.mark.parametrize(
    "field, options, expected",
    [
        ("tuner_options", {"acquisiton": "eubo"}, "for tuner 'ordinal'. Did you mean"),
        ("operator_options", {"flip_probabilty": 0.1}, "for operator 'synthetic'. Did you"),
        ("problem_options", {"metric_nose": 0.1}, "for problem 'check-6'. Did you mean"),
        ("tuner_options", {"": 3}, "An option of tuner 'ordinal' has no name"),
    ],
)
def test_an_experiment_with_a_bad_option_is_refused_before_its_store_exists(
    tmp_path, field, options, expected
):
    config = _config(**{field: options})
    with pytest.raises(UnknownOption, match=expected):
        config.check_options()
    with pytest.raises(UnknownOption, match=expected):
        Experiment.create(config, tmp_path / "run" / STORE_NAME)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("field", ["tuner_options", "operator_options", "problem_options"])
def test_seed_is_the_experiments_not_an_option(field):
    with pytest.raises(InvalidConfiguration, match="'seed' .* set from the experiment's seed"):
        _config(**{field: {"seed": 3}}).check_options()


def test_a_store_with_valid_options_resumes(tmp_path):
    config = _config(
        iterations=4,
        tuner_options={"acquisition": "eubo", "preference_lapse": 0.05},
        operator_options={"flip_probability": 0.1},
        problem_options={"metric_noise": 0.0},
    )
    path = tmp_path / STORE_NAME
    experiment = Experiment.create(config, path)
    experiment.run(2)
    experiment.close()
    resumed = Experiment.resume(path)
    assert resumed.iteration == 2 and resumed.tuner.config["acquisition"] == "eubo"
    resumed.run()
    assert resumed.iteration == 4
    resumed.close()


BAD_COMMAND_LINES = [
    (
        ["--tuner", "preference", "--tuner-option", "acquisiton=eubo"],
        "Unknown option 'acquisiton' for tuner 'preference'. Did you mean 'acquisition'? "
        "Valid options: acquisition, acquisition_options, bias,",
    ),
    (
        ["--operator-option", "bogus=1"],
        "Unknown option 'bogus' for operator 'synthetic'. Valid options: flip_probability,",
    ),
    (
        ["--problem-option", "bogus=1"],
        "Unknown option 'bogus' for problem 'check-6'. Valid options: metric_noise.",
    ),
    (
        ["--robot", "amber", "--problem-option", "bogus=1"],
        "Unknown option 'bogus' for problem 'amber'. Valid options: duration, gait,",
    ),
    (
        ["--tuner", "preference", "--tuner-option", "=3"],
        "An option of tuner 'preference' has no name (options look like name=value). "
        "Valid options: acquisition,",
    ),
]


@pytest.mark.parametrize(
    "extra, expected", BAD_COMMAND_LINES, ids=[" ".join(x) for x, _ in BAD_COMMAND_LINES]
)
def test_tune_refuses_a_bad_option_with_exit_2_and_writes_nothing(
    tmp_path, capsys, no_env, extra, expected
):
    out = tmp_path / "run"
    argv = ["tune", "--robot", "check-6", "--iterations", "2", "--out", str(out), *extra]
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert err.startswith("gains-gym: " + expected), err
    assert err.count("\n") == 1  # one line
    assert not out.exists()
    assert not list(tmp_path.iterdir())


def test_play_refuses_a_bad_problem_option(capsys):
    argv = ["play", "--robot", "check-6", "--problem-option", "metric_nois=0"]
    assert main(argv) == EXIT_USAGE
    assert "Did you mean 'metric_noise'?" in capsys.readouterr().err


def test_tune_takes_valid_options(tmp_path):
    out = tmp_path / "run"
    argv = [
        "tune", "--robot", "check-6", "--tuner", "preference", "--iterations", "2", "--quiet",
        "--no-plots", "--out", str(out), "--tuner-option", "acquisition=eubo",
        "--operator-option", "flip_probability=0.1", "--problem-option", " metric_noise=0",
    ]  # fmt: skip
    assert main(argv) == EXIT_OK
    experiment = Experiment.resume(out / STORE_NAME)
    assert experiment.config.tuner_options == {"acquisition": "eubo"}
    assert experiment.config.problem_options == {"metric_noise": 0}
    experiment.close()
