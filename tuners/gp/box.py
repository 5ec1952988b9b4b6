"""A search box: the part of a space's grid where a GP tuner asks, and how it moves.

The paper fixes the action space beforehand and names this a limitation ("the action space
must be predefined with set bounds ... these bounds are difficult to know a priori ...
future work ... to shift action space based on the user's preferences"). Here the
:class:`~gains_core.spaces.GainSpace` holds the **hard limits** the user sets (never
crossed) and its grid; a :class:`SearchBox` is a sub-box of that grid, the **initial box**
where the tuner starts asking (the box a user would have given the paper's tuner), which
may then move:

* after every tell from the :data:`MOVE_AFTER`-th on, the box **follows the best guess**:
  it is the initial box, stretched along each gain to hold the best guess, and one grid
  step further where the best guess is at or beyond an initial face and the posterior
  says better may lie one step beyond it (the utility there exceeds the best guess's with
  posterior probability above ``Phi(-z)``, ``z`` = :data:`OPTIMISM`, from their joint
  posterior); never past the hard limits. So the box grows step by step towards better
  gains beyond a face and shrinks back when the best guess returns inside: a stretch
  that the answers do not bear out stops drawing asks. Every earlier observation stays
  in the model;
* the box is a function of the feedback log alone (the posterior is), so a tuner rebuilt
  by re-telling the log (:meth:`~tuners.base.Tuner.from_state`, ``gains-gym resume``)
  moves its box exactly as before.

Chosen on the tuning seeds of ``benchmarks.moving_bounds`` (100-139) against two other
rules. On 12 gains, final regret moving - fixed was -0.229 +- 0.021 (optimum outside) and
+0.025 +- 0.019 (inside) for this rule, -0.197 +- 0.023 and +0.047 +- 0.019 for a box that
only grows (one step past a face where the same test passes, never shrinking; on 6 gains
the two were level). The growing box grew along 7-12 of 12 gains where the optimum sat
on 1-5 faces (6 tuning seeds), and its asks then went outside the initial box 45-79 times
in 80; a shift (the box recentred on the
best guess, its width kept) closed about half as much of the regret to an optimum
outside, because after a wrong answer near a face the region it left was out of reach.

Coordinates: the GP's unit coordinates are those of the **initial** box (0 and 1 at its
faces, beyond them below 0 or above 1), so lengthscales keep the meaning they have on the
paper's box however far the box moves. Grid indices here are always the space's.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gains_core.errors import InvalidConfiguration, InvalidGains
from gains_core.spaces import Gain, GainSpace

__all__ = ["MOVE_AFTER", "OPTIMISM", "SearchBox", "box_from_option"]

#: Tells before the box may first move: the posterior of a handful of answers points
#: anywhere; moving on it grows the box for noise (chosen on tuning seeds 100-139).
MOVE_AFTER = 20
#: ``z`` of the moving rule: the box grows past a face when the posterior difference of
#: the utility one step beyond it and at the best guess exceeds ``-z`` of its standard
#: deviations, i.e. when better lies beyond with probability above ``Phi(-z)`` (0.40).
#: Chosen on seeds 100-139 of ``benchmarks.moving_bounds`` (6 gains, with the box that only
#: grew): z = 0, 0.25, 0.5 gave final regret moving - fixed -0.09, -0.24, -0.27 (optimum
#: outside) and +0.01, +0.01, +0.05 (inside, the last 2.4 standard errors).
OPTIMISM = 0.25


@dataclass(frozen=True)
class SearchBox:
    """A sub-box of a space's grid, ``low[i] .. high[i]`` (grid indices, inclusive).

    Attributes:
        space: the hard limits and the grid.
        low, high: ``(v,)`` ``int64`` grid indices of the box's faces, ``low < high``.
        origin, span: ``(v,)`` grid indices of the initial box's lower face and its width
            in grid steps: the frame of the GP's unit coordinates.
    """

    space: GainSpace
    low: np.ndarray
    high: np.ndarray
    origin: np.ndarray
    span: np.ndarray
    _window: GainSpace = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        levels = self.space.levels
        for name in ("low", "high", "origin", "span"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=np.int64))
        inside = np.all(self.low >= 0) and np.all(self.high <= levels - 1)
        if not (inside and np.all(self.low < self.high)):
            raise InvalidConfiguration(
                f"A search box needs 0 <= low < high <= levels - 1 on every gain; got low "
                f"{self.low.tolist()}, high {self.high.tolist()}, levels {levels.tolist()}."
            )
        gains = tuple(
            Gain(g.name, float(g.grid[lo]), float(g.grid[hi]), int(hi - lo + 1), g.unit)
            for g, lo, hi in zip(self.space.gains, self.low, self.high, strict=True)
        )
        object.__setattr__(self, "_window", GainSpace(gains, name=f"{self.space.name}-box"))

    @classmethod
    def initial(cls, space: GainSpace, low: np.ndarray, high: np.ndarray) -> SearchBox:
        """The initial box ``low .. high`` (grid indices), the frame of unit coordinates."""
        low = np.asarray(low, dtype=np.int64)
        high = np.asarray(high, dtype=np.int64)
        return cls(space, low, high, low.copy(), high - low)

    # ------------------------------------------------------------------ description
    @property
    def window(self) -> GainSpace:
        """The box as a space of its own (its grid indices are ``space index - low``)."""
        return self._window

    def bounds(self) -> dict[str, list[float]]:
        """The box's physical faces, ``{"low": (v,), "high": (v,)}``, JSON-ready."""
        return {"low": self._window.low.tolist(), "high": self._window.high.tolist()}

    def contains(self, index: np.ndarray) -> np.ndarray:
        """Whether grid indices ``(..., v)`` lie in the box, ``(...)``."""
        idx = np.asarray(index, dtype=np.int64)
        return np.all((idx >= self.low) & (idx <= self.high), axis=-1)

    # ------------------------------------------------------------------ coordinates
    def to_space(self, window_index: np.ndarray) -> np.ndarray:
        """Grid indices of :attr:`window` ``(..., v)`` -> the space's ``(..., v)``."""
        return np.asarray(window_index, dtype=np.int64) + self.low

    def to_window(self, index: np.ndarray) -> np.ndarray:
        """The space's grid indices ``(..., v)`` inside the box -> :attr:`window`'s."""
        return np.asarray(index, dtype=np.int64) - self.low

    def index_to_unit(self, index: np.ndarray) -> np.ndarray:
        """The space's grid indices ``(..., v)`` -> the GP's unit coordinates ``(..., v)``
        (0 .. 1 across the initial box)."""
        return (np.asarray(index, dtype=float) - self.origin) / self.span

    def from_space_unit(self, unit: np.ndarray) -> np.ndarray:
        """The space's unit coordinates ``(..., v)`` -> the GP's (the initial box's)."""
        steps = np.asarray(unit, dtype=float) * (self.space.levels - 1)
        return (steps - self.origin) / self.span

    # ------------------------------------------------------------------ moving
    def moved(
        self,
        incumbent: np.ndarray,
        predict: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
        optimism: float = OPTIMISM,
    ) -> SearchBox:
        """The box that follows the best guess (the rule of the module docstring).

        Args:
            incumbent: the best guess, grid indices ``(v,)``.
            predict: posterior mean ``(c,)`` and covariance ``(c, c)`` of the utility at
                grid indices ``(c, v)``.
            optimism: ``z``, in posterior standard deviations of the difference.

        Returns:
            The initial box, stretched to hold ``incumbent`` and one step past it along
            every gain where it is at or beyond an initial face and better may lie
            beyond; ``self`` when that is the box already.
        """
        incumbent = np.asarray(incumbent, dtype=np.int64)
        first_low, first_high = self.origin, self.origin + self.span
        top = self.space.levels - 1
        low = np.minimum(first_low, incumbent)
        high = np.maximum(first_high, incumbent)
        probes, where = [], []
        for i in range(self.space.dim):
            for step, outward in (
                (1, incumbent[i] >= first_high[i]),
                (-1, incumbent[i] <= first_low[i]),
            ):
                if outward and 0 <= incumbent[i] + step <= top[i]:
                    probe = incumbent.copy()
                    probe[i] += step
                    probes.append(probe)
                    where.append((i, step))
        if probes:
            mean, cov = predict(np.array([incumbent, *probes], dtype=np.int64))
            mean, cov = np.asarray(mean, dtype=float), np.asarray(cov, dtype=float)
            for k, (i, step) in enumerate(where, start=1):
                spread = np.sqrt(max(cov[k, k] + cov[0, 0] - 2.0 * cov[0, k], 1e-12))
                if (mean[k] - mean[0]) / spread > -optimism:
                    if step > 0:
                        high[i] = incumbent[i] + 1
                    else:
                        low[i] = incumbent[i] - 1
        if np.array_equal(low, self.low) and np.array_equal(high, self.high):
            return self
        return SearchBox(self.space, low, high, self.origin, self.span)


def box_from_option(space: GainSpace, option: Mapping[str, Any]) -> SearchBox:
    """The initial box of the tuner option ``box={"low": (v,), "high": (v,)}`` (physical
    gains on the space's grid, ``low < high`` on every gain).

    Raises:
        InvalidConfiguration: not such a mapping, faces off the grid or out of the space,
            or a gain whose faces are not ``low < high``.
    """
    if not isinstance(option, Mapping) or set(option) != {"low", "high"}:
        raise InvalidConfiguration(
            f'box must be {{"low": [...], "high": [...]}} (physical gains of the space '
            f"{space.name!r}, on its grid), got {option!r}."
        )
    try:
        low = space.value_to_index(space.validate(option["low"], on_grid=True))
        high = space.value_to_index(space.validate(option["high"], on_grid=True))
    except InvalidGains as exc:
        raise InvalidConfiguration(f"box faces must be grid gains of the space: {exc}") from exc
    if np.any(low >= high):
        bad = [n for n, lo, hi in zip(space.names, low, high, strict=True) if lo >= hi]
        raise InvalidConfiguration(f"box needs low < high on every gain; not on {bad}.")
    return SearchBox.initial(space, low, high)
