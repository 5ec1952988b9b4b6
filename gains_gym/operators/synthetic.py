"""A synthetic operator: a hidden utility plus a realistic noise model.

For each episode the operator compares the current action ``a`` with the previous ``b``
and labels ``a``:

* **preference** -- with ``diff = f(a) - f(b)``: no preference when ``|diff| <= tie_margin``;
  otherwise ``a`` is preferred with probability ``sigmoid(diff / preference_noise)``
  (logistic noise with scale ``c_p``; deterministic when ``preference_noise == 0``); then the
  answer is flipped with probability ``flip_probability`` (the paper's "correct with
  probability 0.9" is ``flip_probability = 0.1``).
* **k-way choice** (the episode shown with ``shown``, earlier ones): each utility gets
  Gumbel noise of scale ``preference_noise`` and the largest is picked (so that
  ``P(pick j) = softmax(f / c_p)_j``, the pairwise rule for ``k = 2``); no preference when
  the two largest utilities differ by at most ``tie_margin``; then, with probability
  ``flip_probability``, another of the ``k`` is picked, uniformly (for ``k = 2``: the
  flipped answer).
* **ordinal label** -- category ``1 + #{thresholds below f(a)}`` with thresholds jittered per
  answer by ``N(0, threshold_noise^2)``; then, with probability ``ordinal_flip_probability``,
  moved to an adjacent category.

Randomness: with ``iteration`` given, each answer draws from its own generator seeded by
``(seed, iteration)``, so answers are reproducible, do not depend on earlier calls (a
resumed experiment answers the same), and two tuners run with one seed see the same noise.
Every answer draws the same random numbers whatever the settings (a choice among ``k``
draws ``k + 2`` more, after the others).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration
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
from gains_gym.utilities import Utility

__all__ = ["SyntheticOperator", "DEFAULT_THRESHOLDS"]

#: Ordinal thresholds of a utility that names none (calibrated on the paper's check,
#: ``f = -distance`` in unit coordinates: "very good" within 0.6 of the optimum).
DEFAULT_THRESHOLDS = (-1.2, -0.6)


class SyntheticOperator:
    """A simulated person with a hidden utility.

    ``previous_utility`` of a k-way answer is the best utility among the episodes shown
    with the current one.

    Args:
        utility: ``utility(gains, metrics) -> float``.
        seed: seed of the answer noise.
        preference_noise: logistic noise scale ``c_p`` on utility differences (0: none).
        flip_probability: probability that a strict preference is reversed.
        tie_margin: utility differences at most this small give "no preference".
        thresholds: increasing utility thresholds between the ordinal categories
            (``n_levels - 1`` of them); default: the utility's own ``label_thresholds``
            (a robot's utility is calibrated with them), else :data:`DEFAULT_THRESHOLDS`.
        threshold_noise: standard deviation of the per-answer jitter of the thresholds.
        ordinal_flip_probability: probability that a label moves to an adjacent category
            (default: ``flip_probability``).
        n_levels: number of ordinal categories (the paper uses 3).
        ordinal: whether to give ordinal labels at all.
    """

    def __init__(
        self,
        utility: Utility,
        *,
        seed: int | None = None,
        preference_noise: float = 0.0,
        flip_probability: float = 0.0,
        tie_margin: float = 0.0,
        thresholds: Sequence[float] | None = None,
        threshold_noise: float = 0.0,
        ordinal_flip_probability: float | None = None,
        n_levels: int = 3,
        ordinal: bool = True,
    ):
        preference_noise = values.nonnegative("preference_noise", preference_noise)
        tie_margin = values.nonnegative("tie_margin", tie_margin)
        threshold_noise = values.nonnegative("threshold_noise", threshold_noise)
        flip_probability = values.probability("flip_probability", flip_probability)
        ofp = values.probability(
            "ordinal_flip_probability",
            flip_probability if ordinal_flip_probability is None else ordinal_flip_probability,
        )
        n_levels = values.integer("n_levels", n_levels, minimum=2)
        if thresholds is None:
            thresholds = getattr(utility, "label_thresholds", None)
            if thresholds is None:
                thresholds = DEFAULT_THRESHOLDS
        thr = values.reals("thresholds", thresholds)
        if thr.shape != (n_levels - 1,) or np.any(np.diff(thr) <= 0):
            raise InvalidConfiguration(
                f"thresholds must be {n_levels - 1} finite increasing numbers, got {thresholds!r}."
            )
        self.utility = utility
        self.seed = values.seed(seed)
        self.preference_noise = preference_noise
        self.flip_probability = flip_probability
        self.tie_margin = tie_margin
        self.thresholds = thr
        self.threshold_noise = threshold_noise
        self.ordinal_flip_probability = ofp
        self.n_levels = n_levels
        self.ordinal = values.flag("ordinal", ordinal)
        self.answers_choices = True
        self._rng = np.random.default_rng(seed)
        # Root of the per-iteration generators; from the OS when no seed is given.
        self._root = int(seed) if seed is not None else int(np.random.SeedSequence().entropy)

    def _generator(self, iteration: int | None) -> np.random.Generator:
        if iteration is None:
            return self._rng
        return np.random.default_rng([self._root, int(iteration)])

    def preference_outcome(self, diff: float, draws: np.ndarray) -> int:
        """Outcome (+1, -1 or 0) for ``diff = f(a) - f(b)`` given two uniform draws."""
        if abs(diff) <= self.tie_margin:
            return NO_PREFERENCE
        if self.preference_noise > 0:
            z = np.clip(diff / self.preference_noise, -500, 500)
            first = draws[0] < 1.0 / (1.0 + np.exp(-z))
        else:
            first = diff > 0
        if draws[1] < self.flip_probability:
            first = not first
        return PREFER_FIRST if first else PREFER_SECOND

    def choice_outcome(self, utilities: np.ndarray, draws: np.ndarray) -> int | None:
        """The picked position among ``utilities (k,)`` (``None``: no preference), given
        ``k + 2`` uniform draws."""
        f = np.asarray(utilities, dtype=float)
        k = f.size
        top = np.sort(f)[::-1]
        if top[0] - top[1] <= self.tie_margin:
            return None
        if self.preference_noise > 0:
            u = np.clip(draws[:k], 1e-300, 1.0 - 1e-16)
            picked = int(np.argmax(f - self.preference_noise * np.log(-np.log(u))))
        else:
            picked = int(np.argmax(f))
        if draws[k] < self.flip_probability:
            others = [j for j in range(k) if j != picked]
            picked = others[min(int(draws[k + 1] * (k - 1)), k - 2)]
        return picked

    def ordinal_level(self, utility: float, jitter: np.ndarray, draws: np.ndarray) -> int:
        """Category ``1..n_levels`` of ``utility`` given threshold jitter and two uniform draws."""
        thr = np.sort(self.thresholds + self.threshold_noise * jitter)
        level = 1 + int(np.sum(utility > thr))
        if draws[0] < self.ordinal_flip_probability:
            if level == 1:
                level = 2
            elif level == self.n_levels:
                level = self.n_levels - 1
            else:
                level += 1 if draws[1] < 0.5 else -1
        return level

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
        """Answer for the current action ``gains`` against ``previous``, or pick the best
        of ``gains`` and the episodes ``shown`` with it (a k-way question).

        Args:
            gains: current action ``(v,)``.
            previous: previous action ``(v,)`` or ``None`` on the first episode.
            metrics: metrics of the current episode (for utilities over metrics).
            iteration: seeds this answer's noise (see the module docstring).
            previous_metrics: metrics of the previous episode (for utilities over metrics).
            shown: earlier episodes shown with this one (``previous`` must be ``None``).
        """
        rng = self._generator(iteration)
        pref_draws = rng.random(2)
        jitter = rng.standard_normal(self.n_levels - 1)
        ord_draws = rng.random(2)
        gains = np.asarray(gains, dtype=float)
        f_a = float(self.utility(gains, metrics))
        preference = None
        f_b = None
        if previous is not None:
            previous = np.asarray(previous, dtype=float)
            f_b = float(self.utility(previous, previous_metrics))
            outcome = self.preference_outcome(f_a - f_b, pref_draws)
            preference = Preference(tuple(gains), tuple(previous), outcome)
        choice = None
        if shown:
            if previous is not None:
                raise InvalidConfiguration("respond() takes previous or shown, not both.")
            others = [np.asarray(s.gains, dtype=float) for s in shown]
            f_shown = [
                float(self.utility(g, s.metrics)) for g, s in zip(others, shown, strict=True)
            ]
            picked = self.choice_outcome(np.array([f_a, *f_shown]), rng.random(len(others) + 3))
            choice = Choice((tuple(gains), *(tuple(g) for g in others)), picked)
            f_b = max(f_shown)
        label = None
        if self.ordinal:
            level = self.ordinal_level(f_a, jitter, ord_draws)
            label = OrdinalLabel(tuple(gains), level, self.n_levels)
        feedback = Feedback(tuple(gains), preference=preference, ordinal=label, choice=choice)
        return Response(feedback=feedback, utility=f_a, previous_utility=f_b)

    def config(self) -> dict:
        """The constructor options (without the utility), JSON-ready."""
        return {
            "seed": self.seed,
            "preference_noise": self.preference_noise,
            "flip_probability": self.flip_probability,
            "tie_margin": self.tie_margin,
            "thresholds": self.thresholds.tolist(),
            "threshold_noise": self.threshold_noise,
            "ordinal_flip_probability": self.ordinal_flip_probability,
            "n_levels": self.n_levels,
            "ordinal": self.ordinal,
        }
