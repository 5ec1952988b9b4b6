"""Controller building blocks shared by the robots.

* :mod:`robots.control.bezier` -- Bézier virtual constraints over a phase variable;
* :mod:`robots.control.clf` -- CARE for the output dynamics and the RES-CLF;
* :mod:`robots.control.qp` -- one function that solves a ``qpsolvers.Problem``.

Each controller (CLF-QP+, ID-CLF-QP+) builds a QP value and calls :func:`solve`.
"""

from robots.control.bezier import bezier, bezier_derivative_coefficients
from robots.control.clf import ResClf, output_care
from robots.control.qp import QPResult, solve

__all__ = [
    "bezier",
    "bezier_derivative_coefficients",
    "ResClf",
    "output_care",
    "QPResult",
    "solve",
]
