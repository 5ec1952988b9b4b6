"""Subsets of the action grid on which a GP tuner decides.

The grid of the 12-gain check has ``8**12 ~ 7e10`` actions, far too many to put a joint
posterior on. LineCoSpar (Tucker et al. 2020) restricts the posterior to the visited
actions plus the grid actions on one random line through the current best action; this
module builds such subsets as grid indices ``(c, v)``:

* :func:`line_through` -- a random line through a centre action, snapped to the grid;
* :func:`coordinate_neighbours` -- actions that differ from a centre in one gain by at most
  ``radius`` grid steps;
* :func:`random_actions` -- uniform grid actions;
* :class:`SubsetRule` -- the union of these around the incumbent, visited actions first.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration
from gains_core.spaces import GainSpace

__all__ = [
    "unique_rows",
    "line_through",
    "coordinate_neighbours",
    "random_actions",
    "SubsetRule",
]


def unique_rows(blocks: Iterable[np.ndarray], dim: int) -> np.ndarray:
    """The distinct rows of the stacked index arrays, in order of first appearance, ``(c, v)``."""
    seen: dict[tuple[int, ...], None] = {}
    for block in blocks:
        for row in np.asarray(block, dtype=np.int64).reshape(-1, dim):
            seen.setdefault(tuple(int(i) for i in row), None)
    if not seen:
        return np.zeros((0, dim), dtype=np.int64)
    return np.array(list(seen), dtype=np.int64)


def line_through(
    space: GainSpace, center: np.ndarray, rng: np.random.Generator, *, direction=None
) -> np.ndarray:
    """Grid actions on a line through ``center`` (grid indices ``(v,)``), ``(c, v)``.

    The direction is uniform on the unit sphere in unit coordinates (or ``direction``,
    ``(v,)``). The line is walked in steps of half the finest grid step over a length that
    crosses the whole cube, each point clipped to the cube and snapped to the nearest grid
    action; the distinct actions are returned in order along the line (``center`` among
    them). Clipping keeps the line useful when ``center`` lies on a face of the cube, where
    a random direction leaves the cube at once.
    """
    center = np.asarray(center, dtype=np.int64)
    u0 = space.index_to_unit(center)
    d = rng.standard_normal(space.dim) if direction is None else np.asarray(direction, float)
    norm = np.linalg.norm(d)
    if not np.isfinite(norm) or norm == 0:
        raise InvalidConfiguration(f"A line direction must be a non-zero vector, got {d!r}.")
    d = d / norm
    step = 0.5 / float(np.max(space.levels - 1))
    reach = float(np.sqrt(space.dim))
    ts = np.arange(-reach, reach + step / 2, step)
    pts = space.unit_to_index(np.clip(u0[None, :] + ts[:, None] * d[None, :], 0.0, 1.0))
    return unique_rows([pts, center[None, :]], space.dim)


def coordinate_neighbours(space: GainSpace, center: np.ndarray, radius: int = 1) -> np.ndarray:
    """Actions that differ from ``center`` in exactly one gain by ``1..radius`` grid steps
    (inside the grid), ``(c, v)``."""
    center = np.asarray(center, dtype=np.int64)
    out = []
    for i in range(space.dim):
        for step in range(-int(radius), int(radius) + 1):
            if step == 0:
                continue
            j = center[i] + step
            if 0 <= j < space.levels[i]:
                nb = center.copy()
                nb[i] = j
                out.append(nb)
    if not out:
        return np.zeros((0, space.dim), dtype=np.int64)
    return np.array(out, dtype=np.int64)


def random_actions(space: GainSpace, rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` uniform grid actions, ``(n, v)``."""
    return space.sample_index(rng, int(n))


@dataclass(frozen=True)
class SubsetRule:
    """Which grid actions a tuner decides among.

    Attributes:
        lines: random lines through the incumbent (LineCoSpar uses 1).
        neighbour_radius: coordinate neighbours of the incumbent up to this many grid steps
            (0: none).
        n_random: extra uniform grid actions.
    """

    lines: int = 1
    neighbour_radius: int = 0
    n_random: int = 0

    def __post_init__(self) -> None:
        for name in ("lines", "neighbour_radius", "n_random"):
            values.integer(f"SubsetRule.{name}", getattr(self, name), minimum=0)

    def __call__(
        self,
        space: GainSpace,
        visited: np.ndarray,
        incumbent: np.ndarray,
        rng: np.random.Generator,
    ) -> np.ndarray:
        """Visited actions, then the incumbent's lines, neighbours and random actions,
        without repeats, as grid indices ``(c, v)``."""
        parts = [np.asarray(visited, dtype=np.int64).reshape(-1, space.dim), incumbent[None, :]]
        for _ in range(self.lines):
            parts.append(line_through(space, incumbent, rng))
        if self.neighbour_radius:
            parts.append(coordinate_neighbours(space, incumbent, self.neighbour_radius))
        if self.n_random:
            parts.append(random_actions(space, rng, self.n_random))
        return unique_rows(parts, space.dim)
