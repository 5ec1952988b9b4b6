"""A tuner that lives outside gains-gym: preference-driven coordinate search.

It keeps an incumbent action and asks, in turn, actions that change one gain of the
incumbent by one grid step (cycling through gains and directions). A candidate the operator
prefers to the incumbent becomes the incumbent; after a candidate loses, the incumbent is
asked again so that the next candidate is compared with it. Registered through the
``gains_gym.tuners`` entry-point group of this package's ``pyproject.toml``.
"""

from __future__ import annotations

import numpy as np

from tuners.base import Tuner


class CoordinateTuner(Tuner):
    name = "coordinate"
    feedback_kinds = frozenset({"preference"})

    def __init__(self, space, *, seed=None):
        super().__init__(space, seed=seed)
        self._incumbent = space.sample_index(self.rng)
        self._last: np.ndarray | None = None
        self._moves = [(i, s) for i in range(space.dim) for s in (1, -1)]
        self._next = 0

    def _ask_index(self):
        if self._last is None or not np.array_equal(self._last, self._incumbent):
            return self._incumbent.copy()
        for _ in range(len(self._moves)):
            i, step = self._moves[self._next % len(self._moves)]
            self._next += 1
            candidate = self._incumbent.copy()
            candidate[i] += step
            if 0 <= candidate[i] < self.space.levels[i]:
                return candidate
        return self._incumbent.copy()

    def _observe(self, feedback, index):
        pref = feedback.preference
        if pref is not None and pref.outcome == 1:
            previous = self.space.value_to_index(np.asarray(pref.second))
            if np.array_equal(previous, self._incumbent):
                self._incumbent = np.asarray(index, dtype=np.int64)
        self._last = np.asarray(index, dtype=np.int64)

    def _best_index(self):
        return self._incumbent.copy()
