"""Bézier polynomials for virtual constraints ``y_d(s) = sum_k alpha_k b_k(s)``, ``s in [0, 1]``.

:func:`bezier` evaluates any curve (arrays of phases too); :class:`BezierPolynomial` is the
per-tick form: the curve converted once to the monomial basis, its value and first two
derivatives from one matrix-vector product.
"""

from __future__ import annotations

import numpy as np
from scipy.special import comb

__all__ = ["bezier", "bezier_derivative_coefficients", "BezierPolynomial"]


def bezier_derivative_coefficients(alpha: np.ndarray) -> np.ndarray:
    """Coefficients of ``d y_d / ds``: shape ``(p, M)`` from ``alpha`` of shape ``(p, M + 1)``."""
    alpha = np.asarray(alpha, dtype=float)
    m = alpha.shape[-1] - 1
    return m * np.diff(alpha, axis=-1)


def _bernstein(m: int, s: np.ndarray) -> np.ndarray:
    k = np.arange(m + 1)
    s = np.asarray(s, dtype=float)[..., None]
    return comb(m, k) * s**k * (1.0 - s) ** (m - k)


def bezier(alpha: np.ndarray, s: float | np.ndarray, order: int = 2) -> tuple[np.ndarray, ...]:
    """Evaluate a Bézier curve and its phase derivatives.

    Args:
        alpha: coefficients, shape ``(p, M + 1)`` (``p`` outputs, degree ``M``).
        s: phase, scalar or shape ``(n,)``; values outside ``[0, 1]`` extrapolate the
            polynomial (callers clamp the phase if they want saturation).
        order: how many derivatives to return (0, 1 or 2).

    Returns:
        ``(y, dy/ds, d2y/ds2)`` up to ``order``; each of shape ``(p,)`` for scalar ``s``
        or ``(n, p)`` for an array.
    """
    alpha = np.asarray(alpha, dtype=float)
    out = []
    coeffs = alpha
    for _ in range(order + 1):
        m = coeffs.shape[-1] - 1
        if m < 0:
            out.append(np.zeros_like(out[-1]))
            continue
        out.append(_bernstein(m, s) @ coeffs.T)
        coeffs = bezier_derivative_coefficients(coeffs) if m > 0 else coeffs[..., :0]
    return tuple(out)


class BezierPolynomial:
    """Fast evaluation of a Bézier curve ``alpha`` (p, M+1) and its first two derivatives.

    The curve is converted once to the monomial basis; each call costs one product of the
    stacked coefficients (3p, M+1) with the powers of ``s``. Agrees with :func:`bezier`.

    Args:
        alpha: Bézier coefficients (p, M + 1), M >= 2.
        scale: factors on the first and the second derivative (e.g. ``1/T`` and ``1/T**2``
            for time rates of a step of duration ``T``); default 1.
    """

    def __init__(self, alpha: np.ndarray, scale: tuple[float, float] = (1.0, 1.0)):
        alpha = np.asarray(alpha, dtype=float)
        m = alpha.shape[1] - 1
        # Bernstein b_k(s) = C(m,k) s^k (1-s)^(m-k) = sum_j C(m,k) C(m-k,j-k) (-1)^(j-k) s^j
        T = np.zeros((m + 1, m + 1))
        for k in range(m + 1):
            for j in range(k, m + 1):
                T[k, j] = comb(m, k) * comb(m - k, j - k) * (-1) ** (j - k)
        p = alpha.shape[0]
        c0 = alpha @ T  # (p, m+1) monomial coefficients
        j = np.arange(m + 1)
        c1 = c0[:, 1:] * j[1:]
        c2 = c1[:, 1:] * j[1:-1]
        if scale != (1.0, 1.0):
            c1 = c1 * scale[0]
            c2 = c2 * scale[1]
        # Value, first and second derivative stacked: one product per call.
        self._c = np.zeros((3 * p, m + 1))
        self._c[:p] = c0
        self._c[p : 2 * p, :m] = c1
        self._c[2 * p :, : m - 1] = c2
        self._exp = j.astype(float)
        self.p = p

    def plus(self, coeffs: np.ndarray) -> BezierPolynomial:
        """A copy with ``coeffs`` (3p, k) added to the monomial coefficients of
        ``s**0 .. s**(k-1)`` (k <= M + 1): the sum of this curve and a polynomial."""
        out = object.__new__(BezierPolynomial)
        out._c = self._c.copy()
        out._c[:, : coeffs.shape[1]] += coeffs
        out._exp, out.p = self._exp, self.p
        return out

    @property
    def coefficients(self) -> np.ndarray:
        """The stacked monomial coefficients (3p, M+1): rows ``y``, ``dy/ds``,
        ``d2y/ds2``, columns ``s**0 .. s**M`` (for compiled evaluators)."""
        return self._c

    def stacked(self, s: float) -> np.ndarray:
        """``[y, dy/ds, d2y/ds2]`` (3p,) at phase ``s`` (a new array)."""
        return self._c.dot(s**self._exp)

    def __call__(self, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(y, dy/ds, d2y/ds2)``, (p,) each (views of one new array)."""
        out = self._c.dot(s**self._exp)
        p = self.p
        return out[:p], out[p : 2 * p], out[2 * p :]
