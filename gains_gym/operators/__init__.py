"""Operators: who answers the paper's two questions about each episode."""

from gains_gym.operators.base import (
    OPERATORS,
    Operator,
    Response,
    make_operator,
    operator_options,
)
from gains_gym.operators.synthetic import SyntheticOperator

__all__ = [
    "Operator",
    "Response",
    "SyntheticOperator",
    "OPERATORS",
    "make_operator",
    "operator_options",
]
