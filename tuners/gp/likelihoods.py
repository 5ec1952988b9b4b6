"""Observation likelihoods of the latent utility, as functions of scalar projections.

Every observation ``k`` depends on the latent utilities ``f`` at the data points only
through one scalar ``z_k = (A f)_k``, where ``A`` is the observation's design row (a
preference compares two points: ``z = f(first) - f(second)``; an ordinal label or a
measured score looks at one point: ``z = f(a)``). A likelihood gives, for arrays of
projections ``z (m,)`` and targets ``y (m,)``:

* ``log p(y_k | z_k)``,
* its derivative ``g_k = d log p / d z_k``,
* its negative second derivative ``w_k = -d^2 log p / d z_k^2 >= 0``.

The paper's likelihoods are log-concave in ``z`` (``w >= 0``). The lapse-robust ones are
not, far on the wrong side: there ``derivatives`` clips ``w`` at 0 (a Newton step on the
clipped curvature is an ascent step) and :meth:`Likelihood.curvature` gives the exact,
unclipped value (for Newton steps near the mode and the evidence gradient,
:mod:`tuners.gp.laplace`, :mod:`tuners.gp.evidence`). Log-sigmoids use
:func:`scipy.special.log_expit`, so nothing overflows for large ``|z|``.
"""

from __future__ import annotations

import itertools
from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np
from scipy.special import expit, log_expit, logsumexp

from gains_core import values
from gains_core.errors import InvalidConfiguration, UnknownName

__all__ = [
    "Likelihood",
    "PreferenceLikelihood",
    "ChoiceLikelihood",
    "choice_pairs",
    "OrdinalLikelihood",
    "GaussianLikelihood",
    "log_sigmoid_diff",
    "default_thresholds",
]


def _log1mexp(x: np.ndarray) -> np.ndarray:
    """``log(1 - exp(x))`` for ``x <= 0``, accurate near 0 and for very negative ``x``."""
    x = np.asarray(x, dtype=float)
    out = np.empty_like(x)
    near = x > -np.log(2.0)
    with np.errstate(divide="ignore"):
        out[near] = np.log(-np.expm1(x[near]))
        out[~near] = np.log1p(-np.exp(x[~near]))
    return out


def log_sigmoid_diff(upper: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """``log(sigmoid(upper) - sigmoid(lower))`` for ``upper > lower`` (``+-inf`` allowed).

    Uses ``sigmoid(a) - sigmoid(b) = sigmoid(a) sigmoid(-b) (1 - exp(b - a))``, which stays
    accurate where both sigmoids are close to 0 or to 1.
    """
    a = np.asarray(upper, dtype=float)
    b = np.asarray(lower, dtype=float)
    with np.errstate(invalid="ignore"):
        gap = np.where(np.isinf(a) | np.isinf(b), -np.inf, b - a)
    return log_expit(a) + log_expit(-b) + _log1mexp(gap)


class Likelihood(ABC):
    """Independent observations ``y_k`` of scalar projections ``z_k`` of the latent utility."""

    #: Whether an observation spans several consecutive rows whose ``log p``, ``g`` and
    #: ``w`` depend on all of the group's projections (:class:`ChoiceLikelihood`), so that
    #: a derivative in one ``z_k`` alone is not defined (:mod:`tuners.gp.evidence` then
    #: takes directional derivatives).
    grouped: bool = False

    @abstractmethod
    def derivatives(
        self, z: np.ndarray, y: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(log p, g, w)``, each ``(m,)``: log-likelihood and its first derivative and
        negative second derivative with respect to ``z``."""

    def exact_derivatives(
        self, z: np.ndarray, y: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(log p, g, curvature)`` like :meth:`derivatives`, with the exact
        ``-d^2 log p / d z^2`` (negative where ``log p`` is convex) in place of ``w``; the
        same as :meth:`derivatives` for a log-concave likelihood."""
        return self.derivatives(z, y)

    def curvature(self, z: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The exact ``-d^2 log p / d z^2``, ``(m,)`` (:meth:`exact_derivatives`)."""
        return self.exact_derivatives(z, y)[2]

    def log_prob(self, z: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``log p(y_k | z_k)``, shape ``(m,)``."""
        return self.derivatives(z, y)[0]

    def information(self, z: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The curvature ``(m,) >= 0`` used for the posterior covariance at the mode; the
        negative second derivative ``w`` unless a likelihood says otherwise."""
        return self.derivatives(z, y)[2]


class PreferenceLikelihood(Likelihood):
    """The paper's logistic preference model with ``z = f(first) - f(second)``.

    ``P(first preferred) = q(z) = eps + (1 - 2 eps) sigmoid(z / c_p)``; ``eps = 0`` is the
    paper's model, ``eps > 0`` allows for answers that are wrong whatever the utilities
    (a lapse rate: a person who is "correct with probability 0.9" has ``eps = 0.1``), so
    that one wrong answer cannot outweigh many right ones.

    Targets ``y``: ``+1`` first preferred, ``-1`` second preferred, ``0`` no preference. A
    tie is taken as half a win for each side, ``log p = (log q + log(1 - q)) / 2``:
    evidence that the two utilities are close, peaked at ``z = 0`` (soft-label cross
    entropy with target probability 1/2).

    With ``eps = 0`` the log-likelihood is concave and ``w`` is its exact negative second
    derivative ``sigmoid(u) sigmoid(-u) / c_p^2``. With ``eps > 0`` it is not concave far on
    the wrong side (where an answer is best explained as a lapse): ``w`` is then the exact
    negative second derivative clipped at 0 (Newton's method stays an ascent method and
    converges fast), and the posterior covariance uses the Fisher information
    ``q'^2 / (q (1 - q)) > 0`` (:meth:`information`), which equals the exact curvature at
    ``eps = 0``.

    Args:
        noise: ``c_p > 0``, the latent-utility difference at which a person is right with
            probability ``sigmoid(1) = 0.73`` (when ``eps = 0``).
        lapse: ``eps`` in ``[0, 0.5)``.
    """

    def __init__(self, noise: float = 0.1, lapse: float = 0.0):
        self.noise = values.positive("Preference noise c_p", noise)
        self.lapse = values.real("Preference lapse", lapse, low=0.0, high=0.5, high_open=True)

    def derivatives(self, z, y):
        logp, g, curvature = self.exact_derivatives(z, y)
        return logp, g, np.maximum(curvature, 0.0)

    def exact_derivatives(self, z, y):
        u = np.asarray(z, dtype=float) / self.noise
        p = (1.0 + np.asarray(y, dtype=float)) / 2.0  # target probability of "first wins"
        c = self.noise
        if self.lapse == 0.0:
            logp = p * log_expit(u) + (1.0 - p) * log_expit(-u)
            s = expit(u)
            return logp, (p - s) / c, s * (1.0 - s) / c**2
        eps = self.lapse
        log_q = np.logaddexp(np.log(eps), np.log1p(-2.0 * eps) + log_expit(u))
        log_1q = np.logaddexp(np.log(eps), np.log1p(-2.0 * eps) + log_expit(-u))
        logp = p * log_q + (1.0 - p) * log_1q
        log_dq = np.log1p(-2.0 * eps) + log_expit(u) + log_expit(-u) - np.log(c)  # log q'(z)
        r_q = np.exp(log_dq - log_q)  # q' / q
        r_1q = np.exp(log_dq - log_1q)  # q' / (1 - q)
        g = p * r_q - (1.0 - p) * r_1q
        # q'' / q' = (1 - 2 sigmoid(u)) / c, so
        # d2 log p / dz2 = g (1 - 2 sigmoid(u)) / c - p r_q^2 - (1 - p) r_1q^2.
        curvature = g * (1.0 - 2.0 * expit(u)) / c - p * r_q**2 - (1.0 - p) * r_1q**2
        return logp, g, -curvature

    def information(self, z, y):
        """Fisher information ``q'^2 / (q (1 - q))`` of one answer, ``(m,)``."""
        if self.lapse == 0.0:
            return self.derivatives(z, y)[2]
        u = np.asarray(z, dtype=float) / self.noise
        eps = self.lapse
        log_q = np.logaddexp(np.log(eps), np.log1p(-2.0 * eps) + log_expit(u))
        log_1q = np.logaddexp(np.log(eps), np.log1p(-2.0 * eps) + log_expit(-u))
        log_dq = np.log1p(-2.0 * eps) + log_expit(u) + log_expit(-u) - np.log(self.noise)
        return np.exp(2.0 * log_dq - log_q - log_1q)

    def __repr__(self) -> str:
        lapse = f", lapse={self.lapse:g}" if self.lapse else ""
        return f"PreferenceLikelihood(noise={self.noise:g}{lapse})"


def choice_pairs(k: int) -> list[tuple[int, int]]:
    """The design rows of one ``k``-way choice: every pair ``(i, l)``, ``i < l``, of the
    positions shown, in :func:`itertools.combinations` order (``(0, 1) .. (0, k-1)``
    first), ``k (k - 1) / 2`` of them; the row of ``(i, l)`` is ``e_i - e_l``."""
    return list(itertools.combinations(range(int(k)), 2))


class ChoiceLikelihood(Likelihood):
    """The best of ``k`` actions shown together, under the multinomial logit model
    (Luce's choice axiom; top-1 Plackett-Luce)::

        P(position j picked) = p_j = exp(f_j / c_p) / sum_i exp(f_i / c_p),

    the same ``c_p`` as :class:`PreferenceLikelihood`, which it equals for ``k = 2``
    (``p_0 = sigmoid((f_0 - f_1) / c_p)``). It is what a person does who adds Gumbel
    noise of scale ``c_p`` to each utility and picks the largest (the synthetic operator,
    :mod:`gains_gym.operators.synthetic`). "No preference" is the soft target ``1/k`` on
    every position, ``log p = sum_i log p_i / k`` (half a win each for ``k = 2``, as a
    pairwise tie).

    **Rows.** One choice spans the ``k (k - 1) / 2`` consecutive design rows of
    :func:`choice_pairs` (``z_(i,l) = f_i - f_l``), so the exact Hessian fits the
    framework's ``W = A' diag(w) A`` with no approximation:
    ``diag(p) - p p' = sum_(i<l) p_i p_l (e_i - e_l)(e_i - e_l)'``, i.e. ``w_(i,l) =
    p_i p_l / c_p^2``; and the gradient ``(t - p) / c_p`` (``t``: the target) is ``A' g``
    with ``g_(i,l) = (t_i p_l - t_l p_i) / c_p``. The group's ``log p`` is spread evenly
    over its rows (only its sum counts). The log-likelihood is concave; no lapse.

    Targets ``y``: the picked position ``j`` (``0 .. k-1``) on every row of its choice, or
    ``-1`` for no preference.

    Args:
        noise: ``c_p > 0`` (latent units).
        k: the number of actions shown in each choice (``>= 2``).
    """

    grouped = True

    def __init__(self, noise: float, k: int):
        noise = values.positive("Choice noise c_p", noise)
        if isinstance(k, bool) or int(k) != k or k < 2:
            raise InvalidConfiguration(f"A choice shows k >= 2 actions, got k={k!r}.")
        self.noise = float(noise)
        self.k = int(k)
        pairs = np.array(choice_pairs(self.k))
        self._first, self._second = pairs[:, 0], pairs[:, 1]

    def _groups(self, z: np.ndarray, y: np.ndarray):
        """Choice probabilities ``p (G, k)`` and targets ``t (G, k)`` of the ``G`` groups."""
        rows = len(self._first)
        z = np.asarray(z, dtype=float).reshape(-1, rows)
        picked = np.asarray(y, dtype=float).reshape(-1, rows)[:, 0].astype(np.int64)
        u = np.zeros((z.shape[0], self.k))
        u[:, 1:] = -z[:, : self.k - 1] / self.noise  # (f_l - f_0) / c_p from rows (0, l)
        logp = u - logsumexp(u, axis=1, keepdims=True)
        t = np.full_like(u, 1.0 / self.k)
        chosen = picked >= 0
        t[chosen] = 0.0
        t[np.flatnonzero(chosen), picked[chosen]] = 1.0
        return logp, t

    def derivatives(self, z, y):
        logp, t = self._groups(z, y)
        p = np.exp(logp)
        rows = len(self._first)
        i, l = self._first, self._second
        group_logp = np.sum(t * logp, axis=1)
        g = (t[:, i] * p[:, l] - t[:, l] * p[:, i]) / self.noise
        w = p[:, i] * p[:, l] / self.noise**2
        return np.repeat(group_logp / rows, rows), g.reshape(-1), w.reshape(-1)

    def __repr__(self) -> str:
        return f"ChoiceLikelihood(noise={self.noise:g}, k={self.k})"


def default_thresholds(n_levels: int, low: float = -1.0, high: float = 1.0) -> np.ndarray:
    """``n_levels - 1`` evenly spaced thresholds from ``low`` to ``high`` (latent units).

    For the paper's 3 categories this gives ``(-1, 1)``: a "neutral" action's latent utility
    lies within one prior standard deviation of the prior mean.
    """
    if n_levels < 2:
        raise InvalidConfiguration(f"n_levels must be >= 2, got {n_levels}.")
    if n_levels == 2:
        return np.array([(low + high) / 2.0])
    return np.linspace(low, high, n_levels - 1)


class OrdinalLikelihood(Likelihood):
    """The paper's ordinal model with ``z = f(a)`` and label ``r in 1..R``:

    ``pi_r(f) = sigmoid((b_r - f) / c_o) - sigmoid((b_{r-1} - f) / c_o)``
    with ``b_0 = -inf``, ``b_R = +inf``, and ``P(r | f) = (1 - eps) pi_r(f) + eps / R``: with
    the lapse rate ``eps > 0`` a label may also be given at random, so that a wrong label
    ("neutral" for a very bad action) cannot pin the utility of its action. ``eps = 0``
    (the paper's model) is log-concave; with ``eps > 0`` Newton uses the curvature clipped
    at 0 and the covariance the Fisher information of the categorical answer
    (:meth:`information`), as for :class:`PreferenceLikelihood`.

    With ``confusion="adjacent"`` a lapse moves the label to a neighbouring category
    instead (a person who hesitates between "neutral" and "very good"): with the true
    category ``c``, ``P(r | c) = 1 - eps`` for ``r = c`` and ``eps`` shared by the
    neighbours of ``c``, so that ``P(r | f) = sum_c P(r | c) pi_c(f)``. A "very good" label
    then still says the action is not "very bad".

    Args:
        thresholds: ``(R - 1,)`` increasing finite thresholds ``b_1 .. b_{R-1}`` (latent units).
        noise: ``c_o > 0``, the spread of the category boundaries.
        lapse: ``eps`` in ``[0, 1)``.
        confusion: ``"uniform"`` (a lapse is a label at random) or ``"adjacent"``.
    """

    CONFUSIONS = ("uniform", "adjacent")

    def __init__(
        self,
        thresholds: Sequence[float] | np.ndarray,
        noise: float = 0.1,
        lapse: float = 0.0,
        confusion: str = "uniform",
    ):
        b = values.reals("Ordinal thresholds", thresholds).reshape(-1)
        if np.any(np.diff(b) <= 0):
            raise InvalidConfiguration(
                f"Ordinal thresholds must be finite and strictly increasing, got {thresholds!r}."
            )
        self.noise = values.positive("Ordinal noise c_o", noise)
        self.lapse = values.real("Ordinal lapse", lapse, low=0.0, high=1.0, high_open=True)
        if not isinstance(confusion, str) or confusion not in self.CONFUSIONS:
            raise UnknownName("ordinal confusion", str(confusion), self.CONFUSIONS)
        self.thresholds = b
        self.confusion = confusion
        self._edges = np.concatenate([[-np.inf], b, [np.inf]])
        R = b.size + 1
        T = (1.0 - self.lapse) * np.eye(R)  # T[r, c] = P(label r | true category c)
        for c in range(R):
            neighbours = [k for k in (c - 1, c + 1) if 0 <= k < R]
            for k in neighbours:
                T[k, c] += self.lapse / len(neighbours)
        with np.errstate(divide="ignore"):
            self._log_confusion = np.log(T)

    @property
    def n_levels(self) -> int:
        return int(self.thresholds.size + 1)

    def _model(self, f: np.ndarray, r: np.ndarray):
        """``log pi_r``, ``pi_r' / pi_r`` and ``pi_r'' / pi_r`` of the paper's model."""
        if np.any(r < 1) or np.any(r > self.n_levels):
            raise InvalidConfiguration(
                f"Ordinal levels must lie in 1..{self.n_levels} for thresholds "
                f"{self.thresholds.tolist()}, got {sorted(set(r.tolist()))}."
            )
        c = self.noise
        with np.errstate(invalid="ignore"):
            z_hi = (self._edges[r] - f) / c
            z_lo = (self._edges[r - 1] - f) / c
        log_pi = log_sigmoid_diff(z_hi, z_lo)

        def ratio(zk: np.ndarray) -> np.ndarray:
            # sigmoid'(zk) / pi, computed in log space.
            with np.errstate(invalid="ignore"):
                log_dens = log_expit(zk) + log_expit(-zk)
            return np.where(np.isinf(zk), 0.0, np.exp(log_dens - log_pi))

        q_hi, q_lo = ratio(z_hi), ratio(z_lo)
        t_hi = np.where(np.isinf(z_hi), 0.0, 1.0 - 2.0 * expit(z_hi))
        t_lo = np.where(np.isinf(z_lo), 0.0, 1.0 - 2.0 * expit(z_lo))
        return log_pi, -(q_hi - q_lo) / c, (q_hi * t_hi - q_lo * t_lo) / c**2

    def _mixture(self, f: np.ndarray, r: np.ndarray):
        """``log p``, ``g``, ``d2 log p / df2`` of the lapse mixture."""
        if self.lapse > 0.0 and self.confusion == "adjacent":
            return self._confused(f, r)
        log_pi, d1, d2 = self._model(f, r)
        if self.lapse == 0.0:
            return log_pi, d1, d2 - d1**2
        eps = self.lapse
        log_p = np.logaddexp(np.log1p(-eps) + log_pi, np.log(eps / self.n_levels))
        rho = np.exp(np.log1p(-eps) + log_pi - log_p)  # share of the model in p
        g = rho * d1
        return log_p, g, rho * d2 - g**2

    def _categories(self, f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``log pi_c``, ``pi_c' / pi_c`` and ``pi_c'' / pi_c`` of every category, ``(R, m)``."""
        rows = [self._model(f, np.full(f.shape, c)) for c in range(1, self.n_levels + 1)]
        return tuple(np.stack([row[k] for row in rows]) for k in range(3))

    def _confused(self, f: np.ndarray, r: np.ndarray, categories=None):
        """``log p``, ``g``, ``d2 log p / df2`` of ``P(r | f) = sum_c T[r, c] pi_c(f)``
        (``categories``: :meth:`_categories` of ``f``, if already computed)."""
        if np.any(r < 1) or np.any(r > self.n_levels):
            self._model(f, r)  # raises with the valid levels
        log_pi, d1, d2 = self._categories(f) if categories is None else categories
        log_terms = self._log_confusion[r - 1].T + log_pi  # (R, m)
        log_p = np.logaddexp.reduce(log_terms, axis=0)
        weight = np.exp(log_terms - log_p)  # each category's share of p
        g = np.sum(weight * d1, axis=0)  # p' / p
        return log_p, g, np.sum(weight * d2, axis=0) - g**2  # p'' / p - (p' / p)^2

    def derivatives(self, z, y):
        logp, g, curvature = self.exact_derivatives(z, y)
        return logp, g, np.maximum(curvature, 0.0)

    def exact_derivatives(self, z, y):
        f = np.asarray(z, dtype=float)
        logp, g, second = self._mixture(f, np.asarray(y, dtype=np.int64))
        return logp, g, -second

    def information(self, z, y):
        """``w`` for ``eps = 0``; otherwise the Fisher information
        ``sum_r (dP(r | f) / df)^2 / P(r | f)`` of the categorical answer, ``(m,)``."""
        if self.lapse == 0.0:
            return self.derivatives(z, y)[2]
        f = np.asarray(z, dtype=float)
        total = np.zeros_like(f)
        adjacent = self.confusion == "adjacent"
        categories = self._categories(f) if adjacent else None
        for level in range(1, self.n_levels + 1):
            r = np.full(f.shape, level)
            if adjacent:
                log_p, g, _ = self._confused(f, r, categories)
            else:
                log_p, g, _ = self._mixture(f, r)
            total += g**2 * np.exp(log_p)  # (dp/df)^2 / p = g^2 p
        return total

    def __repr__(self) -> str:
        lapse = f", lapse={self.lapse:g}" if self.lapse else ""
        if self.lapse and self.confusion != "uniform":
            lapse += f", confusion={self.confusion!r}"
        return (
            f"OrdinalLikelihood(thresholds={self.thresholds.tolist()}, noise={self.noise:g}{lapse})"
        )


class GaussianLikelihood(Likelihood):
    """Measured scores ``y = f(a) + N(0, noise_variance)`` (GP regression; the Laplace
    approximation is then exact and converges in one Newton step).

    Args:
        noise_variance: variance of the measurement noise, latent units squared.
    """

    def __init__(self, noise_variance: float = 1e-2):
        noise_variance = values.positive("noise_variance", noise_variance)
        self.noise_variance = float(noise_variance)

    def derivatives(self, z, y):
        resid = np.asarray(y, dtype=float) - np.asarray(z, dtype=float)
        s2 = self.noise_variance
        logp = -0.5 * resid**2 / s2 - 0.5 * np.log(2.0 * np.pi * s2)
        return logp, resid / s2, np.full(resid.shape, 1.0 / s2)

    def __repr__(self) -> str:
        return f"GaussianLikelihood(noise_variance={self.noise_variance:g})"
