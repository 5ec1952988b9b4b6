"""The gradient of the Laplace evidence in the hyperparameters.

The Laplace estimate of the log evidence (:class:`~tuners.gp.laplace.LaplacePosterior`) is

    ``log Z(theta) = Psi(f_hat) - log|B| / 2``,
    ``Psi(f) = log p(y | A f) - (f - m)' K^-1 (f - m) / 2``,

with ``B = I + S A K A' S`` and ``S = diag(sqrt(info(z_hat)))``, ``z_hat = A f_hat``. A
hyperparameter ``theta_i`` moves ``K`` (kernel parameters) or the likelihood (noise scales,
ordinal cut-points). Its derivative has an explicit part (``f_hat`` held fixed) and an
implicit part through the mode ``f_hat(theta)`` (Rasmussen & Williams 2006, Sec. 5.5.1,
generalised here to non-diagonal ``W = A' diag(w) A`` and to likelihood parameters):

* explicit: ``sum_k dlogp_k + alpha' dK alpha / 2 - tr(R dK) / 2 - sum_k s_k dinfo_k / 2``
  with ``R = (S A)' B^-1 (S A)`` and ``s = diag(A Sigma A')``, ``Sigma`` the posterior
  covariance at the data points;
* implicit: ``- sum_k s_k info'(z_k) (A df)_k / 2`` with the mode's derivative
  ``df = (I + K A' W A)^-1 (dK alpha + K A' dg)`` (``W`` the exact curvature
  ``-d g / d z``), from differentiating the stationarity condition ``f - m = K A' g(A f)``.

``Psi`` has no implicit part: its gradient in ``f`` vanishes at the mode.

The caller says how ``K`` and the likelihoods move with each hyperparameter by a function
``perturbed(i, delta)`` that returns the kernel and the observation blocks with ``theta_i``
shifted by ``delta`` (``None`` for the one it leaves alone). The partial derivatives
``dK``, ``dlogp``, ``dg`` and ``dinfo`` at the fixed mode are taken by central differences
of these explicit quantities (no refits), ``info'(z)`` by central differences in ``z``, and
``W`` is the likelihoods' exact curvature; the rest is the closed form above. Blocks whose
designs (and targets) move with a hyperparameter too (the hybrid tuner's whitened scores,
:mod:`tuners.hybrid`) take ``d log|B|`` and ``d (A' g)`` by central differences of those
quantities themselves. The mode must have converged for the formula to hold.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy.linalg import lu_factor, lu_solve, solve_triangular

from gains_core.errors import InvalidConfiguration
from tuners.gp.kernels import Kernel
from tuners.gp.laplace import LaplacePosterior, Observations

__all__ = ["log_evidence_gradient", "Perturbed"]

#: ``perturbed(i, delta) -> (kernel, observation blocks)`` with hyperparameter ``i`` moved;
#: either is ``None`` when hyperparameter ``i`` does not move it.
Perturbed = Callable[[int, float], tuple[Kernel | None, Sequence[Observations] | None]]


def _stack(blocks: Sequence[Observations], f: np.ndarray) -> tuple[np.ndarray, ...]:
    """``logp, g, w, info`` of every observation, stacked over the blocks, ``(m,)`` each."""
    parts = [[], [], [], []]
    for o in blocks:
        if o.size == 0:
            continue
        z = o.design @ f
        logp, g, w = o.likelihood.derivatives(z, o.targets)
        info = o.likelihood.information(z, o.targets)
        for out, value in zip(parts, (logp, g, w, info), strict=True):
            out.append(np.asarray(value, dtype=float))
    return tuple(np.concatenate(p) if p else np.zeros(0) for p in parts)


def _design(blocks: Sequence[Observations], n: int) -> np.ndarray:
    """The designs of the non-empty blocks stacked, ``(m, n)``."""
    parts = [o.design for o in blocks if o.size > 0]
    return np.vstack(parts) if parts else np.zeros((0, n))


def _log_det_b(A: np.ndarray, info: np.ndarray, K: np.ndarray) -> float:
    """``log |I + S A K A' S|`` with ``S = diag(sqrt(info))``."""
    SA = np.sqrt(np.maximum(info, 0.0))[:, None] * A
    sign, logdet = np.linalg.slogdet(np.eye(A.shape[0]) + SA @ K @ SA.T)
    return float(logdet)


def _slopes(
    blocks: Sequence[Observations], f: np.ndarray, h: float
) -> tuple[np.ndarray, np.ndarray, list[tuple[int, Observations, np.ndarray]]]:
    """``d info / d z`` (by central differences) and the exact curvature ``-d g / d z``
    (:meth:`~tuners.gp.likelihoods.Likelihood.curvature`, not clipped at 0 like Newton's
    ``w``) at the mode's projections, ``(m,)`` each. Rows of grouped likelihoods (whose
    information depends on the whole group's projections) get slope 0 here and are
    listed as ``(first row, block, z)``: :func:`_grouped_change` differentiates them
    along the mode's change."""
    info_slope, curvature, grouped = [], [], []
    row = 0
    for o in blocks:
        if o.size == 0:
            continue
        z = o.design @ f
        if o.likelihood.grouped:
            info_slope.append(np.zeros(o.size))
            grouped.append((row, o, z))
        else:
            hi = o.likelihood.information(z + h, o.targets)
            lo = o.likelihood.information(z - h, o.targets)
            info_slope.append((hi - lo) / (2.0 * h))
        curvature.append(o.likelihood.curvature(z, o.targets))
        row += o.size
    if not info_slope:
        return np.zeros(0), np.zeros(0), []
    return np.concatenate(info_slope), np.concatenate(curvature), grouped


def _grouped_change(
    grouped: list[tuple[int, Observations, np.ndarray]], s: np.ndarray, dz: np.ndarray, h: float
) -> float:
    """``sum_k s_k d info_k`` over the rows of grouped likelihoods when the projections
    move by ``dz (m,)``: central differences along ``dz``."""
    total = 0.0
    for start, o, z in grouped:
        step = dz[start : start + o.size]
        hi = o.likelihood.information(z + h * step, o.targets)
        lo = o.likelihood.information(z - h * step, o.targets)
        total += float(s[start : start + o.size] @ ((hi - lo) / (2.0 * h)))
    return total


def log_evidence_gradient(
    posterior: LaplacePosterior, perturbed: Perturbed, n_params: int, step: float = 1e-5
) -> np.ndarray:
    """``d log Z / d theta`` at the posterior's hyperparameters, ``(n_params,)``.

    Args:
        posterior: a converged Laplace posterior (its kernel and blocks are ``theta``'s).
        perturbed: see the module docstring; ``perturbed(i, 0.0)`` must give the
            posterior's own kernel and blocks (or ``None``).
        n_params: number of hyperparameters ``p``.
        step: central-difference step in ``theta`` (and in ``z``).

    Raises:
        InvalidConfiguration: the posterior has not converged.
    """
    grad = np.zeros(int(n_params))
    A, X, f, alpha = posterior.A, posterior.X, posterior.f_hat, posterior.alpha
    if A.shape[0] == 0:
        return grad
    if not posterior.converged:
        raise InvalidConfiguration("The evidence gradient needs a converged Laplace mode.")
    K = posterior.K
    jitter = posterior.jitter
    n = K.shape[0]
    # Sigma's projections and R from the factor the posterior keeps (built from info).
    SA, L = posterior._SA, posterior._L
    C = solve_triangular(L, SA @ K, lower=True)  # (m, n): L^-1 S A K
    M_diag = np.sum((A @ K) * A, axis=1)  # diag(A K A')
    s = M_diag - np.sum((C @ A.T) ** 2, axis=0)  # diag(A Sigma A')
    G = solve_triangular(L, SA, lower=True)  # L^-1 S A, so R = G' G
    R = G.T @ G
    slope, curvature, grouped = _slopes(posterior.blocks, f, step)
    # The mode's derivative solves (I + K A' W A) df = v with the exact curvature W (which
    # may be negative where a lapse-robust likelihood is not log-concave): an LU solve.
    shift = lu_factor(np.eye(n) + K @ (A.T @ (curvature[:, None] * A)))

    for i in range(int(n_params)):
        (k_hi, b_hi), (k_lo, b_lo) = perturbed(i, step), perturbed(i, -step)
        explicit = 0.0
        v = np.zeros(n)
        if k_hi is not None:
            K_hi = k_hi(X) + jitter * k_hi.variance * np.eye(n)
            K_lo = k_lo(X) + jitter * k_lo.variance * np.eye(n)
            dK = (K_hi - K_lo) / (2.0 * step)
            dK_alpha = dK @ alpha
            explicit += 0.5 * float(alpha @ dK_alpha) - 0.5 * float(np.sum(R * dK))
            v += dK_alpha
        if b_hi is not None:
            lp_hi, g_hi, _, in_hi = _stack(b_hi, f)
            lp_lo, g_lo, _, in_lo = _stack(b_lo, f)
            A_hi, A_lo = _design(b_hi, n), _design(b_lo, n)
            if A_hi.shape == A.shape and np.array_equal(A_hi, A) and np.array_equal(A_lo, A):
                dg = (g_hi - g_lo) / (2.0 * step)
                explicit += float(np.sum(lp_hi - lp_lo)) / (2.0 * step) - 0.5 * float(
                    s @ (in_hi - in_lo)
                ) / (2.0 * step)
                v += K @ (A.T @ dg)
            else:  # the designs move with it too: B and A' g by differences of their own
                d_log_det = _log_det_b(A_hi, in_hi, K) - _log_det_b(A_lo, in_lo, K)
                explicit += float(np.sum(lp_hi - lp_lo)) / (2.0 * step) - 0.5 * d_log_det / (
                    2.0 * step
                )
                v += K @ ((A_hi.T @ g_hi - A_lo.T @ g_lo) / (2.0 * step))
        df = lu_solve(shift, v)
        dz = A @ df
        implicit = -0.5 * float(s @ (slope * dz))
        if grouped:
            implicit -= 0.5 * _grouped_change(grouped, s, dz, step)
        grad[i] = explicit + implicit
    return grad
