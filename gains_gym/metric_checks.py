"""Checks whose measured score is not the person's utility (for tuners that use both).

On the paper's check (``check-6``, ``check-12``) the episode's score is the person's utility
itself plus a little noise, so a tuner that reads the score cannot be misled by it. These
problems keep the paper's person (utility ``f(a) = -||u(a) - u(a*)||`` in unit coordinates,
:class:`~gains_gym.utilities.DistanceUtility`, the paper's label thresholds) and change
what is measured:

``blind``
    The score sees only half of the gains: ``score = -||u_R(a) - u_R(a*)||`` over a random
    set ``R`` of ``v // 2`` gains. The person also cares about the other half, which no
    metric measures (the issue's "a person cares about something the metrics do not
    measure"): a score-only tuner ends anywhere along those gains.
``misleading``
    The score prefers another action: ``score = -||u(a) - u(a')||`` with ``a'`` a random
    grid action at least half the box's diagonal from ``a*`` (in unit coordinates), so
    following the score leads away from what the person wants.

The score carries ``N(0, metric_noise^2)`` noise per episode (seeded by the problem's seed
and the iteration) and is reported as the ``measured`` metric. Problems:
``metric-6-blind``, ``metric-6-misleading`` (AMBER's grid) and ``metric-12-blind``,
``metric-12-misleading`` (12 gains, ``d = 8``); the normalised regret of a guess is its
distance to ``a*`` over the median distance of a random grid action, as on ``check-6``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gains_core.errors import InvalidConfiguration, UnknownName
from gains_core.spaces import GainSpace, make_space
from gains_gym.problems import Evaluation, Problem, metric_check_name
from gains_gym.utilities import DistanceUtility

__all__ = ["METRIC_KINDS", "MetricCheckProblem"]

#: How the score differs from the utility.
METRIC_KINDS = ("blind", "misleading")  # the names registered in gains_gym.problems
#: The spaces of the two sizes (the paper's checks).
_SPACES = {6: "amber", 12: "cassie"}
#: Random grid actions that set the regret normaliser.
CALIBRATION_ACTIONS = 4000


class MetricCheckProblem(Problem):
    """The paper's check with a score that is not the utility (module docstring).

    Args:
        dim: 6 (AMBER's grid) or 12 (12 gains, ``d = 8``).
        kind: ``"blind"`` or ``"misleading"``.
        seed: draws ``a*``, the score's gains or optimum, and the score noise.
        metric_noise: standard deviation of the score noise (unit-coordinate distance).

    Attributes:
        utility: the person's :class:`~gains_gym.utilities.DistanceUtility`.
        regret_normaliser: the median distance of a random grid action to ``a*``.
        measured_gains: indices of the gains the score sees (``blind``; all otherwise).
        score_optimum: the action the score prefers, physical ``(v,)``.
    """

    def __init__(self, dim: int, kind: str, *, seed: int = 0, metric_noise: float = 0.05) -> None:
        if dim not in _SPACES:
            raise UnknownName("metric check size", str(dim), [str(d) for d in _SPACES])
        if kind not in METRIC_KINDS:
            raise UnknownName("metric check kind", str(kind), METRIC_KINDS)
        if not np.isfinite(metric_noise) or metric_noise < 0:
            raise InvalidConfiguration(f"metric_noise must be >= 0, got {metric_noise}.")
        self.space: GainSpace = make_space(_SPACES[dim])
        self.kind = kind
        self.name = metric_check_name(dim, kind)
        self.seed = int(seed)
        self.metric_noise = float(metric_noise)
        rng = np.random.default_rng([self.seed, 0x3E7C])
        self.utility = DistanceUtility.random(self.space, rng)
        target = self.space.to_unit(self.utility.optimum)
        self.measured_gains = np.arange(dim)
        self.score_optimum = self.utility.optimum
        if kind == "blind":
            self.measured_gains = np.sort(rng.choice(dim, size=dim // 2, replace=False))
        else:
            far = 0.5 * np.sqrt(dim)
            while True:
                other = self.space.index_to_value(self.space.sample_index(rng))
                if np.linalg.norm(self.space.to_unit(other) - target) >= far:
                    break
            self.score_optimum = other
        self._score_target = self.space.to_unit(self.score_optimum)[self.measured_gains]
        actions = self.space.index_to_unit(
            np.stack([self.space.sample_index(rng) for _ in range(CALIBRATION_ACTIONS)])
        )
        self.regret_normaliser = float(np.median(np.linalg.norm(actions - target, axis=1)))

    def measured(self, gains: np.ndarray) -> float:
        """The noise-free score of ``gains`` ``(v,)``: minus the distance the metric sees."""
        unit = self.space.to_unit(self.space.validate(gains))[self.measured_gains]
        return -float(np.linalg.norm(unit - self._score_target))

    def evaluate(self, gains: np.ndarray, *, iteration: int | None = None) -> Evaluation:
        score = self.measured(gains)
        if iteration is not None and self.metric_noise > 0:
            rng = np.random.default_rng([self.seed, 0x5C0E, int(iteration)])
            score += self.metric_noise * float(rng.standard_normal())
        return Evaluation(metrics={"measured": score}, score=score)

    def describe(self) -> dict[str, Any]:
        """The problem with its optimum, the score's gains or optimum and the normaliser."""
        return {
            **super().describe(),
            "kind": self.kind,
            "optimum": self.utility.optimum.tolist(),
            "score_optimum": self.score_optimum.tolist(),
            "measured_gains": self.measured_gains.tolist(),
            "metric_noise": self.metric_noise,
            "regret_normaliser": self.regret_normaliser,
        }
