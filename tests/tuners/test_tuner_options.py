"""Tuner options are checked by name: a misspelled option fails with the valid names
instead of running under the default (issue 14)."""

import pytest

from gains_core.errors import (
    InvalidConfiguration,
    TunerStateError,
    UnknownName,
    UnknownOption,
)
from gains_core.registry import Registry
from gains_gym.tuner_conformance import (
    ConformanceError,
    check_rejects_unknown_options,
    small_space,
)
from tuners import TUNERS, Tuner, list_tuners, make_tuner, tuner_options
from tuners.preference import PreferenceTuner
from tuners.random_search import RandomTuner

PREFERENCE_OPTIONS = (
    "acquisition, acquisition_options, bias, box, coarse_step, compare_with, jitter, kernel, "
    "learn, learn_after, learn_every, lengthscale, lines, local_steps, move_box, n_random, "
    "neighbour_radius, preference_lapse, preference_noise, prior_spread, question_rounds, "
    "question_size, refine, variance"
)


def test_the_issue_typo_is_refused_with_the_valid_names():
    with pytest.raises(UnknownOption) as info:
        make_tuner("preference", small_space(), acquisiton="eubo")
    assert str(info.value) == (
        "Unknown option 'acquisiton' for tuner 'preference'. Did you mean 'acquisition'? "
        f"Valid options: {PREFERENCE_OPTIONS}."
    )
    # Both a configuration error and a name error, for generic handlers.
    assert isinstance(info.value, InvalidConfiguration) and isinstance(info.value, UnknownName)
    assert info.value.options == ["acquisiton"] and "acquisition" in info.value.choices
    # Built by class it is refused the same way.
    with pytest.raises(UnknownOption, match="Did you mean 'acquisition'"):
        PreferenceTuner(small_space(), acquisiton="eubo")


def test_an_option_without_a_name_is_refused():
    with pytest.raises(UnknownOption, match="has no name .* Valid options: acquisition"):
        make_tuner("preference", small_space(), **{"": 3})


def test_several_unknown_options_are_named_together():
    with pytest.raises(UnknownOption) as info:
        make_tuner("ordinal", small_space(), ordinal_nois=0.1, bogus=1)
    message = str(info.value)
    assert "'ordinal_nois' (did you mean 'ordinal_noise'?), 'bogus'" in message
    assert "Valid options:" in message and "thresholds" in message


@pytest.mark.parametrize("name", list_tuners())
def test_the_valid_options_are_what_the_tuner_records(name):
    """The listed names are exactly the configuration a tuner stores (and from_state gives
    back), so every one of them is accepted and none is missing (the sb3 tuner runs torch
    on one thread itself)."""
    tuner = make_tuner(name, small_space(), seed=0)
    assert sorted(tuner.config) == tuner_options(name)
    again = make_tuner(name, small_space(), seed=0, **tuner.config)
    assert again.config == tuner.config


@pytest.mark.parametrize("name", list_tuners())
def test_no_tuner_of_the_project_takes_free_form_options(name):
    cls = TUNERS.get(name)
    if cls.__module__.split(".")[0] == "tuners":
        assert not cls.free_options and cls.option_names() is not None


def test_a_stored_state_with_a_bad_option_is_refused_as_a_state_error():
    state = make_tuner("preference", small_space(), seed=0).get_state()
    state["config"]["acquisiton"] = "eubo"
    with pytest.raises(TunerStateError, match="acquisiton"):
        Tuner.from_state(state)


def test_nested_options_are_checked_too():
    with pytest.raises(UnknownOption, match="Unknown option 'bta' for acquisition 'ucb'"):
        make_tuner("preference", small_space(), acquisition="ucb", acquisition_options={"bta": 1})
    with pytest.raises(UnknownOption, match="Did you mean 'n_epochs'"):
        make_tuner("sb3", small_space(), algorithm_options={"n_epoch": 3})
    with pytest.raises(InvalidConfiguration, match="'seed' of SB3 algorithm 'PPO' cannot"):
        make_tuner("sb3", small_space(), algorithm_options={"seed": 3})


class Stepper(Tuner):
    """A plug-in style tuner whose ``**options`` go on to its base: checked."""

    name = "stepper"

    def __init__(self, space, *, seed=None, step=1, **options):
        super().__init__(space, seed=seed, step=step, **options)

    _ask_index = RandomTuner._ask_index

    def _observe(self, feedback, index):
        pass

    def _best_index(self):
        return (self.space.levels - 1) // 2


class Free(Stepper):
    """A tuner that takes any option on purpose."""

    name = "free"
    free_options = True


def test_plug_in_tuners_are_checked_unless_free_form_on_purpose(monkeypatch):
    monkeypatch.setattr(TUNERS, "_targets", {**TUNERS._targets, "stepper": Stepper, "free": Free})
    monkeypatch.setattr(TUNERS, "_loaded", {})
    assert tuner_options("stepper") == ["step"]
    with pytest.raises(UnknownOption, match="Did you mean 'step'.* Valid options: step."):
        make_tuner("stepper", small_space(), stpe=2)
    assert make_tuner("stepper", small_space(), step=2).config == {"step": 2}
    check_rejects_unknown_options("stepper")
    assert tuner_options("free") is None
    assert make_tuner("free", small_space(), anything=1).config == {"step": 1, "anything": 1}
    with pytest.raises(UnknownOption, match="has no name"):
        make_tuner("free", small_space(), **{"": 1})
    check_rejects_unknown_options("free")


def test_the_options_check_can_fail():
    """A tuner that swallows its options is caught by the conformance check."""

    class Swallow(RandomTuner):
        def __init__(self, space, *, seed=None, **ignored):
            super().__init__(space, seed=seed)

    with pytest.raises(ConformanceError, match="was accepted"):
        check_rejects_unknown_options(Swallow)


def test_the_registry_checks_any_factory_by_its_signature():
    registry = Registry("widget")
    registry.register("closed", lambda size, *, colour="red": (size, colour))
    registry.register("open", lambda size, **anything: (size, anything))
    declared = lambda size, **kw: (size, kw)  # noqa: E731
    declared.option_names = ("shape",)
    registry.register("declared", declared)
    assert registry.make("closed", 1, colour="blue") == (1, "blue")
    with pytest.raises(UnknownOption, match="Did you mean 'colour'.* Valid options: colour."):
        registry.make("closed", 1, color="blue")
    assert registry.option_names("closed", positional=1) == {"colour"}
    assert registry.make("open", 1, whatever=2) == (1, {"whatever": 2})
    with pytest.raises(UnknownOption, match="has no name"):
        registry.make("open", 1, **{"": 2})
    with pytest.raises(UnknownOption, match="Valid options: shape."):
        registry.make("declared", 1, shap="round")
    with pytest.raises(UnknownName):
        registry.check_options("nothing", {})
