"""The paper's CLF-QP+: a QP over torques that tracks outputs and rewards CLF decrease.

    u* = argmin_u  || L_f^2 y + L_g L_f y u ||^2 + w_Vdot * Vdot(x, u)
         s.t.      u_min <= u <= u_max

with ``Vdot = L_f V + L_g V u`` of the RES-CLF ``V = eta' I_eps P I_eps eta``
(:class:`robots.control.clf.ResClf`). In ``qpsolvers`` form (``1/2 u'Pu + q'u``):
``P = 2 A'A`` and ``q = 2 A'b + w L_g V'`` with ``A = L_g L_f y``, ``b = L_f^2 y``.

:meth:`ClfQpPlus.build` returns the QP as a :class:`qpsolvers.Problem` value (its arrays
are reused between calls, so a controller builds it at 2 kHz without allocating);
:meth:`ClfQpPlus.solve` builds it and solves it: with PIQP's own dense solver, kept
(:class:`robots.control.qp.PiqpDense`, the same result as through ``qpsolvers`` bit for
bit, without the wrapper's overhead) when the solver is ``"piqp"``, otherwise through
:func:`robots.control.qp.solve`.

Decrease condition. Without active bounds the solution gives ``ydd = nu`` with
``nu = -w G' P xi``, ``xi = I_eps eta``, and, by the CARE,
``Vdot = -(1/eps) xi'Q xi + (1/eps - 2 w) |G' P xi|^2``. Hence
``Vdot <= -(gamma / eps) V`` whenever ``w >= 1 / (2 eps)``; for smaller ``w`` the QP
still feeds back like a PD on the outputs (stiffness ``w sqrt(Q_pos) / eps``) but does
not enforce the RES-CLF rate. The paper's box holds gains on both sides of that line.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numba
import numpy as np
import qpsolvers

from gains_core.errors import InvalidConfiguration
from robots.control.clf import ResClf
from robots.control.qp import DEFAULT_SOLVER, PiqpDense, QPResult, solve

__all__ = ["ClfQpPlus", "ClfQpSolution"]


@dataclass(slots=True)
class ClfQpSolution:
    """One CLF-QP+ solve.

    Attributes:
        u: torque (m,) [N m]: the QP solution, or the fallback when ``found`` is False.
        found: whether the QP solved.
        V: CLF value at ``eta``.
        Vdot: ``L_f V + L_g V u`` at the returned ``u``.
        solve_time: seconds spent in the QP solver call.
        build_time: seconds spent building the QP.
    """

    u: np.ndarray
    found: bool
    V: float
    Vdot: float
    solve_time: float
    build_time: float


class ClfQpPlus:
    """CLF-QP+ for ``p`` relative-degree-two outputs and ``m`` inputs.

    Args:
        clf: the RES-CLF (``P``, ``epsilon``).
        w_vdot: weight of ``Vdot`` in the cost, ``> 0``.
        u_min, u_max: torque bounds (m,) [N m].
        solver: ``qpsolvers`` solver name (``"piqp"``: PIQP's dense solver, kept).
        interior_shortcut: when True, first take the unconstrained minimizer
            ``u = -P^-1 q``; if it lies within the bounds it *is* the QP's unique solution
            (the cost is strictly convex), and the solver is called only otherwise. Off by
            default (every tick goes through ``solver``); a speed option, exact up to
            round-off.
    """

    def __init__(
        self,
        clf: ResClf,
        w_vdot: float,
        u_min: np.ndarray,
        u_max: np.ndarray,
        solver: str = DEFAULT_SOLVER,
        interior_shortcut: bool = False,
    ):
        u_min = np.asarray(u_min, dtype=float).copy()
        u_max = np.asarray(u_max, dtype=float).copy()
        if not (np.isfinite(w_vdot) and w_vdot > 0):
            raise InvalidConfiguration(f"w_vdot must be a positive number, got {w_vdot}.")
        if u_min.shape != u_max.shape or u_min.ndim != 1 or np.any(u_min >= u_max):
            raise InvalidConfiguration("Torque bounds need u_min < u_max, both of shape (m,).")
        self.clf = clf
        self.w_vdot = float(w_vdot)
        self.u_min = u_min
        self.u_max = u_max
        self.solver = solver
        self.interior_shortcut = bool(interior_shortcut)
        m = u_min.size
        # P (m, m), q (m,), L_g V (m,), then (V, L_f V) of the last build: views of one
        # buffer, which the compiled build takes as one argument
        self._buffer = np.zeros(m * m + 2 * m + 2)
        self._P = self._buffer[: m * m].reshape(m, m)
        self._q = self._buffer[m * m : m * m + m]
        self._problem = qpsolvers.Problem(self._P, self._q, lb=self.u_min, ub=self.u_max)
        self._dense = PiqpDense() if solver == PiqpDense.name else None
        self._Pe = clf.P_eps
        self._p = clf.n_outputs
        self.lgv = self._buffer[m * m + m : m * m + 2 * m]
        self._values = self._buffer[m * m + 2 * m :]  # V, L_f V of the last build
        #: the arguments of :func:`_build` after ``(eta, lf2y, lglfy)``, for a caller that
        #: builds the QP inside its own compiled kernel and then calls :meth:`solve_built`
        self.kernel_arguments = (self._Pe, self.w_vdot, self._buffer)

    @property
    def V(self) -> float:
        """The CLF's value at the last build's ``eta``."""
        return float(self._values[0])

    @property
    def lfv(self) -> float:
        """``L_f V`` at the last build's state."""
        return float(self._values[1])

    @property
    def n_inputs(self) -> int:
        return self.u_min.size

    def build(self, eta: np.ndarray, lf2y: np.ndarray, lglfy: np.ndarray) -> qpsolvers.Problem:
        """The QP at one state.

        Args:
            eta: ``[y, ydot]`` (2p,).
            lf2y: ``L_f^2 y`` (p,).
            lglfy: ``L_g L_f y`` (p, m).

        Returns:
            The (reused) ``qpsolvers.Problem``; :attr:`V`, :attr:`lfv` and :attr:`lgv` hold
            ``V``, ``L_f V`` and ``L_g V`` (m,) of this state (:attr:`lgv` rewritten in
            place).
        """
        p, m = self._p, self._P.shape[0]
        if eta.shape != (2 * p,) or lf2y.shape != (p,) or lglfy.shape != (p, m):
            raise InvalidConfiguration(
                f"CLF-QP+ needs eta ({2 * p},), lf2y ({p},), lglfy ({p}, {m}); got "
                f"{eta.shape}, {lf2y.shape}, {lglfy.shape}."
            )
        _build(eta, lf2y, lglfy, *self.kernel_arguments)
        return self._problem

    def _interior(self, t0: float) -> QPResult | None:
        """The unconstrained minimizer when it satisfies the bounds, else None."""
        try:
            u = np.linalg.solve(self._P, -self._q)
        except np.linalg.LinAlgError:
            return None
        if not (np.all(u >= self.u_min) and np.all(u <= self.u_max)):
            return None  # also rejects NaN
        return QPResult(x=u, found=True, solver="interior", solve_time=time.perf_counter() - t0)

    def solve(
        self,
        eta: np.ndarray,
        lf2y: np.ndarray,
        lglfy: np.ndarray,
        fallback: np.ndarray | None = None,
    ) -> ClfQpSolution:
        """Build and solve; a failed solve returns ``fallback`` clipped to the bounds
        (zeros when ``fallback`` is None) with ``found=False``."""
        t0 = time.perf_counter()
        self.build(eta, lf2y, lglfy)
        return self.solve_built(fallback, time.perf_counter() - t0)

    def solve_built(
        self, fallback: np.ndarray | None = None, build_time: float = 0.0
    ) -> ClfQpSolution:
        """Solve the QP of the last build (:meth:`build`, or a caller's compiled call of
        :func:`_build` on :attr:`kernel_arguments`), as :meth:`solve` does; ``build_time``
        [s] is reported with it."""
        t1 = time.perf_counter()
        res: QPResult | None = self._interior(t1) if self.interior_shortcut else None
        if res is None:
            if self._dense is not None:
                res = self._dense.solve(self._P, self._q, lb=self.u_min, ub=self.u_max)
            else:
                res = solve(self._problem, self.solver)
        if res.found:
            u = res.x  # within the bounds up to the solver's tolerance
        else:
            base = np.zeros(self.n_inputs) if fallback is None else fallback
            u = np.clip(base, self.u_min, self.u_max)
        values = self._values
        return ClfQpSolution(
            u=u,
            found=res.found,
            V=values.item(0),
            Vdot=values.item(1) + float(self.lgv.dot(u)),
            solve_time=res.solve_time,
            build_time=build_time,
        )


@numba.njit(cache=True)
def _build(eta, lf2y, lglfy, Pe, w_vdot, out):  # pragma: no cover - compiled
    """The arithmetic of :meth:`ClfQpPlus.build`, in place: ``out = [P (m, m), q (m,),
    L_g V (m,), V, L_f V]`` (flat).

    ``q = 2 A'(b + w pe_v)`` with ``A = L_g L_f y``, ``b = L_f^2 y``, ``pe = P_eps eta``
    (``dV/d eta = 2 pe``)."""
    p, m = lglfy.shape
    P = out[: m * m].reshape((m, m))
    q = out[m * m : m * m + m]
    lgv = out[m * m + m : m * m + 2 * m]
    values = out[m * m + 2 * m :]
    pe = np.empty(2 * p)
    for i in range(2 * p):
        acc = 0.0
        for j in range(2 * p):
            acc += Pe[i, j] * eta[j]
        pe[i] = acc
    V = 0.0
    for i in range(2 * p):
        V += pe[i] * eta[i]
    lfv = 0.0
    for i in range(p):
        lfv += pe[i] * eta[p + i] + pe[p + i] * lf2y[i]
    c = np.empty(p)
    for i in range(p):
        c[i] = pe[p + i] * w_vdot + lf2y[i]
    for a in range(m):
        acc_q = 0.0
        acc_g = 0.0
        for i in range(p):
            acc_q += lglfy[i, a] * c[i]
            acc_g += pe[p + i] * lglfy[i, a]
        q[a] = 2.0 * acc_q
        lgv[a] = 2.0 * acc_g
        for b in range(m):
            acc = 0.0
            for i in range(p):
                acc += lglfy[i, a] * lglfy[i, b]
            P[a, b] = 2.0 * acc
    values[0] = V
    values[1] = 2.0 * lfv
