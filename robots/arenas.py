"""The ground a robot walks on, added to its PyMJCF model (``dm_control.mjcf``).

An arena adds its geoms (and any asset they need) to a robot's
:class:`dm_control.mjcf.RootElement`; the robot's own model stays the same. Every ground
geom's name starts with :data:`GROUND_PREFIX` (the main one is ``"floor"``), so the
simulators find all of them with :func:`ground_geoms`. The controllers are never told about
the ground: as on the real robots, they assume flat ground at ``z = 0``.

Family (:data:`ARENAS`; the environments' ``terrain=`` option takes a name or a mapping):

* :class:`Flat` -- an infinite plane at ``z = 0`` (the default);
* :class:`Slope` -- flat up to ``start`` [m] along ``x``, then a ramp of ``angle`` [deg]
  (up if positive, down if negative);
* :class:`Rough` -- a seeded heightfield: zero-mean, band-limited heights of RMS
  ``amplitude`` [m] with wavelength ``wavelength`` [m], faded to flat within
  ``flat_radius`` [m] of the start so that the robot starts on level ground;
* :class:`Step` -- flat, then a box of ``height`` [m] from ``start`` [m] along ``x``: a step
  (``length=None``, the rest of the way) or a curb ``length`` [m] long.

An arena that needs data after compiling (the heightfield's heights) fills it in
:meth:`Arena.prepare`; :func:`compile_model` does both steps.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, fields
from functools import cached_property
from typing import Any, ClassVar

import mujoco
import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration, UnknownName

__all__ = [
    "Arena",
    "Flat",
    "Slope",
    "Rough",
    "Step",
    "ARENAS",
    "FLAT",
    "GROUND_PREFIX",
    "as_arena",
    "compile_model",
    "ground_geoms",
]

#: Every ground geom's name starts with this.
GROUND_PREFIX = "floor"
#: Half-extent of the finite ground pieces along x and y [m].
_HALF = 50.0
#: Level ground the robots start on: a slope or a step begins at least this far ahead [m].
START_CLEAR = 0.3
#: Thickness of box-shaped ground pieces [m].
_THICK = 0.5


@dataclass(frozen=True)
class Arena(ABC):
    """Base of the ground family; subclasses set :attr:`kind` and :meth:`add_geoms`."""

    kind: ClassVar[str] = ""

    def add_to(self, root, *, friction, material: str | None = "grid") -> None:
        """Add this ground to ``root`` (a ``dm_control.mjcf.RootElement``).

        Args:
            root: the robot's model; its default class applies to the ground's geoms.
            friction: MuJoCo ``friction`` (sliding, torsional, rolling) of the ground (3,).
            material: name of a material of ``root`` for the ground, or ``None``.
        """
        common = {"contype": 1, "conaffinity": 1, "friction": [float(f) for f in friction]}
        if material is not None:
            common["material"] = material
        self.add_geoms(root, common)

    @abstractmethod
    def add_geoms(self, root, common: dict[str, Any]) -> None:
        """Add the ground's geoms (named ``floor*``) with the ``common`` attributes."""

    def prepare(self, model: mujoco.MjModel) -> None:  # noqa: B027 - optional hook
        """Fill what the compiled ``model`` needs from this arena (default: nothing)."""

    def ground_height(self, x: float, y: float = 0.0) -> float:
        """Ground height under ``(x, y)`` [m] (the top surface, ignoring other pieces)."""
        return 0.0

    def highest_height(self) -> float:
        """The highest ground height anywhere [m] (0 or above): a fall check looks up the
        ground under the robot only when the robot is within its fall height of this."""
        return 0.0

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **{f.name: getattr(self, f.name) for f in fields(self)}}


@dataclass(frozen=True)
class Flat(Arena):
    """An infinite plane at ``z = 0``."""

    kind: ClassVar[str] = "flat"

    def add_geoms(self, root, common: dict[str, Any]) -> None:
        root.worldbody.add("geom", name="floor", type="plane", size=[0, 0, 0.05], **common)


FLAT = Flat()


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise InvalidConfiguration(message)


def _box(root, name: str, common, *, x0: float, x1: float, top: float, angle: float = 0.0):
    """A box whose top face runs from ``x0`` to ``x1`` at height ``top`` at ``x0``, tilted up
    by ``angle`` [rad] about ``-y`` (so its top rises along ``+x`` for a positive angle)."""
    half_len = 0.5 * (x1 - x0) / math.cos(angle)
    c, s = math.cos(angle), math.sin(angle)
    # centre of the top face, then down half the thickness along the box's own normal
    cx = x0 + c * half_len
    cz = top + s * half_len
    cx += s * 0.5 * _THICK
    cz -= c * 0.5 * _THICK
    root.worldbody.add(
        "geom",
        name=name,
        type="box",
        size=[half_len, _HALF, 0.5 * _THICK],
        pos=[cx, 0.0, cz],
        quat=[math.cos(-angle / 2), 0.0, math.sin(-angle / 2), 0.0],
        **common,
    )


@dataclass(frozen=True)
class Slope(Arena):
    """Flat ground up to ``start`` [m] along ``x``, then a ramp of ``angle`` [deg] (positive:
    uphill) for ``length`` [m] (along the ramp's horizontal projection)."""

    kind: ClassVar[str] = "slope"
    angle: float = 5.0
    start: float = 1.0
    length: float = 20.0

    def __post_init__(self) -> None:
        _check(math.isfinite(self.angle) and abs(self.angle) <= 30.0,
               f"slope angle must be within +-30 deg, got {self.angle}.")  # fmt: skip
        _check(math.isfinite(self.start) and START_CLEAR <= self.start <= 20.0,
               f"slope start must be in [{START_CLEAR}, 20] m (the robots start on level "
               f"ground at x = 0), got {self.start}.")  # fmt: skip
        _check(math.isfinite(self.length) and 0.0 < self.length <= 2 * _HALF,
               f"slope length must be in (0, {2 * _HALF}] m, got {self.length}.")  # fmt: skip

    def add_geoms(self, root, common: dict[str, Any]) -> None:
        a = math.radians(self.angle)
        _box(root, "floor", common, x0=-_HALF, x1=self.start, top=0.0)
        _box(root, "floor_ramp", common, x0=self.start, x1=self.start + self.length, top=0.0,
             angle=a)  # fmt: skip
        top = self.ground_height(self.start + self.length)
        _box(root, "floor_top", common, x0=self.start + self.length, x1=_HALF + self.length,
             top=top)  # fmt: skip

    def highest_height(self) -> float:
        return max(0.0, self.ground_height(self.start + self.length))

    def ground_height(self, x: float, y: float = 0.0) -> float:
        run = min(max(x - self.start, 0.0), self.length)
        return run * math.tan(math.radians(self.angle))


@dataclass(frozen=True)
class Step(Arena):
    """Flat ground with a box of ``height`` [m] from ``start`` [m] along ``x``: a step up
    (``length=None``: the rest of the way) or a curb ``length`` [m] long."""

    kind: ClassVar[str] = "step"
    height: float = 0.03
    start: float = 1.0
    length: float | None = None

    def __post_init__(self) -> None:
        _check(math.isfinite(self.height) and 0.0 < self.height <= 0.3,
               f"step height must be in (0, 0.3] m, got {self.height}.")  # fmt: skip
        _check(math.isfinite(self.start) and START_CLEAR <= self.start <= 20.0,
               f"step start must be in [{START_CLEAR}, 20] m (the robots start on level "
               f"ground at x = 0), got {self.start}.")  # fmt: skip
        _check(self.length is None or (math.isfinite(self.length) and 0.0 < self.length <= 20.0),
               f"step length must be in (0, 20] m or None, got {self.length}.")  # fmt: skip

    def add_geoms(self, root, common: dict[str, Any]) -> None:
        root.worldbody.add("geom", name="floor", type="plane", size=[0, 0, 0.05], **common)
        end = self.start + (self.length if self.length is not None else 2 * _HALF)
        _box(root, "floor_step", common, x0=self.start, x1=end, top=self.height)

    def highest_height(self) -> float:
        return self.height

    def ground_height(self, x: float, y: float = 0.0) -> float:
        end = self.start + (self.length if self.length is not None else math.inf)
        return self.height if self.start <= x <= end else 0.0


@dataclass(frozen=True)
class Rough(Arena):
    """Seeded rough ground: a heightfield of RMS ``amplitude`` [m] whose bumps are about
    ``wavelength`` [m] apart (white noise low-passed at ``1 / wavelength`` with a Gaussian
    filter in the Fourier domain, then scaled to the RMS), flat within ``flat_radius`` [m]
    of the origin (a smooth fade over another ``flat_radius``). The field covers
    ``x`` in ``[-extent / 4, 3 extent / 4]`` and ``y`` in ``[-extent / 4, extent / 4]`` [m]
    at a spacing of ``wavelength / 8``; the same ``seed`` gives the same ground."""

    kind: ClassVar[str] = "rough"
    amplitude: float = 0.01
    wavelength: float = 0.5
    seed: int = 0
    flat_radius: float = 0.4
    extent: float = 16.0

    def __post_init__(self) -> None:
        _check(math.isfinite(self.amplitude) and 0.0 <= self.amplitude <= 0.1,
               f"rough amplitude must be in [0, 0.1] m, got {self.amplitude}.")  # fmt: skip
        _check(math.isfinite(self.wavelength) and 0.1 <= self.wavelength <= 5.0,
               f"rough wavelength must be in [0.1, 5] m, got {self.wavelength}.")  # fmt: skip
        _check(math.isfinite(self.flat_radius) and 0.0 <= self.flat_radius <= 2.0,
               f"rough flat_radius must be in [0, 2] m, got {self.flat_radius}.")  # fmt: skip
        _check(math.isfinite(self.extent) and 2.0 <= self.extent <= 40.0,
               f"rough extent must be in [2, 40] m, got {self.extent}.")  # fmt: skip
        _check(int(self.seed) == self.seed and self.seed >= 0,
               f"rough seed must be a non-negative integer, got {self.seed}.")  # fmt: skip

    @property
    def _grid(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates along x (ncol,) and y (nrow,) [m]."""
        h = self.wavelength / 8.0
        nx = int(math.ceil(self.extent / h)) + 1
        ny = int(math.ceil(0.5 * self.extent / h)) + 1
        x = np.linspace(-0.25 * self.extent, 0.75 * self.extent, nx)
        y = np.linspace(-0.25 * self.extent, 0.25 * self.extent, ny)
        return x, y

    @cached_property
    def heights(self) -> np.ndarray:
        """Ground heights on the grid ``(nrow = len(y), ncol = len(x))`` [m]."""
        x, y = self._grid
        rng = np.random.default_rng([int(self.seed), 0xA4E7A])
        noise = rng.standard_normal((len(y), len(x)))
        fy = np.fft.fftfreq(len(y), d=y[1] - y[0])
        fx = np.fft.rfftfreq(len(x), d=x[1] - x[0])
        f2 = fy[:, None] ** 2 + fx[None, :] ** 2
        smooth = np.fft.irfft2(np.fft.rfft2(noise) * np.exp(-0.5 * f2 * self.wavelength**2),
                               s=noise.shape)  # fmt: skip
        smooth -= smooth.mean()
        rms = float(np.sqrt(np.mean(smooth**2)))
        z = smooth * (self.amplitude / rms if rms > 0 else 0.0)
        r = np.hypot(x[None, :], y[:, None])
        if self.flat_radius > 0:
            s = np.clip((r - self.flat_radius) / self.flat_radius, 0.0, 1.0)
            z *= s * s * (3.0 - 2.0 * s)  # smoothstep fade to level ground at the start
        return z

    def _range(self) -> tuple[float, float]:
        """Lowest height and the height span of the field [m]."""
        z = self.heights
        lo, hi = float(z.min()), float(z.max())
        return lo, max(hi - lo, 1e-6)

    def add_geoms(self, root, common: dict[str, Any]) -> None:
        x, y = self._grid
        lo, span = self._range()
        root.asset.add(
            "hfield", name="floor_terrain", nrow=len(y), ncol=len(x),
            size=[0.5 * (x[-1] - x[0]), 0.5 * (y[-1] - y[0]), span, _THICK],
        )  # fmt: skip
        centre = [0.5 * (x[0] + x[-1]), 0.5 * (y[0] + y[-1]), lo]
        root.worldbody.add("geom", name="floor", type="hfield", hfield="floor_terrain",
                           pos=centre, **common)  # fmt: skip

    def prepare(self, model: mujoco.MjModel) -> None:  # noqa: B027 - optional hook
        hid = model.hfield("floor_terrain").id
        lo, span = self._range()
        z = (self.heights - lo) / span
        adr, n = model.hfield_adr[hid], model.hfield_nrow[hid] * model.hfield_ncol[hid]
        model.hfield_data[adr : adr + n] = z.ravel()  # row-major: y rows, x columns

    def highest_height(self) -> float:
        return max(0.0, float(self.heights.max()))

    def ground_height(self, x: float, y: float = 0.0) -> float:
        gx, gy = self._grid
        z = self.heights
        i = float(np.interp(y, gy, np.arange(len(gy))))
        j = float(np.interp(x, gx, np.arange(len(gx))))
        i0, j0 = min(int(i), len(gy) - 2), min(int(j), len(gx) - 2)
        a, b = i - i0, j - j0
        return float((1 - a) * ((1 - b) * z[i0, j0] + b * z[i0, j0 + 1])
                     + a * ((1 - b) * z[i0 + 1, j0] + b * z[i0 + 1, j0 + 1]))  # fmt: skip


#: The ground family by name (the ``terrain=`` option's names; ``"curb"`` is a 4 cm step
#: 0.3 m long).
ARENAS: dict[str, type[Arena]] = {"flat": Flat, "slope": Slope, "rough": Rough, "step": Step}


def as_arena(value: Any) -> Arena:
    """An :class:`Arena` from an arena, a name (``"flat"``, ``"slope"``, ``"rough"``,
    ``"step"``, ``"curb"``) or a mapping ``{"kind": name, **fields}``; ``None`` is flat."""
    if value is None:
        return FLAT
    if isinstance(value, Arena):
        return value
    if isinstance(value, str):
        if value == "curb":
            return Step(height=0.04, length=0.3)
        if value not in ARENAS:
            raise UnknownName("terrain", value, [*ARENAS, "curb"])
        return ARENAS[value]()
    if isinstance(value, Mapping):
        spec = dict(value)
        kind = spec.pop("kind", None)
        if kind not in ARENAS:
            raise UnknownName("terrain kind", str(kind), list(ARENAS))
        cls = ARENAS[kind]
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(spec) - names)
        if unknown:
            raise InvalidConfiguration(
                f"Unknown field(s) {unknown} for terrain {kind!r}; valid: {sorted(names)}."
            )
        return cls(**values.fields_of(f"terrain {kind!r}", cls, spec))
    raise InvalidConfiguration(
        f"terrain must be a name {[*ARENAS, 'curb']}, a mapping with 'kind', or an Arena; "
        f"got {value!r}."
    )


def compile_model(root, arena: Arena) -> mujoco.MjModel:
    """Compile a PyMJCF ``root`` (already holding ``arena``'s geoms) and let the arena fill
    its data (:meth:`Arena.prepare`)."""
    model = mujoco.MjModel.from_xml_string(root.to_xml_string(), assets=root.get_assets())
    arena.prepare(model)
    return model


def ground_geoms(model: mujoco.MjModel) -> frozenset[int]:
    """Ids of the ground's geoms (names starting with :data:`GROUND_PREFIX`)."""
    return frozenset(
        i for i in range(model.ngeom) if (model.geom(i).name or "").startswith(GROUND_PREFIX)
    )
