"""The paper's preference learner: a GP utility learned from pairwise preferences.

Latent utility ``f`` over the grid actions (unit coordinates) with a GP prior; each
preference ``a_i`` vs ``a_{i-1}`` is modelled by ``P(a_i > a_{i-1}) = sigmoid((f(a_i) -
f(a_{i-1})) / c_p)``, a "no preference" answer as half a win for each side
(:class:`~tuners.gp.likelihoods.PreferenceLikelihood`); the best of ``k`` episodes shown
together (a k-way :class:`~gains_core.feedback.Choice`, option ``question_size``) by the
multinomial logit with the same ``c_p``, which is this model for ``k = 2``
(:class:`~tuners.gp.likelihoods.ChoiceLikelihood`); the posterior is the Laplace
approximation over the visited actions; the next action is chosen on LineCoSpar's subset
(visited actions plus a random line through the current best) by Thompson sampling, or by
another acquisition (``acquisition="eubo"`` is the strong alternative, see
:mod:`tuners.gp.acquisitions`).

Defaults (unit coordinates, latent utility with prior variance 1, see
:mod:`tuners.gp_tuner`): EUBO, RBF kernel with lengthscale 0.6 of each gain's range, ``c_p``
scaled to the grid (:func:`grid_preference_noise`: 0.2 with 12 gains of 8 levels, 0.4 on
AMBER's coarser 6-gain grid), no lapse. One lengthscale per gain and the variance can be
learned from the data (``learn=["lengthscales", "variance"]``, MAP of the Laplace evidence)
but are fixed by default: on the check shapes with 10 % flips learning them did not pay
(e.g. the multimodal shape, seeds 100-109: regret 0.37 learned against 0.32 fixed). On
AMBER's grid, learning ``c_p`` alone helped the preference tuner (0.12 against 0.34 on
the distance check, seeds 100-119) but less than the grid-scaled value did with labels,
and not on the 12-gain grid (0.20 against 0.19). A lapse rate
(``preference_lapse``) makes the model robust to flipped answers but, with preferences
alone, also leaves the latent scale unanchored: on the check shapes with 10 % flips it made
this tuner worse (``c_p = 0.1`` with lapse 0.1 on the multimodal shape, seeds 100-109:
regret 0.43 against 0.32). The paper's rule is ``acquisition="thompson"`` (and ``learn=[]``
for its fixed values).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration, InvalidFeedback
from gains_core.feedback import Feedback
from gains_core.spaces import GainSpace
from tuners.gp.kernels import Kernel
from tuners.gp.laplace import Observations, choice_design, pair_design
from tuners.gp.likelihoods import ChoiceLikelihood, PreferenceLikelihood
from tuners.gp_tuner import GPTuner

__all__ = ["PreferenceTuner", "grid_preference_noise", "PREFERENCE_NOISE_PER_STEP"]

#: The default ``c_p`` in units of one grid step's prior spread (:func:`grid_preference_noise`).
PREFERENCE_NOISE_PER_STEP = 0.85


def grid_preference_noise(space: GainSpace, kernel: Kernel) -> float:
    """The default ``c_p``: :data:`PREFERENCE_NOISE_PER_STEP` times the prior standard
    deviation of the utility difference across one grid step of one gain, averaged over
    the gains (:meth:`~tuners.gp.kernels.Kernel.step_spread`, latent units).

    A person then tells apart two actions one grid step apart with about the confidence
    of ``sigmoid(1 / 0.85) = 0.76`` when their utilities differ by the prior's typical
    amount. With the default kernel (RBF, lengthscale 0.6, variance 1) this is 0.20 on
    the 12-gain space with 8 levels per gain and 0.40 on AMBER's 6 gains with 4-5 levels:
    the values that did best on each (seeds 100-119 of the check shapes, 10 % flips; the
    12-gain space's 0.2 beat 0.4 on all six shapes, and on the 6-gain space 0.4 beat 0.2
    on five of six, e.g. the one-label shape 0.04 against 0.21 with labels, 0.14 against
    0.34 without). A grid's coarser steps mean larger utility differences between the
    actions a person compares, and so answers are less decisive per unit of utility.
    """
    steps = [1.0 / (n - 1) if n > 1 else 0.0 for n in space.levels]
    spread = kernel.step_spread(steps)
    return PREFERENCE_NOISE_PER_STEP * spread if spread > 0 else 0.2


class PreferenceTuner(GPTuner):
    """GP preference learner (LineCoSpar-style subsets, Laplace posterior).

    Args:
        space: the gain space.
        seed: seed of the tuner's generator.
        preference_noise: ``c_p > 0`` of the logistic preference likelihood (latent units);
            ``None``: scaled to the grid, :func:`grid_preference_noise` (0.2 on a 12-gain
            grid of 8 levels, 0.4 on AMBER's; with ``coarse_step``, the coarse grid's).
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
        preference_noise: float | None = None,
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
        preference_lapse = values.real(
            "preference_lapse", preference_lapse, low=0.0, high=0.5, high_open=True
        )
        if preference_noise is not None:
            preference_noise = values.positive("preference_noise (c_p)", preference_noise)
        else:
            # the grid the person's comparisons start on: the coarse one when there is one
            grid = space if self.coarse is None else self.coarse.grid
            preference_noise = grid_preference_noise(grid, self.kernel)
        self.preference_likelihood = PreferenceLikelihood(preference_noise, preference_lapse)
        if preference_lapse and self.question_rule.is_choice:
            raise InvalidConfiguration(
                "k-way questions (question_size > 2 or question_rounds) have no lapse model: "
                "use preference_lapse=0."
            )
        self._pairs: list[tuple[int, int, int]] = []  # (first, second, outcome)
        # k -> [(data-point positions of the k actions shown, picked position or -1)]
        self._choices: dict[int, list[tuple[tuple[int, ...], int]]] = {}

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

    def _check_choice(self, feedback: Feedback) -> None:
        """Refuse a k-way choice this model cannot take (before anything changes)."""
        if feedback.choice is not None and self.preference_likelihood.lapse > 0:
            raise InvalidFeedback(
                "A k-way choice needs preference_lapse=0 (the choice model has no lapse); "
                f"this tuner has preference_lapse={self.preference_likelihood.lapse:g}."
            )

    def _record(self, feedback: Feedback, index: np.ndarray) -> None:
        self._check_choice(feedback)
        choice = feedback.choice
        if choice is not None:
            positions = tuple(self._point_of_gains(o) for o in choice.options)
            picked = -1 if choice.chosen is None else choice.chosen
            self._choices.setdefault(choice.size, []).append((positions, picked))
        pref = feedback.preference
        if pref is not None:
            first = self._point_of_gains(pref.first)
            second = self._point_of_gains(pref.second)
            if first != second:
                self._pairs.append((first, second, pref.outcome))

    def _observations(self, n: int) -> list[Observations]:
        blocks = []
        if self._pairs:
            first, second, outcome = (np.array(c) for c in zip(*self._pairs, strict=True))
            blocks.append(
                Observations(self.preference_likelihood, pair_design(first, second, n), outcome)
            )
        for k in sorted(self._choices):
            positions, picked = zip(*self._choices[k], strict=True)
            rows = k * (k - 1) // 2
            blocks.append(
                Observations(
                    ChoiceLikelihood(self.preference_likelihood.noise, k),
                    choice_design(positions, n),
                    np.repeat(np.array(picked), rows),
                )
            )
        return blocks
