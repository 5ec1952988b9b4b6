"""The operator protocol and the operator registry.

An operator is built by name as ``make_operator(name, utility, seed=..., **options)``; the
options' names are checked against its constructor's keyword parameters before it is
built (:meth:`Registry.make <gains_core.registry.Registry.make>`), so a misspelled option
raises :class:`~gains_core.errors.UnknownOption` with the valid names.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from gains_core.feedback import Feedback
from gains_core.registry import Registry

__all__ = [
    "Operator",
    "Response",
    "Shown",
    "OPERATORS",
    "make_operator",
    "operator_options",
]


@dataclass(frozen=True)
class Response:
    """An operator's answer about one episode.

    Attributes:
        feedback: what the tuner is told.
        utility: the operator's true utility of the current action (NaN for a person).
        previous_utility: the same for the previous action, if any.
        unsafe: the person answered "unsafe, stop": the experiment records ``feedback`` (the
            lowest level, and a preference for the previous action when there is one), sends
            the problem's safe starting gains at once (when it can) and never lets this
            action be evaluated again.
        notes: the person's free-text note, stored with the iteration's record.
    """

    feedback: Feedback
    utility: float = float("nan")
    previous_utility: float | None = None
    unsafe: bool = False
    notes: str = ""


@dataclass(frozen=True)
class Shown:
    """An earlier episode shown beside the current one in a k-way question.

    Attributes:
        gains: its action ``(v,)``.
        metrics: its episode's metrics (``None`` when there are none).
        iteration: the iteration that ran it, or ``None``.
    """

    gains: np.ndarray
    metrics: Mapping[str, float] | None = None
    iteration: int | None = None


class Operator(Protocol):
    """Answers, for the current action, a preference against the previous one and a label.

    In a k-way question (:mod:`gains_core.questions`) the experiment passes ``shown``, the
    episodes shown with the current one (``previous`` is then ``None``), and the feedback
    carries a :class:`~gains_core.feedback.Choice` whose options are the current action and
    then ``shown``, in that order. Operators that can answer such questions set
    ``answers_choices = True``; the experiment refuses a k-way rule with any other.
    """

    def respond(
        self,
        gains: np.ndarray,
        previous: np.ndarray | None = None,
        metrics: Mapping[str, float] | None = None,
        *,
        iteration: int | None = None,
        previous_metrics: Mapping[str, float] | None = None,
        shown: Sequence[Shown] | None = None,
    ) -> Response: ...


OPERATORS: Registry[Any] = Registry("operator", group="gains_gym.operators")
OPERATORS.register("synthetic", "gains_gym.operators.synthetic:SyntheticOperator")
OPERATORS.register("web", "gains_gym.operators.web:WebOperator")
OPERATORS.register("terminal", "gains_gym.operators.terminal:TerminalOperator")


def make_operator(name: str, *args: Any, **kwargs: Any) -> Any:
    """Build the operator registered as ``name`` (usually ``name, utility, seed=...,
    **options``).

    Raises:
        UnknownName: no operator is registered as ``name``.
        UnknownOption: a keyword the operator does not take; the message lists the valid
            ones.
    """
    return OPERATORS.make(name, *args, **kwargs)


def operator_options(name: str) -> list[str] | None:
    """The option names of the operator ``name`` built as ``make_operator(name, utility,
    seed=..., **options)`` (sorted, ``seed`` left out), or ``None`` when it takes any."""
    names = OPERATORS.option_names(name, positional=1)
    return None if names is None else sorted(names - {"seed"})
