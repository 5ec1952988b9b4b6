"""The project's exception tree.

Every error raised on purpose by gains-gym derives from :class:`GainsGymError`, and its
message says what went wrong and what to do about it. Each class also derives from the
closest built-in exception (``ValueError``, ``LookupError``, ...) so that generic handlers
keep working.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = [
    "GainsGymError",
    "InvalidGains",
    "UnsafeGains",
    "InvalidFeedback",
    "InvalidConfiguration",
    "UnknownName",
    "UnknownOption",
    "SimulationDiverged",
    "QPFailure",
    "StoreError",
    "TunerStateError",
    "MissingDependency",
    "RobotError",
    "OperatorClosed",
    "ExperimentStopped",
]


class GainsGymError(Exception):
    """Base class of every error gains-gym raises on purpose."""


class InvalidGains(GainsGymError, ValueError):
    """A gain vector has the wrong shape, is not finite, is out of bounds or is off the grid."""


class UnsafeGains(InvalidGains):
    """A gain vector the safety limits refuse to send to a robot: beyond a hard limit of the
    space file, or a change of a gain larger than its ``max_change`` since the last vector
    sent. Nothing is sent; the experiment records the refusal."""


class InvalidFeedback(GainsGymError, ValueError):
    """Operator feedback that cannot be used (unknown outcome, label out of range, NaN)."""


class InvalidConfiguration(GainsGymError, ValueError):
    """A constructor or configuration value that makes no sense (negative noise, empty space)."""


class UnknownName(GainsGymError, LookupError):
    """A name (tuner, operator, robot, metric) that is not registered.

    The message lists the close matches and every valid choice.
    """

    def __init__(self, kind: str, name: str, choices: Iterable[str]):
        choices = sorted(choices)
        close = difflib.get_close_matches(name, choices, n=3)
        hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        super().__init__(
            f"Unknown {kind} {name!r}.{hint} Valid choices: {', '.join(choices) or '(none)'}."
        )
        self.kind = kind
        self.name = name
        self.choices = choices

    def __str__(self) -> str:  # LookupError would otherwise quote the message
        return str(self.args[0])


class UnknownOption(InvalidConfiguration, UnknownName):
    """A keyword option that a tuner, operator, problem or environment does not take
    (a misspelled name, most often), or an option without a name.

    It is both an :class:`InvalidConfiguration` and an :class:`UnknownName`. The message
    names the offending options, suggests the closest valid name for each and lists every
    valid option.

    Args:
        kind: what takes the options (``"tuner"``).
        name: its registered name (``"preference"``).
        options: the option names that are not taken (``""`` for an option without a name).
        choices: every valid option name (``None``: any name is taken, only a missing
            name is wrong).
    """

    def __init__(self, kind: str, name: str, options: Iterable[str], choices: Iterable[str] | None):
        free = choices is None
        choices = sorted(choices or ())
        options = list(options)
        named = [o for o in options if o]
        sentences = []
        if len(options) > len(named):
            sentences.append(
                f"An option of {kind} {name!r} has no name (options look like name=value)."
            )
        if len(named) == 1:
            close = difflib.get_close_matches(named[0], choices, n=1)
            sentences.append(f"Unknown option {named[0]!r} for {kind} {name!r}.")
            if close:
                sentences.append(f"Did you mean {', '.join(repr(c) for c in close)}?")
        elif named:
            parts = []
            for option in named:
                close = difflib.get_close_matches(option, choices, n=1)
                hint = f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""
                parts.append(f"{option!r}{hint}")
            sentences.append(f"Unknown options {', '.join(parts)} for {kind} {name!r}.")
        if not free:
            sentences.append(f"Valid options: {', '.join(choices) or '(none)'}.")
        Exception.__init__(self, " ".join(sentences))
        self.kind = kind
        self.name = name
        self.options = options
        self.choices = None if free else choices

    def __reduce__(self):  # picklable (errors cross process pools in sweeps)
        return type(self), (self.kind, self.name, self.options, self.choices)


class SimulationDiverged(GainsGymError, RuntimeError):
    """The physics simulation produced non-finite states or left its valid region."""


class QPFailure(GainsGymError, RuntimeError):
    """A quadratic program had no solution (infeasible, or the solver failed)."""


class StoreError(GainsGymError, OSError):
    """An experiment store is corrupt, foreign, or belongs to a different configuration."""


class TunerStateError(GainsGymError, ValueError):
    """A saved tuner state that cannot be restored (other tuner, other space, replay mismatch)."""


class MissingDependency(GainsGymError, ImportError):
    """An optional dependency is not installed; the message gives the install command."""


class RobotError(GainsGymError, RuntimeError):
    """Sending gains to a robot failed: its command exited non-zero, its endpoint answered
    an error, or no result came in time. The message carries the robot's own words (the
    tail of its standard error or of its response)."""


class OperatorClosed(GainsGymError, EOFError):
    """The operator's input ended (end of file at a terminal prompt) before an answer was
    complete; every answer given before is kept in the store."""


class ExperimentStopped(GainsGymError, RuntimeError):
    """The experiment stopped itself (e.g. too many refused or failed iterations in a row);
    the store keeps every record, ``gains-gym resume`` continues it."""
