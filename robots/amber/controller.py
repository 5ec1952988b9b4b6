"""AMBER's CLF-QP+ controller with the paper's gain parameterization.

Gains ``a = [a1, ..., a6]`` (:func:`gains_core.spaces.amber_space`) give
``Q = diag(Q1, Q2)``, ``Q1 = diag(a1, a2, a2, a1)``, ``Q2 = diag(a3, a4, a4, a3)`` in the
output order (stance knee, stance hip, swing hip, swing knee), ``epsilon = a5`` and
``w_Vdot = a6``. The QP is :class:`robots.control.clf_qp.ClfQpPlus`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numba
import numpy as np

from gains_core.errors import InvalidConfiguration, InvalidGains
from robots.amber.coordinates import actuated_indices
from robots.amber.dynamics import NOT_PHYSICAL, AmberDynamics, _constrained_terms
from robots.amber.gait import Gait
from robots.amber.outputs import AmberOutputs, OutputState, _outputs
from robots.control.clf import ResClf
from robots.control.clf_qp import ClfQpPlus, _build
from robots.control.qp import DEFAULT_SOLVER

__all__ = ["AmberController", "ControlStep", "q_diagonal"]


def q_diagonal(gains: np.ndarray) -> np.ndarray:
    """``diag(Q)`` (8,) from the six AMBER gains."""
    a1, a2, a3, a4 = (float(g) for g in gains[:4])
    return np.array([a1, a2, a2, a1, a3, a4, a4, a3])


@dataclass(slots=True)
class ControlStep:
    """What one control tick produced.

    Attributes:
        u: torques in MuJoCo actuator order (left hip, left knee, right hip, right knee)
            [N m] (4,).
        outputs: the output state (y, dy, tau, Lie derivatives); its arrays are the
            controller's, rewritten by the next tick.
        V, Vdot: CLF value and the planned ``Vdot``.
        found: whether the QP solved (False: last torque, clipped).
        dynamics_time, qp_time: seconds in the dynamics/outputs and in the QP (build + solve).
        solve_time: seconds of ``qp_time`` in the solver call (with the interior shortcut,
            the interior check's when it holds).
    """

    u: np.ndarray
    outputs: OutputState
    V: float
    Vdot: float
    found: bool
    dynamics_time: float
    qp_time: float
    solve_time: float


class AmberController:
    """CLF-QP+ on the four joint outputs of AMBER-3M.

    Args:
        gait: the HZD gait to track.
        gains: the six gains (physical values, validated by the caller's GainSpace).
        torque_limit: symmetric torque bound [N m].
        dynamics: Pinocchio model (a new one when None).
        solver: ``qpsolvers`` solver.
        interior_shortcut: skip the solver when the unconstrained minimizer is within the
            bounds (exact; see :class:`robots.control.clf_qp.ClfQpPlus`).
    """

    def __init__(
        self,
        gait: Gait,
        gains: np.ndarray,
        *,
        torque_limit: float = 22.0,
        dynamics: AmberDynamics | None = None,
        solver: str = DEFAULT_SOLVER,
        interior_shortcut: bool = False,
    ):
        gains = np.asarray(gains, dtype=float)
        if gains.shape != (6,) or not np.all(np.isfinite(gains)):
            raise InvalidGains(f"AMBER needs 6 finite gains, got {gains!r}.")
        self.gains = gains
        self.dynamics = dynamics or AmberDynamics()
        self.outputs = AmberOutputs(gait, self.dynamics)
        self.clf = ResClf.from_gains(q_diagonal(gains), float(gains[4]))
        lim = np.full(4, float(torque_limit))
        self.qp = ClfQpPlus(
            self.clf, float(gains[5]), -lim, lim, solver, interior_shortcut=interior_shortcut
        )
        # Output order -> MuJoCo actuator order, per stance leg: u_act = u_out[perm].
        self._perm = tuple(np.argsort(actuated_indices(st) - 3) for st in (0, 1))
        self._last = np.zeros(4)  # last torque in output order
        # per stance, the arguments of _tick_terms after (q, v): the dynamics', the
        # outputs' and the QP's kernels' arrays, kept for the controller's life
        self._tick_arguments = tuple(
            self.dynamics.kernel_arguments[st]
            + self.outputs.kernel_arguments[st]
            + self.qp.kernel_arguments
            for st in (0, 1)
        )

    def reset(self) -> None:
        self._last[:] = 0.0

    def step(self, q: np.ndarray, v: np.ndarray, stance: int) -> ControlStep:
        """One tick: outputs from ``(q, v)`` (measured qpos/qvel, (7,)) and the QP torque.

        Pinocchio's pass, then one compiled call (:func:`_tick_terms`: the constrained
        dynamics, the outputs and the QP's build, the same kernels as
        :meth:`AmberDynamics.compute`, :meth:`AmberOutputs.from_terms` and
        :meth:`ClfQpPlus.build`), then the solver.

        Raises:
            numpy.linalg.LinAlgError: the dynamics are singular at ``(q, v)``.
        """
        if q.shape != (7,) or v.shape != (7,) or stance not in (0, 1):
            raise InvalidConfiguration(
                f"AMBER's controller needs qpos, qvel (7,) and stance 0 or 1; got {q.shape}, "
                f"{v.shape}, {stance!r}."
            )
        t0 = time.perf_counter()
        self.dynamics.kinematics(q, v)
        ok, tau, tau_dot = _tick_terms(q, v, *self._tick_arguments[stance])
        if not ok:
            raise np.linalg.LinAlgError(NOT_PHYSICAL)
        out = self.outputs.state
        out.tau, out.tau_dot = tau, tau_dot
        t1 = time.perf_counter()
        sol = self.qp.solve_built(self._last)
        t2 = time.perf_counter()
        self._last[:] = sol.u
        return ControlStep(
            sol.u.take(self._perm[stance]),
            out,
            sol.V,
            sol.Vdot,
            sol.found,
            t1 - t0,
            t2 - t1,
            sol.solve_time,
        )

    def swap_stance(self) -> None:
        """After a strike the legs swap roles: the last torque is relabeled to match."""
        self._last[:] = self._last[::-1]


@numba.njit(cache=True)
def _tick_terms(
    q,
    v,
    d_transposed,
    nle,
    joint_jacobians,
    rotation,
    translation,
    velocity,
    acceleration,
    constants,
    terms,
    columns,
    phase,
    coeffs,
    outputs,
    Pe,
    w_vdot,
    qp,
):  # pragma: no cover - compiled
    """One tick's arithmetic between Pinocchio and the solver: :func:`_constrained_terms`
    (into ``terms``), :func:`_outputs` (into ``outputs``) and :func:`_build` (into ``qp``)
    one after another on their arguments; returns ``(ok, tau, tau_dot)``, ``ok`` False
    where the dynamics are singular (nothing after them written)."""
    if not _constrained_terms(
        d_transposed, nle, joint_jacobians, rotation, translation, velocity, acceleration,
        constants, terms,
    ):  # fmt: skip
        return False, 0.0, 0.0
    tau, tau_dot = _outputs(q, v, terms, columns, phase, coeffs, outputs)
    p = columns.shape[0] - 1
    # eta = [y, dy], L_f^2 y and L_g L_f y: the outputs' rows 0, 1 and 2, then their matrix
    _build(outputs[: 2 * p], outputs[2 * p : 3 * p], outputs[4 * p :].reshape((p, p)), Pe,
           w_vdot, qp)  # fmt: skip
    return True, tau, tau_dot
