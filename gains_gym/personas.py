"""Synthetic people of different skill: what they weigh in a gait, and how well they answer.

The paper ran Cassie "once with a domain expert, and once with a naïve user". A persona is
the two things a synthetic operator needs beyond its noise-free default: a hidden utility
over an episode's metrics (per robot problem; the problem option ``utility_weights``) and
the noise of its answers (:class:`~gains_gym.operators.synthetic.SyntheticOperator`
options). Personas are configuration, not code: :func:`persona_options` turns one into the
problem and operator options of an :class:`~gains_gym.experiment.ExperimentConfig`, so a
persona's run is stored, resumed and compared like any other.

``default``
    The project's synthetic operator: the robot's ``default_utility_weights`` ("walks
    without falling, tracks well, no chatter") with the paper's "correct with probability
    0.9" (10 % of preferences and labels flipped).
``expert``
    A roboticist who knows the controller: weighs tracking of the designed gait and the
    robustness margins a person can read off the telemetry (time at a torque limit, swing
    feet that scuff the floor, a falls penalty half again as large), hardly hears chatter,
    and answers carefully: 5 % flips, no tie band.
``naive``
    A visitor who sees the robot, not its telemetry: weighs smoothness (torque chatter, which
    they hear) and speed (a brisk walk looks good), and tracking only a little (a degree of
    joint error is invisible). Answers noisily: 20 % flips, logistic noise on every
    comparison, no preference between gaits whose utilities are close (they cannot tell),
    and category bounds jittered per label: 0.1, 0.03 and 0.15 of the robot's "neutral"
    band (0.06, 0.018 and 0.09 utility units on AMBER).

The weights are in the default utility's units, so the default label thresholds keep their
meaning: on AMBER a walk of the designed gait scores about -0.3 for the default and the
expert persona; for the naive persona a brisk walk adds its speed in m/s (about 0.6), so
the naive persona calls more gaits "very good" (a lenient judge). Utilities of different
personas are different scales: compare tuners within a persona, not across.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from gains_core.errors import UnknownName
from gains_gym.operators.synthetic import DEFAULT_THRESHOLDS

__all__ = ["Persona", "PERSONAS", "default_label_thresholds", "persona_options"]


@dataclass(frozen=True)
class Persona:
    """A synthetic person.

    Attributes:
        name: the persona's name.
        utility_weights: ``{problem name: {metric: weight}}``, the hidden utility per robot
            problem; a problem not named keeps its default utility.
        operator_options: :class:`~gains_gym.operators.synthetic.SyntheticOperator`
            keyword options (noise of the answers); those in utility units
            (:data:`UTILITY_UNIT_OPTIONS`) are given in units of the robot's "neutral" band
            (the distance between its two label thresholds: 0.6 on AMBER, 7 on Cassie), so
            a persona is as noisy on every robot.
    """

    name: str
    utility_weights: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    operator_options: Mapping[str, Any] = field(default_factory=dict)


#: Operator options in utility units, which :func:`persona_options` scales to the problem.
UTILITY_UNIT_OPTIONS = ("preference_noise", "tie_margin", "threshold_noise")


def default_label_thresholds(problem: str) -> tuple[float, ...]:
    """The label thresholds of a robot problem's default utility (Cassie's calibrated
    ``DEFAULT_LABEL_THRESHOLDS``; AMBER's are the operator's defaults), which a persona's
    weights, in the same units, keep."""
    if problem == "cassie":
        from gains_gym.envs.cassie import DEFAULT_LABEL_THRESHOLDS

        return tuple(DEFAULT_LABEL_THRESHOLDS)
    return tuple(DEFAULT_THRESHOLDS)


PERSONAS: dict[str, Persona] = {
    "default": Persona("default", {}, {"flip_probability": 0.1}),
    "expert": Persona(
        "expert",
        {
            "amber": {
                "fell": -3.0,
                "walked_fraction": 0.5,
                "tracking_rms": -50.0,
                "saturation_fraction": -2.0,
                "scuffs": -0.05,
                "torque_chatter": -0.05,
            },
            "cassie": {
                "walked_fraction": 11.0,
                "fell": -7.5,
                "tuned_rms": -200.0,
                "saturation_fraction": -20.0,
                "recenters": -1.0,
                "velocity_error": -10.0,
                "torque_chatter": -0.5,
            },
        },
        {"flip_probability": 0.05},
    ),
    "naive": Persona(
        "naive",
        {
            "amber": {
                "fell": -2.0,
                "walked_fraction": 0.5,
                "torque_chatter": -0.2,
                "speed": 1.0,
                "tracking_rms": -5.0,
            },
            "cassie": {
                "walked_fraction": 11.0,
                "fell": -5.0,
                "torque_chatter": -2.0,
                "speed": 5.0,
                "recenters": -1.0,
                "tuned_rms": -20.0,
            },
        },
        {
            "flip_probability": 0.2,
            "preference_noise": 0.1,
            "tie_margin": 0.03,
            "threshold_noise": 0.15,
        },
    ),
}


def persona_options(name: str, problem: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(problem_options, operator_options)`` of persona ``name`` on ``problem`` (a
    registered problem name, e.g. ``"amber"``): ``{"utility_weights": ...}`` when the
    persona weighs that problem's metrics its own way (else ``{}``), and the operator's
    noise options (with the robot's default label thresholds, :func:`default_label_thresholds`,
    when the weights are the persona's).

    Raises:
        UnknownName: ``name`` is not a persona (the message lists them).
    """
    if name not in PERSONAS:
        raise UnknownName("persona", str(name), PERSONAS)
    persona = PERSONAS[name]
    weights = persona.utility_weights.get(problem)
    thresholds = default_label_thresholds(problem)
    band = thresholds[-1] - thresholds[0]
    operator_options = {
        k: round(v * band, 9) if k in UTILITY_UNIT_OPTIONS else v
        for k, v in persona.operator_options.items()
    }
    if weights is None:
        return {}, operator_options
    operator_options["thresholds"] = list(thresholds)
    return {"utility_weights": dict(weights)}, operator_options
