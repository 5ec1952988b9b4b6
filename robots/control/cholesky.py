"""Compiled (numba) Cholesky factor and solve for the controllers' small dense systems.

A control tick factors matrices of a few dozen rows at most (AMBER's mass matrix (7, 7),
the condensed ID-CLF-QP+'s multiplier block), inside other compiled kernels: plain loops
on the caller's arrays, with no copy, allocation or check of their arguments (numba's
``np.linalg`` makes all three per call).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["cholesky", "cholesky_solve"]


@numba.njit(cache=True)
def cholesky(A, L):  # pragma: no cover - compiled
    """The lower Cholesky factor of the symmetric ``A`` (k, k) into ``L`` (k, k, zeros
    above the diagonal), reading ``A``'s lower triangle; False (``L`` incomplete) where
    ``A`` is not positive definite."""
    k = A.shape[0]
    for j in range(k):
        d = A[j, j]
        for r in range(j):
            d -= L[j, r] * L[j, r]
        if not d > 0.0:  # also refuses NaN
            return False
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, k):
            acc = A[i, j]
            for r in range(j):
                acc -= L[i, r] * L[j, r]
            L[i, j] = acc / L[j, j]
    return True


@numba.njit(cache=True)
def cholesky_solve(L, b, x):  # pragma: no cover - compiled
    """``x = (L L')^-1 b`` (k,) by forward then back substitution (``x`` may be a view)."""
    k = b.shape[0]
    for i in range(k):  # L y = b
        acc = b[i]
        for r in range(i):
            acc -= L[i, r] * x[r]
        x[i] = acc / L[i, i]
    for i in range(k - 1, -1, -1):  # L' x = y
        acc = x[i]
        for r in range(i + 1, k):
            acc -= L[r, i] * x[r]
        x[i] = acc / L[i, i]
