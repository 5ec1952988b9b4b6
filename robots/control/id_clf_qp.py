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
the output errors. :func:`build_id_clf_qp` returns the full QP as a
:class:`qpsolvers.Problem` and the data to read its solution; :func:`robots.control.qp.solve`
solves it.

The condensed QP (:class:`CondensedIdClfQp`, what the controller solves at each tick) has
the same optimum with fewer variables:

1. the dynamics equality gives ``qdd = M^-1 (B u + J_h' lambda - H)``, affine in
   ``z = [u, lambda]``: ``qdd`` leaves the QP and the equality with it;
2. inputs whose bounds coincide (Cassie's passive stance toe) are constants, not variables;
3. every term is a squared residual (the ``Vdot`` term completes the square with the
   output term: ``w_out |a + c|^2 + w_vdot 2 e'a = w_out |a + c + (w_vdot / w_out) e|^2
   + const`` with ``a = J_y qdd``, ``e`` the velocity half of ``P_eps eta``), so the cost
   is ``1/2 |E [1; z]|^2`` (the residuals weighted by ``sqrt(2 w)``, the regularization
   included) up to a constant: ``P`` and ``q`` are blocks of ``E'E``, one product;
4. multipliers that no inequality involves (held springs, rod closures) are minimized in
   closed form: with ``z = [a, b]``, ``b = -P_bb^-1 (P_ba a + c_b)`` and the QP over ``a``
   has the Schur complement ``P_aa - P_ab P_bb^-1 P_ba``;
5. the QP is solved for the step ``a - a_ref`` from the previous tick's solution
   ``a_ref`` (the same optimum): its linear term is then small, so that PIQP's relative
   stopping test yields the accuracy of the full QP on this ill-conditioned cost (the
   regularization weights span eight decades).

Cassie's 43 variables (41 without the swing springs held) and 22 equalities become 14
variables (9 torques, 5 foot wrench components) with the same 9 friction inequalities.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numba
import numpy as np
import qpsolvers

from gains_core.errors import InvalidConfiguration
from robots.control.cholesky import cholesky, cholesky_solve
from robots.control.clf import ResClf
from robots.control.qp import PiqpDense, QPResult

__all__ = [
    "IdClfQpWeights",
    "IdClfQpInput",
    "IdClfQp",
    "CondensedIdClfQp",
    "CondensedQp",
    "build_id_clf_qp",
    "split_solution",
]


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


@dataclass(slots=True)
class CondensedQp:
    """The condensed ID-CLF-QP+ of one tick (see the module docstring), as PIQP solves it.

    ``min 1/2 d'Pd + c'd`` s.t. ``G d <= G_rhs``, ``lb <= d <= ub`` over ``d = a - a_ref``.

    Attributes:
        P (na, na), c (na,), G (k, na), G_rhs (k,), lb, ub (na,): the QP, as views of the
            layout's buffers (overwritten by the next build with the same fixed inputs:
            copy them to keep them).
        n, m, h: sizes of ``qdd``, ``u``, ``lambda`` of the full QP (``x`` below).
        V: CLF value. vdot_const, vdot_row: ``Vdot = vdot_row @ qdd + vdot_const``.
    """

    P: np.ndarray
    c: np.ndarray
    G: np.ndarray
    G_rhs: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    n: int
    m: int
    h: int
    V: float
    vdot_row: np.ndarray
    vdot_const: float
    #: ``(x, Vdot at x)`` of the solution :meth:`CondensedIdClfQp.solve` returned (its
    #: recovery computes it), or None
    planned: tuple | None = None

    def vdot(self, x: np.ndarray) -> float:
        """``Vdot`` planned at the full solution ``x = [qdd, u, lambda]``."""
        planned = self.planned
        if planned is not None and planned[0] is x:
            return planned[1]
        return float(self.vdot_row.dot(x[: self.n]) + self.vdot_const)


#: The float arrays of a :class:`_Layout`, in its buffer's order (:func:`_layout_views`).
_FLOAT_PIECES = (
    "R", "B_fixed", "W", "E", "reg_neg", "ref1", "lb", "ub", "G_neg", "P", "c", "G_rhs", "S",
)  # fmt: skip
#: Its integer arrays, in its integer buffer's order after the header.
_INT_PIECES = ("lam_cols", "fixed", "z_idx", "u_free", "free_dof")


class _Layout:
    """Columns of one set of fixed inputs: ``[1 | a | b]``, the constant, then
    ``a = [u_free, lambda_bounded]`` (what PIQP solves for) and ``b = lambda_free`` (closed
    form).

    Its arrays are views of two buffers, ``floats`` and ``ints`` (the sizes and every
    array's offset in its header), which the compiled build takes whole
    (:func:`_layout_views`): ``P``, ``c``, ``G_rhs`` and ``S`` are the build's outputs,
    overwritten by the next build of this layout."""

    def __init__(self, qp: CondensedIdClfQp, fixed: tuple[int, ...]):
        n, m, h, p, w = qp.n, qp.m, qp.h, qp.p, qp.w
        fixed_idx = np.array(fixed, dtype=np.int64)
        u_free = np.array([i for i in range(m) if i not in fixed], dtype=np.int64)
        mf = u_free.size
        self.mf, self.na, self.nc = mf, mf + qp.bounded_lam.size, mf + h + 1
        na, nc = self.na, self.nc
        nb, k, nf = nc - na - 1, qp.G_lam.shape[0], fixed_idx.size
        self.reg_start = h + p + n
        shapes = {
            "R": (n, nc), "B_fixed": (n, nf), "W": (n + 1, nc), "E": (h + p + n + nc - 1, nc),
            "reg_neg": (nc - 1,), "ref1": (na + 1,), "lb": (na,), "ub": (na,),
            "G_neg": (k, na), "P": (na, na), "c": (na,), "G_rhs": (k,), "S": (nb, na + 1),
        }  # fmt: skip
        ints = {
            # the multipliers in the columns' order (a's, then b's)
            "lam_cols": np.r_[qp.bounded_lam, qp.free_lam],
            "fixed": fixed_idx,
            # [u, lambda] index of each column of z = [a, b] (the constant left out)
            "z_idx": np.r_[u_free, m + qp.bounded_lam, m + qp.free_lam],
            "u_free": u_free,
            # where each free input's column of B is a unit vector, its row (then M^-1 B
            # is a copy of M^-1's columns); -1 where B is not such a selection
            "free_dof": _selected_rows(qp.B[:, u_free]),
        }
        f_off = np.cumsum([0] + [int(np.prod(shapes[k_])) for k_ in _FLOAT_PIECES])
        i_off = np.cumsum([0] + [ints[k_].size for k_ in _INT_PIECES])
        header = [n, m, h, p, mf, na, nc, nb, k, self.reg_start, nf, *f_off, *i_off]
        assert len(header) == 31  # as _layout_views reads it
        self.floats = np.zeros(f_off[-1])
        self.ints = np.concatenate([np.array(header), *(ints[k_] for k_ in _INT_PIECES)])
        self.ints = self.ints.astype(np.int64)
        views = _layout_views(self.floats, self.ints)
        for name, view in zip(_FLOAT_PIECES + _INT_PIECES, views, strict=True):
            setattr(self, name, view)
        # R = [-H + B_fixed u_fixed | B_free | J_h' (a's, then b's)] (n, nc); W = M^-1 R
        self.R[:, 1 : 1 + mf] = qp.B[:, u_free]
        self.B_fixed[:] = qp.B[:, fixed_idx]
        self.W[0, 0] = 1.0  # [e_1'; W]: qdd = W[1:] [1; a; b]
        # E: rows sqrt(2 w) x [holonomic (h), outputs (p), qdd (n), regularization (nc - 1)]
        self.reg = np.sqrt(2.0 * np.r_[np.full(mf, w.u), np.full(h, w.lam)])
        self.E[self.reg_start :, 1:] = np.diag(self.reg)
        self.reg_neg[:] = -self.reg
        # inequalities on a (Fortran-ordered for PIQP); bounds on a (the multipliers'
        # are infinite)
        self.G = np.asfortranarray(np.hstack([np.zeros((k, mf)), qp.G_bounded]))
        self.G_neg[:] = -self.G
        self.lb[:] = -np.inf
        self.ub[:] = np.inf
        self.ref1[:] = 1.0  # [1, a_ref]
        # the compiled build's arguments after M_inv, per reference mode
        self.arguments = tuple(
            (qp.Pe, qp._scales, self.floats, self.ints, qp._x, mode, qp._vdot_row)
            for mode in range(3)
        )
        # the QP of the last build in these buffers (V and vdot_const set by each build)
        self.qp = CondensedQp(
            P=self.P, c=self.c, G=self.G, G_rhs=self.G_rhs, lb=self.lb, ub=self.ub, n=n, m=m,
            h=h, V=0.0, vdot_row=qp._vdot_row, vdot_const=0.0,
        )  # fmt: skip


def _selected_rows(B: np.ndarray) -> np.ndarray:
    """The row of the single 1 of each column of ``B`` (k,), or ``-1`` everywhere when
    some column is not a unit vector."""
    rows = np.argmax(B, axis=0)
    unit = np.array_equal(B, np.eye(B.shape[0])[:, rows]) if B.size else False
    return rows.astype(np.int64) if unit else np.full(B.shape[1], -1, dtype=np.int64)


@numba.njit(cache=True)
def _layout_views(floats, ints):  # pragma: no cover - compiled (and called as Python)
    """The arrays of a :class:`_Layout` as views of its buffers: ``_FLOAT_PIECES`` of
    ``floats``, then ``_INT_PIECES`` of ``ints`` (whose header holds the sizes ``n, m, h,
    p, mf, na, nc, nb, k, reg_start, nf`` and both lists of offsets)."""
    n, h, p, na, nc = ints[0], ints[2], ints[3], ints[5], ints[6]
    nb, k, nf = ints[7], ints[8], ints[10]
    f = ints[11:25]
    i = ints[25:31] + 31
    return (
        floats[f[0] : f[1]].reshape((n, nc)),  # R
        floats[f[1] : f[2]].reshape((n, nf)),  # B_fixed
        floats[f[2] : f[3]].reshape((n + 1, nc)),  # W
        floats[f[3] : f[4]].reshape((h + p + n + nc - 1, nc)),  # E
        floats[f[4] : f[5]],  # reg_neg
        floats[f[5] : f[6]],  # ref1
        floats[f[6] : f[7]],  # lb
        floats[f[7] : f[8]],  # ub
        floats[f[8] : f[9]].reshape((k, na)),  # G_neg
        floats[f[9] : f[10]].reshape((na, na)),  # P
        floats[f[10] : f[11]],  # c
        floats[f[11] : f[12]],  # G_rhs
        floats[f[12] : f[13]].reshape((nb, na + 1)),  # S
        ints[i[0] : i[1]],  # lam_cols
        ints[i[1] : i[2]],  # fixed
        ints[i[2] : i[3]],  # z_idx
        ints[i[3] : i[4]],  # u_free
        ints[i[4] : i[5]],  # free_dof
    )


class CondensedIdClfQp:
    """The ID-CLF-QP+ over ``[u, lambda]`` with the optimum of the full QP (module docstring).

    One instance per controller: it keeps its buffers, a PIQP dense solver and the last
    solution (the next tick's ``a_ref``).

    Args:
        clf: the RES-CLF; weights: the cost weights.
        B: actuation ``(n, m)``; G_lam: contact inequalities ``(k, h)`` on lambda
            (multipliers whose column is zero are minimized in closed form).
        P_eps: ``clf.P_eps`` when already computed.
        solver: a :class:`robots.control.qp.PiqpDense` (a new one by default).
        interior_shortcut: when True, :meth:`solve` first takes the unconstrained minimizer
            ``d = -P^-1 c``; if it satisfies the inequalities and the bounds it *is* the
            QP's unique solution (``P`` is positive definite), and the solver is called
            only otherwise (as AMBER's :class:`robots.control.clf_qp.ClfQpPlus`). Off by
            default (every tick through the solver); a speed option, exact up to
            round-off (the solver's own answer differs from it by its tolerance).
    """

    def __init__(
        self,
        clf: ResClf,
        weights: IdClfQpWeights,
        B: np.ndarray,
        G_lam: np.ndarray,
        P_eps: np.ndarray | None = None,
        solver: PiqpDense | None = None,
        interior_shortcut: bool = False,
    ):
        self.clf = clf
        self.interior_shortcut = bool(interior_shortcut)
        self.w = weights
        self.B = np.asarray(B, dtype=float)
        self.G_lam = np.asarray(G_lam, dtype=float)
        self.Pe = clf.P_eps if P_eps is None else P_eps
        self.solver = solver or PiqpDense()
        n, m = self.B.shape
        h = self.G_lam.shape[1]
        p = clf.n_outputs
        self.n, self.m, self.h, self.p = n, m, h, p
        used = np.any(self.G_lam != 0.0, axis=0)
        self.free_lam = np.flatnonzero(~used)
        self.bounded_lam = np.flatnonzero(used)
        self.G_bounded = self.G_lam[:, self.bounded_lam]
        self._layouts: dict[tuple[int, ...], _Layout] = {}
        w = weights
        # row weights sqrt(2 w): E'E is then the QP's P (cost 1/2 x'Px + q'x)
        # [s_hol, s_out, s_qdd, w_vdot / w_out] as the compiled build reads them
        self._scales = np.r_[
            np.sqrt(2.0 * np.array([w.holonomic, w.output, w.qdd])), w.vdot / w.output
        ]
        # sqrt(2 w) [Jdot_h v, J_h; c + ratio P_eps eta, J_y] (h + p, 1 + n)
        self._x = np.zeros(n + m + h)  # last full solution [qdd, u, lambda]
        self._last: _Layout | None = None  # the layout of the last solution (None: none)
        self._vdot_row = np.zeros(n)
        # the input shapes build takes, in _check's order
        self._shapes = (
            (n, n), (n,), (h, n), (h,), (p, n), (p,), (p,), (2 * p,), (m,), (m,), (n,), (m,),
            (h,),
        )  # fmt: skip

    def reset(self) -> None:
        """Forget the last solution (the next tick steps from the regularization targets)."""
        self._last = None

    def layout(self, fixed: tuple[int, ...]) -> _Layout:
        """Buffers and index maps for the inputs ``fixed`` (built once per set)."""
        lay = self._layouts.get(fixed)
        if lay is None:
            lay = self._layouts[fixed] = _Layout(self, fixed)
        return lay

    def _check(self, inp: IdClfQpInput, M_inv: np.ndarray) -> None:
        """Refuse inputs whose shapes the compiled build would read past (one comparison
        of all the shapes at once; the loop below names the first wrong one)."""
        n, m, h, p = self.n, self.m, self.h, self.p
        given = (
            M_inv.shape, inp.H.shape, inp.J_h.shape, inp.Jdot_h_v.shape, inp.J_y.shape,
            inp.Jdot_y_v.shape, inp.ydd_d.shape, inp.eta.shape, inp.u_min.shape,
            inp.u_max.shape, inp.qdd_ref.shape, inp.u_ref.shape, inp.lam_ref.shape,
        )  # fmt: skip
        if given == self._shapes:
            return
        shapes = (
            (M_inv, (n, n)), (inp.H, (n,)), (inp.J_h, (h, n)), (inp.Jdot_h_v, (h,)),
            (inp.J_y, (p, n)), (inp.Jdot_y_v, (p,)), (inp.ydd_d, (p,)), (inp.eta, (2 * p,)),
            (inp.u_min, (m,)), (inp.u_max, (m,)), (inp.qdd_ref, (n,)), (inp.u_ref, (m,)),
            (inp.lam_ref, (h,)),
        )  # fmt: skip
        for a, shape in shapes:
            if a.shape != shape:
                raise InvalidConfiguration(
                    f"ID-CLF-QP+ input of shape {a.shape} where {shape} is expected "
                    f"(n={n} joints, m={m} inputs, h={h} multipliers, p={p} outputs)."
                )

    def build(
        self, inp: IdClfQpInput, M_inv: np.ndarray, fixed: tuple[int, ...] | None = None
    ) -> CondensedQp:
        """The condensed QP at one tick.

        Args:
            inp: the same input as :func:`build_id_clf_qp` (``inp.M`` is not read).
            M_inv: ``M^-1`` (n, n).
            fixed: indices of the inputs with ``u_min == u_max`` (found from the bounds
                when None).
        """
        self._check(inp, M_inv)
        if fixed is None:
            fixed = tuple(int(i) for i in np.flatnonzero(inp.u_min == inp.u_max))
        lay, args = self.kernel_arguments(fixed)
        V, vdot_const = _build(
            inp.H, inp.J_h, inp.Jdot_h_v, inp.J_y, inp.Jdot_y_v, inp.ydd_d, inp.eta,
            inp.u_min, inp.u_max, inp.qdd_ref, inp.u_ref, inp.lam_ref, M_inv, *args,
        )  # fmt: skip
        return self.built(lay, inp.u_min, V, vdot_const)

    def kernel_arguments(self, fixed: tuple[int, ...]) -> tuple[_Layout, tuple]:
        """The layout of ``fixed`` and the arguments of the compiled build after ``M_inv``
        (``P_eps``, the row scales, the layout's buffers, the last solution, the step's
        reference mode, the ``Vdot`` row), for :meth:`build` and for a caller's compiled
        code that builds the QP itself (then :meth:`built`)."""
        lay = self.layout(fixed)
        # the step's reference: kept (the same layout as the last solution), the last
        # solution's, or the regularization targets
        ref_mode = 0 if self._last is lay else (1 if self._last is not None else 2)
        return lay, lay.arguments[ref_mode]

    def built(self, lay: _Layout, u_min: np.ndarray, V: float, vdot_const: float) -> CondensedQp:
        """The QP that the compiled build made in ``lay``'s buffers (from the arguments of
        :meth:`kernel_arguments`; ``u_min`` the torque bounds it read, whose fixed inputs
        :meth:`solve` reads, ``V`` and ``vdot_const`` what it returned), ready for
        :meth:`solve`: the layout's one :class:`CondensedQp`, overwritten by its next
        build."""
        self._pending = (lay, u_min)
        qp = lay.qp
        qp.V = V
        qp.vdot_const = vdot_const
        qp.planned = None
        return qp

    def solve(self, qp: CondensedQp) -> tuple[QPResult, np.ndarray | None]:
        """Solve the QP of the last :meth:`build`; returns the solver's result and the full
        solution ``x = [qdd (n), u (m), lambda (h)]`` (a new array; None when not found).

        With ``interior_shortcut`` the result's ``solver`` is ``"interior"`` when the
        unconstrained minimizer was taken (``solve_time``: that check's seconds)."""
        res = self._interior(qp) if self.interior_shortcut else None
        if res is None:
            res = self.solver.solve(qp.P, qp.c, G=qp.G, h=qp.G_rhs, lb=qp.lb, ub=qp.ub)
        lay, u_min = self._pending
        if not res.found:
            self._last = None
            return res, None
        vdot_qdd = _recover(res.x, lay.floats, lay.ints, self._x, u_min, self._vdot_row)
        self._last = lay
        x = self._x.copy()
        qp.planned = (x, vdot_qdd + qp.vdot_const)
        return res, x

    @staticmethod
    def _interior(qp: CondensedQp) -> QPResult | None:
        """The unconstrained minimizer of ``qp`` when it is feasible, else None."""
        t0 = time.perf_counter()
        d = np.empty(qp.c.shape[0])
        k = d.shape[0]
        if (
            qp.P.shape != (k, k)
            or qp.G.shape[1] != k
            or qp.G_rhs.shape != qp.G.shape[:1]
            or qp.lb.shape != (k,)
            or qp.ub.shape != (k,)
        ):
            raise InvalidConfiguration(
                f"CondensedQp of inconsistent shapes: P {qp.P.shape}, c {qp.c.shape}, G "
                f"{qp.G.shape}, G_rhs {qp.G_rhs.shape}, lb {qp.lb.shape}, ub {qp.ub.shape}."
            )
        if not _interior_minimizer(qp.P, qp.c, qp.G, qp.G_rhs, qp.lb, qp.ub, d):
            return None
        return QPResult(x=d, found=True, solver="interior", solve_time=time.perf_counter() - t0)


@numba.njit(cache=True)
def _interior_minimizer(P, c, G, G_rhs, lb, ub, d):  # pragma: no cover - compiled
    """``d = -P^-1 c`` (Cholesky of ``P``, (k, k)) into ``d`` (k,); True when ``P`` is
    positive definite and ``d`` is finite with ``G d <= G_rhs`` and ``lb <= d <= ub``."""
    k = c.shape[0]
    L = np.zeros((k, k))
    if not cholesky(P, L):
        return False
    cholesky_solve(L, -c, d)
    for i in range(k):
        if not (lb[i] <= d[i] <= ub[i]):  # also refuses NaN
            return False
    for r in range(G.shape[0]):
        acc = 0.0
        for i in range(k):
            acc += G[r, i] * d[i]
        if not acc <= G_rhs[r]:
            return False
    return True


# fmt: off
@numba.njit(cache=True)
def _build(
    H, J_h, Jdot_h_v, J_y, Jdot_y_v, ydd_d, eta, u_min, u_max, qdd_ref, u_ref, lam_ref,
    M_inv, Pe, scales, floats, ints, x_last, ref_mode, vdot_row,
):  # pragma: no cover - compiled
    # fmt: on
    """The arithmetic of :meth:`CondensedIdClfQp.build` (see the module docstring).

    ``scales``: ``(s_hol, s_out, s_qdd, w_vdot / w_out)``, ``s = sqrt(2 w)``; ``floats``,
    ``ints``: a :class:`_Layout`'s buffers. Fills the layout's ``R``, ``W``, ``E``,
    ``ref1``, ``lb``, ``ub``, its outputs ``P``, ``c``, ``G_rhs`` and ``S`` (``b = -S [1;
    a]``, NaN when the closed-form block is not positive definite) and ``vdot_row``;
    returns ``(V, vdot_const)``."""
    (R, B_fixed, W, E, reg_neg, ref1, lb, ub, G_neg, P, c, G_rhs, S, lam_cols, fixed,
     z_idx, u_free, free_dof) = _layout_views(floats, ints)  # fmt: skip
    s_hol, s_out, s_qdd, ratio = scales[0], scales[1], scales[2], scales[3]
    reg_start = ints[9]
    n, m = R.shape[0], u_min.shape[0]
    h, p2 = J_h.shape[0], eta.shape[0]
    p = p2 // 2
    nc = R.shape[1]
    mf = u_free.shape[0]
    na = lb.shape[0]
    nb = nc - na - 1
    # qdd = W[1:] [1; a; b], W[1:] = M^-1 R, R = [-H + B_fixed u_fixed | B_free | J_h']
    for i in range(n):
        acc = -H[i]
        for j in range(fixed.shape[0]):
            acc += B_fixed[i, j] * u_min[fixed[j]]
        R[i, 0] = acc
        for j in range(h):
            R[i, 1 + mf + j] = J_h[lam_cols[j], i]
    if mf > 0 and free_dof[0] >= 0:  # B_free selects joints: M^-1 B_free is M^-1's columns
        rest = np.empty((n, 1 + h))  # the other columns of R
        for i in range(n):
            rest[i, 0] = R[i, 0]
            for j in range(h):
                rest[i, 1 + j] = R[i, 1 + mf + j]
        W_rest = np.dot(M_inv, rest)
        for i in range(n):
            W[1 + i, 0] = W_rest[i, 0]
            for j in range(mf):
                W[1 + i, 1 + j] = M_inv[i, free_dof[j]]
            for j in range(h):
                W[1 + i, 1 + mf + j] = W_rest[i, 1 + j]
    else:
        W[1:] = np.dot(M_inv, R)
    # E [1; a; b] = the weighted residuals
    pe2 = np.empty(p2)  # dV/d eta = 2 P_eps eta
    for i in range(p2):
        acc = 0.0
        for j in range(p2):
            acc += Pe[i, j] * eta[j]
        pe2[i] = 2.0 * acc
    La = np.empty((h + p, n + 1))
    for i in range(h):
        La[i, 0] = Jdot_h_v[i] * s_hol
        for j in range(n):
            La[i, 1 + j] = J_h[i, j] * s_hol
    for i in range(p):
        # sqrt(2 w_out) (c + (w_vdot / w_out) e), c = Jdot_y v - ydd_d
        La[h + i, 0] = (pe2[p + i] * (0.5 * ratio) + (Jdot_y_v[i] - ydd_d[i])) * s_out
        for j in range(n):
            La[h + i, 1 + j] = J_y[i, j] * s_out
    E[: h + p] = np.dot(La, W)
    for i in range(n):
        for k in range(nc):
            E[h + p + i, k] = W[1 + i, k] * s_qdd
        E[h + p + i, 0] -= s_qdd * qdd_ref[i]
    top = E[:reg_start]
    F = np.dot(top.T, top)  # (nc, nc): E'E, the regularization rows added below
    for r in range(nc - 1):  # the regularization rows: a target and one weight each
        zi = z_idx[r]
        target = u_ref[zi] if zi < m else lam_ref[zi - m]
        e0 = target * reg_neg[r]
        E[reg_start + r, 0] = e0
        er = E[reg_start + r, 1 + r]
        F[0, 0] += e0 * e0
        F[0, 1 + r] += e0 * er
        F[1 + r, 0] += e0 * er
        F[1 + r, 1 + r] += er * er
    # b in closed form: b = -S [1; a] with S = F_bb^-1 F_b[1a] (Cholesky of F_bb)
    L = np.zeros((nb, nb))
    ok = cholesky(F[na + 1 :, na + 1 :], L)
    for col in range(na + 1):
        if not ok:
            for i in range(nb):
                S[i, col] = np.nan
            continue
        cholesky_solve(L, F[na + 1 :, col], S[:, col])  # S[:, col] = F_bb^-1 F_b,col
    # the step from a_ref (the last solution, or the regularization targets)
    if ref_mode == 1:
        for i in range(na):
            ref1[1 + i] = x_last[n + z_idx[i]]
    elif ref_mode == 2:
        for i in range(na):
            zi = z_idx[i]
            ref1[1 + i] = u_ref[zi] if zi < m else lam_ref[zi - m]
    for i in range(mf):
        lb[i] = u_min[u_free[i]] - ref1[1 + i]
        ub[i] = u_max[u_free[i]] - ref1[1 + i]
    # Fr = F[:na+1, :na+1] - F[:na+1, na+1:] S = [[., c'], [c, P]]
    for i in range(na + 1):
        for j in range(na + 1):
            acc = F[i, j]
            for k in range(nb):
                acc -= F[i, na + 1 + k] * S[k, j]
            if i >= 1 and j >= 1:
                P[i - 1, j - 1] = acc
            if i >= 1:
                c[i - 1] = (c[i - 1] if j > 0 else 0.0) + acc * ref1[j]
    for i in range(G_rhs.shape[0]):
        acc = 0.0
        for j in range(na):
            acc += G_neg[i, j] * ref1[1 + j]
        G_rhs[i] = acc
    for j in range(n):
        acc = 0.0
        for i in range(p):
            acc += pe2[p + i] * J_y[i, j]
        vdot_row[j] = acc
    V = 0.0
    for i in range(p2):
        V += pe2[i] * eta[i]
    vdot_const = 0.0
    for i in range(p):
        vdot_const += pe2[i] * eta[p + i] + pe2[p + i] * (Jdot_y_v[i] - ydd_d[i])
    return 0.5 * V, vdot_const


@numba.njit(cache=True)
def _recover(d, floats, ints, x, u_min, vdot_row):  # pragma: no cover - compiled
    """The full solution ``x = [qdd, u, lambda]`` (in place) from PIQP's step ``d`` and
    the layout's buffers ``floats``, ``ints`` (:func:`_layout_views`): ``a = a_ref + d``
    (also the next tick's ``a_ref``, into ``ref1``), ``b = -S [1; a]``, ``qdd = W[1:] [1;
    a; b]``, the fixed inputs at their values in ``u_min``; returns ``vdot_row qdd``."""
    views = _layout_views(floats, ints)
    W, ref1, S, fixed, z_idx = views[2], views[5], views[12], views[14], views[15]
    n = ints[0]
    na = d.shape[0]
    nc = W.shape[1]
    z = np.empty(nc)  # [1, a, b]
    z[0] = 1.0
    for i in range(na):
        z[1 + i] = d[i] + ref1[1 + i]
    for i in range(S.shape[0]):
        acc = 0.0
        for j in range(na + 1):
            acc += S[i, j] * z[j]
        z[na + 1 + i] = -acc
    for i in range(na):
        ref1[1 + i] = z[1 + i]
    for i in range(n):
        acc = 0.0
        for j in range(nc):
            acc += W[1 + i, j] * z[j]
        x[i] = acc
    for j in range(nc - 1):
        x[n + z_idx[j]] = z[1 + j]
    for j in range(fixed.shape[0]):
        x[n + fixed[j]] = u_min[fixed[j]]
    vdot = 0.0
    for i in range(n):
        vdot += vdot_row[i] * x[i]
    return vdot
