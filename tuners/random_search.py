"""Uniform random search over the grid: the baseline every tuner must beat."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from gains_core.feedback import Feedback
from tuners.base import Tuner

__all__ = ["RandomTuner"]


class RandomTuner(Tuner):
    """Asks uniformly random grid actions.

    Its best guess is the action with the highest ordinal label seen, ties broken by how
    often the action won its preference comparison, then by the latest seen; with only
    metrics, the highest score. This is what a person doing random search would keep.
    """

    name: ClassVar[str] = "random"

    def __init__(self, space, *, seed=None):
        super().__init__(space, seed=seed)
        self._score: dict[tuple[int, ...], list[float]] = {}
        self._order: list[tuple[int, ...]] = []

    def _ask_index(self) -> np.ndarray:
        return self.space.sample_index(self.rng)

    def _observe(self, feedback: Feedback, index: np.ndarray) -> None:
        key = tuple(int(i) for i in index)
        # [ordinal level, preference wins - losses, metric score]
        rec = self._score.setdefault(key, [0.0, 0.0, -np.inf])
        if feedback.ordinal is not None:
            rec[0] = max(rec[0], float(feedback.ordinal.level))
        if feedback.metrics is not None:
            rec[2] = max(rec[2], feedback.metrics.score)
        pref = feedback.preference
        if pref is not None and not pref.is_tie:
            win = tuple(int(i) for i in self.space.value_to_index(np.array(pref.winner)))
            lose = tuple(int(i) for i in self.space.value_to_index(np.array(pref.loser)))
            self._score.setdefault(win, [0.0, 0.0, -np.inf])[1] += 1.0
            self._score.setdefault(lose, [0.0, 0.0, -np.inf])[1] -= 1.0
        choice = feedback.choice
        if choice is not None and not choice.is_tie:
            for k, option in enumerate(choice.options):
                shown = tuple(int(i) for i in self.space.value_to_index(np.array(option)))
                won = k == choice.chosen
                self._score.setdefault(shown, [0.0, 0.0, -np.inf])[1] += (
                    choice.size - 1 if won else -1.0
                )
        if key in self._order:
            self._order.remove(key)
        self._order.append(key)

    def _best_index(self) -> np.ndarray:
        if not self._order:
            # Nothing seen yet: the centre of the grid.
            return (self.space.levels - 1) // 2
        rank = {k: i for i, k in enumerate(self._order)}
        best = max(self._order, key=lambda k: (*self._score[k], rank[k]))
        return np.array(best, dtype=np.int64)
