"""One function that solves a QP value through ``qpsolvers``.

Controllers build a :class:`qpsolvers.Problem` (cost ``1/2 x'Px + q'x``, equalities,
inequalities, bounds) and call :func:`solve`; a failed or infeasible solve never raises,
it returns ``QPResult(found=False)`` so that the controller can fall back.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import qpsolvers
from qpsolvers.exceptions import QPError

from gains_gym.errors import UnknownName

__all__ = ["QPResult", "solve", "DEFAULT_SOLVER"]

DEFAULT_SOLVER = "piqp"


@dataclass(slots=True)
class QPResult:
    """Outcome of one QP solve.

    Attributes:
        x: primal solution, shape ``(n,)``, or ``None`` when not found.
        found: whether the solver returned a finite solution.
        solver: name of the solver used.
        solve_time: wall time of the solver call [s].
    """

    x: np.ndarray | None
    found: bool
    solver: str
    solve_time: float


def solve(problem: qpsolvers.Problem, solver: str = DEFAULT_SOLVER, **options) -> QPResult:
    """Solve ``problem`` with ``solver`` (any of ``qpsolvers.available_solvers``)."""
    if solver not in qpsolvers.available_solvers:
        raise UnknownName("QP solver", solver, qpsolvers.available_solvers)
    t0 = time.perf_counter()
    try:
        sol = qpsolvers.solve_problem(problem, solver=solver, **options)
        x = sol.x if sol.found else None
    except (QPError, ValueError, ArithmeticError, np.linalg.LinAlgError):
        # A solver that rejects or cannot solve the problem is a recorded failure.
        x = None
    dt = time.perf_counter() - t0
    # x.x is finite iff every entry is (short of an overflow, also a failure)
    found = x is not None and math.isfinite(x.dot(x))
    return QPResult(x=np.asarray(x) if found else None, found=found, solver=solver, solve_time=dt)
