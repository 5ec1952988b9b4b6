"""A gain space from a TOML file: your own robot's gains, their grid and their safety limits.

The format::

    name = "my_robot"            # optional: the space's name (default: the file's stem)
    description = "..."          # optional

    [[gain]]                     # one table per gain, in order
    name = "kp_knee"             # required, unique
    unit = "N m/rad"             # optional, for display
    description = "..."          # optional
    lower = 100.0                # required: the tuner's search box, lower < upper
    upper = 1500.0
    levels = 8                   # grid values, endpoints included (>= 2); or instead:
    # step = 200.0               # grid spacing: upper - lower must be a multiple of it
    start = 400.0                # the safe starting value in [lower, upper]
                                 #   (default: the middle grid value, the lower of two)
    hard_lower = 50.0            # optional, <= lower: nothing below is ever sent
    hard_upper = 2000.0          # optional, >= upper: nothing above is ever sent
    max_change = 300.0           # optional, > 0: the largest change of this gain between
                                 #   two gain vectors sent to the robot

The hard limits default to ``lower`` and ``upper``. A bad file raises
:class:`~gains_core.errors.InvalidConfiguration` naming the file, the line and the field
(a missing bound, ``lower >= upper``, an unknown key with the valid ones, a start outside
the bounds, a step that does not divide the range, a TOML syntax error).
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gains_core.errors import InvalidConfiguration
from gains_core.spaces import Gain, GainSpace

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["GainLimits", "SpaceFile", "load_space_file", "parse_space_text", "GAIN_KEYS"]

#: The keys of a ``[[gain]]`` table.
GAIN_KEYS = (
    "name",
    "unit",
    "description",
    "lower",
    "upper",
    "levels",
    "step",
    "start",
    "hard_lower",
    "hard_upper",
    "max_change",
)
#: The keys at the top of the file.
TOP_KEYS = ("name", "description", "gain")


@dataclass(frozen=True)
class GainLimits:
    """The safety limits of one gain.

    Attributes:
        name: the gain.
        start: the safe starting value (sent first, and on "unsafe, stop").
        hard_lower, hard_upper: nothing outside is ever sent.
        max_change: the largest change between two sent gain vectors (``inf``: none).
    """

    name: str
    start: float
    hard_lower: float
    hard_upper: float
    max_change: float = math.inf


@dataclass(frozen=True)
class SpaceFile:
    """A loaded space file: the :class:`GainSpace` (what the tuner searches), the limits of
    each gain (in the space's order), where it came from and its text."""

    space: GainSpace
    limits: tuple[GainLimits, ...]
    source: str
    text: str

    @property
    def start(self) -> list[float]:
        """The safe starting gain vector."""
        return [lim.start for lim in self.limits]


_TABLE = re.compile(r"^\s*\[\[\s*gain\s*\]\]")
_HEADER = re.compile(r"^\s*\[")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-]+|\"[^\"]*\")\s*=")


def _lines(text: str) -> tuple[dict[str, int], list[tuple[int, dict[str, int]]]]:
    """Line numbers (1-based) of the top-level keys and, for each ``[[gain]]`` table, of its
    header and its keys."""
    top: dict[str, int] = {}
    tables: list[tuple[int, dict[str, int]]] = []
    current: dict[str, int] | None = top
    for number, line in enumerate(text.splitlines(), start=1):
        if _TABLE.match(line):
            current = {}
            tables.append((number, current))
            continue
        if _HEADER.match(line):
            current = None  # another table: not ours to locate
            continue
        m = _KEY.match(line)
        if m and current is not None:
            current.setdefault(m.group(1).strip('"'), number)
    return top, tables


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


class _Table:
    """One ``[[gain]]`` table and where its fields are in the file, for messages."""

    def __init__(self, source: str, table: dict, header: int | None, keys: dict[str, int]):
        self.source, self.table, self.header, self.keys = source, table, header, keys
        self.label = f"gain {table['name']!r}" if isinstance(table.get("name"), str) else ""

    def line(self, field: str) -> int | None:
        """The line of ``field`` in the file, else the table's header line."""
        return self.keys.get(field, self.header)

    def fail(self, field: str | None, message: str) -> InvalidConfiguration:
        line = self.header if field is None else self.line(field)
        return _error(self.source, line, f"{self.label}: {message}")


def _error(source: str, line: int | None, message: str) -> InvalidConfiguration:
    where = f", line {line}" if line else ""
    return InvalidConfiguration(f"{source}{where}: {message}")


def _toml(text: str, source: str) -> dict:
    """The TOML data of ``text``; a syntax error names its line."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        line = getattr(exc, "lineno", None)
        if line is None:  # Python < 3.14: the line is only in the message
            m = re.search(r"at line (\d+)", str(exc))
            line = int(m.group(1)) if m else None
        raise _error(source, line, f"TOML syntax error: {exc}") from exc


def _top(data: dict, top_lines: dict[str, int], source: str) -> tuple[str, list[dict]]:
    """The space's name and its ``[[gain]]`` tables, the top-level keys checked."""
    for key in data:
        if key not in TOP_KEYS:
            raise _error(
                source,
                top_lines.get(key),
                f"unknown key {key!r} at the top of the file; valid keys: {', '.join(TOP_KEYS)} "
                f"(each gain is a [[gain]] table with {', '.join(GAIN_KEYS)}).",
            )
    raw = data.get("gain")
    if not isinstance(raw, list) or not raw or not all(isinstance(g, dict) for g in raw):
        raise _error(
            source, None, "no [[gain]] tables; a space file has one [[gain]] table per gain."
        )
    name = data.get("name", Path(source).stem if source != "<space file>" else "custom")
    if not isinstance(name, str) or not name:
        raise _error(
            source, top_lines.get("name"), f"field 'name' must be a non-empty string, got {name!r}."
        )
    return name, raw


def _check_fields(t: _Table) -> None:
    """Every key known, strings and finite numbers where they belong, both bounds given."""
    for key in t.table:
        if key not in GAIN_KEYS:
            raise t.fail(key, f"unknown key {key!r}; valid keys: {', '.join(GAIN_KEYS)}.")
    for key, value in t.table.items():
        if key in ("name", "unit", "description"):
            if not isinstance(value, str):
                raise t.fail(key, f"field {key!r} must be a string, got {value!r}.")
        elif not _number(value) or not math.isfinite(value):
            raise t.fail(key, f"field {key!r} must be a finite number, got {value!r}.")
    for bound in ("lower", "upper"):
        if bound not in t.table:
            raise t.fail(bound, f"field {bound!r} is missing (a bound is required).")


def _levels(t: _Table, lower: float, upper: float) -> int:
    """The grid's number of values, from ``levels`` or from ``step``."""
    table = t.table
    if ("levels" in table) == ("step" in table):
        raise t.fail(
            "levels" if "levels" in table else None,
            "give exactly one of 'levels' (grid values) and 'step' (spacing).",
        )
    if "levels" in table:
        levels = table["levels"]
        if int(levels) != levels or levels < 2:
            raise t.fail("levels", f"field 'levels' must be an integer >= 2, got {levels}.")
        return int(levels)
    step = float(table["step"])
    if step <= 0:
        raise t.fail("step", f"field 'step' must be > 0, got {step}.")
    count = (upper - lower) / step
    if abs(count - round(count)) > 1e-9 * max(1.0, count) or round(count) < 1:
        raise t.fail(
            "step",
            f"field 'step' ({step}) must divide upper - lower "
            f"({upper - lower}) a whole number of times.",
        )
    return int(round(count)) + 1


def _limits(t: _Table, gain: Gain) -> GainLimits:
    """The gain's start, hard limits and largest change, each checked against its box."""
    table, lower, upper = t.table, gain.low, gain.high
    start = float(table.get("start", gain.grid[(gain.levels - 1) // 2]))
    if not lower <= start <= upper:
        raise t.fail("start", f"field 'start' ({start}) must lie in [{lower}, {upper}].")
    hard_lower = float(table.get("hard_lower", lower))
    hard_upper = float(table.get("hard_upper", upper))
    if hard_lower > lower:
        raise t.fail(
            "hard_lower", f"field 'hard_lower' ({hard_lower}) must be <= 'lower' ({lower})."
        )
    if hard_upper < upper:
        raise t.fail(
            "hard_upper", f"field 'hard_upper' ({hard_upper}) must be >= 'upper' ({upper})."
        )
    max_change = float(table.get("max_change", math.inf))
    if max_change <= 0:
        raise t.fail("max_change", f"field 'max_change' must be > 0, got {max_change}.")
    return GainLimits(gain.name, start, hard_lower, hard_upper, max_change)


def _gain(t: _Table) -> tuple[Gain, GainLimits]:
    """The gain of a checked-named table and its limits."""
    _check_fields(t)
    table = t.table
    lower, upper = float(table["lower"]), float(table["upper"])
    if lower >= upper:
        raise t.fail("upper", f"field 'upper' ({upper}) must be > 'lower' ({lower}).")
    levels = _levels(t, lower, upper)
    gain = Gain(
        table["name"],
        lower,
        upper,
        levels,
        str(table.get("unit", "")),
        str(table.get("description", "")),
    )
    return gain, _limits(t, gain)


def parse_space_text(text: str, source: str = "<space file>") -> SpaceFile:
    """Parse the text of a space file (``source`` names it in messages).

    Raises:
        InvalidConfiguration: a syntax error or a bad value, with the line and the field.
    """
    data = _toml(text, source)
    top_lines, tables = _lines(text)
    name, raw = _top(data, top_lines, source)
    gains: list[Gain] = []
    limits: list[GainLimits] = []
    seen: dict[str, int] = {}
    for k, table in enumerate(raw):
        header, keys = tables[k] if k < len(tables) else (None, {})
        t = _Table(source, table, header, keys)
        gname = table.get("name")
        if not isinstance(gname, str) or not gname:
            raise _error(
                source,
                t.line("name"),
                f"gain {k + 1}: field 'name' is missing or not a non-empty string.",
            )
        if gname in seen:
            raise t.fail("name", f"the name is used already (line {seen[gname]}).")
        seen[gname] = t.line("name") or 0
        gain, limit = _gain(t)
        gains.append(gain)
        limits.append(limit)
    return SpaceFile(GainSpace(tuple(gains), name=name), tuple(limits), source, text)


def load_space_file(path: str | Path, *, text: str | None = None) -> SpaceFile:
    """Load the space file at ``path`` (or parse ``text``, naming it ``path``).

    Raises:
        InvalidConfiguration: the file cannot be read, or is not a valid space file (the
            message names the file, the line and the field).
    """
    if text is None:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as exc:
            raise InvalidConfiguration(f"Cannot read the space file {path}: {exc}") from exc
    return parse_space_text(text, str(path))


def limits_config(limits: Mapping[str, GainLimits] | tuple[GainLimits, ...]) -> list[dict]:
    """JSON-ready form of the limits."""
    items = limits.values() if isinstance(limits, Mapping) else limits
    return [
        {
            "name": lim.name,
            "start": lim.start,
            "hard_lower": lim.hard_lower,
            "hard_upper": lim.hard_upper,
            "max_change": None if math.isinf(lim.max_change) else lim.max_change,
        }
        for lim in items
    ]
