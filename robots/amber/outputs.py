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
from robots.amber.dynamics import AmberDynamics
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
    """

    def __init__(self, gait: Gait, dynamics: AmberDynamics):
        self.gait = gait
        self.dynamics = dynamics
        self.curve = BezierPolynomial(gait.alpha)
        self.dp = gait.p_max - gait.p_min
        self._inv_dp = 1.0 / self.dp
        self._p_min = float(gait.p_min)
        self._idx = (actuated_indices(0), actuated_indices(1))
        # Columns of [N | drift] read per stance: the outputs' joints, then the drift.
        self._cols = tuple(np.r_[idx, 7] for idx in self._idx)

    def evaluate(self, q: np.ndarray, v: np.ndarray, stance: int) -> OutputState:
        t = self.dynamics.compute(q, v, stance)
        return self.from_terms(q, v, stance, t)

    def from_terms(self, q, v, stance, t) -> OutputState:
        """Outputs from already computed :class:`ConstrainedDynamics` terms ``t`` (one
        compiled kernel, :func:`_outputs`)."""
        if q.shape != (7,) or v.shape != (7,) or stance not in (0, 1):
            raise InvalidConfiguration(
                f"AMBER outputs need qpos, qvel (7,) and stance 0 or 1; got {q.shape}, "
                f"{v.shape}, {stance!r}."
            )
        lo, hi = PHASE_RANGE
        tau, tau_dot, y, dy, lf2y, lglfy, yd = _outputs(
            q, v, self._idx[stance], t.J[0], t.foot[0], t.Jdv[0], t.block, self._cols[stance],
            self._p_min, self._inv_dp, lo, hi, self.curve.coefficients, self.curve.p,
        )  # fmt: skip
        return OutputState(tau, tau_dot, y, dy, lf2y, lglfy, yd)


@numba.njit(cache=True)
def _outputs(
    q, v, idx, j_foot_x, foot_x, jdv_foot_x, block, cols, p_min, inv_dp, lo, hi, coeffs, p
):  # pragma: no cover - compiled
    """``(tau, tau_dot, y, dy, lf2y, lglfy, y_d)`` of :class:`OutputState` (new arrays).

    ``j_foot_x`` (7,), ``jdv_foot_x``: the stance foot's horizontal Jacobian row and
    ``Jdot v``; ``block = [N | drift]`` (7, 8) with ``cols`` its columns of the outputs'
    joints and the drift; ``coeffs`` (3p, M+1): the gait's stacked monomial coefficients
    (:class:`~robots.control.bezier.BezierPolynomial`)."""
    n = q.shape[0]
    j_tau = np.empty(n)  # the phase Jacobian
    for i in range(n):
        j_tau[i] = ((1.0 if i == QPOS_X else 0.0) - j_foot_x[i]) * inv_dp
    tau = (q[QPOS_X] - foot_x - p_min) * inv_dp
    tau_dot = 0.0
    for i in range(n):
        tau_dot += j_tau[i] * v[i]
    jdv_tau = -jdv_foot_x * inv_dp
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
    yd = stacked[:p].copy()
    dyd = stacked[p : 2 * p]
    ddyd = stacked[2 * p :]
    y = np.empty(p)
    dy = np.empty(p)
    lf2y = np.empty(p)
    lglfy = np.empty((p, p))
    m = cols.shape[0]
    for i in range(p):
        y[i] = q[idx[i]] - yd[i]
        dy[i] = v[idx[i]] - dyd[i] * tau_dot
        # [L_g L_f y | J_y a] = J_y [N B | a] with J_y = S - y_d' J_tau
        for c in range(m):
            col = cols[c]
            acc = block[idx[i], col]
            for j in range(n):
                acc -= dyd[i] * j_tau[j] * block[j, col]
            if c < p:
                lglfy[i, c] = acc
            else:
                lf2y[i] = acc - dyd[i] * jdv_tau - ddyd[i] * (tau_dot * tau_dot)
    return tau, tau_dot, y, dy, lf2y, lglfy, yd
