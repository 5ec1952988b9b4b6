"""Keyword options checked by name: a misspelled option fails loudly instead of vanishing.

Tuners, operators, problems and environments are built from keyword options that come from
code, configuration files and the command line (``--tuner-option KEY=VALUE``). An option
that a factory does not take must be refused, with the valid names, before anything is
built: a factory that takes ``**kwargs`` and passes them along would otherwise drop a typo
(``acquisiton="eubo"``) and run with the default.

A factory's valid option names (:func:`accepted_options`) are

* what it declares: an ``option_names`` attribute, a collection of names or a callable
  returning one (``None``: it takes any option on purpose); :class:`tuners.base.Tuner`
  defines it from the constructors of the class and its bases;
* else its signature's keyword parameters, when it has no ``**kwargs``;
* else unknown: ``None``, the options are free-form and not checked.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Collection, Mapping
from typing import Any

from gains_core.errors import InvalidConfiguration, UnknownOption

__all__ = ["accepted_options", "signature_parameters", "signature_options", "check_options"]

_NAMED = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)


def signature_parameters(
    func: Callable[..., Any], *, skip: int = 0
) -> tuple[tuple[inspect.Parameter, ...], bool]:
    """The keyword parameters of ``func`` after its first ``skip`` positional ones (with
    their defaults), and whether it also takes ``**kwargs``."""
    params = list(inspect.signature(func).parameters.values())
    positional = [
        p
        for p in params
        if p.kind in (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    ]
    bound = {p.name for p in positional[:skip]}
    named = tuple(p for p in params if p.kind in _NAMED and p.name not in bound)
    return named, any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


def signature_options(func: Callable[..., Any], *, skip: int = 0) -> tuple[frozenset[str], bool]:
    """The names of :func:`signature_parameters`, and whether ``func`` takes ``**kwargs``."""
    named, var_keyword = signature_parameters(func, skip=skip)
    return frozenset(p.name for p in named), var_keyword


def accepted_options(factory: Callable[..., Any], *, positional: int = 0) -> frozenset[str] | None:
    """The option names ``factory`` takes as keywords after ``positional`` positional
    arguments, or ``None`` when it takes any (free-form options, not checked)."""
    declared = getattr(factory, "option_names", None)
    if declared is not None:
        names = declared() if callable(declared) else declared
        return None if names is None else frozenset(names)
    try:
        names, var_keyword = signature_options(factory, skip=positional)
    except (TypeError, ValueError):  # no signature to read (some builtins)
        return None
    return None if var_keyword else names


def check_options(
    kind: str,
    name: str,
    options: Mapping[str, Any],
    valid: Collection[str] | None,
    *,
    reserved: Mapping[str, str] | None = None,
) -> None:
    """Refuse option names of ``options`` that ``kind`` ``name`` does not take.

    Args:
        kind, name: what the options are for, for messages (``"tuner"``, ``"preference"``).
        options: the options given.
        valid: every valid option name; ``None`` when any name is taken (only empty and
            reserved names are refused then).
        reserved: names the caller sets itself, each with what sets it (``{"seed": "the
            experiment's seed"}``); they are not options and are not listed as such.

    Raises:
        UnknownOption: an option without a name, or one that is not valid.
        InvalidConfiguration: a name that is not a string, or a reserved one.
    """
    reserved = dict(reserved or {})
    choices = None if valid is None else sorted(n for n in valid if n not in reserved)
    for key in options:
        if not isinstance(key, str):
            raise InvalidConfiguration(
                f"Option names of {kind} {name!r} must be strings, got {key!r}."
            )
    for key in options:
        if key in reserved:
            listed = "" if choices is None else f" Valid options: {', '.join(choices) or '(none)'}."
            raise InvalidConfiguration(
                f"Option {key!r} of {kind} {name!r} cannot be given: it is set from "
                f"{reserved[key]}.{listed}"
            )
    unknown = [k for k in options if not k or (valid is not None and k not in valid)]
    if unknown:
        raise UnknownOption(kind, name, unknown, choices)
