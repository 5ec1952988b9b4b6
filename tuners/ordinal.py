"""The paper's learner with ordinal labels added to the preferences.

Each ordinal label ``r`` of an action ``a`` ("very bad" .. "very good") is modelled by
``P(r | f(a)) = sigmoid((b_r - f(a)) / c_o) - sigmoid((b_{r-1} - f(a)) / c_o)``
(:class:`~tuners.gp.likelihoods.OrdinalLikelihood`), on top of the preference model of
:class:`~tuners.preference.PreferenceTuner`. The number of categories ``R`` comes from the
labels; the thresholds ``b_1 < .. < b_{R-1}`` are given in latent units (default: evenly
from -1 to 1, i.e. ``(-1, 1)`` for 3 categories, within one prior standard deviation).

Defaults (see :mod:`tuners.gp_tuner`; chosen on seeds 100-119 of the check shapes of
:mod:`gains_gym.check_shapes` with 10 % flipped answers): EUBO; preferences as in
:class:`~tuners.preference.PreferenceTuner` (``c_p`` scaled to the grid, no lapse), so that the two
tuners are the same model with and without labels; labels with ``c_o = 0.3`` and a lapse
rate of 0.1 to an adjacent category (``ordinal_confusion="adjacent"``: a person who
hesitates between two neighbouring categories, which is also what the synthetic operator's
flips do); the cut-points and ``c_o`` learned from the data (:attr:`default_learn`; MAP of
the Laplace evidence). With fixed cut-points (-1, 1), labels that fall mostly into one
category hurt: on the ``one-label`` shape (93 % of actions "very good") the ordinal tuner
ended at regret 0.45 against the preference tuner's 0.19 (seeds 100-109). Learning the
kernel's lengthscales and variance too was worse on the paper's distance check (0.30 against
0.21, seeds 110-119) and on the multimodal shape (0.29 against 0.22, 9 of 10 seeds) and only
level on the shape with very different scales per gain (0.14 against 0.16). The paper's
model is ``acquisition="thompson", learn=[], ordinal_lapse=0`` (fixed cut-points, no lapse).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from gains_core import values
from gains_core.errors import InvalidFeedback
from gains_core.feedback import Feedback
from gains_core.spaces import GainSpace
from tuners.gp.laplace import Observations, point_design
from tuners.gp.likelihoods import OrdinalLikelihood, default_thresholds
from tuners.preference import PreferenceTuner

__all__ = ["OrdinalTuner"]


class OrdinalTuner(PreferenceTuner):
    """GP learner from preferences and ordinal labels.

    Args:
        space: the gain space.
        seed: seed of the tuner's generator.
        thresholds: ``R - 1`` increasing latent thresholds, or ``None`` for
            :func:`~tuners.gp.likelihoods.default_thresholds` of the labels' ``R``.
        ordinal_noise: ``c_o > 0`` of the ordinal likelihood (latent units).
        ordinal_lapse: probability ``eps`` of a wrong label.
        ordinal_confusion: what a wrong label is: ``"uniform"`` (any category at random) or
            ``"adjacent"`` (a neighbouring category; see
            :class:`~tuners.gp.likelihoods.OrdinalLikelihood`).
        preference_noise: ``c_p`` of the preference likelihood (latent units); ``None``:
            scaled to the grid (:func:`~tuners.preference.grid_preference_noise`).
        preference_lapse: lapse rate ``eps`` of the preference likelihood.
        **options: :class:`~tuners.preference.PreferenceTuner` options.
    """

    name: ClassVar[str] = "ordinal"
    feedback_kinds: ClassVar[frozenset[str]] = frozenset({"preference", "ordinal"})
    default_learn: ClassVar[tuple[str, ...]] = ("thresholds", "ordinal_noise")

    def __init__(
        self,
        space: GainSpace,
        *,
        seed: int | None = None,
        thresholds: Sequence[float] | None = None,
        ordinal_noise: float = 0.3,
        ordinal_lapse: float = 0.1,
        ordinal_confusion: str = "adjacent",
        preference_noise: float | None = None,
        preference_lapse: float = 0.0,
        **options: Any,
    ):
        if thresholds is not None:
            thresholds = values.reals("thresholds", thresholds).reshape(-1).tolist()
        ordinal_noise = values.positive("ordinal_noise (c_o)", ordinal_noise)
        ordinal_lapse = values.real(
            "ordinal_lapse", ordinal_lapse, low=0.0, high=1.0, high_open=True
        )
        super().__init__(
            space,
            seed=seed,
            thresholds=thresholds,
            ordinal_noise=ordinal_noise,
            ordinal_lapse=ordinal_lapse,
            ordinal_confusion=ordinal_confusion,
            preference_noise=preference_noise,
            preference_lapse=preference_lapse,
            **options,
        )
        self._fixed_thresholds = thresholds
        self.ordinal_noise = float(ordinal_noise)
        self.ordinal_lapse = float(ordinal_lapse)
        self.ordinal_confusion = ordinal_confusion
        # Validates thresholds, noise and lapse now rather than at the first label.
        OrdinalLikelihood(
            default_thresholds(3) if thresholds is None else thresholds,
            self.ordinal_noise,
            self.ordinal_lapse,
            self.ordinal_confusion,
        )
        self.ordinal_likelihood: OrdinalLikelihood | None = None
        self._labels: list[tuple[int, int]] = []  # (point, level)

    def _likelihood(self, thresholds) -> OrdinalLikelihood:
        """The ordinal likelihood with ``thresholds`` and the tuner's noise model."""
        return OrdinalLikelihood(
            thresholds, self.ordinal_noise, self.ordinal_lapse, self.ordinal_confusion
        )

    def _learnable(self) -> tuple[str, ...]:
        return (*super()._learnable(), "ordinal_noise", "thresholds")

    def _get_hyperparameter(self, name: str) -> float:
        if name == "ordinal_noise":
            return self.ordinal_noise
        if name == "thresholds":
            lik = self.ordinal_likelihood
            return None if lik is None else lik.thresholds.tolist()
        return super()._get_hyperparameter(name)

    def _get_unconstrained(self, name: str) -> np.ndarray | None:
        if name == "thresholds":  # the first cut-point and the logarithms of the gaps
            lik = self.ordinal_likelihood
            if lik is None:
                return None
            b = lik.thresholds
            return np.concatenate([b[:1], np.log(np.diff(b))])
        return super()._get_unconstrained(name)

    def _set_unconstrained(self, name: str, value: np.ndarray) -> None:
        if name == "thresholds":
            b = value[0] + np.concatenate([[0.0], np.cumsum(np.exp(value[1:]))])
            self.ordinal_likelihood = self._likelihood(b)
        else:
            super()._set_unconstrained(name, value)

    def _set_hyperparameter(self, name: str, value: float) -> None:
        if name == "ordinal_noise":
            self.ordinal_noise = float(value)
            if self.ordinal_likelihood is not None:
                self.ordinal_likelihood = self._likelihood(self.ordinal_likelihood.thresholds)
        else:
            super()._set_hyperparameter(name, value)

    def _record(self, feedback: Feedback, index: np.ndarray) -> None:
        self._check_choice(feedback)
        label = feedback.ordinal
        if label is not None:
            lik = self.ordinal_likelihood
            if lik is None:
                b = self._fixed_thresholds
                if b is not None and len(b) != label.n_levels - 1:
                    raise InvalidFeedback(
                        f"Ordinal label with {label.n_levels} categories, but this tuner's "
                        f"{len(b)} thresholds are for {len(b) + 1}; build it with "
                        f"{label.n_levels - 1} thresholds (or thresholds=None)."
                    )
                thr = default_thresholds(label.n_levels) if b is None else b
                lik = self._likelihood(thr)
            elif label.n_levels != lik.n_levels:
                raise InvalidFeedback(
                    f"Ordinal label with {label.n_levels} categories after labels with "
                    f"{lik.n_levels}; every label of one experiment must use the same scale."
                )
            self.ordinal_likelihood = lik
        super()._record(feedback, index)
        if label is not None:
            self._labels.append((self._point(index), label.level))

    def _observations(self, n: int) -> list[Observations]:
        blocks = super()._observations(n)
        if self._labels:
            points, levels = (np.array(c) for c in zip(*self._labels, strict=True))
            blocks.append(Observations(self.ordinal_likelihood, point_design(points, n), levels))
        return blocks
