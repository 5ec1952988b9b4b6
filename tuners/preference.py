"""The paper's preference learner: a GP utility learned from pairwise preferences.

Latent utility ``f`` over the grid actions (unit coordinates) with a GP prior; each
preference ``a_i`` vs ``a_{i-1}`` is modelled by ``P(a_i > a_{i-1}) = sigmoid((f(a_i) -
f(a_{i-1})) / c_p)``, a "no preference" answer as half a win for each side
(:class:`~tuners.gp.likelihoods.PreferenceLikelihood`); the posterior is the Laplace
approximation over the visited actions; the next action is chosen on LineCoSpar's subset
(visited actions plus a random line through the current best) by Thompson sampling, or by
another acquisition (``acquisition="eubo"`` is the strong alternative, see
:mod:`tuners.gp.acquisitions`).

Defaults (unit coordinates, latent utility with prior variance 1, see
:mod:`tuners.gp_tuner`): EUBO, RBF kernel with lengthscale 0.6 of each gain's range, ``c_p =
0.2``, no lapse. One lengthscale per gain and the variance can be learned from the data
(``learn=["lengthscales", "variance"]``, MAP of the Laplace evidence) but are fixed by
default: on the check shapes with 10 % flips learning them did not pay (e.g. the multimodal
shape, seeds 100-109: regret 0.37 learned against 0.32 fixed). A lapse rate
(``preference_lapse``) makes the model robust to flipped answers but, with preferences
alone, also leaves the latent scale unanchored: on the check shapes with 10 % flips it made
this tuner worse (``c_p = 0.1`` with lapse 0.1 on the multimodal shape, seeds 100-109:
regret 0.43 against 0.32). The paper's rule is ``acquisition="thompson"`` (and ``learn=[]``
for its fixed values).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from gains_core.feedback import Feedback
from gains_core.spaces import GainSpace
from tuners.gp.laplace import Observations, pair_design
from tuners.gp.likelihoods import PreferenceLikelihood
from tuners.gp_tuner import GPTuner

__all__ = ["PreferenceTuner"]


class PreferenceTuner(GPTuner):
    """GP preference learner (LineCoSpar-style subsets, Laplace posterior).

    Args:
        space: the gain space.
        seed: seed of the tuner's generator.
        preference_noise: ``c_p > 0`` of the logistic preference likelihood (latent units).
        preference_lapse: probability ``eps`` of an answer that is wrong whatever the
            utilities (:class:`~tuners.gp.likelihoods.PreferenceLikelihood`).
        **options: the GP options of :class:`~tuners.gp_tuner.GPTuner` (kernel, lengthscale,
            variance, acquisition, ...).
    """

    name: ClassVar[str] = "preference"
    feedback_kinds: ClassVar[frozenset[str]] = frozenset({"preference"})

    def __init__(
        self,
        space: GainSpace,
        *,
        seed: int | None = None,
        preference_noise: float = 0.2,
        preference_lapse: float = 0.0,
        **options: Any,
    ):
        super().__init__(
            space,
            seed=seed,
            preference_noise=preference_noise,
            preference_lapse=preference_lapse,
            **options,
        )
        self.preference_likelihood = PreferenceLikelihood(preference_noise, preference_lapse)
        self._pairs: list[tuple[int, int, int]] = []  # (first, second, outcome)

    def _learnable(self) -> tuple[str, ...]:
        return (*super()._learnable(), "preference_noise")

    def _get_hyperparameter(self, name: str) -> float:
        if name == "preference_noise":
            return self.preference_likelihood.noise
        return super()._get_hyperparameter(name)

    def _set_hyperparameter(self, name: str, value: float) -> None:
        if name == "preference_noise":
            self.preference_likelihood = PreferenceLikelihood(
                value, self.preference_likelihood.lapse
            )
        else:
            super()._set_hyperparameter(name, value)

    def _record(self, feedback: Feedback, index: np.ndarray) -> None:
        pref = feedback.preference
        if pref is not None:
            first = self._point_of_gains(pref.first)
            second = self._point_of_gains(pref.second)
            if first != second:
                self._pairs.append((first, second, pref.outcome))

    def _observations(self, n: int) -> list[Observations]:
        if not self._pairs:
            return []
        first, second, outcome = (np.array(c) for c in zip(*self._pairs, strict=True))
        return [Observations(self.preference_likelihood, pair_design(first, second, n), outcome)]
