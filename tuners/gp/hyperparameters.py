"""Hyperparameters from the data: the maximum a posteriori of the Laplace evidence.

The hyperparameters ``theta (p,)`` live in unconstrained coordinates (logarithms of the
positive ones: lengthscales, signal variance, noise scales; the first ordinal cut-point and
the logarithms of the gaps between cut-points). Each coordinate has a Gaussian prior
``N(center_i, spread_i^2)`` centred on the configured value, so that with little data the
configured values hold and the data moves them only as far as the evidence justifies (on
the paper's check, plain evidence maximisation chose lengthscales that were too short:
see :mod:`tuners.gp_tuner`). The objective

    ``log Z(theta) + sum_i log N(theta_i; center_i, spread_i^2)``

is maximised by L-BFGS-B within ``center +- bound_spreads * spread``, with the exact
gradient of :func:`~tuners.gp.evidence.log_evidence_gradient`; every evaluation refits the
Laplace mode, warm-started from the previous one. Everything is deterministic: the same
data and starting point give the same hyperparameters.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from gains_core.errors import InvalidConfiguration
from tuners.gp.evidence import Perturbed, log_evidence_gradient
from tuners.gp.laplace import LaplacePosterior

__all__ = ["GaussianPrior", "MapFit", "fit_map"]


@dataclass(frozen=True)
class GaussianPrior:
    """Independent Gaussian priors on unconstrained hyperparameters.

    Attributes:
        center: ``(p,)`` prior means (the configured values, transformed).
        spread: ``(p,)`` prior standard deviations (unconstrained units: ``0.7`` on a
            logarithm is a factor of 2 either way).
        bound_spreads: the search stays within ``center +- bound_spreads * spread``.
    """

    center: np.ndarray
    spread: np.ndarray
    bound_spreads: float = 3.0

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=float).reshape(-1)
        s = np.broadcast_to(np.asarray(self.spread, dtype=float), c.shape).copy()
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(s)) and np.all(s > 0)):
            raise InvalidConfiguration(
                f"Hyperparameter priors need finite centers and positive spreads, got "
                f"{c.tolist()} and {s.tolist()}."
            )
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "spread", s)

    def log_density(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        """Log prior (up to a constant) and its gradient at ``theta (p,)``."""
        r = (theta - self.center) / self.spread
        return -0.5 * float(r @ r), -r / self.spread

    def bounds(self) -> list[tuple[float, float]]:
        half = self.bound_spreads * self.spread
        return list(zip(self.center - half, self.center + half, strict=True))


@dataclass(frozen=True)
class MapFit:
    """The result of :func:`fit_map`: ``theta (p,)``, its posterior, the objective value,
    and how many Laplace fits the search used."""

    theta: np.ndarray
    posterior: LaplacePosterior
    objective: float
    evaluations: int


def fit_map(
    theta0: np.ndarray,
    posterior_at: Callable[[np.ndarray, np.ndarray | None], LaplacePosterior],
    perturbed_at: Callable[[np.ndarray], Perturbed],
    prior: GaussianPrior,
    *,
    max_iter: int = 30,
) -> MapFit | None:
    """Maximise the Laplace evidence plus the log prior over ``theta``.

    Args:
        theta0: ``(p,)`` starting point (clipped into the prior's bounds).
        posterior_at: ``posterior_at(theta, alpha0)`` fits the Laplace posterior at
            ``theta``, Newton warm-started from ``alpha0`` (or from 0).
        perturbed_at: ``perturbed_at(theta)`` gives the ``perturbed(i, delta)`` function
            of :func:`~tuners.gp.evidence.log_evidence_gradient` around ``theta``.
        prior: the priors and bounds.
        max_iter: L-BFGS-B iterations.

    Returns:
        The best point evaluated (never worse than ``theta0``'s objective), or ``None``
        when the Laplace mode converges at none of them (the caller keeps what it has).
    """
    bounds = prior.bounds()
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    start = np.clip(np.asarray(theta0, dtype=float), lo, hi)
    state: dict = {"alpha": None, "best": None, "count": 0}

    def negative(theta: np.ndarray) -> tuple[float, np.ndarray]:
        theta = np.clip(theta, lo, hi)
        post = posterior_at(theta, state["alpha"])
        state["count"] += 1
        if not post.converged:  # a point where Newton stalls is not taken
            return np.inf, np.zeros_like(theta)
        state["alpha"] = post.alpha
        log_prior, d_prior = prior.log_density(theta)
        value = post.log_evidence + log_prior
        if state["best"] is None or value > state["best"].objective:
            state["best"] = MapFit(theta.copy(), post, value, 0)
        grad = log_evidence_gradient(post, perturbed_at(theta), theta.size) + d_prior
        return -value, -grad

    value0, _ = negative(start)
    if np.isfinite(value0):
        minimize(
            negative,
            start,
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={"maxiter": int(max_iter)},
        )
    best = state["best"]
    if best is None:
        return None
    return MapFit(best.theta, best.posterior, best.objective, state["count"])
