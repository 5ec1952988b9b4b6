"""CasADi SX functions as straight-line Python source, for ``numba`` to compile.

A control tick evaluates expressions that are written once in CasADi (outputs, their
Jacobians and Lie derivatives). CasADi's own evaluation of an SX function interprets its
instruction list, about 7 ns an instruction; the same instructions as one compiled
function take a tenth of that. :func:`numba_source` writes an SX function's algorithm
(its instructions in CasADi's order, on CasADi's own work variables) as the source of one
Python function::

    def name(a0, a1, ..., r0, r1, ...):   # inputs, then outputs written in place
        w0 = a0[3]
        w1 = math.sin(w0)
        ...
        r0[5] = w1

The operations and their order are CasADi's, so the results are the same floating-point
numbers as CasADi's evaluation (the same ``libm`` calls). The source goes into a module
file (checked in, with ``@numba.njit(cache=True)``) so that numba's cache keeps the
compiled code between processes; a test compares the compiled function with CasADi's.

Inputs and outputs are read and written by their nonzeros (column-major for matrices):
give dense functions (``ca.densify`` the outputs) unless the caller knows the patterns.
"""

from __future__ import annotations

import math

import casadi as ca

from gains_core.errors import InvalidConfiguration

__all__ = ["numba_source", "SUPPORTED_OPERATIONS"]

_BINARY = {
    ca.OP_ADD: "{} + {}",
    ca.OP_SUB: "{} - {}",
    ca.OP_MUL: "{} * {}",
    ca.OP_DIV: "{} / {}",
    ca.OP_POW: "{} ** {}",
    ca.OP_CONSTPOW: "{} ** {}",
    ca.OP_ATAN2: "math.atan2({}, {})",
    ca.OP_FMIN: "min({}, {})",
    ca.OP_FMAX: "max({}, {})",
    ca.OP_HYPOT: "math.hypot({}, {})",
    ca.OP_COPYSIGN: "math.copysign({}, {})",
}
_UNARY = {
    ca.OP_ASSIGN: "{}",
    ca.OP_NEG: "-{}",
    ca.OP_SQ: "{0} * {0}",
    ca.OP_TWICE: "{0} + {0}",
    ca.OP_INV: "1.0 / {}",
    ca.OP_SQRT: "math.sqrt({})",
    ca.OP_FABS: "abs({})",
    ca.OP_EXP: "math.exp({})",
    ca.OP_LOG: "math.log({})",
    ca.OP_SIN: "math.sin({})",
    ca.OP_COS: "math.cos({})",
    ca.OP_TAN: "math.tan({})",
    ca.OP_ASIN: "math.asin({})",
    ca.OP_ACOS: "math.acos({})",
    ca.OP_ATAN: "math.atan({})",
    ca.OP_SINH: "math.sinh({})",
    ca.OP_COSH: "math.cosh({})",
    ca.OP_TANH: "math.tanh({})",
}
#: CasADi operation codes that :func:`numba_source` translates.
SUPPORTED_OPERATIONS = (
    frozenset(_BINARY)
    | frozenset(_UNARY)
    | {
        ca.OP_INPUT,
        ca.OP_OUTPUT,
        ca.OP_CONST,
    }
)
_NAMES = {getattr(ca, n): n for n in dir(ca) if n.startswith("OP_")}


def _literal(x: float) -> str:
    """A float as Python source that reads back exactly (``math.inf``, ``math.nan``)."""
    if math.isnan(x):
        return "math.nan"
    if math.isinf(x):
        return "math.inf" if x > 0 else "-math.inf"
    return repr(x)


def numba_source(fn: ca.Function, name: str, *, indent: str = "    ") -> str:
    """The source of ``def name(a0, ..., r0, ...)`` computing the SX function ``fn``.

    Args:
        fn: a CasADi SX ``Function`` (``is_a("SXFunction")``) of the operations in
            :data:`SUPPORTED_OPERATIONS`.
        name: the Python function's name.

    Returns:
        The function's source (no decorator, no imports; it uses ``math``). Input ``i`` is
        the array ``a{i}`` (its nonzeros), output ``j`` the array ``r{j}`` written in place.

    Raises:
        InvalidConfiguration: ``fn`` is not an SX function, or uses another operation
            (e.g. a call to another function: expand it first).
    """
    if not isinstance(fn, ca.Function) or not fn.is_a("SXFunction"):
        raise InvalidConfiguration(
            "numba_source translates an SX casadi.Function; build it from SX symbols "
            "(or call .expand() on an MX function first)."
        )
    if not name.isidentifier():
        raise InvalidConfiguration(f"numba_source needs a Python identifier, got {name!r}.")
    args = [f"a{i}" for i in range(fn.n_in())] + [f"r{j}" for j in range(fn.n_out())]
    lines = [f"def {name}({', '.join(args)}):"]
    body = []
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        i = fn.instruction_input(k)
        o = fn.instruction_output(k)
        if op == ca.OP_INPUT:
            body.append(f"w{o[0]} = a{i[0]}[{i[1]}]")
        elif op == ca.OP_OUTPUT:
            body.append(f"r{o[0]}[{o[1]}] = w{i[0]}")
        elif op == ca.OP_CONST:
            body.append(f"w{o[0]} = {_literal(float(fn.instruction_constant(k)))}")
        elif op in _BINARY:
            body.append(f"w{o[0]} = " + _BINARY[op].format(f"w{i[0]}", f"w{i[1]}"))
        elif op in _UNARY:
            body.append(f"w{o[0]} = " + _UNARY[op].format(f"w{i[0]}"))
        else:
            raise InvalidConfiguration(
                f"numba_source cannot translate CasADi's {_NAMES.get(op, op)} (instruction "
                f"{k} of {fn.name()}); supported: "
                f"{sorted(_NAMES.get(c, str(c)) for c in SUPPORTED_OPERATIONS)}."
            )
    if not body:
        body.append("pass")
    lines.extend(indent + line for line in body)
    return "\n".join(lines) + "\n"
