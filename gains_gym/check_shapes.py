"""Hidden utilities of several shapes for the simulated check, each with a known optimum.

The paper's check has one shape, ``f(a) = -||u(a) - u(a*)||`` (:class:`DistanceUtility`).
These shapes each test one thing a tuner may be bad at. All work in unit coordinates
``u = (a - low) / (high - low)`` in ``[0, 1]^v`` of a :class:`~gains_core.spaces.GainSpace`;
every one is drawn from a ``numpy.random.Generator`` and has

* a known best grid action :attr:`~CheckShape.optimum` with utility
  :attr:`~CheckShape.optimum_value` ``= 0`` (so the regret of a guess is exactly ``-f``);
* a normalisation: ``f = raw / normaliser`` with ``normaliser = -median(raw)`` over
  :data:`CALIBRATION_ACTIONS` uniformly random grid actions of the instance, so the median
  random action has ``f = -1`` and regrets ("normalised regret" ``= -f`` of the best
  guess) are comparable across shapes and spaces;
* ``label_thresholds`` (normalised units) for the synthetic operator's 3 ordinal
  categories ("very bad" ``f <= b1`` / "neutral" / "very good" ``f > b2``), chosen per shape
  below;
* ``needs_metrics = False`` (a function of the action alone).

Shapes (``u*`` the optimum's unit coordinates, ``d = ||u - u*||_2``). The label fractions
("very bad" / "neutral" / "very good") are those of uniformly random grid actions, noise-free,
averaged over seeds 0-199, on the 12-gain Cassie-shaped space (d = 8) and on the 6-gain
AMBER-shaped one:

``distance``
    The paper's ``raw = -d`` (:class:`DistanceUtility`; the same optimum for the same
    generator). Thresholds: the paper's
    :data:`~gains_gym.operators.synthetic.DEFAULT_THRESHOLDS` ``(-1.2, -0.6)`` divided by
    the normaliser (about 1.58 with 12 gains, 1.22 with 6), so the labels are the paper's.
    Labels 91 / 9 / 0.01 % (12 gains), 51 / 46 / 2.7 % (6 gains).
``multimodal``
    ``raw = max_k (-s_k ||u - c_k|| - delta_k)``: :data:`MULTIMODAL_BUMPS` cones ("bumps")
    at distinct random grid actions ``c_k``; the global one ``c_1 = u*`` with
    ``delta_1 = 0`` and a steeper slope ``s_1 = 1.25`` (a smaller basin), the others with
    ``s_k = 1`` and tops lower by ``delta_k = rho_k ||c_k - c_1||``, ``rho = 0.2, 0.3, 0.4``;
    each top is a strict local optimum of the grid (redrawn until so). The best trap has
    ``f`` about -0.18 (12 gains) / -0.19 (6 gains); a greedy hill climber over grid
    neighbours from a random action ends on a trap from 64 % / 61 % of starts. Thresholds
    ``(-1, -delta_min / (2 normaliser))``: "very bad" is worse than the median random
    action, "very good" better than every trap (only near ``c_1``). Labels 50 / 50 /
    0.000 % (12 gains), 50 / 50 / 0.01 % (6 gains).
``irrelevant``
    ``raw = -||u_R - u*_R||`` over a random set ``R`` of :func:`relevant_count` gains
    (3 of 12, 2 of 6); the other gains have no effect. The stated optimum has ``u*_R`` and
    random grid values elsewhere (every action with ``u_R = u*_R`` is as good). Thresholds:
    the median (``-1``) and the 95th percentile of the calibration actions. Labels
    51 / 44 / 4.6 % (12 gains), 55 / 43 / 2.1 % (6 gains; the few distinct values of 2
    gains make ties at the quantiles, and the median of a fresh draw of random actions
    lies between -0.83 and -1.27 across seeds).
``scales``
    ``raw = -||w * (u - u*)||`` with per-gain weights ``w_i = 30^(p_i / (v - 1))``, ``p`` a
    random permutation of ``0 .. v-1``: log-evenly spread over exactly 30x (smallest 1).
    Thresholds: the median and the 95th percentile. Labels 50 / 45 / 5.1 % (12 gains),
    50 / 45 / 5.0 % (6 gains; there the heaviest gains dominate and the median of a fresh
    draw lies between -0.74 and -1.36 across seeds).
``one-label``
    The ``distance`` utility (the same optimum for the same generator) with thresholds at
    the 2nd and 7th percentiles of the calibration actions: nearly every action is "very
    good" (a lenient person), so the labels say little. Labels 2.1 / 5.1 / 92.8 %
    (12 gains), 2.1 / 5.1 / 92.8 % (6 gains).
``narrow``
    ``raw = -(P (1 - exp(-d^2 / (2 w^2))) + (1 - P) d / m)`` with peak width ``w = 0.15``,
    peak share ``P = 0.6`` and ``m`` the median ``d`` of random actions: a sharp peak on a
    weak slope towards it. ``f`` is about -1 at a random action, -0.71 just off the peak
    (``d = 3 w``), -0.26 one grid step of the 12-gain space away (``d = 1/7``), -0.51 at
    ``d = 0.25`` (one step of most 6-gain gains). Thresholds ``(-1, f(d = w))`` (about
    -0.27): "very good" only on the peak. Labels 50 / 50 / 0.000 % (12 gains),
    50 / 50 / 0.01 % (6 gains).

The median of the calibration actions is ``-1`` by construction; that of a fresh draw of
random actions lies within 0.05 of it on 12 gains for every shape but ``irrelevant`` (within
0.11: its 3 gains take 512 values).
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gains_core.errors import InvalidConfiguration, UnknownName
from gains_core.spaces import GainSpace
from gains_gym.operators.synthetic import DEFAULT_THRESHOLDS
from gains_gym.utilities import DistanceUtility

__all__ = [
    "CHECK_SHAPES",
    "CALIBRATION_ACTIONS",
    "CheckShape",
    "DistanceShape",
    "MultimodalShape",
    "IrrelevantShape",
    "ScalesShape",
    "OneLabelShape",
    "NarrowShape",
    "make_check_shape",
    "relevant_count",
    "label_fractions",
]

#: Random grid actions of an instance whose median sets its normaliser (and its quantile
#: thresholds).
CALIBRATION_ACTIONS = 4096
#: Number of bumps of ``multimodal`` (the global one included).
MULTIMODAL_BUMPS = 4
#: ``delta_k / ||c_k - c_1||`` of the lower bumps of ``multimodal``.
MULTIMODAL_DEPTHS = (0.2, 0.3, 0.4)
#: Slope of the global bump of ``multimodal`` (the lower bumps' is 1).
MULTIMODAL_GLOBAL_SLOPE = 1.25
#: Ratio of the largest to the smallest gain weight of ``scales``.
SCALES_SPREAD = 30.0
#: Peak width (unit coordinates) and the peak's share of the median utility of ``narrow``.
NARROW_WIDTH = 0.15
NARROW_PEAK_SHARE = 0.6
#: Quantiles of the calibration actions at the thresholds of ``one-label``.
ONE_LABEL_QUANTILES = (0.02, 0.07)
#: Quantile of the calibration actions at the upper threshold of ``irrelevant``/``scales``.
TOP_QUANTILE = 0.95


@dataclass(frozen=True)
class CheckShape(ABC):
    """A hidden utility of a check with a known optimum (see the module docstring).

    Attributes:
        space: the gain space.
        optimum: a best grid action, physical values ``(v,)``; its utility is
            :attr:`optimum_value`.
        normaliser: ``-median`` of the raw utility over the calibration actions
            (raw units, unit coordinates); the utility is ``raw / normaliser``.
        label_thresholds: the 2 increasing utility values between the synthetic operator's
            3 ordinal categories (normalised units).
    """

    space: GainSpace
    optimum: np.ndarray
    normaliser: float
    label_thresholds: tuple[float, ...]

    #: The shape's name (``"distance"``, ``"multimodal"``, ...).
    shape: ClassVar[str]
    #: The utility is a function of the action alone.
    needs_metrics: ClassVar[bool] = False
    #: The utility of :attr:`optimum` (the maximum).
    optimum_value: ClassVar[float] = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "optimum", self.space.validate(self.optimum, on_grid=True))
        if not (np.isfinite(self.normaliser) and self.normaliser > 0):
            raise InvalidConfiguration(f"normaliser must be > 0, got {self.normaliser}.")
        thr = tuple(float(b) for b in self.label_thresholds)
        if len(thr) != 2 or not all(np.isfinite(thr)) or thr[0] >= thr[1]:
            raise InvalidConfiguration(
                f"label_thresholds must be 2 finite increasing numbers, got {thr}."
            )
        object.__setattr__(self, "label_thresholds", thr)

    @property
    def optimum_unit(self) -> np.ndarray:
        """The optimum in unit coordinates ``(v,)``."""
        return self.space.to_unit(self.optimum)

    @abstractmethod
    def raw_values(self, unit: np.ndarray) -> np.ndarray:
        """Un-normalised utilities of unit coordinates ``(n, v)`` -> ``(n,)`` (0 at the
        optimum, negative elsewhere)."""

    def values(self, unit: np.ndarray) -> np.ndarray:
        """Utilities of unit coordinates ``(n, v)`` -> ``(n,)`` (normalised)."""
        unit = np.atleast_2d(np.asarray(unit, dtype=float))
        if unit.shape[-1] != self.space.dim:
            raise InvalidConfiguration(
                f"unit coordinates must have {self.space.dim} columns, got shape {unit.shape}."
            )
        return self.raw_values(unit) / self.normaliser

    def __call__(self, gains: np.ndarray, metrics: Mapping[str, float] | None = None) -> float:
        """Utility of one action ``(v,)`` (physical values; ``metrics`` is ignored)."""
        return float(self.values(self.space.to_unit(self.space.validate(gains)))[0])

    def parameters(self) -> dict[str, Any]:
        """The shape's own drawn parameters, JSON-ready."""
        return {}

    def describe(self) -> dict[str, Any]:
        """JSON-ready description: shape, optimum, normaliser, thresholds, parameters."""
        return {
            "shape": self.shape,
            "optimum": self.optimum.tolist(),
            "optimum_index": self.space.value_to_index(self.optimum).tolist(),
            "optimum_value": self.optimum_value,
            "normaliser": self.normaliser,
            "label_thresholds": list(self.label_thresholds),
            **self.parameters(),
        }

    # ------------------------------------------------------------------ construction
    @classmethod
    @abstractmethod
    def random(cls, space: GainSpace, rng: np.random.Generator) -> CheckShape:
        """An instance drawn with ``rng`` (parameters first, then the calibration actions)."""

    @classmethod
    def _calibrated(
        cls, space: GainSpace, rng: np.random.Generator, **fields: Any
    ) -> tuple[CheckShape, np.ndarray]:
        """The instance of ``fields`` normalised on fresh calibration actions, with its
        placeholder thresholds, and the calibration actions' normalised utilities."""
        draft = cls(space, normaliser=1.0, label_thresholds=(-2.0, -1.0), **fields)
        unit = space.index_to_unit(space.sample_index(rng, CALIBRATION_ACTIONS))
        raw = draft.raw_values(unit)
        normaliser = -float(np.median(raw))
        if not normaliser > 0:
            raise InvalidConfiguration(
                f"{cls.shape}: the median random action is as good as the optimum; the "
                f"space {space.name!r} is too small for this shape."
            )
        return dataclasses.replace(draft, normaliser=normaliser), raw / normaliser


def _thresholds(values: np.ndarray, low: float, high: float) -> tuple[float, float]:
    """Quantiles ``low < high`` of ``values``, kept apart if ties make them equal."""
    a, b = np.quantile(values, [low, high])
    if b <= a:
        b = a + 1e-6
    return float(a), float(b)


def _random_optimum(space: GainSpace, rng: np.random.Generator) -> np.ndarray:
    return space.index_to_value(space.sample_index(rng))


@dataclass(frozen=True)
class DistanceShape(CheckShape):
    """The paper's check ``f = -||u - u*|| / normaliser`` with the paper's labels.

    :attr:`distance` is the un-normalised :class:`DistanceUtility` (the ``check-12`` /
    ``check-6`` problems' utility); the optimum is drawn as
    :meth:`DistanceUtility.random` draws it.
    """

    shape: ClassVar[str] = "distance"

    @property
    def distance(self) -> DistanceUtility:
        """The paper's un-normalised utility ``-||u - u*||`` with the same optimum."""
        return DistanceUtility(self.space, self.optimum)

    def raw_values(self, unit: np.ndarray) -> np.ndarray:
        return -np.linalg.norm(unit - self.optimum_unit, axis=-1)

    @classmethod
    def _label_thresholds(cls, normaliser: float, values: np.ndarray) -> tuple[float, float]:
        low, high = DEFAULT_THRESHOLDS
        return low / normaliser, high / normaliser

    @classmethod
    def random(cls, space: GainSpace, rng: np.random.Generator) -> DistanceShape:
        optimum = DistanceUtility.random(space, rng).optimum
        draft, values = cls._calibrated(space, rng, optimum=optimum)
        thresholds = cls._label_thresholds(draft.normaliser, values)
        return dataclasses.replace(draft, label_thresholds=thresholds)


@dataclass(frozen=True)
class OneLabelShape(DistanceShape):
    """``distance`` with thresholds at the 2nd and 7th percentiles of random actions:
    about 93 % of them are "very good" (labels that say almost nothing)."""

    shape: ClassVar[str] = "one-label"

    @classmethod
    def _label_thresholds(cls, normaliser: float, values: np.ndarray) -> tuple[float, float]:
        return _thresholds(values, *ONE_LABEL_QUANTILES)


@dataclass(frozen=True)
class MultimodalShape(CheckShape):
    """``f = max_k (-s_k ||u - c_k|| - delta_k) / normaliser``: cones at grid actions.

    Attributes:
        centres: unit coordinates of the bumps ``(K, v)``, the global one first
            (``= u*``).
        offsets: how much lower each bump's top is, ``(K,)`` raw units, ``offsets[0] = 0``.
        global_slope: ``s_1``, the global bump's slope (the others' is 1); steeper than
            the others, so its basin is the smaller.
    """

    centres: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))
    offsets: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    global_slope: float = MULTIMODAL_GLOBAL_SLOPE

    shape: ClassVar[str] = "multimodal"

    def __post_init__(self) -> None:
        super().__post_init__()
        centres = np.asarray(self.centres, dtype=float)
        offsets = np.asarray(self.offsets, dtype=float)
        if centres.ndim != 2 or centres.shape[1] != self.space.dim or len(centres) < 2:
            raise InvalidConfiguration(
                f"centres must have shape (K >= 2, {self.space.dim}), got {centres.shape}."
            )
        if offsets.shape != (len(centres),) or offsets[0] != 0 or np.any(offsets[1:] <= 0):
            raise InvalidConfiguration(
                f"offsets must be {len(centres)} numbers, 0 then positive, got {offsets}."
            )
        if not np.allclose(centres[0], self.optimum_unit):
            raise InvalidConfiguration("The first centre must be the optimum.")
        if not (np.isfinite(self.global_slope) and self.global_slope > 0):
            raise InvalidConfiguration(f"global_slope must be > 0, got {self.global_slope}.")
        object.__setattr__(self, "centres", centres)
        object.__setattr__(self, "offsets", offsets)

    @property
    def slopes(self) -> np.ndarray:
        """Each bump's slope ``s_k`` ``(K,)`` (raw units per unit distance)."""
        slopes = np.ones(len(self.centres))
        slopes[0] = self.global_slope
        return slopes

    def raw_values(self, unit: np.ndarray) -> np.ndarray:
        dist = np.linalg.norm(unit[:, None, :] - self.centres[None, :, :], axis=-1)
        return np.max(-self.slopes * dist - self.offsets, axis=-1)

    @property
    def trap_values(self) -> np.ndarray:
        """Normalised utilities of the lower bumps' tops (the local optima) ``(K - 1,)``."""
        return -self.offsets[1:] / self.normaliser

    def parameters(self) -> dict[str, Any]:
        return {
            "centres_index": self.space.unit_to_index(self.centres).tolist(),
            "offsets": self.offsets.tolist(),
            "global_slope": self.global_slope,
            "trap_values": self.trap_values.tolist(),
        }

    @staticmethod
    def _all_strict_optima(
        centres: np.ndarray, offsets: np.ndarray, slopes: np.ndarray, step: float
    ) -> bool:
        """Whether every bump's top beats every other bump there by more than that bump
        can rise in one grid move (``slope * step``, ``step`` the largest grid step), so
        that each top is a strict local optimum of the grid."""
        dist = np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=-1)
        others = -slopes[None, :] * dist - offsets[None, :]  # [k, j]: bump j's value at c_k
        margin = -offsets[:, None] - others - slopes[None, :] * step
        np.fill_diagonal(margin, np.inf)
        return bool(np.all(margin > 0))

    @classmethod
    def random(cls, space: GainSpace, rng: np.random.Generator) -> MultimodalShape:
        step = float(np.max(1.0 / (space.levels - 1)))
        depths = np.array((0.0, *MULTIMODAL_DEPTHS))
        slopes = np.ones(MULTIMODAL_BUMPS)
        slopes[0] = MULTIMODAL_GLOBAL_SLOPE
        for _ in range(1000):
            index = space.sample_index(rng, MULTIMODAL_BUMPS)
            centres = space.index_to_unit(index)
            offsets = depths * np.linalg.norm(centres - centres[0], axis=-1)
            if np.all(offsets[1:] > 0) and cls._all_strict_optima(centres, offsets, slopes, step):
                break
        else:  # pragma: no cover - only on tiny spaces
            raise InvalidConfiguration(
                f"multimodal: found no {MULTIMODAL_BUMPS} separated bumps on {space.name!r}."
            )
        optimum = space.index_to_value(index[0])
        draft, _ = cls._calibrated(space, rng, optimum=optimum, centres=centres, offsets=offsets)
        upper = -float(np.min(offsets[1:])) / (2.0 * draft.normaliser)
        return dataclasses.replace(draft, label_thresholds=(-1.0, upper))


def relevant_count(dim: int) -> int:
    """Gains that matter in ``irrelevant``: a quarter of ``dim``, at least 2 (3 of 12)."""
    return max(2, round(dim / 4))


@dataclass(frozen=True)
class IrrelevantShape(CheckShape):
    """``f = -||u_R - u*_R|| / normaliser``: only the gains ``R`` matter.

    Attributes:
        relevant: positions of the gains that matter, sorted.
    """

    relevant: tuple[int, ...] = ()

    shape: ClassVar[str] = "irrelevant"

    def __post_init__(self) -> None:
        super().__post_init__()
        relevant = tuple(sorted(int(i) for i in self.relevant))
        if not relevant or len(set(relevant)) != len(relevant):
            raise InvalidConfiguration(f"relevant must be distinct positions, got {relevant}.")
        if relevant[0] < 0 or relevant[-1] >= self.space.dim:
            raise InvalidConfiguration(f"relevant positions out of range: {relevant}.")
        object.__setattr__(self, "relevant", relevant)

    @property
    def irrelevant(self) -> tuple[int, ...]:
        """Positions of the gains without effect."""
        return tuple(i for i in range(self.space.dim) if i not in self.relevant)

    def raw_values(self, unit: np.ndarray) -> np.ndarray:
        idx = list(self.relevant)
        return -np.linalg.norm(unit[:, idx] - self.optimum_unit[idx], axis=-1)

    def parameters(self) -> dict[str, Any]:
        return {
            "relevant": list(self.relevant),
            "relevant_names": [self.space.names[i] for i in self.relevant],
        }

    @classmethod
    def random(cls, space: GainSpace, rng: np.random.Generator) -> IrrelevantShape:
        optimum = _random_optimum(space, rng)
        relevant = tuple(
            int(i) for i in rng.choice(space.dim, relevant_count(space.dim), replace=False)
        )
        draft, values = cls._calibrated(space, rng, optimum=optimum, relevant=relevant)
        return dataclasses.replace(draft, label_thresholds=_thresholds(values, 0.5, TOP_QUANTILE))


@dataclass(frozen=True)
class ScalesShape(CheckShape):
    """``f = -||w * (u - u*)|| / normaliser`` with weights spread over :data:`SCALES_SPREAD`.

    Attributes:
        weights: per-gain weights ``(v,)`` (dimensionless; smallest 1, largest 30).
    """

    weights: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))

    shape: ClassVar[str] = "scales"

    def __post_init__(self) -> None:
        super().__post_init__()
        weights = np.asarray(self.weights, dtype=float)
        if weights.shape != (self.space.dim,) or not np.all(weights > 0):
            raise InvalidConfiguration(
                f"weights must be {self.space.dim} positive numbers, got {weights}."
            )
        object.__setattr__(self, "weights", weights)

    def raw_values(self, unit: np.ndarray) -> np.ndarray:
        return -np.linalg.norm(self.weights * (unit - self.optimum_unit), axis=-1)

    def parameters(self) -> dict[str, Any]:
        return {"weights": self.weights.tolist()}

    @classmethod
    def random(cls, space: GainSpace, rng: np.random.Generator) -> ScalesShape:
        optimum = _random_optimum(space, rng)
        order = rng.permutation(space.dim)
        weights = SCALES_SPREAD ** (order / max(1, space.dim - 1))
        draft, values = cls._calibrated(space, rng, optimum=optimum, weights=weights)
        return dataclasses.replace(draft, label_thresholds=_thresholds(values, 0.5, TOP_QUANTILE))


@dataclass(frozen=True)
class NarrowShape(CheckShape):
    """``f = -(P (1 - exp(-d^2 / (2 w^2))) + (1 - P) d / m) / normaliser``, ``d = ||u - u*||``.

    Attributes:
        width: the peak's width ``w`` (unit coordinates).
        peak_share: ``P``, the peak's share of a far action's utility.
        slope_scale: ``m``, the median ``d`` of random actions (unit coordinates).
    """

    width: float = NARROW_WIDTH
    peak_share: float = NARROW_PEAK_SHARE
    slope_scale: float = 1.0

    shape: ClassVar[str] = "narrow"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (self.width > 0 and 0 < self.peak_share < 1 and self.slope_scale > 0):
            raise InvalidConfiguration(
                f"narrow needs width > 0, 0 < peak_share < 1 and slope_scale > 0; got "
                f"{self.width}, {self.peak_share}, {self.slope_scale}."
            )

    def raw_values(self, unit: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(unit - self.optimum_unit, axis=-1)
        peak = self.peak_share * (1.0 - np.exp(-0.5 * (d / self.width) ** 2))
        return -(peak + (1.0 - self.peak_share) * d / self.slope_scale)

    def value_at_distance(self, d: float) -> float:
        """Normalised utility at distance ``d`` (unit coordinates) from the optimum."""
        unit = self.optimum_unit.copy()
        unit[0] += d  # raw_values depends on the distance only
        return float(self.values(unit[None])[0])

    def parameters(self) -> dict[str, Any]:
        return {
            "width": self.width,
            "peak_share": self.peak_share,
            "slope_scale": self.slope_scale,
        }

    @classmethod
    def random(cls, space: GainSpace, rng: np.random.Generator) -> NarrowShape:
        optimum = _random_optimum(space, rng)
        # m from its own draw of random actions, then the calibration proper
        unit = space.index_to_unit(space.sample_index(rng, CALIBRATION_ACTIONS))
        m = float(np.median(np.linalg.norm(unit - space.to_unit(optimum), axis=-1)))
        draft, _ = cls._calibrated(space, rng, optimum=optimum, slope_scale=m)
        upper = draft.value_at_distance(draft.width)
        return dataclasses.replace(draft, label_thresholds=(-1.0, upper))


_SHAPE_CLASSES: dict[str, type[CheckShape]] = {
    cls.shape: cls
    for cls in (
        DistanceShape,
        MultimodalShape,
        IrrelevantShape,
        ScalesShape,
        OneLabelShape,
        NarrowShape,
    )
}
#: Every shape's name, ``"distance"`` (the paper's) first.
CHECK_SHAPES: tuple[str, ...] = tuple(_SHAPE_CLASSES)


def make_check_shape(name: str, space: GainSpace, rng: np.random.Generator) -> CheckShape:
    """The shape ``name`` on ``space``, drawn with ``rng``.

    Raises:
        UnknownName: ``name`` is not one of :data:`CHECK_SHAPES` (the message lists them).
    """
    if name not in _SHAPE_CLASSES:
        raise UnknownName("check shape", name, CHECK_SHAPES)
    return _SHAPE_CLASSES[name].random(space, rng)


def label_fractions(
    shape: CheckShape, rng: np.random.Generator, n: int = CALIBRATION_ACTIONS
) -> np.ndarray:
    """Fractions of ``n`` uniformly random grid actions in each ordinal category
    ("very bad", "neutral", "very good") of the noise-free synthetic operator, ``(3,)``."""
    if int(n) != n or n < 1:
        raise InvalidConfiguration(f"n must be a positive integer, got {n}.")
    values = shape.values(shape.space.index_to_unit(shape.space.sample_index(rng, int(n))))
    levels = np.sum(values[:, None] > np.asarray(shape.label_thresholds)[None, :], axis=1)
    return np.bincount(levels, minlength=3) / float(n)
