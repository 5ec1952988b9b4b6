"""Synthetic personas: configuration that builds experiments, and utilities that weigh what
their docstring says."""

import pytest

from gains_core.errors import UnknownName
from gains_gym.envs.amber import AmberGainsEnv
from gains_gym.envs.cassie import CassieGainsEnv
from gains_gym.experiment import ExperimentConfig
from gains_gym.personas import PERSONAS, persona_options
from gains_gym.utilities import MetricUtility

ENVS = {"amber": AmberGainsEnv, "cassie": CassieGainsEnv}


@pytest.mark.parametrize("persona", list(PERSONAS))
@pytest.mark.parametrize("robot", list(ENVS))
def test_every_persona_makes_a_valid_experiment_over_metrics_the_robot_has(persona, robot):
    problem_options, operator_options = persona_options(persona, robot)
    weights = problem_options.get("utility_weights", {})
    assert set(weights) <= set(ENVS[robot].metric_names)
    config = ExperimentConfig(
        problem=robot,
        tuner="ordinal",
        operator="synthetic",
        iterations=2,
        problem_options=problem_options,
        operator_options=operator_options,
    )
    config.check_options()  # every option name is one the problem and operator take


def test_unknown_personas_are_refused_and_noise_follows_the_robot_scale():
    with pytest.raises(UnknownName, match="expert"):
        persona_options("expret", "amber")
    amber = persona_options("naive", "amber")[1]
    cassie = persona_options("naive", "cassie")[1]
    assert cassie["preference_noise"] / amber["preference_noise"] == pytest.approx(7 / 0.6)
    assert amber["flip_probability"] == cassie["flip_probability"] == 0.2
    assert persona_options("expert", "amber")[1]["flip_probability"] == 0.05


def test_the_expert_and_the_naive_user_disagree_on_a_fast_sloppy_gait():
    """A walk that tracks its gait within 1 degree at the designed speed, against one that is
    faster and smoother but tracks 3 times worse: the expert prefers the first, the naive user
    the second; both put a fall below either."""
    base = {"fell": 0.0, "walked_fraction": 1.0, "saturation_fraction": 0.01, "scuffs": 0.0}
    tidy = {**base, "tracking_rms": 0.017, "torque_chatter": 6.0, "speed": 0.55}
    brisk = {**base, "tracking_rms": 0.05, "torque_chatter": 3.0, "speed": 0.75}
    fall = {**base, "fell": 1.0, "walked_fraction": 0.3, "tracking_rms": 0.05,
            "torque_chatter": 3.0, "speed": 0.3}  # fmt: skip
    utility = {
        p: MetricUtility(persona_options(p, "amber")[0]["utility_weights"])
        for p in ("expert", "naive")
    }
    assert utility["expert"](None, tidy) > utility["expert"](None, brisk)
    assert utility["naive"](None, brisk) > utility["naive"](None, tidy)
    for u in utility.values():
        assert u(None, fall) < min(u(None, tidy), u(None, brisk))
