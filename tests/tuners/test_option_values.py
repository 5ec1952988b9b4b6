"""Option values of the wrong type or range fail with the option's name, whatever their
source: ``--tuner-option variance=inf`` arrives as the string ``"inf"``, and a string of
names is not read letter by letter."""

import inspect

import numpy as np
import pytest
import torch

from gains_core import values
from gains_core.errors import InvalidConfiguration, UnknownName
from gains_gym.cli import EXIT_OK, EXIT_USAGE, main
from gains_gym.operators import OPERATORS, SyntheticOperator, make_operator
from gains_gym.tuner_conformance import small_space
from gains_gym.utilities import DistanceUtility
from tuners import TUNERS, make_tuner
from tuners.base import Tuner, constructor_parameters

torch.set_num_threads(1)


@pytest.mark.parametrize(
    ("check", "good", "bad"),
    [
        (lambda v: values.positive("x", v), [1, 0.5, np.float32(2.0), np.int64(3)],
         [0, -1, float("nan"), float("inf"), "1", None, True, [1]]),
        (lambda v: values.nonnegative("x", v), [0, 2.5], [-1e-9, "0", None]),
        (lambda v: values.probability("x", v), [0, 1, 0.3], [1.01, -0.1, "0.1"]),
        (lambda v: values.probability("x", v, below_one=True), [0, 0.99], [1]),
        (lambda v: values.integer("x", v, minimum=1), [1, 3.0, np.int64(7)],
         [0, 2.5, "3", True, float("nan"), None]),
        (lambda v: values.flag("x", v), [True, False, np.bool_(True)], ["false", 0, 1, None]),
        (lambda v: values.reals("x", v), [1.0, [1, 2], np.ones(3), (0.5,)],
         ["a", [], ["a"], [1, float("nan")], [[1, 2]], None]),
        (lambda v: values.seed(v), [None, 0, 12, 2**127 + 1, np.uint64(2**63)], [-1, 1.5, "3"]),
    ],
)  # fmt: skip
def test_each_check_takes_its_values_and_names_the_option_otherwise(check, good, bad):
    for value in good:
        check(value)
    for value in bad:
        with pytest.raises(InvalidConfiguration, match="^x |^seed "):
            check(value)


def test_names_take_a_list_or_one_comma_separated_string():
    assert values.names("learn", "lengthscales") == ["lengthscales"]
    assert values.names("learn", " lengthscales, variance ") == ["lengthscales", "variance"]
    assert values.names("learn", "") == []
    assert values.names("learn", ("a", "b")) == ["a", "b"]
    for bad in ([1], None, 3):
        with pytest.raises(InvalidConfiguration, match="learn must be a list of names"):
            values.names("learn", bad)


def _numeric_defaults(cls: type[Tuner]) -> dict[str, float]:
    """The options of ``cls`` (and the bases its ``**options`` reach) whose default is a
    number (not a bool); the nearest constructor's default where several declare one."""
    out: dict[str, float] = {}
    for p in constructor_parameters(cls):
        if isinstance(p.default, (int, float)) and not isinstance(p.default, bool):
            out.setdefault(p.name, p.default)
    return out


@pytest.mark.parametrize("name", TUNERS.names())
def test_every_numeric_tuner_option_refuses_a_string_with_its_name(name):
    space = small_space()
    options = _numeric_defaults(TUNERS.get(name))
    assert name == "random" or options, name
    for option in options:
        for bad in ("x", None, [1.0, 2.0]):
            with pytest.raises((InvalidConfiguration, UnknownName)) as info:
                make_tuner(name, space, seed=0, **{option: bad})
            assert option in str(info.value), (name, option, bad, str(info.value))


@pytest.mark.parametrize("name", TUNERS.names())
def test_every_tuner_refuses_a_seed_that_is_not_a_non_negative_integer(name):
    for bad in (-1, 1.5, "3"):
        with pytest.raises(InvalidConfiguration, match="seed must be an integer >= 0"):
            make_tuner(name, small_space(), seed=bad)


def test_learn_takes_one_name_or_comma_separated_names():
    space = small_space()
    assert make_tuner("preference", space, seed=0, learn="variance").learn == ["variance"]
    tuner = make_tuner("ordinal", space, seed=0, learn="lengthscales,thresholds")
    assert tuner.learn == ["lengthscales", "thresholds"]
    with pytest.raises(UnknownName, match="Unknown learnable hyperparameter 'lengthscale2'"):
        make_tuner("ordinal", space, seed=0, learn="lengthscale2")


@pytest.mark.parametrize(
    "option",
    ["preference_noise", "tie_margin", "threshold_noise", "flip_probability",
     "ordinal_flip_probability", "n_levels", "thresholds", "ordinal", "seed"],
)  # fmt: skip
def test_the_synthetic_operator_refuses_a_value_of_the_wrong_type_with_its_name(option):
    utility = DistanceUtility.random(small_space(), np.random.default_rng(0))
    nullable = option in ("thresholds", "ordinal_flip_probability")  # None: the default
    for bad in ("x",) if nullable else ("x", -1) if option == "seed" else ("x", None):
        with pytest.raises(InvalidConfiguration, match=option):
            SyntheticOperator(utility, **{option: bad})


def test_the_command_line_takes_learn_names_and_refuses_a_string_number(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["tune", "--robot", "check-6", "--iterations", "2", "--video", "none", "--quiet"]
    assert main([*args, "--out", str(out), "--tuner-option", "learn=variance"]) == EXIT_OK
    code = main([*args, "--out", str(tmp_path / "r2"), "--tuner-option", "variance=inf"])
    assert code == EXIT_USAGE
    assert "variance must be a finite number > 0, got 'inf'." in capsys.readouterr().err
    assert not (tmp_path / "r2").exists()


@pytest.mark.parametrize("name", OPERATORS.names())
def test_every_numeric_operator_option_refuses_a_string_with_its_name(name):
    utility = DistanceUtility.random(small_space(), np.random.default_rng(0))
    params = inspect.signature(OPERATORS.get(name)).parameters.values()
    numeric = [
        p.name
        for p in params
        if isinstance(p.default, (int, float)) and not isinstance(p.default, bool)
    ]
    assert numeric, name
    for option in numeric:
        with pytest.raises(InvalidConfiguration, match=option):
            make_operator(name, utility, seed=0, **{option: "x"})


def test_fields_of_checks_the_scalar_fields_of_a_dataclass_by_their_annotation():
    from dataclasses import dataclass

    @dataclass
    class Plan:
        count: int = 1
        spread: float = 0.5
        on: bool = True
        cutoff: float | None = None
        body: str = "pelvis"

    assert values.fields_of("plan", Plan, {"count": 2.0, "cutoff": None, "body": 3}) == {
        "count": 2,
        "cutoff": None,
        "body": 3,  # not a scalar annotation: the dataclass checks it
    }
    for key, bad in (("count", 1.5), ("spread", "x"), ("on", "false"), ("cutoff", "1")):
        with pytest.raises(InvalidConfiguration, match=f"plan option '{key}' must be"):
            values.fields_of("plan", Plan, {key: bad})


@pytest.mark.parametrize(
    ("env_id", "option", "value", "words"),
    [
        ("gains_gym/AmberGains-v0", "hardware", {"joint_friction": "x"}, "'joint_friction'"),
        ("gains_gym/AmberGains-v0", "initial_state", {"index": 0.5}, "'index'"),
        ("gains_gym/AmberGains-v0", "terrain", {"kind": "slope", "angle": "x"}, "'angle'"),
        ("gains_gym/AmberGains-v0", "pushes", {"impulse": "x"}, "'impulse'"),
        ("gains_gym/AmberGains-v0", "pushes", {"count": "2"}, "'count'"),
        ("gains_gym/AmberGains-v0", "score", "x", "score must be a ScoreTerms"),
        ("gains_gym/AmberGains-v0", "duration", "5", "duration"),
        ("gains_gym/CassieGains-v0", "hardware", {"estimator": "no"}, "'estimator'"),
        ("gains_gym/CassieGains-v0", "duration", [1], "duration"),
    ],
)
def test_an_environment_option_of_the_wrong_type_names_itself(env_id, option, value, words):
    import gymnasium as gym

    import gains_gym  # noqa: F401  (registers the environments)

    with pytest.raises(InvalidConfiguration, match=words):
        gym.make(env_id, **{option: value})
