"""The Laplace approximation of a GP posterior under non-Gaussian likelihoods.

Model (the paper's Sec. "Learning Framework", after Chu & Ghahramani 2005, Sec. 2.3):
latent utilities ``f = f(X)`` at the ``n`` data points ``X (n, v)`` (unit coordinates) have
the prior ``N(m 1, K)`` with ``K = k(X, X)``; observations depend on ``f`` through
projections ``z = A f`` (:mod:`tuners.gp.likelihoods`). The posterior is approximated by
``N(f_hat, (K^-1 + W)^-1)`` around its mode ``f_hat``, with ``W = A' diag(w) A`` the
negative Hessian of the log-likelihood. ``W`` is not diagonal for preferences (each one
couples two points), so the usual ``W^(1/2)`` of GPML Alg. 3.1 is replaced by the factor
``W = (S A)' (S A)`` with ``S = diag(sqrt(w))`` and the ``(m, m)`` matrix

    ``B = I + S A K A' S``     (Cholesky ``B = L L'``, eigenvalues >= 1),

so that ``(K^-1 + W)^-1 = K - K A' S B^-1 S A K`` and ``K`` is never inverted. Newton's
method runs on ``alpha = K^-1 (f - m)``, with ``f = m + K alpha``, and a backtracking line
search on the objective ``Psi = sum log p - alpha' K alpha / 2``, stopping when the
gradient ``A' g - alpha`` is below ``tol``. For log-concave likelihoods (the paper's) the
objective is strictly concave and the mode unique. The lapse-robust likelihoods are not
log-concave far on an answer's wrong side: there Newton takes its step on the exact
Hessian while that is negative definite (quadratic convergence near the mode), and
otherwise on the curvature clipped at 0 (still an ascent method, but only linear where
curvature is clipped); the covariance uses the Fisher information
(:meth:`~tuners.gp.likelihoods.Likelihood.information`).

Predictions at new points ``X* (s, v)``: mean ``m + k(X, X*)' alpha`` and covariance
``k(X*, X*) - V' V`` with ``V = L^-1 S A k(X, X*)``. Restricting the posterior to a subset
(visited actions plus a line, LineCoSpar) and predicting on it gives exactly the Laplace
posterior computed over that whole subset, because points without observations do not
move the mode and their conditional given the data points is Gaussian.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve, cholesky, solve_triangular

from gains_core.errors import InvalidConfiguration
from tuners.gp.kernels import Kernel
from tuners.gp.likelihoods import Likelihood, choice_pairs

__all__ = [
    "Observations",
    "LaplacePosterior",
    "LaplaceObjective",
    "pair_design",
    "point_design",
    "choice_design",
]


@dataclass(frozen=True)
class Observations:
    """Observations of one likelihood family: ``targets[k] ~ likelihood(z_k)`` with
    ``z = design @ f``.

    Attributes:
        likelihood: the observation model.
        design: ``(m, n)`` design matrix over the ``n`` data points.
        targets: ``(m,)`` observed outcomes (preference outcome, ordinal level, score).
    """

    likelihood: Likelihood
    design: np.ndarray
    targets: np.ndarray

    def __post_init__(self) -> None:
        A = np.atleast_2d(np.asarray(self.design, dtype=float))
        y = np.asarray(self.targets).reshape(-1)
        if A.shape[0] != y.shape[0]:
            raise InvalidConfiguration(
                f"Observations: {A.shape[0]} design rows but {y.shape[0]} targets."
            )
        object.__setattr__(self, "design", A)
        object.__setattr__(self, "targets", y)

    @property
    def size(self) -> int:
        return int(self.targets.shape[0])


def pair_design(first: Sequence[int], second: Sequence[int], n: int) -> np.ndarray:
    """Design rows ``e_first - e_second`` for comparisons, shape ``(m, n)``."""
    first = np.asarray(first, dtype=np.int64)
    second = np.asarray(second, dtype=np.int64)
    A = np.zeros((first.size, int(n)))
    rows = np.arange(first.size)
    A[rows, first] += 1.0
    A[rows, second] -= 1.0
    return A


def choice_design(options: Sequence[Sequence[int]], n: int) -> np.ndarray:
    """Design rows of ``k``-way choices: for each choice (the data-point positions of the
    ``k`` actions shown, in their shown order) the ``k (k - 1) / 2`` rows ``e_(options[i])
    - e_(options[l])`` of :func:`~tuners.gp.likelihoods.choice_pairs`, shape
    ``(m k (k - 1) / 2, n)`` for ``m`` choices."""
    options = np.asarray(options, dtype=np.int64)
    if options.ndim != 2 or options.shape[1] < 2:
        raise InvalidConfiguration(
            f"choice_design needs (m, k >= 2) positions, got {options.shape}."
        )
    pairs = np.array(choice_pairs(options.shape[1]))
    return pair_design(options[:, pairs[:, 0]].reshape(-1), options[:, pairs[:, 1]].reshape(-1), n)


def point_design(points: Sequence[int], n: int) -> np.ndarray:
    """Design rows ``e_point`` for observations of single points, shape ``(m, n)``."""
    points = np.asarray(points, dtype=np.int64)
    A = np.zeros((points.size, int(n)))
    A[np.arange(points.size), points] = 1.0
    return A


def _split_blocks(observations: Sequence[Observations], n: int) -> list[Observations]:
    blocks = [o for o in observations if o.size > 0]
    for o in blocks:
        if o.design.shape[1] != n:
            raise InvalidConfiguration(
                f"Observations over {o.design.shape[1]} points given for {n} data points."
            )
    return blocks


def _log_lik(blocks: list[Observations], f: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Summed log-likelihood, stacked ``g`` and ``w`` over every block."""
    total, g, curvature = _exact_log_lik(blocks, f)
    return total, g, np.maximum(curvature, 0.0)


def _exact_log_lik(
    blocks: list[Observations], f: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Summed log-likelihood, stacked ``g`` and exact curvature (``w`` before it is clipped
    at 0, :meth:`~tuners.gp.likelihoods.Likelihood.exact_derivatives`) over every block."""
    total = 0.0
    gs, cs = [], []
    for o in blocks:
        logp, g, c = o.likelihood.exact_derivatives(o.design @ f, o.targets)
        total += float(np.sum(logp))
        gs.append(g)
        cs.append(c)
    if not gs:
        return 0.0, np.zeros(0), np.zeros(0)
    return total, np.concatenate(gs), np.concatenate(cs)


class LaplaceObjective:
    """``Psi(f) = log p(y | f) + log N(f; m, K)`` (up to a constant), its gradient and
    Hessian in ``f``. For checks and diagnostics; :class:`LaplacePosterior` does not use it.
    """

    def __init__(self, K: np.ndarray, prior_mean: float, observations: Sequence[Observations]):
        self.K = np.asarray(K, dtype=float)
        self.prior_mean = float(prior_mean)
        self.blocks = _split_blocks(observations, self.K.shape[0])
        self._chol = cho_factor(self.K, lower=True)
        self.A = (
            np.vstack([o.design for o in self.blocks])
            if self.blocks
            else np.zeros((0, self.K.shape[0]))
        )

    def value(self, f: np.ndarray) -> float:
        d = f - self.prior_mean
        return _log_lik(self.blocks, f)[0] - 0.5 * float(d @ cho_solve(self._chol, d))

    def gradient(self, f: np.ndarray) -> np.ndarray:
        _, g, _ = _log_lik(self.blocks, f)
        return self.A.T @ g - cho_solve(self._chol, f - self.prior_mean)

    def hessian(self, f: np.ndarray) -> np.ndarray:
        _, _, w = _log_lik(self.blocks, f)
        K_inv = cho_solve(self._chol, np.eye(self.K.shape[0]))
        return -(self.A.T @ (w[:, None] * self.A)) - K_inv


class LaplacePosterior:
    """The Laplace posterior of the latent utility given observations at data points.

    Args:
        X: ``(n, v)`` data points in unit coordinates (distinct; ``n = 0`` gives the prior).
        kernel: the GP prior covariance.
        observations: blocks of observations whose designs have ``n`` columns.
        prior_mean: constant prior mean ``m`` (latent units).
        jitter: added to the diagonal of ``K``, relative to the kernel variance.
        max_iter: Newton iteration limit.
        tol: convergence tolerance on the largest entry of the gradient ``A' g - alpha``.
        alpha0: starting ``alpha`` for Newton's method, ``(n0,)`` with ``n0 <= n`` (the
            previous posterior's ``alpha`` when the data points were extended; missing
            entries start at 0). The mode does not depend on it (the objective is strictly
            concave), only the number of iterations does.

    Attributes:
        f_hat: ``(n,)`` posterior mode at the data points.
        alpha: ``(n,)`` ``K^-1 (f_hat - m)``; at the mode ``alpha = A' g``.
        log_evidence: Laplace estimate of ``log p(data | hyperparameters)``.
        n_iter: Newton iterations used; ``converged`` whether ``tol`` was met.
    """

    def __init__(
        self,
        X: np.ndarray,
        kernel: Kernel,
        observations: Sequence[Observations] = (),
        *,
        prior_mean: float = 0.0,
        jitter: float = 1e-6,
        max_iter: int = 100,
        tol: float = 1e-8,
        alpha0: np.ndarray | None = None,
    ):
        X = np.asarray(X, dtype=float).reshape(-1, kernel.dim)
        self.X = X
        self.kernel = kernel
        self.prior_mean = float(prior_mean)
        self.jitter = float(jitter)
        n = X.shape[0]
        self.blocks = _split_blocks(observations, n)
        self.A = np.vstack([o.design for o in self.blocks]) if self.blocks else np.zeros((0, n))
        self.K = kernel(X) + self.jitter * kernel.variance * np.eye(n)
        self._chol_K: np.ndarray | None = None  # Cholesky factor of K, when needed
        start = np.zeros(n)
        if alpha0 is not None:
            a0 = np.asarray(alpha0, dtype=float).reshape(-1)
            if a0.size > n or not np.all(np.isfinite(a0)):
                raise InvalidConfiguration(
                    f"alpha0 must hold at most {n} finite numbers, got {a0.size}."
                )
            start[: a0.size] = a0
        self._fit(start, max_iter, tol)

    # ------------------------------------------------------------------ fitting
    def _objective(self, alpha: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """``Psi``, ``f``, ``g`` and the exact curvature at ``alpha``."""
        f = self.prior_mean + self.K @ alpha
        ll, g, curvature = _exact_log_lik(self.blocks, f)
        return ll - 0.5 * float(alpha @ (f - self.prior_mean)), f, g, curvature

    def _factor(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        SA = np.sqrt(w)[:, None] * self.A
        B = np.eye(SA.shape[0]) + SA @ self.K @ SA.T
        return SA, cholesky(B, lower=True)

    def _exact_step(
        self, alpha: np.ndarray, g: np.ndarray, curvature: np.ndarray
    ) -> np.ndarray | None:
        """Newton's step in ``alpha`` on the exact Hessian ``-(K^-1 + A' diag(c) A)``, where
        it is negative definite (else ``None``): ``(I + W K) d = A' g - alpha``.

        Where some curvature is negative (a lapse likelihood far on its wrong side), the
        step on the clipped curvature converges only linearly; this one converges
        quadratically near a mode. Negative definiteness is tested by the Cholesky factor
        of ``I + Lk' W Lk`` (``K = Lk Lk'``), both ``(n, n)``.
        """
        n = alpha.shape[0]
        W = self.A.T @ (curvature[:, None] * self.A)
        if self._chol_K is None:
            self._chol_K = cholesky(self.K, lower=True)
        Lk = self._chol_K
        try:
            cholesky(np.eye(n) + Lk.T @ W @ Lk, lower=True)
        except np.linalg.LinAlgError:
            return None
        return np.linalg.solve(np.eye(n) + W @ self.K, self.A.T @ g - alpha)

    def _fit(self, alpha: np.ndarray, max_iter: int, tol: float) -> None:
        if self.A.shape[0] == 0:
            alpha = np.zeros_like(alpha)
        psi, f, g, curvature = self._objective(alpha)
        self.n_iter = 0
        self.converged = self.A.shape[0] == 0
        while not self.converged and self.n_iter < max_iter:
            self.n_iter += 1
            step = self._exact_step(alpha, g, curvature) if np.any(curvature < 0) else None
            if step is None:  # Newton on the curvature clipped at 0
                SA, L = self._factor(np.maximum(curvature, 0.0))
                b = SA.T @ (SA @ (f - self.prior_mean)) + self.A.T @ g
                c = solve_triangular(L, SA @ (self.K @ b), lower=True)
                step = b - SA.T @ solve_triangular(L.T, c, lower=False) - alpha
            t = 1.0
            slack = 1e-12 * (1.0 + abs(psi))  # rounding of Psi near the mode
            for _ in range(30):  # backtracking: never accept a lower objective
                trial = self._objective(alpha + t * step)
                if trial[0] >= psi - slack:
                    break
                t *= 0.5
            else:
                break  # no ascent left at machine precision
            alpha = alpha + t * step
            psi, f, g, curvature = trial
            # Stationarity: the gradient of Psi in f is A' g - alpha.
            self.converged = float(np.max(np.abs(self.A.T @ g - alpha))) <= tol
        if not self.converged and self.A.shape[0] > 0:
            self.converged = float(np.max(np.abs(self.A.T @ g - alpha))) <= tol
        self.alpha = alpha
        self.f_hat = f
        if self.A.shape[0]:
            info = np.concatenate(
                [o.likelihood.information(o.design @ f, o.targets) for o in self.blocks]
            )
            self._SA, self._L = self._factor(info)
        else:
            self._SA, self._L = self.A, np.zeros((0, 0))
        ll = psi + 0.5 * float(alpha @ (f - self.prior_mean))
        self.log_likelihood = ll
        self.log_evidence = psi - float(np.sum(np.log(np.diag(self._L))))

    # ------------------------------------------------------------------ predictions
    def _check(self, Xs: np.ndarray) -> np.ndarray:
        Xs = np.asarray(Xs, dtype=float)
        if Xs.ndim != 2 or Xs.shape[1] != self.kernel.dim:
            raise InvalidConfiguration(
                f"Prediction points must have shape (s, {self.kernel.dim}), got {Xs.shape}."
            )
        return Xs

    def _v(self, Xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Ks = self.kernel(self.X, Xs) if self.X.shape[0] else np.zeros((0, Xs.shape[0]))
        if self._SA.shape[0] == 0:
            return Ks, np.zeros((0, Xs.shape[0]))
        return Ks, solve_triangular(self._L, self._SA @ Ks, lower=True)

    def mean(self, Xs: np.ndarray) -> np.ndarray:
        """Posterior mean of ``f`` at ``Xs (s, v)``, shape ``(s,)``."""
        Xs = self._check(Xs)
        if self.X.shape[0] == 0:
            return np.full(Xs.shape[0], self.prior_mean)
        return self.prior_mean + self.kernel(Xs, self.X) @ self.alpha

    def predict(self, Xs: np.ndarray, *, full_cov: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean ``(s,)`` and variance ``(s,)`` (or covariance ``(s, s)``) at ``Xs``."""
        Xs = self._check(Xs)
        Ks, V = self._v(Xs)
        mean = (
            self.prior_mean + Ks.T @ self.alpha
            if Ks.shape[0]
            else np.full(Xs.shape[0], self.prior_mean)
        )
        if full_cov:
            return mean, self.kernel(Xs) - V.T @ V
        var = self.kernel.diag(Xs) - np.sum(V * V, axis=0)
        return mean, np.maximum(var, 0.0)

    def variance(self, Xs: np.ndarray) -> np.ndarray:
        """Posterior variance of ``f`` at ``Xs (s, v)``, shape ``(s,)``."""
        return self.predict(Xs)[1]

    def covariance(self, X1: np.ndarray, X2: np.ndarray | None = None) -> np.ndarray:
        """Posterior covariance between ``f(X1)`` and ``f(X2)``, shape ``(s1, s2)``."""
        X1 = self._check(X1)
        if X2 is None:
            return self.predict(X1, full_cov=True)[1]
        X2 = self._check(X2)
        _, V1 = self._v(X1)
        _, V2 = self._v(X2)
        return self.kernel(X1, X2) - V1.T @ V2

    def joint_predict(
        self, X: np.ndarray, R: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Marginals at many points and their joint with a few reference points.

        Args:
            X: ``(s, v)`` points; R: ``(r, v)`` reference points.

        Returns:
            ``mean_X (s,)``, ``var_X (s,)``, ``mean_R (r,)``, ``cov_RR (r, r)``,
            ``cov_XR (s, r)``.
        """
        X = self._check(X)
        R = self._check(R)
        Kx, Vx = self._v(X)
        Kr, Vr = self._v(R)
        if Kx.shape[0]:
            mean_x = self.prior_mean + Kx.T @ self.alpha
            mean_r = self.prior_mean + Kr.T @ self.alpha
        else:
            mean_x = np.full(X.shape[0], self.prior_mean)
            mean_r = np.full(R.shape[0], self.prior_mean)
        var_x = np.maximum(self.kernel.diag(X) - np.sum(Vx * Vx, axis=0), 0.0)
        cov_rr = self.kernel(R) - Vr.T @ Vr
        cov_xr = self.kernel(X, R) - Vx.T @ Vr
        return mean_x, var_x, mean_r, cov_rr, cov_xr

    def sample(self, Xs: np.ndarray, rng: np.random.Generator, n_samples: int = 1) -> np.ndarray:
        """Joint posterior draws of ``f(Xs)``, shape ``(n_samples, s)``.

        The covariance is factored by Cholesky with a small jitter (relative to the kernel
        variance), grown tenfold until it succeeds.
        """
        mean, cov = self.predict(Xs, full_cov=True)
        s = mean.shape[0]
        jitter = self.jitter * self.kernel.variance
        for _ in range(8):
            try:
                L = cholesky(cov + jitter * np.eye(s), lower=True)
                break
            except np.linalg.LinAlgError:
                jitter *= 10.0
        else:  # pragma: no cover - only for a covariance that is not PSD at all
            raise InvalidConfiguration("Posterior covariance is not positive semi-definite.")
        eps = rng.standard_normal((int(n_samples), s))
        return mean[None, :] + eps @ L.T

    def __repr__(self) -> str:
        return (
            f"LaplacePosterior(n={self.X.shape[0]}, observations={self.A.shape[0]}, "
            f"kernel={self.kernel!r}, iterations={self.n_iter})"
        )
