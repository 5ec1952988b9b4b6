"""The ask/tell protocol every tuner follows, and the tuner registry.

A tuner proposes gain vectors on a :class:`~gains_core.spaces.GainSpace` grid and learns
from the operator's :class:`~gains_core.feedback.Feedback`::

    tuner = make_tuner("ordinal", space, seed=0)
    for i in range(50):
        gains = tuner.ask()                 # (v,) physical gains, on the grid
        feedback = operator(gains, ...)     # preference vs previous, ordinal label, metrics
        tuner.tell(feedback)
    best = tuner.best()                     # the current best guess, (v,)

A tuner's whole state is its configuration, its seed, the feedback it was told and its
random generator's state; :meth:`Tuner.get_state` returns that as JSON-ready data and
:meth:`Tuner.from_state` rebuilds an equal tuner.

Options are checked by name: a tuner takes the keyword parameters of its constructor and,
where a constructor passes ``**options`` on to its base class, those of the base classes
(:meth:`Tuner.option_names`). Any other name -- a misspelling such as ``acquisiton`` --
raises :class:`~gains_core.errors.UnknownOption` with the valid names, whether the tuner
is built by :func:`make_tuner`, by its class or from a saved state. A tuner that takes any
option on purpose sets ``free_options = True``.
"""

from __future__ import annotations

import copy
import functools
import inspect
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from gains_core import values
from gains_core.errors import InvalidFeedback, InvalidGains, TunerStateError
from gains_core.feedback import Feedback, feedback_from_dict, feedback_to_dict
from gains_core.options import check_options, signature_parameters
from gains_core.questions import COMPARISONS, QuestionRule
from gains_core.registry import Registry
from gains_core.spaces import GainSpace

__all__ = [
    "COMPARISONS",
    "Tuner",
    "TUNERS",
    "make_tuner",
    "register_tuner",
    "list_tuners",
    "tuner_options",
]


class Tuner(ABC):
    """Base class of tuners: subclasses implement :meth:`_ask_index`, :meth:`_observe`
    and :meth:`_best_index`.

    Args:
        space: the gain space searched.
        seed: seed of the tuner's own ``numpy.random.Generator``.
        **config: tuner-specific options, stored for :meth:`get_state`; each name must be
            one of :meth:`option_names`.

    Raises:
        UnknownOption: a ``config`` name the tuner does not take (the message lists the
            valid ones).
    """

    #: The registry name of the tuner class.
    name: ClassVar[str] = "tuner"
    #: Which parts of :class:`Feedback` the tuner learns from.
    feedback_kinds: ClassVar[frozenset[str]] = frozenset({"preference", "ordinal", "metrics"})
    #: Whether :meth:`from_state` must replay each ``ask`` before its ``tell`` (tuners whose
    #: state depends on what they asked, not only on the feedback, e.g. RL agents).
    replay_asks: ClassVar[bool] = False
    #: Whether the tuner takes any keyword option on purpose (not checked by name). The
    #: project's tuners never do; a plug-in whose ``**kwargs`` are free-form may.
    free_options: ClassVar[bool] = False
    #: What the operator compares each new action with (one of :data:`COMPARISONS`); the
    #: experiment reads it. Tuners with the option ``compare_with`` set it per instance.
    compare_with: str = "previous"
    #: How many episodes each comparison question shows, and whether they come in rounds
    #: (:class:`~gains_core.questions.QuestionRule`); tuners with the options
    #: ``question_size`` and ``question_rounds`` set them per instance.
    question_size: int = 2
    question_rounds: bool = False

    def __init__(self, space: GainSpace, *, seed: int | None = None, **config: Any):
        if not isinstance(space, GainSpace):
            raise TypeError(f"space must be a GainSpace, got {type(space).__name__}.")
        check_options("tuner", self.name, config, self.option_names(), reserved=_RESERVED_OPTIONS)
        self.space = space
        self.seed = values.seed(seed)
        self.config: dict[str, Any] = dict(config)
        self.rng = np.random.default_rng(self.seed)
        self.feedback: list[Feedback] = []

    @classmethod
    def option_names(cls) -> frozenset[str] | None:
        """Every keyword option the tuner takes (``seed`` included), or ``None`` when it
        takes any (:attr:`free_options`).

        The keyword parameters of the class's constructor; when that constructor also takes
        ``**options`` (passed on to its base class), those of the base class's constructor
        too, and so on up to :class:`Tuner`. Subclasses may override this with a fixed set.
        """
        return None if cls.free_options else _constructor_options(cls)

    @property
    def question_rule(self) -> QuestionRule:
        """What each comparison question shows (the experiment and the acquisition read it)."""
        return QuestionRule(self.question_size, self.question_rounds, self.compare_with)

    # ------------------------------------------------------------------ subclass hooks
    @abstractmethod
    def _ask_index(self) -> np.ndarray:
        """The next action as grid indices, shape ``(v,)``."""

    @abstractmethod
    def _observe(self, feedback: Feedback, index: np.ndarray) -> None:
        """Learn from validated feedback about the action with grid indices ``index``."""

    @abstractmethod
    def _best_index(self) -> np.ndarray:
        """The current best guess as grid indices, shape ``(v,)``."""

    # ------------------------------------------------------------------ public API
    def ask(self) -> np.ndarray:
        """The next gain vector to evaluate, physical values of shape ``(v,)`` on the grid."""
        return self.space.index_to_value(np.asarray(self._ask_index(), dtype=np.int64))

    def ask_index(self) -> np.ndarray:
        """The next action as grid indices, shape ``(v,)`` (``int64``; ``index[i]`` in
        ``0 .. levels[i] - 1``): the same action :meth:`ask` would return, for adapters to
        frameworks that work on the grid (``space.index_to_value`` turns it into gains)."""
        return np.asarray(self._ask_index(), dtype=np.int64).copy()

    def ask_batch(self, n: int) -> np.ndarray:
        """``n`` gain vectors to evaluate together (in parallel), shape ``(n, v)``.

        The default asks ``n`` times without feedback in between; tuners with a batch rule
        override :meth:`_ask_batch_index`.
        """
        if int(n) != n or n < 1:
            raise InvalidGains(f"ask_batch needs a positive integer n, got {n!r}.")
        index = np.asarray(self._ask_batch_index(int(n)), dtype=np.int64)
        return self.space.index_to_value(index)

    def _ask_batch_index(self, n: int) -> np.ndarray:
        """``n`` actions as grid indices, shape ``(n, v)``."""
        return np.stack([np.asarray(self._ask_index(), dtype=np.int64) for _ in range(n)])

    def _unit_points(self, gains: Any) -> np.ndarray:
        """Physical ``gains`` ``(v,)`` or ``(n, v)`` (any in-bounds values), validated, in
        unit coordinates ``(n, v)`` (for tuners that predict at arbitrary gains)."""
        x = np.asarray(gains, dtype=float)
        rows = x.reshape(1, -1) if x.ndim == 1 else x
        if rows.ndim != 2:
            raise InvalidGains(f"gains must have shape (v,) or (n, v), got {x.shape}.")
        return self.space.to_unit(np.stack([self.space.validate(r) for r in rows]))

    def tell(self, feedback: Feedback) -> None:
        """Learn from the operator's feedback about one evaluated action.

        Raises:
            InvalidFeedback: not a Feedback, or its gains are not on this tuner's grid.
        """
        if not isinstance(feedback, Feedback):
            raise InvalidFeedback(
                f"tell() takes a gains_core.feedback.Feedback, got {type(feedback).__name__}."
            )
        try:
            index = self.space.value_to_index(self.space.validate(feedback.gains, on_grid=True))
            if feedback.preference is not None:
                for side in (feedback.preference.first, feedback.preference.second):
                    self.space.validate(side, on_grid=True)
            if feedback.choice is not None:
                for option in feedback.choice.options:
                    self.space.validate(option, on_grid=True)
        except InvalidGains as exc:
            raise InvalidFeedback(f"Feedback about gains outside this tuner's grid: {exc}") from exc
        self._observe(feedback, index)
        self.feedback.append(feedback)

    def best(self) -> np.ndarray:
        """The current best guess, physical values of shape ``(v,)`` on the grid."""
        return self.space.index_to_value(np.asarray(self._best_index(), dtype=np.int64))

    def best_index(self) -> np.ndarray:
        """The current best guess as grid indices, shape ``(v,)`` (``int64``): the action
        :meth:`best` returns."""
        return np.asarray(self._best_index(), dtype=np.int64).copy()

    @property
    def n_told(self) -> int:
        """How many feedback records the tuner has learned from."""
        return len(self.feedback)

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict[str, Any]:
        """JSON-ready state: configuration, seed, feedback log and generator state."""
        return {
            "tuner": self.name,
            "space": self.space.to_config(),
            "seed": self.seed,
            "config": copy.deepcopy(self.config),
            "feedback": [feedback_to_dict(f) for f in self.feedback],
            "rng": copy.deepcopy(self.rng.bit_generator.state),
        }

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> Tuner:
        """Rebuild a tuner from :meth:`get_state` output (re-tells the feedback log)."""
        try:
            name = state["tuner"]
            space = GainSpace.from_config(state["space"])
            factory = cls if cls is not Tuner else TUNERS.get(name)
            if getattr(factory, "name", name) != name:
                raise TunerStateError(
                    f"State belongs to tuner {name!r}, not {getattr(factory, 'name', '?')!r}."
                )
            tuner = factory(space, seed=state["seed"], **state["config"])
            for i, record in enumerate(state["feedback"]):
                feedback = feedback_from_dict(record)
                if factory.replay_asks:
                    asked = tuner.ask()
                    if not np.allclose(asked, feedback.gains):
                        raise TunerStateError(
                            f"Replaying record {i}: the tuner asks {asked.tolist()} but the "
                            f"state recorded {list(feedback.gains)}."
                        )
                tuner.tell(feedback)
            tuner.rng.bit_generator.state = copy.deepcopy(state["rng"])
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, TunerStateError):
                raise
            raise TunerStateError(f"Cannot restore tuner state: {exc}") from exc
        return tuner

    def __repr__(self) -> str:
        name = type(self).__name__
        return f"{name}(space={self.space.name!r}, seed={self.seed}, told={self.n_told})"


#: Keyword arguments of a tuner that are not options (set by the caller, not stored in
#: the configuration).
_RESERVED_OPTIONS = {"seed": "the tuner's seed argument"}


@functools.cache
def constructor_parameters(cls: type[Tuner]) -> tuple[inspect.Parameter, ...]:
    """Keyword parameters (with their defaults) of the constructors of ``cls`` and of the
    bases its ``**kwargs`` reach, the class's own first (see :meth:`Tuner.option_names`)."""
    out: list[inspect.Parameter] = []
    for klass in cls.__mro__:
        if klass is Tuner or klass is object:
            break
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        own, forwards = signature_parameters(init, skip=2)  # self, space
        out.extend(own)
        if not forwards:
            break
    return tuple(out)


def _constructor_options(cls: type[Tuner]) -> frozenset[str]:
    """The option names of :func:`constructor_parameters` and ``seed``."""
    return frozenset({"seed", *(p.name for p in constructor_parameters(cls))})


TUNERS: Registry[Tuner] = Registry("tuner", group="gains_gym.tuners")
TUNERS.register("random", "tuners.random_search:RandomTuner")
TUNERS.register("preference", "tuners.preference:PreferenceTuner")
TUNERS.register("ordinal", "tuners.ordinal:OrdinalTuner")
TUNERS.register("metric-bo", "tuners.metric_bo:MetricBOTuner")
TUNERS.register("hybrid", "tuners.hybrid:HybridTuner")
TUNERS.register("sb3", "tuners.sb3:SB3Tuner")
TUNERS.register("botorch", "tuners.botorch_pairwise:BoTorchTuner")


def register_tuner(name: str, target: str | type[Tuner], *, overwrite: bool = False) -> None:
    """Register a tuner class (or a lazy ``"module:Class"`` string) under ``name``."""
    TUNERS.register(name, target, overwrite=overwrite)


def list_tuners() -> list[str]:
    """Names of every registered tuner, external entry points included."""
    return TUNERS.names()


def make_tuner(name: str, space: GainSpace, *, seed: int | None = None, **config: Any) -> Tuner:
    """Build the tuner registered as ``name`` on ``space``.

    Raises:
        UnknownName: no tuner is registered as ``name``.
        UnknownOption: a ``config`` name the tuner does not take; the message suggests the
            closest valid name and lists them all (``tuner_options(name)``).
    """
    TUNERS.check_options(name, config, positional=1, reserved=_RESERVED_OPTIONS)
    return TUNERS.make(name, space, seed=seed, **config)


def tuner_options(name: str) -> list[str] | None:
    """The option names the tuner ``name`` takes (sorted, ``seed`` left out), or ``None``
    when it takes any."""
    names = TUNERS.option_names(name, positional=1)
    return None if names is None else sorted(names - set(_RESERVED_OPTIONS))
