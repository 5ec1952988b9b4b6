"""Actions a person answered "unsafe, stop": never evaluated again.

:class:`BannedActions` holds them (by value, rounded to 1e-9) and, for a banned action a
tuner asks for again, gives the nearest grid action that is not banned: nearest in unit
coordinates (each gain scaled to [0, 1] over its bounds), ties broken by grid index, found
by a best-first search over grid neighbours.
"""

from __future__ import annotations

import heapq

import numpy as np

from gains_core.errors import InvalidGains
from gains_core.spaces import GainSpace

__all__ = ["BannedActions"]


def _key(gains: np.ndarray) -> tuple[float, ...]:
    return tuple(round(float(g), 9) for g in np.asarray(gains, dtype=float))


class BannedActions:
    """The banned actions of one experiment on ``space``."""

    def __init__(self, space: GainSpace):
        self.space = space
        self._keys: set[tuple[float, ...]] = set()

    def add(self, gains: np.ndarray) -> None:
        """Ban ``gains`` ``(v,)``."""
        self._keys.add(_key(gains))

    def __contains__(self, gains: np.ndarray) -> bool:
        return _key(gains) in self._keys

    def sorted(self) -> list[tuple[float, ...]]:
        """The banned actions, sorted."""
        return sorted(self._keys)

    def substitute(self, gains: np.ndarray) -> np.ndarray | None:
        """The nearest grid action that is not banned when ``gains`` ``(v,)`` is banned, else
        ``None``.

        Raises:
            InvalidGains: every action of the space is banned.
        """
        if gains not in self:
            return None
        space = self.space
        levels = np.asarray(space.levels)
        unit = (np.asarray(gains, dtype=float) - space.low) / (space.high - space.low)
        start = tuple(int(k) for k in np.clip(np.rint(unit * (levels - 1)), 0, levels - 1))

        def dist(index: tuple[int, ...]) -> float:
            return float(np.sum((np.asarray(index) / (levels - 1) - unit) ** 2))

        heap = [(dist(start), start)]
        seen = {start}
        while heap:
            _, index = heapq.heappop(heap)
            value = np.asarray(space.index_to_value(np.asarray(index, dtype=np.int64)), float)
            if value not in self:
                return value
            for j in range(len(index)):
                for step in (-1, 1):
                    k = list(index)
                    k[j] += step
                    if 0 <= k[j] < levels[j] and tuple(k) not in seen:
                        seen.add(tuple(k))
                        heapq.heappush(heap, (dist(tuple(k)), tuple(k)))
        raise InvalidGains('Every action of the space is banned (answered "unsafe, stop").')
