"""The ID-CLF-QP+ (inverse-dynamics CLF-QP with incentivized convergence), as a QP value.

Decision variables ``X = [qdd (n), u (m), lambda (h)]``. Hard constraints: the dynamics
``M qdd + H = B u + J_h' lambda``, torque bounds ``u_min <= u <= u_max`` and linear
contact inequalities ``G_lambda lambda <= 0`` (a friction pyramid). Cost (all terms
weighted, all soft)::

    w_hol |J_h qdd + Jdot_h v|^2              holonomic constraints
  + w_out |J_y qdd + Jdot_y v - ydd_d|^2        output tracking (feedback-linearizing term)
  + w_vdot Vdot(eta, qdd)                       RES-CLF decrease, linear in qdd
  + w_qdd |qdd - qdd*|^2 + w_u |u - u*|^2 + w_lambda |lambda - lambda*|^2

with ``Vdot = 2 eta' P_eps (F eta + G (J_y qdd + Jdot_y v - ydd_d))``, ``eta = [y, ydot]``
the output errors. :func:`build_id_clf_qp` returns a :class:`qpsolvers.Problem` and the
data to read its solution; :func:`robots.control.qp.solve` solves it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import qpsolvers

from robots.control.clf import ResClf

__all__ = ["IdClfQpWeights", "IdClfQpInput", "IdClfQp", "build_id_clf_qp", "split_solution"]


@dataclass(frozen=True)
class IdClfQpWeights:
    """Cost weights of the ID-CLF-QP+ (see the module docstring)."""

    holonomic: float = 1.0
    output: float = 1.4
    vdot: float = 1.4
    qdd: float = 1e-3
    u: float = 1e-2
    lam: float = 1e-4


@dataclass
class IdClfQpInput:
    """Everything one tick of the controller hands to the QP.

    Attributes:
        M: mass matrix ``(n, n)``; H: bias ``(n,)`` (Coriolis, gravity, springs, damping).
        B: actuation ``(n, m)``.
        J_h: holonomic Jacobian ``(h, n)``; Jdot_h_v: ``Jdot_h v`` ``(h,)``.
        J_y: output Jacobian ``(p, n)``; Jdot_y_v: ``(p,)``; ydd_d: desired output
            acceleration ``(p,)``; eta: output error ``[y, ydot]`` ``(2p,)``.
        u_min, u_max: torque bounds ``(m,)``.
        G_lam: contact inequalities on lambda, ``G_lam lambda <= 0``, ``(k, h)``.
        qdd_ref, u_ref, lam_ref: regularization targets ``(n,)``, ``(m,)``, ``(h,)``.
    """

    M: np.ndarray
    H: np.ndarray
    B: np.ndarray
    J_h: np.ndarray
    Jdot_h_v: np.ndarray
    J_y: np.ndarray
    Jdot_y_v: np.ndarray
    ydd_d: np.ndarray
    eta: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray
    G_lam: np.ndarray
    qdd_ref: np.ndarray
    u_ref: np.ndarray
    lam_ref: np.ndarray


@dataclass
class IdClfQp:
    """A built ID-CLF-QP+: the QP and what is needed to read its solution.

    Attributes:
        problem: the QP (cost ``1/2 x'Px + q'x``).
        n, m, h: sizes of ``qdd``, ``u``, ``lambda``.
        V: CLF value at this tick.
        vdot_row, vdot_const: ``Vdot = vdot_row @ x + vdot_const``.
    """

    problem: qpsolvers.Problem
    n: int
    m: int
    h: int
    V: float
    vdot_row: np.ndarray
    vdot_const: float

    def vdot(self, x: np.ndarray) -> float:
        """``Vdot`` the QP plans at solution ``x``."""
        return float(self.vdot_row @ x + self.vdot_const)


def build_id_clf_qp(
    inp: IdClfQpInput, clf: ResClf, w: IdClfQpWeights, P_eps: np.ndarray | None = None
) -> IdClfQp:
    """Assemble the ID-CLF-QP+ for one tick (see the module docstring).

    ``P_eps`` may pass ``clf.P_eps`` computed once (it is constant for fixed gains).
    """
    n = inp.M.shape[0]
    m = inp.B.shape[1]
    h = inp.J_h.shape[0]
    p = inp.J_y.shape[0]
    nx = n + m + h
    sq, su, sl = slice(0, n), slice(n, n + m), slice(n + m, nx)
    P = np.zeros((nx, nx))
    q = np.zeros(nx)
    # holonomic: w |J_h qdd + Jdot_h v|^2
    P[sq, sq] += 2 * w.holonomic * inp.J_h.T @ inp.J_h
    q[sq] += 2 * w.holonomic * inp.J_h.T @ inp.Jdot_h_v
    # outputs: w |J_y qdd + c|^2 with c = Jdot_y v - ydd_d
    c = inp.Jdot_y_v - inp.ydd_d
    P[sq, sq] += 2 * w.output * inp.J_y.T @ inp.J_y
    q[sq] += 2 * w.output * inp.J_y.T @ c
    # Vdot = 2 eta' Pe (F eta + G e_dd), e_dd = J_y qdd + c
    Pe = clf.P_eps if P_eps is None else P_eps
    eta = inp.eta
    Pe_eta = Pe @ eta
    V = float(eta @ Pe_eta)
    vdot_row = np.zeros(nx)
    vdot_row[sq] = 2.0 * Pe_eta[p:] @ inp.J_y
    vdot_const = float(2.0 * Pe_eta[:p] @ eta[p:] + 2.0 * Pe_eta[p:] @ c)
    q += w.vdot * vdot_row
    # regularization
    diag = np.concatenate([np.full(n, w.qdd), np.full(m, w.u), np.full(h, w.lam)])
    P[np.diag_indices(nx)] += 2 * diag
    q -= 2 * diag * np.concatenate([inp.qdd_ref, inp.u_ref, inp.lam_ref])
    # dynamics: M qdd - B u - J_h' lambda = -H
    A = np.hstack([inp.M, -inp.B, -inp.J_h.T])
    b = -inp.H
    G = np.zeros((inp.G_lam.shape[0], nx))
    G[:, sl] = inp.G_lam
    lb = np.full(nx, -np.inf)
    ub = np.full(nx, np.inf)
    lb[su] = inp.u_min
    ub[su] = inp.u_max
    problem = qpsolvers.Problem(P=P, q=q, G=G, h=np.zeros(G.shape[0]), A=A, b=b, lb=lb, ub=ub)
    return IdClfQp(problem, n, m, h, V, vdot_row, vdot_const)


def split_solution(qp: IdClfQp, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x`` -> ``(qdd (n,), u (m,), lambda (h,))``."""
    return x[: qp.n], x[qp.n : qp.n + qp.m], x[qp.n + qp.m :]
