"""Gain spaces: named, bounded, discretized controller gains.

A :class:`GainSpace` is the set of actions :math:`\\mathcal{A}` of the paper: ``v`` named
gains, each with physical bounds ``[low, high]`` and ``d_i`` grid levels. Three coordinate
systems are used throughout the project:

* **value** -- physical gains, shape ``(..., v)``, in each gain's unit;
* **index** -- integer grid indices, shape ``(..., v)``, ``0 <= index[i] < d_i``;
* **unit**  -- normalized coordinates in ``[0, 1]^v`` (``index / (d_i - 1)`` on the grid).

Tuners work on the grid; environments accept any in-bounds value (the paper's learned
gains are not all on its grid).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration, InvalidGains, UnknownName

__all__ = ["Gain", "GainSpace", "amber_space", "cassie_space", "make_space", "SPACES"]


@dataclass(frozen=True)
class Gain:
    """One tunable gain.

    Attributes:
        name: identifier, unique within a space (e.g. ``"q_knee_pos"``).
        low, high: physical bounds, ``low < high``.
        levels: number of grid values ``d_i >= 2`` (endpoints included).
        unit: physical unit, for display only.
        description: one line for people.
    """

    name: str
    low: float
    high: float
    levels: int
    unit: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise InvalidConfiguration(f"A gain needs a non-empty string name, got {self.name!r}.")
        low = values.real(f"Gain {self.name!r}: low", self.low)
        high = values.real(f"Gain {self.name!r}: high", self.high)
        if not low < high:
            raise InvalidConfiguration(
                f"Gain {self.name!r}: bounds must be finite with low < high, "
                f"got [{self.low}, {self.high}]."
            )
        values.integer(f"Gain {self.name!r}: levels", self.levels, minimum=2)

    @property
    def grid(self) -> np.ndarray:
        """The ``levels`` grid values, shape ``(d_i,)``."""
        return np.linspace(self.low, self.high, int(self.levels))


@dataclass(frozen=True)
class GainSpace:
    """A box of named gains with a per-dimension grid.

    Args:
        gains: the gains, in order.
        name: identifier of the space (``"amber"``, ``"cassie"``, ...).
    """

    gains: tuple[Gain, ...]
    name: str = "custom"
    _lows: np.ndarray = field(init=False, repr=False, compare=False)
    _highs: np.ndarray = field(init=False, repr=False, compare=False)
    _levels: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        gains = tuple(self.gains)
        if not gains:
            raise InvalidConfiguration("A GainSpace needs at least one gain.")
        if not all(isinstance(g, Gain) for g in gains):
            raise InvalidConfiguration("GainSpace.gains must be Gain instances.")
        names = [g.name for g in gains]
        if len(set(names)) != len(names):
            raise InvalidConfiguration(f"Gain names must be unique, got {names}.")
        object.__setattr__(self, "gains", gains)
        object.__setattr__(self, "_lows", np.array([g.low for g in gains], dtype=float))
        object.__setattr__(self, "_highs", np.array([g.high for g in gains], dtype=float))
        object.__setattr__(self, "_levels", np.array([g.levels for g in gains], dtype=np.int64))

    # ------------------------------------------------------------------ description
    @property
    def dim(self) -> int:
        """Number of gains ``v``."""
        return len(self.gains)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(g.name for g in self.gains)

    @property
    def low(self) -> np.ndarray:
        """Lower bounds, shape ``(v,)``."""
        return self._lows.copy()

    @property
    def high(self) -> np.ndarray:
        """Upper bounds, shape ``(v,)``."""
        return self._highs.copy()

    @property
    def levels(self) -> np.ndarray:
        """Grid sizes ``d``, shape ``(v,)``."""
        return self._levels.copy()

    @property
    def size(self) -> int:
        """Number of grid actions ``|A| = prod(d)`` (a Python int, may exceed 2**31)."""
        return math.prod(int(d) for d in self._levels)

    def grid(self, i: int | str) -> np.ndarray:
        """Grid values of gain ``i`` (position or name), shape ``(d_i,)``."""
        return self.gains[self._position(i)].grid

    def _position(self, i: int | str) -> int:
        if isinstance(i, str):
            if i not in self.names:
                raise UnknownName("gain", i, self.names)
            return self.names.index(i)
        if not 0 <= int(i) < self.dim:
            raise InvalidGains(f"Gain position {i} out of range 0..{self.dim - 1}.")
        return int(i)

    # ------------------------------------------------------------------ validation
    def validate(self, values: Any, *, on_grid: bool = False, atol: float = 1e-9) -> np.ndarray:
        """Check a gain vector and return it as a float array of shape ``(v,)``.

        Raises:
            InvalidGains: wrong shape, non-finite, out of bounds, or (with ``on_grid``)
                not a grid point. The message names the offending gains.
        """
        if isinstance(values, Mapping):
            values = self.from_dict(values)
        try:
            x = np.asarray(values, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidGains(
                f"Gains for space {self.name!r} must be {self.dim} numbers "
                f"({', '.join(self.names)}); got {values!r}."
            ) from exc
        if x.shape != (self.dim,):
            raise InvalidGains(
                f"Gains for space {self.name!r} must have shape ({self.dim},) in the order "
                f"({', '.join(self.names)}); got shape {x.shape}."
            )
        bad = ~np.isfinite(x)
        if bad.any():
            names = [n for n, b in zip(self.names, bad, strict=True) if b]
            raise InvalidGains(f"Gains must be finite; {', '.join(names)} are NaN or infinite.")
        span = self._highs - self._lows
        tol = atol * np.maximum(span, 1.0)
        out = (x < self._lows - tol) | (x > self._highs + tol)
        if out.any():
            parts = [
                f"{g.name}={v:g} not in [{g.low:g}, {g.high:g}]"
                for g, v, o in zip(self.gains, x, out, strict=True)
                if o
            ]
            raise InvalidGains("Gains out of bounds: " + "; ".join(parts) + ".")
        x = np.clip(x, self._lows, self._highs)
        if on_grid:
            self.value_to_index(x, atol=atol)
        return x

    # ------------------------------------------------------------------ conversions
    def index_to_value(self, index: Any) -> np.ndarray:
        """Grid indices ``(..., v)`` -> physical values ``(..., v)``."""
        idx = self._check_index(index)
        return self._lows + idx / (self._levels - 1) * (self._highs - self._lows)

    def index_to_unit(self, index: Any) -> np.ndarray:
        """Grid indices ``(..., v)`` -> unit coordinates ``(..., v)`` in ``[0, 1]``."""
        idx = self._check_index(index)
        return idx / (self._levels - 1)

    def unit_to_index(self, unit: Any) -> np.ndarray:
        """Unit coordinates ``(..., v)`` -> nearest grid indices ``(..., v)`` (clipped)."""
        u = np.asarray(unit, dtype=float)
        idx = np.rint(np.clip(u, 0.0, 1.0) * (self._levels - 1))
        return idx.astype(np.int64)

    def to_unit(self, values: Any) -> np.ndarray:
        """Physical values ``(..., v)`` -> unit coordinates ``(..., v)`` (not clipped)."""
        x = np.asarray(values, dtype=float)
        return (x - self._lows) / (self._highs - self._lows)

    def from_unit(self, unit: Any) -> np.ndarray:
        """Unit coordinates ``(..., v)`` -> physical values ``(..., v)`` (not snapped)."""
        u = np.asarray(unit, dtype=float)
        return self._lows + u * (self._highs - self._lows)

    def value_to_index(self, values: Any, *, atol: float = 1e-9) -> np.ndarray:
        """Physical values on the grid ``(..., v)`` -> indices ``(..., v)``.

        Raises:
            InvalidGains: a value is not within ``atol`` (relative to the grid step) of
                a grid point; :meth:`snap` rounds instead.
        """
        raw = self.to_unit(values) * (self._levels - 1)
        idx = np.rint(raw)
        off = np.abs(raw - idx) > atol * 1e3
        if np.any(off) or np.any(idx < 0) or np.any(idx > self._levels - 1):
            raise InvalidGains(
                f"Gains {np.asarray(values).tolist()} are not on the grid of space "
                f"{self.name!r} (levels {self._levels.tolist()}); use GainSpace.snap()."
            )
        return idx.astype(np.int64)

    def snap(self, values: Any) -> np.ndarray:
        """Physical values -> the nearest grid values (clipped to the bounds)."""
        return self.index_to_value(self.unit_to_index(self.to_unit(values)))

    def ravel(self, index: Any) -> np.ndarray:
        """Grid indices ``(..., v)`` -> flat action numbers ``(...)`` in ``[0, |A|)``."""
        idx = self._check_index(index)
        return np.ravel_multi_index(tuple(np.moveaxis(idx, -1, 0)), tuple(self._levels))

    def unravel(self, flat: Any) -> np.ndarray:
        """Flat action numbers ``(...)`` -> grid indices ``(..., v)``."""
        return np.stack(np.unravel_index(np.asarray(flat), tuple(self._levels)), axis=-1)

    def sample_index(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Uniform random grid indices, shape ``(v,)`` or ``(n, v)``."""
        shape = (self.dim,) if n is None else (int(n), self.dim)
        return rng.integers(0, self._levels, size=shape, dtype=np.int64)

    def _check_index(self, index: Any) -> np.ndarray:
        idx = np.asarray(index)
        if idx.shape[-1:] != (self.dim,):
            raise InvalidGains(
                f"Grid indices for space {self.name!r} must have last dimension {self.dim}, "
                f"got shape {idx.shape}."
            )
        if not np.issubdtype(idx.dtype, np.integer):
            if not np.all(np.isfinite(idx)) or np.any(idx != np.rint(idx)):
                raise InvalidGains(f"Grid indices must be integers, got {idx.tolist()}.")
            idx = idx.astype(np.int64)
        if np.any(idx < 0) or np.any(idx >= self._levels):
            raise InvalidGains(
                f"Grid indices {idx.tolist()} out of range; levels are {self._levels.tolist()}."
            )
        return idx

    # ------------------------------------------------------------------ dict forms
    def as_dict(self, values: Any) -> dict[str, float]:
        """A gain vector ``(v,)`` as ``{name: value}`` (any other shape raises InvalidGains)."""
        x = np.asarray(values, dtype=float)
        if x.shape != (self.dim,):
            raise InvalidGains(
                f"Gains for space {self.name!r} must have shape ({self.dim},) in the order "
                f"({', '.join(self.names)}); got shape {x.shape}."
            )
        return {n: float(v) for n, v in zip(self.names, x, strict=True)}

    def from_dict(self, mapping: Mapping[str, float]) -> np.ndarray:
        """``{name: value}`` -> vector ``(v,)``; every name must be given exactly."""
        unknown = set(mapping) - set(self.names)
        if unknown:
            raise UnknownName("gain", sorted(unknown)[0], self.names)
        missing = [n for n in self.names if n not in mapping]
        if missing:
            raise InvalidGains(f"Missing gains for space {self.name!r}: {', '.join(missing)}.")
        return np.array([float(mapping[n]) for n in self.names])

    def to_config(self) -> dict[str, Any]:
        """JSON-ready description; :meth:`from_config` inverts it."""
        return {
            "name": self.name,
            "gains": [
                {
                    "name": g.name,
                    "low": g.low,
                    "high": g.high,
                    "levels": int(g.levels),
                    "unit": g.unit,
                    "description": g.description,
                }
                for g in self.gains
            ],
        }

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> GainSpace:
        try:
            gains = tuple(Gain(**dict(g)) for g in config["gains"])
            return cls(gains, name=str(config.get("name", "custom")))
        except (KeyError, TypeError) as exc:
            raise InvalidConfiguration(f"Not a GainSpace configuration: {config!r}") from exc

    def refined(self, factor: int) -> GainSpace:
        """The same bounds on a grid ``factor`` times finer: ``(d_i - 1) * factor + 1``
        levels per gain, so every level of this grid is one of the new grid's (every
        ``factor``-th); named ``"<name>-x<factor>"``."""
        if isinstance(factor, bool) or int(factor) != factor or factor < 1:
            raise InvalidConfiguration(f"factor must be an integer >= 1, got {factor!r}.")
        gains = tuple(
            Gain(g.name, g.low, g.high, (int(g.levels) - 1) * int(factor) + 1, g.unit)
            for g in self.gains
        )
        return GainSpace(gains, name=f"{self.name}-x{int(factor)}")

    @classmethod
    def box(
        cls,
        low: Sequence[float],
        high: Sequence[float],
        levels: Sequence[int] | int,
        names: Iterable[str] | None = None,
        name: str = "box",
    ) -> GainSpace:
        """A space from bounds arrays; names default to ``a1 .. av``."""
        low = list(low)
        high = list(high)
        if len(low) != len(high):
            raise InvalidConfiguration("low and high must have the same length.")
        lv = [int(levels)] * len(low) if np.isscalar(levels) else list(levels)  # type: ignore[arg-type]
        nm = list(names) if names is not None else [f"a{i + 1}" for i in range(len(low))]
        if not (len(lv) == len(nm) == len(low)):
            raise InvalidConfiguration("levels and names must match the number of bounds.")
        return cls(
            tuple(Gain(n, lo, hi, d) for n, lo, hi, d in zip(nm, low, high, lv, strict=True)), name
        )


def amber_space() -> GainSpace:
    """The paper's AMBER CLF-QP+ action space (6 gains, d = [4, 4, 5, 5, 4, 5])."""
    return GainSpace(
        (
            Gain("q_knee_pos", 100.0, 1500.0, 4, "", "Q entry of the knee position outputs (a1)"),
            Gain("q_hip_pos", 100.0, 1500.0, 4, "", "Q entry of the hip position outputs (a2)"),
            Gain("q_knee_vel", 10.0, 300.0, 5, "", "Q entry of the knee velocity outputs (a3)"),
            Gain("q_hip_vel", 10.0, 300.0, 5, "", "Q entry of the hip velocity outputs (a4)"),
            Gain("epsilon", 0.08, 0.2, 4, "s", "RES-CLF convergence parameter epsilon (a5)"),
            Gain("w_vdot", 1.0, 5.0, 5, "", "weight of the V-dot term in the QP cost (a6)"),
        ),
        name="amber",
    )


def cassie_space() -> GainSpace:
    """The paper's Cassie ID-CLF-QP+ action space (12 gains, d = 8)."""
    spec = [
        ("q_pelvis_roll_pos", 2000, 12000, "pelvis roll position (a1)"),
        ("q_pelvis_pitch_pos", 2000, 12000, "pelvis pitch position (a2)"),
        ("q_stance_length_pos", 4000, 15000, "stance leg length position (a3)"),
        ("q_swing_length_pos", 4000, 20000, "swing leg length position (a4)"),
        ("q_swing_angle_pos", 1000, 10000, "swing leg angle position (a5)"),
        ("q_swing_roll_pos", 1000, 8000, "swing leg roll position (a6)"),
        ("q_pelvis_roll_vel", 5, 200, "pelvis roll velocity (a7)"),
        ("q_pelvis_pitch_vel", 5, 200, "pelvis pitch velocity (a8)"),
        ("q_stance_length_vel", 50, 500, "stance leg length velocity (a9)"),
        ("q_swing_length_vel", 50, 500, "swing leg length velocity (a10)"),
        ("q_swing_angle_vel", 10, 200, "swing leg angle velocity (a11)"),
        ("q_swing_roll_vel", 5, 150, "swing leg roll velocity (a12)"),
    ]
    return GainSpace(
        tuple(Gain(n, float(lo), float(hi), 8, "", "Q entry of the " + d) for n, lo, hi, d in spec),
        name="cassie",
    )


SPACES = {"amber": amber_space, "cassie": cassie_space}


def make_space(name: str) -> GainSpace:
    """A named paper space: ``"amber"`` or ``"cassie"``."""
    if name not in SPACES:
        raise UnknownName("gain space", name, SPACES)
    return SPACES[name]()
