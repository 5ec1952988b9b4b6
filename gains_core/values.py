"""Option values checked at the boundary: the wrong type or range fails with the option's name.

Options reach tuners, likelihoods and kernels from code, configuration files and the command
line, where ``--tuner-option variance=inf`` arrives as the string ``"inf"`` and
``learn=variance`` as the string ``"variance"``. A bare ``np.isfinite("inf")`` raises a
``TypeError`` that names neither the option nor what it should be, and iterating a string
of names reads it letter by letter. These helpers check one value each and raise
:class:`~gains_core.errors.InvalidConfiguration` with the option's name, what it must be
and what was given; they return the value in its canonical type.

* :func:`real` -- a finite number (``bool`` refused), optionally within bounds;
  :func:`positive`, :func:`nonnegative` and :func:`probability` are its common cases.
* :func:`integer` -- a whole number at least ``minimum`` (``3.0`` accepted, ``2.5`` not).
* :func:`flag` -- ``True`` or ``False`` only (``"false"`` would be truthy).
* :func:`reals` -- a finite number or a sequence of them, as a float array.
* :func:`names` -- a sequence of names, or one string of comma-separated names.
* :func:`seed` -- ``None`` or a non-negative integer, for ``numpy.random.default_rng``.
* :func:`fields_of` -- the entries of a mapping that will build a dataclass, each checked
  against its field's annotation when that is ``int``, ``float`` or ``bool`` (or one of
  them ``| None``); the dataclass's own checks (ranges) come after.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from gains_core.errors import InvalidConfiguration

__all__ = [
    "real",
    "positive",
    "nonnegative",
    "probability",
    "integer",
    "flag",
    "reals",
    "names",
    "seed",
    "fields_of",
]


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _bounds_text(low, high, low_open: bool, high_open: bool) -> str:
    if low is not None and high is not None:
        return f" in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if low is not None:
        return f" {'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f" {'<' if high_open else '<='} {high:g}"
    return ""


def real(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """``value`` as a finite float within the bounds (open or closed), else
    :class:`InvalidConfiguration` naming ``name``."""
    if _is_number(value):
        x = float(value)
        if math.isfinite(x) and not (
            (low is not None and (x <= low if low_open else x < low))
            or (high is not None and (x >= high if high_open else x > high))
        ):
            return x
    raise InvalidConfiguration(
        f"{name} must be a finite number{_bounds_text(low, high, low_open, high_open)}, "
        f"got {value!r}."
    )


def positive(name: str, value: Any) -> float:
    """A finite number > 0."""
    return real(name, value, low=0.0, low_open=True)


def nonnegative(name: str, value: Any) -> float:
    """A finite number >= 0."""
    return real(name, value, low=0.0)


def probability(name: str, value: Any, *, below_one: bool = False) -> float:
    """A number in [0, 1] (in [0, 1) with ``below_one``)."""
    return real(name, value, low=0.0, high=1.0, high_open=below_one)


def integer(name: str, value: Any, *, minimum: int | None = None) -> int:
    """A whole number (an integral float such as ``3.0`` too) at least ``minimum``."""
    n = None
    if _is_number(value):
        if isinstance(value, numbers.Integral):  # exact, however large (a 128-bit seed)
            n = int(value)
        elif math.isfinite(float(value)) and float(value).is_integer():
            n = int(value)
    if n is not None and (minimum is None or n >= minimum):
        return n
    at_least = "" if minimum is None else f" >= {minimum}"
    raise InvalidConfiguration(f"{name} must be an integer{at_least}, got {value!r}.")


def flag(name: str, value: Any) -> bool:
    """``True`` or ``False`` (numpy's booleans too), nothing else."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise InvalidConfiguration(f"{name} must be true or false, got {value!r}.")


def reals(name: str, value: Any, *, positive_only: bool = False) -> np.ndarray:
    """A finite number or a non-empty sequence of them, as a float array (0-d or 1-d)."""
    items = value.tolist() if isinstance(value, np.ndarray) else value
    if _is_number(items):
        flat = [items]
    elif isinstance(items, Sequence) and not isinstance(items, str) and len(items) > 0:
        flat = list(items)
    else:
        flat = None
    what = "positive finite" if positive_only else "finite"
    if (
        flat is None
        or not all(_is_number(x) and math.isfinite(float(x)) for x in flat)
        or (positive_only and any(float(x) <= 0 for x in flat))
    ):
        raise InvalidConfiguration(
            f"{name} must be a {what} number or a list of them, got {value!r}."
        )
    return np.asarray(items, dtype=float)


def names(name: str, value: Any) -> list[str]:
    """A list of names from a sequence of strings, or from one string of comma-separated
    names (``"lengthscales,variance"``; ``""`` is none)."""
    if isinstance(value, str):
        return [part.strip() for part in value.split(",") if part.strip()]
    if isinstance(value, Sequence) and all(isinstance(v, str) for v in value):
        return list(value)
    raise InvalidConfiguration(
        f"{name} must be a list of names or one string of comma-separated names, got {value!r}."
    )


def seed(value: Any) -> int | None:
    """``None`` or a non-negative integer (the seed of a ``numpy.random.Generator``)."""
    if value is None:
        return None
    return integer("seed", value, minimum=0)


_SCALARS = {"int": "int", "float": "float", "bool": "bool"}


def fields_of(name: str, cls: type, mapping: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of ``mapping`` (field names of the dataclass ``cls``, already checked by
    name) with those whose field is annotated ``int``, ``float`` or ``bool`` (optionally
    ``| None``) checked by type: ``"x"`` for a ``float`` field raises
    :class:`InvalidConfiguration` naming ``name`` and the field, instead of a ``TypeError``
    from inside the dataclass's own checks. Other fields pass unchanged.

    Args:
        name: what the mapping configures, for messages (``"hardware"``).
    """
    types = {
        f.name: f.type.__name__ if isinstance(f.type, type) else str(f.type).replace(" ", "")
        for f in dataclasses.fields(cls)
    }  # "float", "int | None" written as annotations, or the types themselves
    out = dict(mapping)
    for key, value in out.items():
        annotation = types.get(key, "")
        optional = annotation.endswith("|None")
        kind = _SCALARS.get(annotation[: -len("|None")] if optional else annotation)
        if kind is None or (optional and value is None):
            continue
        label = f"{name} option {key!r}"
        if kind == "int":
            out[key] = integer(label, value)
        elif kind == "float":
            out[key] = real(label, value)
        else:
            out[key] = flag(label, value)
    return out
