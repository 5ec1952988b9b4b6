"""Registries of named plug-ins with lazy ``"module:attr"`` targets and entry points.

A :class:`Registry` maps names to factories (usually classes). A target may be given as an
import string ``"package.module:Attr"``, imported only when first used, so that listing
names never imports heavy dependencies. Packages outside gains-gym add plug-ins through a
Python entry-point group, e.g. in their ``pyproject.toml``::

    [project.entry-points."gains_gym.tuners"]
    my-tuner = "my_package.tuner:MyTuner"

:meth:`Registry.make` checks the keyword options' names against what the factory takes
(:func:`gains_core.options.accepted_options`) before calling it, so a misspelled option is
refused with the valid names rather than dropped by a factory that passes ``**kwargs`` on.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from importlib import metadata
from typing import Any, Generic, TypeVar

from gains_core.errors import InvalidConfiguration, UnknownName
from gains_core.options import accepted_options, check_options

__all__ = ["Registry", "load_target"]

T = TypeVar("T")


def load_target(target: str) -> Any:
    """Import ``"package.module:attr"`` and return the attribute."""
    if ":" not in target:
        raise InvalidConfiguration(f"Import target must look like 'module:attr', got {target!r}.")
    module_name, attr = target.split(":", 1)
    module = importlib.import_module(module_name)
    obj: Any = module
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


class Registry(Generic[T]):
    """Named factories of one kind.

    Args:
        kind: what the entries are, for messages (``"tuner"``).
        group: the entry-point group searched for external plug-ins, or ``None``.
    """

    def __init__(self, kind: str, group: str | None = None):
        self.kind = kind
        self.group = group
        self._targets: dict[str, str | Callable[..., T]] = {}
        self._loaded: dict[str, Callable[..., T]] = {}
        self._scanned = False

    def register(
        self, name: str, target: str | Callable[..., T], *, overwrite: bool = False
    ) -> None:
        """Add ``name``; ``target`` is a factory or a lazy ``"module:attr"`` string."""
        if not isinstance(name, str) or not name:
            raise InvalidConfiguration(f"A {self.kind} name must be a non-empty string.")
        if name in self._targets and not overwrite and self._targets[name] != target:
            raise InvalidConfiguration(
                f"A {self.kind} named {name!r} is already registered; pass overwrite=True "
                f"to replace it."
            )
        self._targets[name] = target
        self._loaded.pop(name, None)

    def _scan_entry_points(self) -> None:
        if self._scanned or self.group is None:
            return
        self._scanned = True
        for ep in metadata.entry_points(group=self.group):
            self._targets.setdefault(ep.name, ep.value)

    def names(self) -> list[str]:
        """Every registered name, entry points included, sorted."""
        self._scan_entry_points()
        return sorted(self._targets)

    def __contains__(self, name: object) -> bool:
        return name in self.names()

    def target(self, name: str) -> str | Callable[..., T]:
        """The registered target of ``name`` (not imported)."""
        self._scan_entry_points()
        if name not in self._targets:
            raise UnknownName(self.kind, name, self._targets)
        return self._targets[name]

    def get(self, name: str) -> Callable[..., T]:
        """The factory registered as ``name``, importing it on first use."""
        if name in self._loaded:
            return self._loaded[name]
        target = self.target(name)
        factory = load_target(target) if isinstance(target, str) else target
        self._loaded[name] = factory
        return factory

    def option_names(self, name: str, *, positional: int = 0) -> frozenset[str] | None:
        """The keyword options the entry ``name`` takes after ``positional`` positional
        arguments; ``None`` when it takes any (see :func:`~gains_core.options.accepted_options`)."""
        return accepted_options(self.get(name), positional=positional)

    def check_options(
        self,
        name: str,
        options: Mapping[str, Any],
        *,
        positional: int = 0,
        reserved: Mapping[str, str] | None = None,
    ) -> None:
        """Refuse option names the entry ``name`` does not take (without building it).

        Raises:
            UnknownName: ``name`` is not registered.
            UnknownOption: an option without a name or one ``name`` does not take; the
                message lists the valid options.
            InvalidConfiguration: a ``reserved`` option (one the caller sets itself).
        """
        valid = self.option_names(name, positional=positional)
        check_options(self.kind, name, options, valid, reserved=reserved)

    def make(self, name: str, *args: Any, **kwargs: Any) -> T:
        """Build the entry ``name`` with the given arguments, once the keyword options'
        names are checked (:meth:`check_options`)."""
        self.check_options(name, kwargs, positional=len(args))
        return self.get(name)(*args, **kwargs)
