"""One utility learned from a person's answers and from a measured number together.

The paper's conclusion names "coupling preference-based learning with metric-based
optimization" as future work. This tuner is the :class:`~tuners.ordinal.OrdinalTuner`
(preferences and ordinal labels on a latent utility ``f``) with the episode's score
(``MetricReport.score``, e.g. the environment's reward) as a third kind of evidence about
the same ``f``. The ``m`` scores, standardized as in :class:`~tuners.metric_bo.MetricBOTuner`
(``y``), are modelled as

    ``y_i - mean(y) = beta * (f(a_i) - mean f) + (g(a_i) - mean g) + e_i``,

* ``beta > 0`` (``metric_weight``): latent utility units per standardized score unit;
* ``g ~ GP(0, tau^2 k)`` (``metric_discrepancy`` ``tau^2``, the kernel ``k`` of ``f`` with
  unit variance): what the score measures that the person does not care about, or misses
  of what they do: a smooth function of the gains, not noise;
* ``e_i ~ N(0, sigma^2)`` (``metric_noise``): episode-to-episode noise;
* the means run over the scored episodes: the centring takes out the unknown offset
  between a score and the utility (a person's "neutral" is no particular reward), so only
  differences of scores count, as only differences of utilities count in a preference.

``g`` and ``e`` are integrated out exactly: given ``f``, the centred scores are Gaussian
with covariance ``S = tau^2 C K_g C' + sigma^2 I`` (``C`` the centred design), so the block
is a Gaussian likelihood of the whitened scores ``L^-1 y`` with design ``beta L^-1 C``
(``S = L L'``), and the Laplace posterior of :mod:`tuners.gp.laplace` is unchanged.

``beta``, ``tau^2`` and ``sigma^2`` are learned with the ordinal tuner's cut-points (maximum
a posteriori of the Laplace evidence, :mod:`tuners.gp.hyperparameters`, log-normal priors
centred on the configured values), so a score that the answers contradict is explained by
``g`` and discounted, and the answers decide; until the first refit (10 tells) the
configured values hold, so early on a score that tracks the utility speeds the search up.

With no score in the feedback (a person at the page without metrics) the tuner is the
ordinal tuner; with no answers it is GP regression on the score.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from scipy.linalg import cholesky, solve_triangular

from gains_core import values
from gains_core.errors import InvalidFeedback
from gains_core.feedback import Feedback
from gains_core.spaces import GainSpace
from tuners.gp.laplace import Observations, point_design
from tuners.gp.likelihoods import GaussianLikelihood
from tuners.ordinal import OrdinalTuner

__all__ = ["HybridTuner"]

#: The score model's hyperparameters (attributes of the tuner, all positive).
_METRIC_PARAMETERS = ("metric_weight", "metric_noise", "metric_discrepancy")


class HybridTuner(OrdinalTuner):
    """Preferences, ordinal labels and the episode's score on one latent utility.

    Args:
        space: the gain space.
        seed: seed of the tuner's generator.
        metric_weight: ``beta > 0``, latent utility units per standardized score unit
            (the starting value and the centre of its prior when learned).
        metric_noise: ``sigma^2 > 0``, variance of the score's episode-to-episode noise,
            standardized units squared (likewise).
        metric_discrepancy: ``tau^2 > 0``, prior variance of the smooth part of the score
            that is not the utility, standardized units squared (likewise).
        **options: :class:`~tuners.ordinal.OrdinalTuner` options (``learn`` included:
            ``[]`` keeps every hyperparameter at its configured value).
    """

    name: ClassVar[str] = "hybrid"
    feedback_kinds: ClassVar[frozenset[str]] = frozenset({"preference", "ordinal", "metrics"})
    default_learn: ClassVar[tuple[str, ...]] = (
        *OrdinalTuner.default_learn,
        "metric_weight",
        "metric_noise",
        "metric_discrepancy",
    )

    def __init__(
        self,
        space: GainSpace,
        *,
        seed: int | None = None,
        metric_weight: float = 1.0,
        metric_noise: float = 0.1,
        metric_discrepancy: float = 0.25,
        **options: Any,
    ):
        metric_weight = values.positive("metric_weight", metric_weight)
        metric_noise = values.positive("metric_noise", metric_noise)
        metric_discrepancy = values.positive("metric_discrepancy", metric_discrepancy)
        super().__init__(
            space,
            seed=seed,
            metric_weight=metric_weight,
            metric_noise=metric_noise,
            metric_discrepancy=metric_discrepancy,
            **options,
        )
        self.metric_weight = float(metric_weight)
        self.metric_noise = float(metric_noise)
        self.metric_discrepancy = float(metric_discrepancy)
        self._scores: list[tuple[int, float]] = []  # (point, score)

    def _learnable(self) -> tuple[str, ...]:
        return (*super()._learnable(), *_METRIC_PARAMETERS)

    def _get_hyperparameter(self, name: str) -> float:
        if name in _METRIC_PARAMETERS:
            return getattr(self, name)
        return super()._get_hyperparameter(name)

    def _set_hyperparameter(self, name: str, value: float) -> None:
        if name in _METRIC_PARAMETERS:
            setattr(self, name, float(value))
        else:
            super()._set_hyperparameter(name, value)

    def _record(self, feedback: Feedback, index: np.ndarray) -> None:
        report = feedback.metrics
        if report is not None and not np.isfinite(float(report.score)):
            raise InvalidFeedback(
                f"the hybrid tuner needs a finite score, got {report.score}; report a failed "
                "episode with a low finite score."
            )
        super()._record(feedback, index)
        if report is not None:
            self._scores.append((self._point(index), float(report.score)))

    def _observations(self, n: int) -> list[Observations]:
        blocks = super()._observations(n)
        if len(self._scores) < 2:  # one centred score says nothing
            return blocks
        points, y = (np.array(c) for c in zip(*self._scores, strict=True))
        scale = float(np.std(y))
        if not scale > 0:
            return blocks
        P = point_design(points, n)
        C = P - P.mean(axis=0, keepdims=True)  # centred design (m, n)
        K_g = self.kernel.with_params(variance=1.0)(self._unit(self.visited))
        S = self.metric_discrepancy * (C @ K_g @ C.T) + self.metric_noise * np.eye(len(y))
        L = cholesky(S, lower=True)
        design = self.metric_weight * solve_triangular(L, C, lower=True)
        targets = solve_triangular(L, (y - float(np.mean(y))) / scale, lower=True)
        blocks.append(Observations(GaussianLikelihood(1.0), design, targets))
        return blocks

    def metric_summary(self) -> dict[str, Any]:
        """What the tuner makes of the score now: ``{"metric_weight", "metric_noise",
        "metric_discrepancy", "scores"}`` (the last: the number of scored episodes)."""
        out: dict[str, Any] = {name: getattr(self, name) for name in _METRIC_PARAMETERS}
        out["scores"] = len(self._scores)
        return out
