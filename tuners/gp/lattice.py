"""Adaptive granularity: ask on a coarse grid, and on a finer one where the optimum is.

The paper's tuner asks only on the grid it was given ("the current framework limits the
set of potential new actions to the set of actions discretized by d_i ... future work also
includes adapting the granularity of the action space based on the uncertainty in specific
regions"). Here the :class:`~gains_core.spaces.GainSpace` holds the **finest** grid a tuner
may ask on (e.g. ``space.refined(4)``) and a :class:`Lattice` is a regular sub-grid of it:

* the **coarse lattice**: every ``coarse_step``-th level of every gain (the grid a user
  would have given the paper's tuner), where the tuner asks everywhere;
* the **focus**: after every tell from the :data:`REFINE_AFTER`-th on, the tuner checks how
  sure it is where the optimum lies. Starting at the coarse step ``s``, it compares the best
  guess with its ``2 v`` coordinate neighbours ``s`` fine levels away: when the best guess
  beats every one of them with posterior probability at least ``Phi(z)`` (``z`` =
  :data:`CONFIDENCE`, from their joint posterior), the optimum lies within ``s`` of it, and
  the check repeats at ``s / 2`` (integer halving). The focus is the lattice of the finest
  step so reached, around the best guess, reaching as far as the last step that was passed
  (``ceil(s_passed / s)`` of its steps each way). Where the posterior is not confident,
  there is no focus and the tuner asks on the coarse lattice only;
* asks are chosen among the candidates of both lattices (each built by the tuner's subset
  rule: visited actions, a random line and neighbours through the best guess, random
  actions) and every visited action; hill climbing runs on the finest lattice that holds
  each start;
* the focus is a function of the feedback log alone (the posterior is), so a tuner rebuilt
  by re-telling its log (``gains-gym resume``) refines exactly as before. The experiment
  records it after each iteration (``search_box``: its faces and step) and checks it on
  resume.

The GP works in the fine space's unit coordinates, which are the coarse grid's as well:
lengthscales mean the same on both.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration
from gains_core.spaces import Gain, GainSpace

__all__ = ["CONFIDENCE", "REFINE_AFTER", "Lattice", "coarse_lattice", "refined_focus"]

#: Tells before the grid may first refine (a handful of answers points anywhere).
REFINE_AFTER = 15
#: ``z`` of the refining rule: the best guess must beat each neighbour with posterior
#: probability at least ``Phi(z)`` (0.5: in posterior mean) for the optimum to count as
#: within reach. Chosen on seeds 100-115 of ``fine-6`` (ordinal tuner, 10 % flips, 50
#: iterations; final normalised regret): z = 1.0 never refined there (0.248, the coarse
#: grid's), 0.5 gave 0.185, 0.25 0.182, 0 0.154 (seeds 100-107); over 100-115, 0 gave 0.179
#: and -0.25 0.206, against 0.247 for the coarse grid and 0.301 for the fine one.
CONFIDENCE = 0.0


@dataclass(frozen=True)
class Lattice:
    """Grid indices ``offset + step * k``, ``0 <= k < count``, of a space (per gain).

    Attributes:
        space: the finest grid.
        offset: ``(v,)`` the space's grid index of the lattice's first point per gain.
        step: ``(v,)`` fine levels between neighbouring lattice points (``>= 1``).
        count: ``(v,)`` lattice points per gain (``>= 2``).
    """

    space: GainSpace
    offset: np.ndarray
    step: np.ndarray
    count: np.ndarray
    _grid: GainSpace = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("offset", "step", "count"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=np.int64))
        last = self.offset + self.step * (self.count - 1)
        if not (
            np.all(self.step >= 1)
            and np.all(self.count >= 2)
            and np.all(self.offset >= 0)
            and np.all(last <= self.space.levels - 1)
        ):
            raise InvalidConfiguration(
                f"A lattice needs steps >= 1, >= 2 points per gain and to lie in the grid; got "
                f"offset {self.offset.tolist()}, step {self.step.tolist()}, count "
                f"{self.count.tolist()}, levels {self.space.levels.tolist()}."
            )
        gains = tuple(
            Gain(g.name, float(g.grid[lo]), float(g.grid[hi]), int(n), g.unit)
            for g, lo, hi, n in zip(self.space.gains, self.offset, last, self.count, strict=True)
        )
        object.__setattr__(self, "_grid", GainSpace(gains, name=f"{self.space.name}-lattice"))

    @property
    def grid(self) -> GainSpace:
        """The lattice as a space of its own (its grid indices are the ``k`` above)."""
        return self._grid

    def to_space(self, k: np.ndarray) -> np.ndarray:
        """Lattice indices ``(..., v)`` -> the space's grid indices ``(..., v)``."""
        return self.offset + self.step * np.asarray(k, dtype=np.int64)

    def contains(self, index: np.ndarray) -> np.ndarray:
        """Whether the space's grid indices ``(..., v)`` are lattice points, ``(...)``."""
        rel = np.asarray(index, dtype=np.int64) - self.offset
        k = rel // self.step
        return np.all((rel % self.step == 0) & (k >= 0) & (k < self.count), axis=-1)

    def from_space(self, index: np.ndarray) -> np.ndarray:
        """The space's grid indices of lattice points ``(..., v)`` -> lattice indices."""
        return (np.asarray(index, dtype=np.int64) - self.offset) // self.step

    def nearest(self, index: np.ndarray) -> np.ndarray:
        """The lattice point nearest to the space's grid index ``(v,)`` (lattice index)."""
        k = np.rint((np.asarray(index, dtype=float) - self.offset) / self.step)
        return np.clip(k, 0, self.count - 1).astype(np.int64)

    def bounds(self) -> dict[str, list[float]]:
        """Physical faces and step, ``{"low": (v,), "high": (v,), "step": (v,)}``."""
        low, high = self._grid.low, self._grid.high
        return {
            "low": low.tolist(),
            "high": high.tolist(),
            "step": ((high - low) / (self.count - 1)).tolist(),
        }


def coarse_lattice(space: GainSpace, step: int) -> Lattice:
    """Every ``step``-th level of every gain of ``space``.

    Raises:
        InvalidConfiguration: ``step`` is not an integer >= 1 or does not divide
            ``levels - 1`` on every gain (the coarse grid must end on the space's faces).
    """
    step = values.integer("coarse_step", step, minimum=1)
    spans = space.levels - 1
    if np.any(spans % step):
        raise InvalidConfiguration(
            f"coarse_step {step} must divide levels - 1 on every gain (levels "
            f"{space.levels.tolist()}); build the space with space.refined({int(step)}) from "
            "the coarse grid."
        )
    n = space.dim
    return Lattice(space, np.zeros(n), np.full(n, int(step)), spans // int(step) + 1)


def _focus(space: GainSpace, center: np.ndarray, step: int, reach: int) -> Lattice:
    """The lattice of ``step`` around ``center`` (grid indices), ``reach`` steps each way,
    clipped to the grid."""
    top = space.levels - 1
    below = np.minimum(reach, center // step)
    above = np.minimum(reach, (top - center) // step)
    return Lattice(space, center - step * below, np.full(space.dim, step), below + above + 1)


def refined_focus(
    space: GainSpace,
    coarse_step: int,
    incumbent: np.ndarray,
    predict: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    confidence: float = CONFIDENCE,
) -> Lattice | None:
    """The focus lattice around ``incumbent`` (the rule of the module docstring), or
    ``None`` when the posterior is not confident at the coarse step.

    Args:
        space: the finest grid.
        coarse_step: fine levels per coarse step.
        incumbent: the best guess, grid indices ``(v,)``.
        predict: posterior mean ``(c,)`` and covariance ``(c, c)`` of the utility at grid
            indices ``(c, v)``.
        confidence: ``z``, in posterior standard deviations of each difference.
    """
    if coarse_step < 2:
        return None  # no coarser grid to refine
    incumbent = np.asarray(incumbent, dtype=np.int64)
    top = space.levels - 1
    step, passed = int(coarse_step), None
    while step >= 1:
        probes = []
        for i in range(space.dim):
            for sign in (1, -1):
                j = incumbent[i] + sign * step
                if 0 <= j <= top[i]:
                    probe = incumbent.copy()
                    probe[i] = j
                    probes.append(probe)
        mean, cov = predict(np.array([incumbent, *probes], dtype=np.int64))
        mean, cov = np.asarray(mean, dtype=float), np.asarray(cov, dtype=float)
        var = np.diag(cov)[1:] + cov[0, 0] - 2.0 * cov[0, 1:]
        margin = (mean[0] - mean[1:]) / np.sqrt(np.maximum(var, 1e-12))
        if not np.all(margin >= confidence):
            break
        passed = step
        if step == 1:
            break
        step = step // 2
    if passed is None:
        return None
    # the focus's step: the one that failed (or 1 when even that passed), reaching as far
    # as the last step passed, within which the optimum lies
    reach = -(-passed // step)
    return _focus(space, incumbent, step, reach)
