"""The terminal operator: a person beside the robot answers at prompts (``--operator
terminal``).

For each episode it prints the gains (each in its unit, with its change since the last
episode), the metrics the robot returned, then asks

1. ``Compared with the last episode: [m]ore, [l]ess or [n]o preference?`` ("the best
   episode so far" with the tuner option ``compare_with=best``; not on the first episode);
2. ``How was it? 1 (very bad) .. n (very good)``;
3. ``Note (optional, Enter for none)``.

In a k-way question (tuner option ``question_size``, :mod:`gains_core.questions`) it lists
the earlier episodes shown with this one (their numbers and the gains that differ) and asks
``Which of these k episodes was best? [1] this one (episode i), [2] episode j, ..., [n]o
preference`` in place of the first prompt; "unsafe, stop" there picks the first episode
shown with this one (the latest before it; in rounds, the round's first), as on the page.

At the first two prompts ``u`` (or ``unsafe``, ``stop``) answers "unsafe, stop": the
lowest level and, when there is a previous episode, a preference for it; the experiment
then sends the safe gains and never asks for this action again. A bad answer is said so and
asked again. The end of the input raises :class:`~gains_core.errors.OperatorClosed`; every
answer given before is in the store already.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any, TextIO

import numpy as np

from gains_core import values
from gains_core.errors import OperatorClosed
from gains_core.feedback import (
    NO_PREFERENCE,
    PREFER_FIRST,
    PREFER_SECOND,
    Choice,
    Feedback,
    OrdinalLabel,
    Preference,
)
from gains_gym.operators.base import Response, Shown

__all__ = ["TerminalOperator"]

_UNSAFE = ("u", "unsafe", "stop", "unsafe, stop")
_PREFERENCES = {
    "m": PREFER_FIRST,
    "more": PREFER_FIRST,
    "l": PREFER_SECOND,
    "less": PREFER_SECOND,
    "n": NO_PREFERENCE,
    "none": NO_PREFERENCE,
}


class TerminalOperator:
    """A person answering at a terminal.

    Args:
        utility: unused (a person's utility is hidden); taken for the registry's sake.
        seed: unused.
        n_levels: number of ordinal levels (the paper's 3).
        stdin, stdout: the streams (default: the process's).
    """

    def __init__(
        self,
        utility: Any = None,
        *,
        seed: int | None = None,
        n_levels: int = 3,
        stdin: TextIO | None = None,
        stdout: TextIO | None = None,
    ):
        self.utility = None  # a person: no true utility
        self.n_levels = values.integer("n_levels", n_levels, minimum=2)
        self.stdin = stdin
        self.stdout = stdout
        self.space: Any = None
        self.reference = "the last episode"
        self.answers_choices = True

    def bind(self, experiment: Any) -> None:
        """Learn the gains' names and units from the experiment's space, and what each
        episode is compared with (the tuner's ``compare_with``)."""
        self.space = getattr(experiment.tuner, "space", None)
        if getattr(experiment.tuner, "compare_with", "previous") == "best":
            self.reference = "the best episode so far (the tuner's best guess)"

    # ------------------------------------------------------------------ io
    def _out(self) -> TextIO:
        return self.stdout if self.stdout is not None else sys.stdout

    def _say(self, text: str) -> None:
        out = self._out()
        out.write(text + "\n")
        out.flush()

    def _ask(self, prompt: str) -> str:
        out = self._out()
        out.write(prompt)
        out.flush()
        line = (self.stdin if self.stdin is not None else sys.stdin).readline()
        if line == "":
            raise OperatorClosed(
                "The terminal's input ended before the answer was complete; the answers "
                "given before are stored."
            )
        return line.strip()

    def show(
        self,
        gains: np.ndarray,
        previous: np.ndarray | None,
        metrics: Mapping[str, float] | None,
        iteration: int | None,
    ) -> None:
        """Print the episode's gains (with changes) and metrics."""
        names = self.space.names if self.space is not None else [f"a{i}" for i in range(len(gains))]
        units = [g.unit for g in self.space.gains] if self.space is not None else [""] * len(gains)
        title = "Episode" if iteration is None else f"Episode {iteration}"
        self._say(f"\n{title}: gains sent to the robot")
        width = max(len(n) for n in names)
        for k, (name, value) in enumerate(zip(names, gains, strict=True)):
            unit = f" {units[k]}" if units[k] else ""
            if previous is None:
                change = ""
            elif math.isclose(float(value), float(previous[k]), rel_tol=1e-12, abs_tol=1e-12):
                change = "  (unchanged)"
            else:
                change = f"  (changed {float(value) - float(previous[k]):+g}{unit})"
            self._say(f"  {name:<{width}}  {float(value):g}{unit}{change}")
        if metrics:
            self._say("Metrics the robot returned:")
            for key, value in metrics.items():
                self._say(f"  {key}: {value:g}")

    def respond(
        self,
        gains: np.ndarray,
        previous: np.ndarray | None = None,
        metrics: Mapping[str, float] | None = None,
        *,
        iteration: int | None = None,
        previous_metrics: Mapping[str, float] | None = None,
        shown: Sequence[Shown] | None = None,
    ) -> Response:
        gains = np.asarray(gains, dtype=float)
        prev = None if previous is None else np.asarray(previous, dtype=float)
        if shown:
            prev = np.asarray(shown[0].gains, dtype=float)  # changes since the latest shown
        self.show(gains, prev, metrics, iteration)
        unsafe = False
        outcome = None
        picked: int | None = None
        if shown:
            unsafe, picked = self._choose(iteration, shown)
        elif prev is not None:
            while True:
                raw = self._ask(
                    f"Compared with {self.reference}: [m]ore, [l]ess or [n]o preference? "
                    "([u] unsafe, stop) "
                ).lower()
                if raw in _UNSAFE:
                    unsafe = True
                    break
                if raw in _PREFERENCES:
                    outcome = _PREFERENCES[raw]
                    break
                self._say(f"  Please answer m, l, n or u (got {raw!r}).")
        level = 1
        if not unsafe:
            while True:
                raw = self._ask(
                    f"How was it? 1 (very bad) .. {self.n_levels} (very good) ([u] unsafe, stop) "
                ).lower()
                if raw in _UNSAFE:
                    unsafe = True
                    break
                if raw.isdigit() and 1 <= int(raw) <= self.n_levels:
                    level = int(raw)
                    break
                self._say(f"  Please answer a whole number 1..{self.n_levels} or u (got {raw!r}).")
        if unsafe:
            level = 1
            outcome = None if prev is None else PREFER_SECOND
            picked = 1 if shown else None
            self._say("  Unsafe, stop: the safe starting gains are sent now.")
        notes = self._ask("Note (optional, Enter for none): ")
        preference = choice = None
        if shown:
            options = (tuple(gains), *(tuple(np.asarray(s.gains, dtype=float)) for s in shown))
            choice = Choice(options, picked)
        elif prev is not None and outcome is not None:
            preference = Preference(tuple(gains), tuple(prev), outcome)
        feedback = Feedback(
            tuple(gains),
            preference=preference,
            ordinal=OrdinalLabel(tuple(gains), level, self.n_levels),
            choice=choice,
        )
        return Response(feedback=feedback, unsafe=unsafe, notes=notes)

    def _choose(self, iteration: int | None, shown: Sequence[Shown]) -> tuple[bool, int | None]:
        """Ask which of this episode and ``shown`` was best: ``(unsafe, position or None)``."""
        names = [f"this one (episode {iteration})" if iteration is not None else "this one"]
        names += [
            "an earlier episode" if s.iteration is None else f"episode {s.iteration}" for s in shown
        ]
        self._say("Shown together:")
        for k, name in enumerate(names[1:], start=1):
            self._say(f"  [{k + 1}] {name}")
            if s_metrics := shown[k - 1].metrics:
                text = ", ".join(f"{key} {value:g}" for key, value in s_metrics.items())
                self._say(f"      {text}")
        listed = ", ".join(f"[{k + 1}] {name}" for k, name in enumerate(names))
        while True:
            raw = self._ask(
                f"Which of these {len(names)} episodes was best? {listed}, [n]o preference "
                "([u] unsafe, stop) "
            ).lower()
            if raw in _UNSAFE:
                return True, None
            if raw in ("n", "none"):
                return False, None
            if raw.isdigit() and 1 <= int(raw) <= len(names):
                return False, int(raw) - 1
            self._say(f"  Please answer 1..{len(names)}, n or u (got {raw!r}).")
