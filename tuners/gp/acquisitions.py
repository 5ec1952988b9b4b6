"""Acquisition rules: which candidate action to ask next, given a posterior.

An acquisition only asks the posterior (any object with ``predict``, ``covariance`` and
``sample``, e.g. :class:`~tuners.gp.laplace.LaplacePosterior`) about candidate points in unit
coordinates ``X (c, v)``; it knows nothing of tuners, grids or feedback. Pointwise rules
give a score per candidate (:meth:`Acquisition.scores`) so that a tuner may improve the
candidate set by local search; joint rules (Thompson sampling) pick from the whole set.

By name through :func:`make_acquisition`:

* ``"thompson"`` -- Thompson sampling: argmax of one joint posterior draw (the paper's rule).
* ``"eubo"`` -- expected utility of the best option of the next comparison,
  ``E[max(f(a), f(r))]``, where ``r`` is the action ``a`` will be compared with (the
  previous one). It has the closed form ``mu_r + m Phi(m/s) + s phi(m/s)`` with ``m, s^2``
  the posterior mean and variance of ``f(a) - f(r)`` (covariance included); one-step
  Bayes-optimal for the best-guess reward (Lin et al. 2022; Astudillo et al. 2023). For a
  k-way question, ``E[max(f(a), f(r_1), .., f(r_(k-1)))]`` over the ``k - 1`` actions ``a``
  will be shown with (``context.references``): the maximum over the references is drawn
  (:data:`EUBO_DRAWS` fixed quasi-random normal draws, the same for every candidate, so the
  score is smooth and uses none of the tuner's random numbers) and ``f(a)`` given them is
  integrated in closed form. Asking each action of a round given those before it is
  greedy sequential qEUBO.
* ``"ei"`` -- expected improvement over the best value so far, ``E[(f(a) - y*)^+]``.
* ``"ucb"`` -- upper confidence bound ``mu + beta sigma``.
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np
from scipy.linalg import cho_solve, cholesky
from scipy.special import ndtr, ndtri
from scipy.stats import qmc

from gains_core import values
from gains_core.errors import InvalidConfiguration, UnknownName
from gains_core.options import accepted_options, check_options

__all__ = [
    "Posterior",
    "AcquisitionContext",
    "Acquisition",
    "PointwiseAcquisition",
    "ThompsonSampling",
    "ExpectedBestOfPair",
    "ExpectedImprovement",
    "UpperConfidenceBound",
    "ACQUISITIONS",
    "make_acquisition",
]


class Posterior(Protocol):
    """What acquisitions ask of a posterior over the latent utility."""

    def predict(
        self, Xs: np.ndarray, *, full_cov: bool = False
    ) -> tuple[np.ndarray, np.ndarray]: ...

    def covariance(self, X1: np.ndarray, X2: np.ndarray | None = None) -> np.ndarray: ...

    def joint_predict(
        self, X: np.ndarray, R: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...

    def sample(
        self, Xs: np.ndarray, rng: np.random.Generator, n_samples: int = 1
    ) -> np.ndarray: ...


@dataclass(frozen=True)
class AcquisitionContext:
    """What the decision may depend on besides the posterior.

    Attributes:
        reference: ``(v,)`` unit coordinates of the action the next one will be compared
            with (the previous action), or ``None``.
        best_value: the best value so far (for EI), or ``None``.
        references: ``(m, v)`` unit coordinates of every action the next one will be shown
            with in a k-way question (``reference`` is the first), or ``None``.
    """

    reference: np.ndarray | None = None
    best_value: float | None = None
    references: np.ndarray | None = None


def _normal_pdf(x: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * x * x) / np.sqrt(2.0 * np.pi)


def _expected_positive_part(m: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``E[max(D, 0)]`` for ``D ~ N(m, s^2)`` (``s = 0`` allowed)."""
    s = np.maximum(s, 1e-12)
    u = m / s
    return m * ndtr(u) + s * _normal_pdf(u)


class Acquisition(ABC):
    """A rule that picks one of the candidates ``X (c, v)``."""

    name: ClassVar[str] = "acquisition"
    #: True when the rule needs the candidate set as a whole (no per-point score).
    joint: ClassVar[bool] = True

    @abstractmethod
    def select(
        self,
        posterior: Posterior,
        X: np.ndarray,
        context: AcquisitionContext,
        rng: np.random.Generator,
    ) -> int:
        """Row of ``X`` to ask next."""

    def config(self) -> dict[str, Any]:
        return {}

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in self.config().items())
        return f"{type(self).__name__}({opts})"


class PointwiseAcquisition(Acquisition):
    """A rule that scores each candidate on its own; the pick is the best score."""

    joint = False

    @abstractmethod
    def scores(
        self, posterior: Posterior, X: np.ndarray, context: AcquisitionContext
    ) -> np.ndarray:
        """Per-candidate value, ``(c,)``; higher is better."""

    def select(self, posterior, X, context, rng):
        """Row of ``X`` with the highest score (ties go to the first)."""
        return int(np.argmax(self.scores(posterior, X, context)))


class ThompsonSampling(Acquisition):
    """Argmax of one joint posterior draw over the candidates (Chapelle & Li 2011)."""

    name = "thompson"

    def select(self, posterior, X, context, rng):
        draw = posterior.sample(X, rng, 1)[0]
        return int(np.argmax(draw))


#: Draws of the references' utilities in the k-way EUBO (:class:`ExpectedBestOfPair`),
#: a power of 2 (a Sobol sequence).
EUBO_DRAWS = 512


@functools.cache
def _standard_draws(m: int) -> np.ndarray:
    """Fixed ``(EUBO_DRAWS, m)`` standard-normal quasi-random draws: a scrambled Sobol
    sequence (seed 0, its own generator) through the normal quantile function, whose
    error in the expectation is far below plain Monte Carlo's at this size."""
    points = qmc.Sobol(d=m, scramble=True, seed=0).random(EUBO_DRAWS)
    draws = ndtri(np.clip(points, 1e-12, 1.0 - 1e-12))
    draws.flags.writeable = False
    return draws


class ExpectedBestOfPair(PointwiseAcquisition):
    """``E[max(f(a), f(r))]`` with ``r = context.reference`` (EUBO with the previous action
    as the fixed second option); with several ``context.references`` (a k-way question),
    ``E[max(f(a), max_j f(r_j))]`` (see the module docstring). Without a reference (nothing
    compared yet) it falls back to the upper confidence bound ``mu + sigma``."""

    name = "eubo"

    def scores(self, posterior, X, context):
        refs = context.references
        if refs is not None and len(refs) > 1:
            return self._best_of_many(posterior, X, np.asarray(refs, dtype=float))
        if context.reference is None:
            mean, var = posterior.predict(X)
            return mean + np.sqrt(var)
        r = np.asarray(context.reference, dtype=float)[None, :]
        mean, var, mean_r, cov_rr, cov_xr = posterior.joint_predict(X, r)
        m = mean - mean_r[0]
        s = np.sqrt(np.maximum(var + cov_rr[0, 0] - 2.0 * cov_xr[:, 0], 0.0))
        return mean_r[0] + _expected_positive_part(m, s)

    @staticmethod
    def _best_of_many(posterior, X: np.ndarray, R: np.ndarray) -> np.ndarray:
        """``E[max(f(x), max_j f(R_j))]`` for every row of ``X (c, v)``, ``(c,)``: the
        references' joint drawn, ``f(x)`` given them in closed form."""
        mean_x, var_x, mean_r, cov_rr, cov_xr = posterior.joint_predict(X, R)
        m = R.shape[0]
        scale = max(float(np.max(np.diag(cov_rr))), 1e-12)
        L = cholesky(cov_rr + 1e-9 * scale * np.eye(m), lower=True)
        f_r = mean_r[None, :] + _standard_draws(m) @ L.T  # (S, m)
        top = np.max(f_r, axis=1)  # (S,)
        gain = cho_solve((L, True), cov_xr.T)  # (m, c): Sigma_rr^-1 Sigma_rx
        cond_mean = mean_x[None, :] + (f_r - mean_r[None, :]) @ gain  # (S, c)
        cond_sd = np.sqrt(np.maximum(var_x - np.sum(cov_xr * gain.T, axis=1), 0.0))
        best = top[:, None] + _expected_positive_part(cond_mean - top[:, None], cond_sd[None, :])
        return np.mean(best, axis=0)


class ExpectedImprovement(PointwiseAcquisition):
    """``E[(f(a) - y*)^+]`` with ``y* = context.best_value`` (``xi`` added to ``y*``)."""

    name = "ei"

    def __init__(self, xi: float = 0.0):
        self.xi = values.real("xi", xi)

    def scores(self, posterior, X, context):
        mean, var = posterior.predict(X)
        if context.best_value is None:
            return mean + np.sqrt(var)
        return _expected_positive_part(mean - context.best_value - self.xi, np.sqrt(var))

    def config(self):
        return {"xi": self.xi}


class UpperConfidenceBound(PointwiseAcquisition):
    """``mu(a) + beta sigma(a)``."""

    name = "ucb"

    def __init__(self, beta: float = 2.0):
        self.beta = values.nonnegative("beta", beta)

    def scores(self, posterior, X, context):
        mean, var = posterior.predict(X)
        return mean + self.beta * np.sqrt(var)

    def config(self):
        return {"beta": self.beta}


ACQUISITIONS: dict[str, type[Acquisition]] = {
    cls.name: cls
    for cls in (ThompsonSampling, ExpectedBestOfPair, ExpectedImprovement, UpperConfidenceBound)
}


def make_acquisition(name: str, **options: Any) -> Acquisition:
    """An acquisition by name (``thompson``, ``eubo``, ``ei``, ``ucb``) with its options."""
    if name not in ACQUISITIONS:
        raise UnknownName("acquisition", name, ACQUISITIONS)
    check_options("acquisition", name, options, accepted_options(ACQUISITIONS[name]))
    try:
        return ACQUISITIONS[name](**options)
    except TypeError as exc:
        raise InvalidConfiguration(
            f"Bad options {options!r} for acquisition {name!r}: {exc}"
        ) from exc
