"""AMBER's outputs ``y = y_a - y_d(tau, alpha)`` and their Lie derivatives.

``y_a`` are the four actuated joints ``[stance knee, stance hip, swing hip, swing knee]``,
``y_d`` the gait's Bézier curves at the phase ``tau = (x_hip - x_foot - p_min) / (p_max -
p_min)`` (extrapolated over :data:`robots.amber.gait.PHASE_RANGE`, held beyond). With the
stance-constrained dynamics ``qdd = a(x) + N B u`` (:mod:`robots.amber.dynamics`),

    ydd = L_f^2 y + L_g L_f y u,
    L_f^2 y = J_y a - y_d' Jdot_tau v - y_d'' taudot^2,   L_g L_f y = J_y N B,

with ``J_y = S - y_d' J_tau`` (4, 7), ``S`` the joint selection and ``J_tau`` the phase
Jacobian (7,).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from gains_core.errors import InvalidConfiguration
from robots.amber.coordinates import actuated_indices
from robots.amber.dynamics import AmberDynamics, terms_views
from robots.amber.gait import PHASE_RANGE, Gait
from robots.amber.model import QPOS_X
from robots.control.bezier import BezierPolynomial

__all__ = ["AmberOutputs", "OutputState", "BezierPolynomial"]


@dataclass(slots=True)
class OutputState:
    """Outputs and Lie derivatives at one state.

    Attributes:
        tau: phase (unclamped); tau_dot: its rate [1/s].
        y, dy: output error and rate (4,) [rad, rad/s].
        lf2y: (4,); lglfy: (4, 4) (columns: the outputs' joints).
        y_d: desired outputs (4,) [rad].
    """

    tau: float
    tau_dot: float
    y: np.ndarray
    dy: np.ndarray
    lf2y: np.ndarray
    lglfy: np.ndarray
    y_d: np.ndarray


class AmberOutputs:
    """Evaluates :class:`OutputState` from ``(qpos, qvel)`` and the stance leg.

    Args:
        gait: the HZD gait (``alpha``, ``p_min``, ``p_max``).
        dynamics: the Pinocchio model (shared with whoever else needs it).

    Attributes:
        rows: ``[y; dy; lf2y; y_d]`` (4, p) of the last :meth:`from_terms`, written in
            place.
        lglfy: ``L_g L_f y`` (p, p) of the last :meth:`from_terms`, written in place.
    """

    def __init__(self, gait: Gait, dynamics: AmberDynamics):
        self.gait = gait
        self.dynamics = dynamics
        self.curve = BezierPolynomial(gait.alpha)
        self.dp = gait.p_max - gait.p_min
        lo, hi = PHASE_RANGE
        # the phase map's constants as the kernel reads them: p_min, 1 / (p_max - p_min),
        # and the phase range over which the curves extrapolate
        self._phase = np.array([float(gait.p_min), 1.0 / self.dp, lo, hi])
        # per stance, the outputs' joints, then the drift's column of [N | drift] (7): the
        # columns of [N | drift] the outputs read
        self._columns = tuple(np.r_[actuated_indices(st), 7] for st in (0, 1))
        p = self.curve.p
        self._buffer = np.zeros(4 * p + p * p)
        self.rows = self._buffer[: 4 * p].reshape(4, p)
        self.lglfy = self._buffer[4 * p :].reshape(p, p)
        y, dy, lf2y, y_d = self.rows
        #: the state of the last :meth:`from_terms` (its arrays are :attr:`rows`, :attr:`lglfy`)
        self.state = OutputState(0.0, 0.0, y, dy, lf2y, self.lglfy, y_d)
        #: per stance, the arguments of :func:`_outputs` after the dynamics terms
        self.kernel_arguments = tuple(
            (self._columns[st], self._phase, self.curve.coefficients, self._buffer) for st in (0, 1)
        )

    def evaluate(self, q: np.ndarray, v: np.ndarray, stance: int) -> OutputState:
        """The outputs at ``(q, v)`` as a new :class:`OutputState` (its own arrays)."""
        t = self.dynamics.compute(q, v, stance)
        s = self.from_terms(q, v, stance, t)
        return OutputState(
            s.tau, s.tau_dot, s.y.copy(), s.dy.copy(), s.lf2y.copy(), s.lglfy.copy(),
            s.y_d.copy(),
        )  # fmt: skip

    def from_terms(self, q, v, stance, t) -> OutputState:
        """Outputs from already computed :class:`ConstrainedDynamics` terms ``t`` (one
        compiled kernel, :func:`_outputs`, writing :attr:`rows` and :attr:`lglfy`).

        The returned state is reused (its arrays rewritten) by the next call."""
        if q.shape != (7,) or v.shape != (7,) or stance not in (0, 1):
            raise InvalidConfiguration(
                f"AMBER outputs need qpos, qvel (7,) and stance 0 or 1; got {q.shape}, "
                f"{v.shape}, {stance!r}."
            )
        state = self.state
        state.tau, state.tau_dot = _outputs(q, v, t.buffer, *self.kernel_arguments[stance])
        return state


@numba.njit(cache=True)
def _outputs(q, v, terms, columns, phase, coeffs, out):  # pragma: no cover - compiled
    """``(tau, tau_dot)``; writes ``out = [rows (4, p) = [y; dy; lf2y; y_d], lglfy (p, p)]``
    (flat) of :class:`OutputState`.

    ``terms``: the buffer of the stance-constrained dynamics
    (:func:`robots.amber.dynamics.terms_views`: the stance foot's ``(x, z)`` Jacobian,
    position and ``Jdot v``, ``[N | drift]``); ``columns`` (p + 1,): the outputs' joints,
    then the drift's column of ``[N | drift]``; ``phase``: ``(p_min, 1 / (p_max - p_min),
    lo, hi)``; ``coeffs`` (3p, M+1): the gait's stacked monomial coefficients
    (:class:`~robots.control.bezier.BezierPolynomial`)."""
    n = q.shape[0]
    p = columns.shape[0] - 1
    _, J, Jdv, foot, _, block = terms_views(terms, n)
    rows = out[: 4 * p].reshape((4, p))
    lglfy = out[4 * p :].reshape((p, p))
    idx = columns[:p]
    cols = columns
    p_min, inv_dp, lo, hi = phase[0], phase[1], phase[2], phase[3]
    j_tau = np.empty(n)  # the phase Jacobian
    for i in range(n):
        j_tau[i] = ((1.0 if i == QPOS_X else 0.0) - J[0, i]) * inv_dp
    tau = (q[QPOS_X] - foot[0] - p_min) * inv_dp
    tau_dot = 0.0
    for i in range(n):
        tau_dot += j_tau[i] * v[i]
    jdv_tau = -Jdv[0] * inv_dp
    inside = lo <= tau <= hi
    s = min(max(tau, lo), hi)
    stacked = np.zeros(3 * p)  # [y_d, y_d', y_d'']
    powers = np.empty(coeffs.shape[1])
    x = 1.0
    for k in range(coeffs.shape[1]):
        powers[k] = x
        x *= s
    for r in range(3 * p if inside else p):
        acc = 0.0
        for k in range(coeffs.shape[1]):
            acc += coeffs[r, k] * powers[k]
        stacked[r] = acc
    m = cols.shape[0]
    for i in range(p):
        yd, dyd, ddyd = stacked[i], stacked[p + i], stacked[2 * p + i]
        rows[3, i] = yd
        rows[0, i] = q[idx[i]] - yd
        rows[1, i] = v[idx[i]] - dyd * tau_dot
        # [L_g L_f y | J_y a] = J_y [N B | a] with J_y = S - y_d' J_tau
        for c in range(m):
            col = cols[c]
            acc = block[idx[i], col]
            for j in range(n):
                acc -= dyd * j_tau[j] * block[j, col]
            if c < p:
                lglfy[i, c] = acc
            else:
                rows[2, i] = acc - dyd * jdv_tau - ddyd * (tau_dot * tau_dot)
    return tau, tau_dot
