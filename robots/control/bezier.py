"""Bézier polynomials for virtual constraints ``y_d(s) = sum_k alpha_k b_k(s)``, ``s in [0, 1]``."""

from __future__ import annotations

import numpy as np
from scipy.special import comb

__all__ = ["bezier", "bezier_derivative_coefficients"]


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
