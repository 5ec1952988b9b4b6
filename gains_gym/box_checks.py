"""Checks whose optimum may lie outside the box a user would have chosen (moving bounds).

The paper's tuner searches a box fixed beforehand; its "Limitations and Future Work" asks
for a box that moves towards what the person prefers. These problems test that: the
**initial box** is ``[0, 1]`` on every gain with the grid of the paper's check (6 gains
with AMBER's levels ``d = [4, 4, 5, 5, 4, 5]``, or 12 gains with ``d = 8``); the space
(the **hard limits**) extends that grid by ``d_i - 1`` steps beyond each face, to
``[-1, 2]`` with ``3 (d_i - 1) + 1`` levels, so a moved box may reach one box-width past
either face. The utility is the paper's distance in box units, normalised so that the
median random action *of the initial box* scores -1:

``f(a) = -||a - a*||_2 / normaliser``, 0 at the optimum ``a*`` (a grid action).

``where="outside"``: ``a*`` is a random grid action of the box with :func:`outside_count`
of its gains (1 of 6, 2 of 12) moved beyond a random face by ``1 .. d_i - 1`` steps: a
tuner that keeps to the box ends at least one grid step from it. ``where="inside"``: a
random grid action of the box (the paper's check, on the wider space), to show what moving
costs when there is no need. The synthetic operator's labels are the paper's thresholds
divided by the normaliser, as in ``check-6``/``check-12``.

Problems: ``box-6-outside``, ``box-6-inside``, ``box-12-outside``, ``box-12-inside``; each
exposes :attr:`BoxCheckProblem.initial_box`, the tuner option ``box`` that starts a tuner
in the box (``move_box=True`` lets it move).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gains_core.errors import InvalidConfiguration, UnknownName
from gains_core.spaces import GainSpace
from gains_gym.operators.synthetic import DEFAULT_THRESHOLDS
from gains_gym.problems import Evaluation, Problem, box_check_name, distance_evaluation

__all__ = [
    "BOX_LEVELS",
    "WHERE",
    "BoxDistanceUtility",
    "BoxCheckProblem",
    "box_check_space",
    "initial_box",
    "outside_count",
]

#: Grid levels of the initial box per number of gains (the paper's two check grids).
BOX_LEVELS = {6: (4, 4, 5, 5, 4, 5), 12: (8,) * 12}
#: Where the optimum lies.
WHERE = ("outside", "inside")
#: Random box actions that set the normaliser.
CALIBRATION_ACTIONS = 4000


def box_check_space(dim: int) -> GainSpace:
    """The hard limits ``[-1, 2]`` per gain, on the grid of the initial box extended by
    ``d_i - 1`` steps beyond each face (``3 (d_i - 1) + 1`` levels)."""
    if dim not in BOX_LEVELS:
        raise UnknownName("box check size", str(dim), [str(d) for d in BOX_LEVELS])
    levels = [3 * (d - 1) + 1 for d in BOX_LEVELS[dim]]
    return GainSpace.box([-1.0] * dim, [2.0] * dim, levels, name=f"box-{dim}")


def initial_box(dim: int) -> dict[str, list[float]]:
    """The tuner option ``box`` of the initial box ``[0, 1]^dim``."""
    return {"low": [0.0] * dim, "high": [1.0] * dim}


def outside_count(dim: int) -> int:
    """How many of the optimum's gains lie outside the box (1 of 6, 2 of 12)."""
    return max(1, dim // 6)


@dataclass(frozen=True)
class BoxDistanceUtility:
    """``f(a) = -||a - a*||_2 / normaliser`` in box units (physical gains of the box check).

    Attributes:
        space: the box check's space (:func:`box_check_space`).
        optimum: ``a*``, a grid action ``(v,)``.
        normaliser: the median distance of a random grid action of the initial box.
        label_thresholds: the synthetic operator's 2 category bounds (normalised units).
    """

    space: GainSpace
    optimum: np.ndarray
    normaliser: float
    label_thresholds: tuple[float, float]
    #: The utility is a function of the action alone.
    needs_metrics = False

    def __call__(self, gains: np.ndarray, metrics: Mapping[str, float] | None = None) -> float:
        diff = self.space.validate(gains) - self.optimum
        return -float(np.linalg.norm(diff)) / self.normaliser

    @classmethod
    def random(cls, dim: int, where: str, rng: np.random.Generator) -> BoxDistanceUtility:
        """The optimum drawn with ``rng`` (see the module docstring), then calibrated."""
        if where not in WHERE:
            raise UnknownName("optimum placement", str(where), WHERE)
        space = box_check_space(dim)
        box_levels = np.array(BOX_LEVELS[dim])
        steps = box_levels - 1  # the extension beyond each face, in grid steps
        index = steps + rng.integers(0, box_levels)  # a grid action of the box
        if where == "outside":
            for i in rng.choice(dim, size=outside_count(dim), replace=False):
                beyond = int(rng.integers(1, steps[i] + 1))
                index[i] = steps[i] + (
                    box_levels[i] - 1 + beyond if rng.random() < 0.5 else -beyond
                )
        optimum = space.index_to_value(index)
        box = steps + rng.integers(0, box_levels, size=(CALIBRATION_ACTIONS, dim))
        normaliser = float(np.median(np.linalg.norm(space.index_to_value(box) - optimum, axis=1)))
        low, high = DEFAULT_THRESHOLDS
        return cls(space, optimum, normaliser, (low / normaliser, high / normaliser))


class BoxCheckProblem(Problem):
    """A box check (module docstring): ``dim`` gains, the optimum ``where`` the box is.

    Args:
        dim: 6 or 12.
        where: ``"outside"`` or ``"inside"``.
        seed: draws the optimum and seeds the measurement noise.
        metric_noise: standard deviation of the noise on the reported ``distance`` metric
            (normalised units).

    Attributes:
        initial_box: the tuner option ``box`` of the initial box.
        regret_normaliser: 1 (the utility is normalised already).
    """

    regret_normaliser = 1.0

    def __init__(self, dim: int, where: str, *, seed: int = 0, metric_noise: float = 0.05):
        if not np.isfinite(metric_noise) or metric_noise < 0:
            raise InvalidConfiguration(f"metric_noise must be >= 0, got {metric_noise}.")
        self.seed = int(seed)
        self.metric_noise = float(metric_noise)
        self.utility = BoxDistanceUtility.random(
            dim, where, np.random.default_rng([self.seed, 0xB0C5])
        )
        self.space = self.utility.space
        self.where = where
        self.name = box_check_name(dim, where)
        self.initial_box = initial_box(dim)

    def evaluate(self, gains: np.ndarray, *, iteration: int | None = None) -> Evaluation:
        return distance_evaluation(self.utility, gains, self.seed, self.metric_noise, iteration)

    def describe(self) -> dict[str, Any]:
        """The problem with its optimum, normaliser, thresholds and initial box."""
        return {
            **super().describe(),
            "where": self.where,
            "optimum": self.utility.optimum.tolist(),
            "normaliser": self.utility.normaliser,
            "label_thresholds": list(self.utility.label_thresholds),
            "initial_box": self.initial_box,
            "metric_noise": self.metric_noise,
        }
