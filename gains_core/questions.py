"""Which episodes a comparison question shows: the paper's pair, or the best of ``k``.

The paper asks after every episode whether it beat the one before it. A
:class:`QuestionRule` generalises that, and both sides of the loop read it: the experiment
(which episodes the person sees together) and the tuner (which actions its acquisition
expects the next one to be compared with). Both derive the answer from the same feedback
log, so a resumed run asks the same questions.

* ``size = 2``, ``rounds = False``: the paper's protocol (``compare_with="previous"``) or
  the incumbent (``"best"``); the experiment's pairwise path
  (:class:`~gains_core.feedback.Preference`).
* ``size = k > 2``, ``rounds = False`` (**sliding**): every episode is shown with the
  ``k - 1`` latest distinct episodes before it (with ``"best"``: the incumbent and the
  ``k - 2`` latest others), and the person picks the best of them: one
  :class:`~gains_core.feedback.Choice` per episode.
* ``rounds = True`` (**rounds**, the protocol of qEUBO, Astudillo et al. 2023): episodes
  come in rounds of ``k`` (counted over the feedback the tuner was told; refused or failed
  iterations do not count) and the person picks the best of each round once its last
  episode has run: one choice per ``k`` episodes. ``k = 2`` gives pairs of new actions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from numbers import Integral
from typing import Any

from gains_core.errors import InvalidConfiguration

__all__ = ["COMPARISONS", "QuestionRule"]

#: What a person compares each new action with: the action before it (the paper's
#: protocol) or the tuner's best guess after the last answer (the incumbent).
COMPARISONS = ("previous", "best")

Gains = tuple[float, ...]


@dataclass(frozen=True)
class QuestionRule:
    """How many episodes each comparison shows and which.

    Attributes:
        size: ``k >= 2``, the episodes shown together (2: a pair).
        rounds: ask once per round of ``size`` new episodes (else after every episode).
        compare_with: ``"previous"`` or ``"best"`` (the incumbent is among those shown;
            not with ``rounds``).
    """

    size: int = 2
    rounds: bool = False
    compare_with: str = "previous"

    def __post_init__(self) -> None:
        if isinstance(self.size, bool) or not isinstance(self.size, Integral) or self.size < 2:
            raise InvalidConfiguration(
                f"question_size must be an integer >= 2 (episodes shown per question), got "
                f"{self.size!r}."
            )
        object.__setattr__(self, "size", int(self.size))
        if not isinstance(self.rounds, bool):
            raise InvalidConfiguration(
                f"question_rounds must be true or false, got {self.rounds!r}."
            )
        if self.compare_with not in COMPARISONS:
            raise InvalidConfiguration(
                f"compare_with must be one of {list(COMPARISONS)}, got {self.compare_with!r}."
            )
        if self.rounds and self.compare_with != "previous":
            raise InvalidConfiguration(
                "question_rounds shows the episodes of each round together: it takes "
                "compare_with='previous' (the incumbent is not part of a round)."
            )

    @property
    def is_choice(self) -> bool:
        """Whether questions are k-way choices (else the pairwise path)."""
        return self.size > 2 or self.rounds

    def shown_with(
        self, told: Sequence[Any], best: Sequence[float] | None = None
    ) -> tuple[list[Gains], bool]:
        """The actions the next episode is shown with, and whether its question is asked.

        Args:
            told: the feedback told so far (objects with ``gains``), oldest first.
            best: the tuner's best guess now (for ``compare_with="best"``).

        Returns:
            ``(references, due)``: up to ``size - 1`` distinct gain tuples, and whether the
            person answers a question after the next episode (always, unless ``rounds``
            and the next episode does not end its round). The caller drops a reference
            equal to the next action itself.
        """
        gains = [tuple(float(g) for g in f.gains) for f in told]
        if self.rounds:
            start = len(gains) - len(gains) % self.size
            due = len(gains) % self.size == self.size - 1
            return _distinct(gains[start:], self.size - 1), due
        first = []
        if self.compare_with == "best" and best is not None:
            first = [tuple(float(g) for g in best)]
        return _distinct(first + gains[::-1], self.size - 1), True

    def to_options(self) -> dict[str, Any]:
        """The tuner options that give this rule."""
        return {"question_size": self.size, "question_rounds": self.rounds}


def _distinct(candidates: Sequence[Gains], limit: int) -> list[Gains]:
    """The first ``limit`` distinct entries of ``candidates``, in order."""
    out: list[Gains] = []
    for g in candidates:
        if g not in out:
            out.append(g)
        if len(out) == limit:
            break
    return out
