"""The loop glue shared by the GP tuners: data bookkeeping, posterior, subset, acquisition.

A :class:`GPTuner` keeps the distinct actions it has heard about (its data points), turns
the feedback into :class:`~tuners.gp.laplace.Observations` (subclasses say how), fits a
:class:`~tuners.gp.laplace.LaplacePosterior` when asked, and then

* **ask**: builds the decision subset (:class:`~tuners.gp.subsets.SubsetRule`: visited
  actions plus a random line through the incumbent, LineCoSpar), lets the acquisition
  choose among it, and for pointwise acquisitions improves the choice by hill climbing the
  acquisition over the grid;
* **best**: the argmax of the posterior mean over the visited actions.

All randomness is drawn in ``ask`` from the tuner's generator; the posterior and the best
guess are functions of the feedback alone, so :meth:`Tuner.from_state` (which re-tells the
feedback log and restores the generator) reproduces the next ask exactly.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping
from typing import Any

import numpy as np

from gains_gym.errors import InvalidConfiguration
from gains_gym.feedback import Feedback
from gains_gym.spaces import GainSpace
from tuners.base import Tuner
from tuners.gp.acquisitions import AcquisitionContext, make_acquisition
from tuners.gp.kernels import make_kernel
from tuners.gp.laplace import LaplacePosterior, Observations
from tuners.gp.search import hill_climb
from tuners.gp.subsets import SubsetRule

__all__ = ["GPTuner"]


class GPTuner(Tuner):
    """Base of the GP tuners (``preference``, ``ordinal``, ``metric-bo``).

    Args:
        space: the gain space.
        seed: seed of the tuner's generator.
        kernel: ``"rbf"`` or ``"matern52"``.
        lengthscale: one lengthscale or one per gain, unit coordinates.
        variance: prior variance of the latent utility.
        bias: prior variance of an unknown constant offset of the utility.
        acquisition: ``"thompson"``, ``"eubo"``, ``"ei"`` or ``"ucb"``.
        acquisition_options: keyword options of the acquisition (``beta``, ``xi``).
        lines: random lines through the incumbent in the decision subset.
        neighbour_radius: coordinate neighbours of the incumbent in the subset.
        n_random: uniform grid actions added to the subset.
        local_steps: hill-climbing moves per start for pointwise acquisitions (0: none).
        jitter: diagonal jitter of the prior covariance, relative to ``variance``.
        **config: subclass options, stored for :meth:`get_state`.
    """

    def __init__(
        self,
        space: GainSpace,
        *,
        seed: int | None = None,
        kernel: str = "rbf",
        lengthscale: float | list[float] = 0.5,
        variance: float = 1.0,
        bias: float = 0.0,
        acquisition: str = "thompson",
        acquisition_options: Mapping[str, Any] | None = None,
        lines: int = 1,
        neighbour_radius: int = 0,
        n_random: int = 0,
        local_steps: int = 0,
        jitter: float = 1e-6,
        **config: Any,
    ):
        acquisition_options = dict(acquisition_options or {})
        if isinstance(lengthscale, np.ndarray):
            lengthscale = lengthscale.tolist()
        super().__init__(
            space,
            seed=seed,
            kernel=kernel,
            lengthscale=lengthscale,
            variance=variance,
            bias=bias,
            acquisition=acquisition,
            acquisition_options=acquisition_options,
            lines=lines,
            neighbour_radius=neighbour_radius,
            n_random=n_random,
            local_steps=local_steps,
            jitter=jitter,
            **config,
        )
        self.kernel = make_kernel(kernel, space.dim, lengthscale, variance, bias)
        self.acquisition = make_acquisition(acquisition, **acquisition_options)
        self.subset_rule = SubsetRule(lines, neighbour_radius, n_random)
        if isinstance(local_steps, bool) or int(local_steps) != local_steps or local_steps < 0:
            raise InvalidConfiguration(f"local_steps must be an integer >= 0, got {local_steps!r}.")
        self.local_steps = int(local_steps)
        if not np.isfinite(jitter) or jitter <= 0:
            raise InvalidConfiguration(f"jitter must be positive, got {jitter!r}.")
        self.jitter = float(jitter)
        self._index_of: dict[tuple[int, ...], int] = {}
        self._points: list[np.ndarray] = []
        self._posterior: LaplacePosterior | None = None

    # ------------------------------------------------------------------ data points
    def _point(self, index: np.ndarray) -> int:
        """Position of the grid action ``index`` among the data points (added if new)."""
        key = tuple(int(i) for i in index)
        if key not in self._index_of:
            self._index_of[key] = len(self._points)
            self._points.append(np.array(key, dtype=np.int64))
        return self._index_of[key]

    def _point_of_gains(self, gains: tuple[float, ...]) -> int:
        return self._point(self.space.value_to_index(np.asarray(gains, dtype=float)))

    @property
    def visited(self) -> np.ndarray:
        """Grid indices of the data points, ``(n, v)``, in order of first appearance."""
        if not self._points:
            return np.zeros((0, self.space.dim), dtype=np.int64)
        return np.array(self._points, dtype=np.int64)

    # ------------------------------------------------------------------ subclass hooks
    @abstractmethod
    def _record(self, feedback: Feedback, index: np.ndarray) -> None:
        """Validate ``feedback`` (raise :class:`InvalidFeedback` before changing anything)
        and store what the model uses."""

    @abstractmethod
    def _observations(self, n: int) -> list[Observations]:
        """The observation blocks over the current ``n`` data points."""

    def _prior_mean(self) -> float:
        return 0.0

    def _best_value(self, posterior: LaplacePosterior) -> float | None:
        """The value EI improves on: the best posterior mean at a visited action."""
        if posterior.X.shape[0] == 0:
            return None
        return float(np.max(posterior.f_hat))

    # ------------------------------------------------------------------ model
    def _observe(self, feedback: Feedback, index: np.ndarray) -> None:
        self._record(feedback, index)
        self._point(index)
        self._posterior = self._fit(self._posterior)

    def _fit(self, previous: LaplacePosterior | None) -> LaplacePosterior:
        """The posterior given every feedback so far; Newton starts from ``previous``.

        Fitting on every tell (not lazily) keeps the chain of warm starts a function of the
        feedback log, so a tuner restored by re-telling the log is bit-for-bit the same.
        """
        n = len(self._points)
        return LaplacePosterior(
            self.space.index_to_unit(self.visited),
            self.kernel,
            self._observations(n),
            prior_mean=self._prior_mean(),
            jitter=self.jitter,
            alpha0=None if previous is None else previous.alpha,
        )

    def posterior(self) -> LaplacePosterior:
        """The Laplace posterior given every feedback so far (refitted at every tell)."""
        if self._posterior is None:
            self._posterior = self._fit(None)
        return self._posterior

    def _best_index(self) -> np.ndarray:
        if not self._points:
            return (self.space.levels - 1) // 2
        post = self.posterior()
        return self.visited[int(np.argmax(post.mean(post.X)))]

    # ------------------------------------------------------------------ decision
    def _context(self, posterior: LaplacePosterior) -> AcquisitionContext:
        reference = None
        if self.feedback:
            reference = self.space.to_unit(np.asarray(self.feedback[-1].gains))
        return AcquisitionContext(reference=reference, best_value=self._best_value(posterior))

    def _ask_index(self) -> np.ndarray:
        if not self._points:
            return self.space.sample_index(self.rng)
        post = self.posterior()
        incumbent = self._best_index()
        candidates = self.subset_rule(self.space, self.visited, incumbent, self.rng)
        X = self.space.index_to_unit(candidates)
        context = self._context(post)
        acq = self.acquisition
        if acq.joint or self.local_steps == 0:
            return candidates[acq.select(post, X, context, self.rng)]

        def score(idx: np.ndarray) -> np.ndarray:
            return acq.scores(post, self.space.index_to_unit(idx), context)

        values = score(candidates)
        top = np.argsort(-values, kind="stable")[:3]
        best, _ = hill_climb(
            self.space, score, candidates[top], values[top], max_steps=self.local_steps
        )
        return best
