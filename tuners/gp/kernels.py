"""Stationary covariance kernels over unit coordinates.

A kernel maps two sets of points in the unit cube, ``X1 (n1, v)`` and ``X2 (n2, v)``, to the
prior covariance matrix ``(n1, n2)`` of the latent utility. Both kernels here have an
amplitude ``variance`` (the prior variance of ``f`` at any point, latent-utility units
squared) and ARD ``lengthscales`` (one per gain, in unit coordinates, i.e. fractions of the
gain's range).

Available by name through :func:`make_kernel`: ``"rbf"`` (squared exponential) and
``"matern52"`` (Matern with smoothness 5/2).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration, UnknownName

__all__ = ["Kernel", "RBF", "Matern52", "KERNELS", "make_kernel"]


class Kernel(ABC):
    """A stationary kernel ``k(x, x') = bias + variance * g(r)`` with the ARD-scaled
    distance ``r = ||(x - x') / lengthscales||``.

    Args:
        lengthscales: ``(v,)`` positive lengthscales in unit coordinates.
        variance: positive prior variance of the varying part of the latent utility.
        bias: prior variance ``>= 0`` of a constant offset shared by every action; it
            integrates out an unknown constant prior mean (preferences cannot see it,
            ordinal labels and scores can).
    """

    name: str = "kernel"

    def __init__(
        self, lengthscales: Sequence[float] | np.ndarray, variance: float = 1.0, bias: float = 0.0
    ):
        self.lengthscales = np.atleast_1d(
            values.reals("Kernel lengthscale", lengthscales, positive_only=True)
        )
        self.variance = values.positive("Kernel variance", variance)
        self.bias = values.nonnegative("Kernel bias (variance)", bias)

    @property
    def dim(self) -> int:
        return int(self.lengthscales.size)

    @abstractmethod
    def _profile(self, sq_dist: np.ndarray) -> np.ndarray:
        """``g`` as a function of the squared scaled distance ``r**2``; ``g(0) = 1``."""

    def __call__(self, X1: np.ndarray, X2: np.ndarray | None = None) -> np.ndarray:
        """Covariance matrix ``(n1, n2)`` between ``X1 (n1, v)`` and ``X2 (n2, v)``
        (``X2 = X1`` when omitted)."""
        A = self._scale(X1)
        B = A if X2 is None else self._scale(X2)
        sq = (A * A).sum(1)[:, None] + (B * B).sum(1)[None, :] - 2.0 * (A @ B.T)
        np.maximum(sq, 0.0, out=sq)
        return self.bias + self.variance * self._profile(sq)

    def diag(self, X: np.ndarray) -> np.ndarray:
        """Prior variances at ``X (n, v)``, shape ``(n,)``."""
        return np.full(np.asarray(X).shape[0], self.variance + self.bias)

    def _scale(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise InvalidConfiguration(
                f"{type(self).__name__} over {self.dim} gains needs points of shape (n, "
                f"{self.dim}), got {X.shape}."
            )
        return X / self.lengthscales

    def step_spread(self, steps: Sequence[float] | np.ndarray) -> float:
        """The prior standard deviation of ``f(x + steps_i e_i) - f(x)``, a move of
        ``steps_i`` (unit coordinates) along gain ``i`` alone, averaged over the gains
        (latent units): ``mean_i sqrt(2 variance (1 - g(steps_i^2 / lengthscale_i^2)))``.
        The bias cancels; the kernel is stationary, so ``x`` does not matter."""
        steps = np.broadcast_to(np.asarray(steps, dtype=float), (self.dim,))
        g = self._profile((steps / self.lengthscales) ** 2)
        return float(np.mean(np.sqrt(np.maximum(2.0 * self.variance * (1.0 - g), 0.0))))

    def with_params(
        self, *, lengthscales: Any = None, variance: float | None = None, bias: float | None = None
    ) -> Kernel:
        """A copy with other hyperparameters (scalars broadcast to every gain)."""
        ell = self.lengthscales if lengthscales is None else lengthscales
        ell = np.broadcast_to(np.asarray(ell, dtype=float), (self.dim,)).copy()
        return type(self)(
            ell,
            self.variance if variance is None else variance,
            self.bias if bias is None else bias,
        )

    def __repr__(self) -> str:
        ell = np.unique(self.lengthscales)
        ell_text = f"{ell[0]:g}" if ell.size == 1 else str(self.lengthscales.round(3).tolist())
        bias = f", bias={self.bias:g}" if self.bias else ""
        return f"{type(self).__name__}(lengthscales={ell_text}, variance={self.variance:g}{bias})"


class RBF(Kernel):
    """Squared exponential: ``variance * exp(-r**2 / 2)``; infinitely smooth utilities."""

    name = "rbf"

    def _profile(self, sq_dist: np.ndarray) -> np.ndarray:
        return np.exp(-0.5 * sq_dist)


class Matern52(Kernel):
    """Matern 5/2: ``variance * (1 + s + s**2 / 3) exp(-s)`` with ``s = sqrt(5) r``;
    twice-differentiable utilities, less smooth than :class:`RBF`."""

    name = "matern52"

    def _profile(self, sq_dist: np.ndarray) -> np.ndarray:
        s = np.sqrt(5.0 * sq_dist)
        return (1.0 + s + s * s / 3.0) * np.exp(-s)


KERNELS: dict[str, type[Kernel]] = {"rbf": RBF, "matern52": Matern52}


def make_kernel(
    name: str,
    dim: int,
    lengthscale: float | Sequence[float] = 0.5,
    variance: float = 1.0,
    bias: float = 0.0,
) -> Kernel:
    """A kernel by name over ``dim`` gains.

    Args:
        name: ``"rbf"`` or ``"matern52"``.
        dim: number of gains ``v``.
        lengthscale: one lengthscale for every gain, or ``v`` of them (ARD), unit coordinates.
        variance: prior variance of the varying part of the latent utility.
        bias: prior variance of a constant offset (see :class:`Kernel`).
    """
    if not isinstance(name, str) or name not in KERNELS:
        raise UnknownName("kernel", str(name), KERNELS)
    ell = values.reals("lengthscale", lengthscale, positive_only=True)
    if ell.ndim == 0:
        ell = np.full(int(dim), float(ell))
    if ell.shape != (int(dim),):
        raise InvalidConfiguration(
            f"lengthscale must be one number or {dim} numbers (one per gain), got {lengthscale!r}."
        )
    return KERNELS[name](ell, variance, bias)
