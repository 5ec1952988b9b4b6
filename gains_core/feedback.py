"""Feedback an operator gives about one episode.

Plain frozen dataclasses, JSON-ready through :func:`feedback_to_dict` /
:func:`feedback_from_dict`. Gains are stored as tuples of floats in physical units.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gains_core.errors import InvalidFeedback

__all__ = [
    "Preference",
    "Choice",
    "OrdinalLabel",
    "MetricReport",
    "Feedback",
    "ORDINAL_NAMES",
    "feedback_to_dict",
    "feedback_from_dict",
]

#: Default names of the paper's three ordinal categories, worst first.
ORDINAL_NAMES = ("very bad", "neutral", "very good")

PREFER_FIRST = 1
PREFER_SECOND = -1
NO_PREFERENCE = 0


def _gains_tuple(values: Any, what: str) -> tuple[float, ...]:
    try:
        x = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidFeedback(f"{what} must be a vector of numbers, got {values!r}.") from exc
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise InvalidFeedback(f"{what} must be a non-empty finite vector, got {values!r}.")
    return tuple(float(v) for v in x)


@dataclass(frozen=True)
class Preference:
    """A pairwise comparison of two actions.

    Attributes:
        first: gains of the first action (the paper's current action ``a_i``).
        second: gains of the second action (the paper's previous action ``a_{i-1}``).
        outcome: ``+1`` first preferred, ``-1`` second preferred, ``0`` no preference.
    """

    first: tuple[float, ...]
    second: tuple[float, ...]
    outcome: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "first", _gains_tuple(self.first, "Preference.first"))
        object.__setattr__(self, "second", _gains_tuple(self.second, "Preference.second"))
        if len(self.first) != len(self.second):
            raise InvalidFeedback("Preference.first and .second must have the same length.")
        if self.outcome not in (PREFER_FIRST, PREFER_SECOND, NO_PREFERENCE) or isinstance(
            self.outcome, bool
        ):
            raise InvalidFeedback(
                f"Preference.outcome must be +1 (first preferred), -1 (second preferred) "
                f"or 0 (no preference); got {self.outcome!r}."
            )
        object.__setattr__(self, "outcome", int(self.outcome))

    @property
    def is_tie(self) -> bool:
        return self.outcome == NO_PREFERENCE

    @property
    def winner(self) -> tuple[float, ...] | None:
        return {1: self.first, -1: self.second}.get(self.outcome)

    @property
    def loser(self) -> tuple[float, ...] | None:
        return {1: self.second, -1: self.first}.get(self.outcome)


@dataclass(frozen=True)
class Choice:
    """The best of several actions shown together (a k-way question).

    Attributes:
        options: gains of the ``k >= 2`` distinct actions shown, the current action first
            (the one the feedback is about), then the episodes it was shown with.
        chosen: position in ``options`` of the action picked as the best, or ``None`` for
            "no preference" (none stands out).
    """

    options: tuple[tuple[float, ...], ...]
    chosen: int | None

    def __post_init__(self) -> None:
        if isinstance(self.options, (str, bytes)) or not isinstance(self.options, Sequence):
            raise InvalidFeedback(
                f"Choice.options must be a sequence of gain vectors, got {self.options!r}."
            )
        options = tuple(_gains_tuple(o, f"Choice.options[{k}]") for k, o in enumerate(self.options))
        if len(options) < 2:
            raise InvalidFeedback(f"Choice.options needs at least 2 actions, got {len(options)}.")
        if len({len(o) for o in options}) != 1:
            raise InvalidFeedback("Choice.options must all have the same length.")
        if len(set(options)) != len(options):
            raise InvalidFeedback(
                "Choice.options must be distinct actions (show each episode once)."
            )
        object.__setattr__(self, "options", options)
        chosen = self.chosen
        if chosen is not None and (
            isinstance(chosen, bool)
            or not isinstance(chosen, (int, np.integer))
            or not 0 <= chosen < len(options)
        ):
            raise InvalidFeedback(
                f"Choice.chosen must be a position 0..{len(options) - 1} in options, or None "
                f"for no preference; got {chosen!r}."
            )
        object.__setattr__(self, "chosen", None if chosen is None else int(chosen))

    @property
    def size(self) -> int:
        """``k``, the number of actions shown."""
        return len(self.options)

    @property
    def is_tie(self) -> bool:
        return self.chosen is None

    @property
    def winner(self) -> tuple[float, ...] | None:
        return None if self.chosen is None else self.options[self.chosen]


@dataclass(frozen=True)
class OrdinalLabel:
    """An ordinal label of one action.

    Attributes:
        gains: the labelled action.
        level: category, ``1`` (worst, "very bad") .. ``n_levels`` (best, "very good").
        n_levels: number of categories (the paper uses 3).
    """

    gains: tuple[float, ...]
    level: int
    n_levels: int = 3

    def __post_init__(self) -> None:
        object.__setattr__(self, "gains", _gains_tuple(self.gains, "OrdinalLabel.gains"))
        if (
            isinstance(self.n_levels, bool)
            or int(self.n_levels) != self.n_levels
            or self.n_levels < 2
        ):
            raise InvalidFeedback(
                f"OrdinalLabel.n_levels must be an integer >= 2, got {self.n_levels!r}."
            )
        if (
            isinstance(self.level, bool)
            or int(self.level) != self.level
            or not (1 <= self.level <= self.n_levels)
        ):
            raise InvalidFeedback(
                f"OrdinalLabel.level must be an integer in 1..{self.n_levels}, got {self.level!r}."
            )
        object.__setattr__(self, "level", int(self.level))
        object.__setattr__(self, "n_levels", int(self.n_levels))

    @property
    def name(self) -> str:
        if self.n_levels == len(ORDINAL_NAMES):
            return ORDINAL_NAMES[self.level - 1]
        return f"level {self.level} of {self.n_levels}"


@dataclass(frozen=True)
class MetricReport:
    """Numeric metrics of one episode, for metric-based tuners.

    Attributes:
        gains: the evaluated action.
        metrics: named metrics, ``{name: value}``.
        score: the scalar to maximize (e.g. the environment's reward).
    """

    gains: tuple[float, ...]
    metrics: Mapping[str, float] = field(default_factory=dict)
    score: float = float("nan")

    def __post_init__(self) -> None:
        object.__setattr__(self, "gains", _gains_tuple(self.gains, "MetricReport.gains"))
        object.__setattr__(
            self, "metrics", {str(k): float(v) for k, v in dict(self.metrics).items()}
        )
        object.__setattr__(self, "score", float(self.score))
        if math.isnan(self.score):
            raise InvalidFeedback(
                "MetricReport.score must be a number; a failed episode should report a "
                "(very) low score, not NaN."
            )


@dataclass(frozen=True)
class Feedback:
    """Everything an operator said about one episode.

    Attributes:
        gains: the action this feedback is about (the paper's ``a_i``).
        preference: ``a_i`` compared with the previous action (absent on the first episode).
        choice: the best of ``a_i`` and the episodes shown with it (a k-way question; in
            place of ``preference``).
        ordinal: the ordinal label of ``a_i``.
        metrics: the episode's numeric metrics and score.
    """

    gains: tuple[float, ...]
    preference: Preference | None = None
    ordinal: OrdinalLabel | None = None
    metrics: MetricReport | None = None
    choice: Choice | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "gains", _gains_tuple(self.gains, "Feedback.gains"))
        for part in (self.ordinal, self.metrics):
            if part is not None and not np.allclose(part.gains, self.gains):
                raise InvalidFeedback(
                    f"{type(part).__name__}.gains {part.gains} do not match Feedback.gains "
                    f"{self.gains}."
                )
        if self.preference is not None:
            if len(self.preference.first) != len(self.gains):
                raise InvalidFeedback(
                    "Preference gains have a different length than Feedback.gains."
                )
            if not np.allclose(self.preference.first, self.gains):
                raise InvalidFeedback(
                    f"Preference.first {self.preference.first} must be the current action "
                    f"Feedback.gains {self.gains} (it is compared with Preference.second)."
                )
        if self.choice is not None:
            if self.preference is not None:
                raise InvalidFeedback(
                    "A feedback holds a pairwise preference or a k-way choice, not both."
                )
            if not np.allclose(self.choice.options[0], self.gains):
                raise InvalidFeedback(
                    f"Choice.options[0] {self.choice.options[0]} must be the current action "
                    f"Feedback.gains {self.gains}."
                )

    @property
    def is_empty(self) -> bool:
        return (
            self.preference is None
            and self.ordinal is None
            and self.metrics is None
            and self.choice is None
        )


def feedback_to_dict(fb: Feedback) -> dict[str, Any]:
    """JSON-ready form of a :class:`Feedback`."""
    out: dict[str, Any] = {"gains": list(fb.gains)}
    if fb.preference is not None:
        p = fb.preference
        out["preference"] = {"first": list(p.first), "second": list(p.second), "outcome": p.outcome}
    if fb.choice is not None:
        c = fb.choice
        out["choice"] = {"options": [list(o) for o in c.options], "chosen": c.chosen}
    if fb.ordinal is not None:
        o = fb.ordinal
        out["ordinal"] = {"level": o.level, "n_levels": o.n_levels}
    if fb.metrics is not None:
        m = fb.metrics
        out["metrics"] = {"metrics": dict(m.metrics), "score": m.score}
    return out


def feedback_from_dict(data: Mapping[str, Any]) -> Feedback:
    """Inverse of :func:`feedback_to_dict`; raises :class:`InvalidFeedback` on bad data."""
    try:
        gains: Sequence[float] = data["gains"]
        pref = data.get("preference")
        ordl = data.get("ordinal")
        met = data.get("metrics")
        cho = data.get("choice")
        return Feedback(
            gains=tuple(gains),
            preference=None
            if pref is None
            else Preference(tuple(pref["first"]), tuple(pref["second"]), int(pref["outcome"])),
            ordinal=None
            if ordl is None
            else OrdinalLabel(tuple(gains), int(ordl["level"]), int(ordl.get("n_levels", 3))),
            metrics=None
            if met is None
            else MetricReport(tuple(gains), met.get("metrics", {}), float(met["score"])),
            choice=None
            if cho is None
            else Choice(
                tuple(tuple(o) for o in cho["options"]),
                None if cho["chosen"] is None else int(cho["chosen"]),
            ),
        )
    except (KeyError, TypeError, AttributeError, ValueError) as exc:
        raise InvalidFeedback(f"Not a feedback record: {data!r}") from exc
