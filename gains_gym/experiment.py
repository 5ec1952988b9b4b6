"""The tuning loop: ask -> episode -> operator feedback -> tell, recorded every iteration.

Each iteration::

    gains    = tuner.ask()
    outcome  = problem.evaluate(gains, iteration=i)          # one episode (metrics, score)
    store  <- recorder(i, gains, outcome)                    # optional: video, plots
    response = operator.respond(gains, previous, metrics)    # preference + ordinal label
    store  <- feedback (committed before the tuner learns from it)
    tuner.tell(feedback); best = tuner.best()
    store  <- best guess, true utilities, timings

A stored experiment resumes by replaying its records into a fresh tuner with the same
seed (each replayed ``ask`` must return the recorded action, or the store is refused), so an
interrupted run, synthetic or human, continues exactly where it stopped.

**k-way questions.** When the tuner's :attr:`~tuners.base.Tuner.question_rule` asks for
them (tuner options ``question_size``, ``question_rounds``; :mod:`gains_core.questions`),
the operator is passed ``shown``, the earlier episodes shown with the current one (their
gains, metrics and iteration, from the tuner's feedback log and the history), and answers
a :class:`~gains_core.feedback.Choice` instead of a preference; within a round it only
labels. Such a rule needs an operator with ``answers_choices`` and ``batch_size`` 1.

An operator that needs the experiment itself (the web operator reads the store to post its
queries) defines ``bind(experiment)``; it is called once the experiment is built.

**Refused and failed iterations.** When the problem refuses the gains
(:class:`~gains_core.errors.UnsafeGains`: beyond a hard limit or a largest change of its
space file) or the robot fails (:class:`~gains_core.errors.RobotError`: its command exits
non-zero, its endpoint errs, no result in time), the iteration is stored with
``failure = {"kind": "refused" | "failed", "message": ...}``, the operator is not asked and
the tuner is not told (it is asked again next iteration); the experiment goes on. After
:attr:`Experiment.max_failures` (3) such iterations in a row it stops with
:class:`~gains_core.errors.ExperimentStopped`; ``resume`` continues it (the count starts
again).

**"Unsafe, stop".** A response with ``unsafe=True`` is recorded as given (the lowest level,
a preference for the previous action), the problem's safe starting gains are sent at once
(``problem.send_safe()``, for problems that have one, before anything is stored) and the
action is banned: whenever a tuner asks for a banned action, the experiment evaluates the
nearest grid action that is not banned instead (nearest in unit coordinates, ties broken by
grid index; the record keeps the tuner's action as ``replaced``). The bans are derived from
the stored records, so they survive ``resume``. The person's ``notes`` are stored with the
record.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gains_core import values
from gains_core.errors import (
    ExperimentStopped,
    InvalidConfiguration,
    RobotError,
    StoreError,
    UnsafeGains,
)
from gains_core.feedback import Feedback, MetricReport, feedback_from_dict, feedback_to_dict
from gains_core.questions import QuestionRule
from gains_gym.banned_actions import BannedActions
from gains_gym.operators.base import Shown
from gains_gym.problems import Evaluation, Problem, make_problem
from gains_gym.store import ExperimentStore

__all__ = [
    "ExperimentConfig",
    "IterationRecord",
    "History",
    "Experiment",
    "run_experiment",
]

Evaluate = Callable[..., Evaluation]
#: ``recorder(iteration, gains (v,), evaluation) -> {artifact name: file path}``.
Recorder = Callable[[int, np.ndarray, Evaluation], Mapping[str, Any]]


@dataclass(frozen=True)
class ExperimentConfig:
    """Everything that defines an experiment, JSON-ready.

    Attributes:
        problem: registered problem (``"amber"``, ``"cassie"``, ``"check-12"``, ``"check-6"``).
        tuner: registered tuner name.
        operator: registered operator name (``"synthetic"``; ``"web"`` for a person).
        iterations: number of episodes.
        seed: seeds the problem, the tuner and the operator.
        batch_size: actions asked at once (``tuner.ask_batch``) and evaluated together,
            in parallel when the problem can; the operator still answers one by one.
        problem_options, tuner_options, operator_options: keyword options of each; their
            names are checked by :meth:`check_options` before anything is built.
    """

    problem: str = "amber"
    tuner: str = "ordinal"
    operator: str = "synthetic"
    iterations: int = 50
    seed: int = 0
    batch_size: int = 1
    problem_options: Mapping[str, Any] = field(default_factory=dict)
    tuner_options: Mapping[str, Any] = field(default_factory=dict)
    operator_options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        values.integer("iterations", self.iterations, minimum=1)
        values.integer("seed", self.seed, minimum=0)
        values.integer("batch_size", self.batch_size, minimum=1)
        for kind in ("problem", "tuner", "operator"):
            if not isinstance(getattr(self, kind), str):
                raise InvalidConfiguration(
                    f"{kind} must be a registered name (a string), got {getattr(self, kind)!r}."
                )
            options = getattr(self, f"{kind}_options")
            if not isinstance(options, Mapping):
                raise InvalidConfiguration(
                    f"{kind}_options must be a mapping of option names to values, got {options!r}."
                )

    def check_options(self) -> None:
        """Refuse an unknown problem, tuner or operator name, or an option name one of them
        does not take, without building anything (no environment, store or episode).

        Raises:
            UnknownName: the problem, tuner or operator is not registered.
            UnknownOption: an option without a name or one that is not taken; the message
                suggests the closest valid name and lists them all.
            InvalidConfiguration: an option named ``seed`` (the experiment's ``seed`` is
                every part's seed), or a dry run (``dry_run``: nothing sent, no metrics)
                with the synthetic operator.
        """
        from gains_gym.operators import OPERATORS
        from gains_gym.problems import PROBLEMS
        from tuners import TUNERS

        reserved = {"seed": "the experiment's seed (ExperimentConfig.seed, --seed)"}
        PROBLEMS.check_options(self.problem, self.problem_options, reserved=reserved)
        TUNERS.check_options(self.tuner, self.tuner_options, positional=1, reserved=reserved)
        OPERATORS.check_options(
            self.operator, self.operator_options, positional=1, reserved=reserved
        )
        if self.operator == "synthetic" and self.problem_options.get("dry_run") is True:
            raise InvalidConfiguration(
                "A dry run sends nothing, so no metrics come back for a synthetic operator to "
                "judge: answer yourself (--operator terminal or --operator web), or leave "
                "--dry-run out."
            )

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for k in ("problem_options", "tuner_options", "operator_options"):
            d[k] = dict(d[k])
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ExperimentConfig:
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if unknown:
            raise InvalidConfiguration(f"Unknown experiment options: {', '.join(sorted(unknown))}.")
        return cls(**dict(data))


@dataclass
class IterationRecord:
    """One iteration of an experiment.

    Attributes:
        iteration: 0-based index.
        gains: action asked ``(v,)``.
        feedback: what the tuner was told (JSON form of :class:`Feedback`).
        utility: the operator's true utility of ``gains`` (NaN for a person).
        previous_utility: the same for the previous action (for a k-way answer, the best
            of the episodes shown with this one).
        metrics: the episode's metrics.
        score: the episode's score (environment reward).
        best: the tuner's best guess after this iteration ``(v,)``.
        best_utility: the operator's true utility of ``best`` (reference episode).
        timings: seconds spent in ``ask``, ``evaluate``, ``respond``, ``tell``, ``best``.
        failure: ``{"kind": "refused" | "failed", "message": ...}`` when the gains were not
            sent (safety) or the robot failed; the tuner was not told.
        unsafe: the operator answered "unsafe, stop" (the action is banned).
        notes: the operator's note.
        replaced: the tuner's action when it was banned and replaced by ``gains``.
        box: where a tuner with a moving search box asks after this iteration,
            ``{"low": (v,), "high": (v,)}`` (``tuner.search_box``); checked on resume.
    """

    iteration: int
    gains: list[float]
    feedback: dict[str, Any]
    utility: float
    previous_utility: float | None = None
    metrics: dict[str, float] = field(default_factory=dict)
    score: float | None = None
    best: list[float] | None = None
    best_utility: float | None = None
    timings: dict[str, float] = field(default_factory=dict)
    failure: dict[str, str] | None = None
    unsafe: bool = False
    notes: str = ""
    replaced: list[float] | None = None
    box: dict[str, list[float]] | None = None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        optional = (("failure", None), ("unsafe", False), ("notes", ""), ("replaced", None))
        for key, empty in (*optional, ("box", None)):
            if d[key] == empty:  # only what happened: older records and readers unchanged
                del d[key]
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> IterationRecord:
        return cls(**{k: data[k] for k in cls.__dataclass_fields__ if k in data})


@dataclass
class History:
    """The records of an experiment, in order."""

    records: list[IterationRecord] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.records)

    def best_utilities(self) -> np.ndarray:
        """True utility of the tuner's best guess after each iteration, ``(iterations,)``."""
        return np.array(
            [np.nan if r.best_utility is None else r.best_utility for r in self.records]
        )

    def utilities(self) -> np.ndarray:
        """True utility of each asked action, ``(iterations,)``."""
        return np.array([r.utility for r in self.records], dtype=float)

    def final_best(self) -> np.ndarray:
        """The last best guess ``(v,)``."""
        return np.array(self.records[-1].best, dtype=float)

    def timings(self, key: str) -> np.ndarray:
        return np.array([r.timings.get(key, np.nan) for r in self.records], dtype=float)


class Experiment:
    """A tuner, an operator and a problem, run for some iterations, optionally stored.

    Args:
        tuner: the tuner (fresh, or exactly as built when the store was created).
        operator: the operator.
        problem: what is evaluated; ``None`` when there is nothing to simulate (feedback
            about the action alone).
        store: where records go; records already in it are replayed first (resume).
        config: the configuration this experiment was built from, if any.
        batch_size: actions asked at once and evaluated together (default: the
            configuration's, else 1).
        recorder: called after each new episode (not on replay), before the operator
            answers; the files it returns are registered in the store as the iteration's
            artifacts (e.g. ``{"video": path}``).
    """

    def __init__(
        self,
        tuner: Any,
        operator: Any,
        problem: Problem | Evaluate | None = None,
        *,
        store: ExperimentStore | None = None,
        config: ExperimentConfig | None = None,
        batch_size: int | None = None,
        recorder: Recorder | None = None,
        max_failures: int | None = None,
    ):
        self.tuner = tuner
        self.operator = operator
        self.problem = problem
        self.store = store
        self.config = config
        self.recorder = recorder
        self.history = History()
        self._previous: np.ndarray | None = None
        self._previous_metrics: dict[str, float] | None = None
        self._reference: dict[tuple[float, ...], dict[str, float]] = {}
        self.batch_size = int(batch_size or (config.batch_size if config else 1))
        # Asked actions not yet answered: [gains (v,), evaluation or None], in order.
        self._queue: list[list[Any]] = []
        # Banned actions (answered "unsafe, stop") and the replacements made for them.
        self._banned = BannedActions(tuner.space)
        self._replaced: dict[int, np.ndarray] = {}
        self._failures_in_a_row = 0
        if max_failures is not None:
            self.max_failures = int(max_failures)
        self._rule: QuestionRule = getattr(tuner, "question_rule", QuestionRule())
        if self._rule.is_choice:
            if self.batch_size != 1:
                raise InvalidConfiguration(
                    "k-way questions (question_size > 2 or question_rounds) are asked one "
                    f"episode at a time: use batch_size 1, not {self.batch_size}."
                )
            if not getattr(operator, "answers_choices", False):
                raise InvalidConfiguration(
                    f"The {type(operator).__name__} cannot answer k-way questions "
                    "(question_size > 2 or question_rounds); use the synthetic, terminal or "
                    "web operator, or question_size=2."
                )
        if store is not None:
            self._replay(store.records())
        bind = getattr(operator, "bind", None)
        if callable(bind):
            bind(self)

    #: Refused or failed iterations in a row after which the experiment stops.
    max_failures: int = 3

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_config(
        cls, config: ExperimentConfig, *, store: ExperimentStore | None = None
    ) -> Experiment:
        """Build problem, tuner and operator by name from ``config`` (every option name is
        checked first, :meth:`ExperimentConfig.check_options`)."""
        from gains_gym.operators import make_operator
        from tuners import make_tuner

        config.check_options()
        problem = make_problem(config.problem, seed=config.seed, **config.problem_options)
        tuner = make_tuner(config.tuner, problem.space, seed=config.seed, **config.tuner_options)
        operator = make_operator(
            config.operator, problem.utility, seed=config.seed, **config.operator_options
        )
        return cls(
            tuner, operator, problem, store=store, config=config, batch_size=config.batch_size
        )

    @classmethod
    def create(cls, config: ExperimentConfig, path: str | Path) -> Experiment:
        """A new stored experiment at ``path`` (created only once everything is built)."""
        experiment = cls.from_config(config)
        stored = getattr(experiment.problem, "stored_options", None)
        extra = dict(stored()) if callable(stored) else {}
        if extra:  # e.g. a space file's text, so that resume builds the same space
            from dataclasses import replace

            config = replace(config, problem_options={**config.problem_options, **extra})
            experiment.config = config
        experiment.store = ExperimentStore.create(path, {"experiment": config.to_dict()})
        experiment.store.set_meta("space", experiment.tuner.space.to_config())
        describe = getattr(experiment.problem, "describe", None)
        if extra and callable(describe):
            experiment.store.set_meta("problem", describe())
        return experiment

    @classmethod
    def resume(cls, path: str | Path) -> Experiment:
        """Reopen the stored experiment at ``path``, replaying what it recorded."""
        store = ExperimentStore.open(path)
        try:
            config = ExperimentConfig.from_dict(store.config["experiment"])
        except (KeyError, TypeError, InvalidConfiguration) as exc:
            store.close()
            raise StoreError(
                f"{path}: the stored experiment configuration is unusable ({exc})."
            ) from exc
        try:
            return cls.from_config(config, store=store)
        except BaseException:
            store.close()
            raise

    # ------------------------------------------------------------------ evaluation
    def _evaluate(self, gains: np.ndarray, iteration: int | None) -> Evaluation | None:
        if self.problem is None:
            return None
        if isinstance(self.problem, Problem):
            return self.problem.evaluate(gains, iteration=iteration)
        return self.problem(gains, iteration=iteration)

    def true_utility(self, gains: np.ndarray) -> float:
        """The operator's hidden utility of ``gains`` (its reference episode if it needs one)."""
        utility = getattr(self.operator, "utility", None)
        if utility is None:
            return math.nan
        metrics = None
        if getattr(utility, "needs_metrics", False):
            metrics = self.reference_metrics(gains)
            if metrics is None:
                return math.nan  # e.g. a real robot: no episode is run just to score
        return float(utility(np.asarray(gains, dtype=float), metrics))

    def reference_metrics(self, gains: np.ndarray) -> dict[str, float] | None:
        """The metrics of the reference episode of ``gains`` ``(v,)`` (run once, then kept),
        on which a best guess is scored; ``None`` when the problem runs no reference
        episodes (a real robot)."""
        if not getattr(self.problem, "reference_episodes", True):
            return None
        key = tuple(float(g) for g in gains)
        if key not in self._reference:
            evaluation = self._evaluate(np.asarray(gains), None)
            self._reference[key] = {} if evaluation is None else dict(evaluation.metrics)
        return self._reference[key]

    # ------------------------------------------------------------------ the loop
    @property
    def iteration(self) -> int:
        """Index of the next iteration."""
        return len(self.history)

    def step(self) -> IterationRecord:
        """Run one iteration and return its record."""
        i = self.iteration
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        if not self._queue:
            self._ask()
        t1 = time.perf_counter()
        self._replace_banned()
        try:
            self._evaluate_queue(i)
        except (UnsafeGains, RobotError) as exc:
            return self._failed(i, exc, timings, t1 - t0, time.perf_counter() - t1)
        t2 = time.perf_counter()
        gains, evaluation = self._queue.pop(0)
        replaced = self._replaced.pop(i, None)
        if evaluation is not None and self.recorder is not None:
            self._record_files(i, gains, evaluation)
            timings["record"] = time.perf_counter() - t2
        t_respond = time.perf_counter()
        metrics = {} if evaluation is None else dict(evaluation.metrics)
        response = self._respond(i, gains, None if evaluation is None else metrics)
        t3 = time.perf_counter()
        unsafe = bool(getattr(response, "unsafe", False))
        # the safe gains go out first, before anything is stored
        safe_error = self._send_safe() if unsafe else None
        feedback = response.feedback
        if evaluation is not None and math.isfinite(float(evaluation.score)):
            feedback = Feedback(
                feedback.gains,
                preference=feedback.preference,
                ordinal=feedback.ordinal,
                metrics=MetricReport(feedback.gains, metrics, evaluation.score),
                choice=feedback.choice,
            )
        timings.update(ask=t1 - t0, evaluate=t2 - t1, respond=t3 - t_respond)
        record = IterationRecord(
            iteration=i,
            gains=gains.tolist(),
            feedback=feedback_to_dict(feedback),
            utility=float(response.utility),
            previous_utility=response.previous_utility,
            metrics=metrics,
            score=None if evaluation is None else float(evaluation.score),
            unsafe=unsafe,
            notes=str(getattr(response, "notes", "") or ""),
            replaced=None if replaced is None else replaced.tolist(),
        )
        if self.store is not None:
            # Feedback is durable before the tuner learns from it.
            self.store.put_record(i, record.to_dict())
        self._failures_in_a_row = 0
        self._learn(record, feedback, timings)
        if self.store is not None:
            self.store.put_record(i, record.to_dict(), replace=True)
        learned = getattr(self.operator, "learned", None)
        if callable(learned):  # e.g. the web page's posterior after this answer
            learned()
        if safe_error is not None:
            raise RobotError(
                f'Iteration {i} was answered "unsafe, stop" but sending the safe starting '
                f"gains failed: {safe_error}. Check the robot now."
            ) from safe_error
        return record

    def _record_files(self, i: int, gains: np.ndarray, evaluation: Any) -> None:
        """The recorder's files of iteration ``i`` (videos, poses), kept in the store."""
        files = self.recorder(i, gains, evaluation)
        if self.store is not None:
            for name, path in dict(files or {}).items():
                self.store.add_artifact(i, name, path)

    def _respond(self, i: int, gains: np.ndarray, metrics: dict | None) -> Any:
        """The operator's response to iteration ``i``'s episode (``metrics``: ``None`` when
        nothing was evaluated): a choice among the episodes shown, or an answer about
        ``gains`` against the previous gains (none when the incumbent is asked again)."""
        if self._rule.is_choice:
            return self.operator.respond(
                gains, None, metrics, iteration=i, shown=self._shown_with(gains)
            )
        previous = self._previous
        if (
            previous is not None
            and getattr(self.tuner, "compare_with", "previous") == "best"
            and np.array_equal(previous, gains)
        ):
            previous = None  # the incumbent asked again: a label, no comparison with itself
        return self.operator.respond(
            gains, previous, metrics, iteration=i, previous_metrics=self._previous_metrics
        )

    def _send_safe(self) -> BaseException | None:
        """Send the problem's safe starting gains ("unsafe, stop"); the error, if any, is
        returned to be raised once the answer is stored."""
        send_safe = getattr(self.problem, "send_safe", None)
        if callable(send_safe):
            try:
                send_safe()
            except Exception as exc:  # recorded first, raised by the caller
                return exc
        return None

    # ------------------------------------------------------------------ failures and bans
    def _failed(
        self, i: int, exc: Exception, timings: dict[str, float], ask: float, evaluate: float
    ) -> IterationRecord:
        """Store iteration ``i`` as refused or failed (the tuner is not told); stop after
        :attr:`max_failures` in a row."""
        gains, _ = self._queue.pop(0)
        replaced = self._replaced.pop(i, None)
        for item in self._queue:  # the rest of a batch is evaluated again next time
            item[1] = None
        kind = "refused" if isinstance(exc, UnsafeGains) else "failed"
        timings.update(ask=ask, evaluate=evaluate)
        record = IterationRecord(
            iteration=i,
            gains=np.asarray(gains, dtype=float).tolist(),
            feedback={"gains": np.asarray(gains, dtype=float).tolist()},
            utility=math.nan,
            failure={"kind": kind, "message": str(exc)},
            timings=timings,
            replaced=None if replaced is None else replaced.tolist(),
        )
        self._skip(record)
        if self.store is not None:
            self.store.put_record(i, record.to_dict())
        self._failures_in_a_row += 1
        if self._failures_in_a_row >= self.max_failures:
            raise ExperimentStopped(
                f"Stopped after {self._failures_in_a_row} refused or failed iterations in a "
                f"row (the last, iteration {i}: {exc}). Every iteration is stored; fix the "
                f"cause and continue with `gains-gym resume`."
            )
        return record

    def _skip(self, record: IterationRecord) -> None:
        """Add a refused or failed ``record`` to the history without telling the tuner."""
        if record.best is None:
            last = next((r.best for r in reversed(self.history.records) if r.best), None)
            record.best = last
            if record.best is not None and self.history.records:
                record.best_utility = self.history.records[-1].best_utility
        self.history.records.append(record)

    @property
    def banned(self) -> list[tuple[float, ...]]:
        """The actions answered "unsafe, stop", never evaluated again."""
        return self._banned.sorted()

    def _replace_banned(self) -> None:
        """Replace queued actions that are banned (before they are evaluated)."""
        for k, item in enumerate(self._queue):
            substitute = self._banned.substitute(item[0])
            if substitute is not None:
                self._replaced.setdefault(self.iteration + k, np.asarray(item[0], dtype=float))
                item[0], item[1] = substitute, None

    def _learn(
        self, record: IterationRecord, feedback: Feedback, timings: dict[str, float]
    ) -> None:
        t0 = time.perf_counter()
        self.tuner.tell(feedback)
        t1 = time.perf_counter()
        best = np.asarray(self.tuner.best(), dtype=float)
        t2 = time.perf_counter()
        timings.update(tell=t1 - t0, best=t2 - t1)
        record.best = best.tolist()
        record.best_utility = self.true_utility(best)
        box = getattr(self.tuner, "search_box", None)
        record.box = None if box is None else {k: list(v) for k, v in box.items()}
        record.timings = {**record.timings, **timings}
        self.history.records.append(record)
        if record.unsafe:
            self._banned.add(np.asarray(record.gains, dtype=float))
        self._previous, self._previous_metrics = self._comparison_reference(record)

    def _comparison_reference(
        self, record: IterationRecord
    ) -> tuple[np.ndarray, dict[str, float] | None]:
        """What the next action is compared with, and that episode's metrics: the action of
        ``record`` (the paper's protocol), or the tuner's best guess after it when the tuner
        compares with the incumbent (``compare_with="best"``; its metrics from its latest
        episode in the history)."""
        if getattr(self.tuner, "compare_with", "previous") == "best" and record.best is not None:
            best = np.asarray(record.best, dtype=float)
            earlier = self.latest_episode(best)
            metrics = None if earlier is None else earlier.metrics
            return best, dict(metrics) if metrics else None
        return np.asarray(record.gains, dtype=float), dict(
            record.metrics
        ) if record.metrics else None

    def _shown_with(self, gains: np.ndarray) -> list[Shown] | None:
        """The earlier episodes a k-way question shows with ``gains`` (``None`` when no
        question is due after this episode), from the rule and the tuner's feedback log."""
        last = next((r for r in reversed(self.history.records) if r.best is not None), None)
        best = None if last is None else last.best
        references, due = self._rule.shown_with(self.tuner.feedback, best)
        shown = []
        for ref in references:
            ref = np.asarray(ref, dtype=float)
            if np.allclose(ref, gains):
                continue  # never compared with itself
            episode = self.latest_episode(ref)
            shown.append(
                Shown(
                    ref,
                    None if episode is None or not episode.metrics else dict(episode.metrics),
                    None if episode is None else episode.iteration,
                )
            )
        return shown if due and shown else None

    def latest_episode(
        self, gains: np.ndarray, before: int | None = None
    ) -> IterationRecord | None:
        """The latest recorded iteration (before iteration ``before``, if given) whose
        episode ran ``gains`` ``(v,)``, or ``None``: the episode a comparison with those
        gains refers to."""
        for record in reversed(self.history.records):
            if (
                (before is None or record.iteration < before)
                and record.failure is None
                and np.allclose(record.gains, gains)
            ):
                return record
        return None

    def _ask(self) -> None:
        """Fill the queue with the tuner's next action(s)."""
        if self.batch_size == 1:
            batch = np.asarray(self.tuner.ask(), dtype=float)[None]
        else:
            batch = np.asarray(self.tuner.ask_batch(self.batch_size), dtype=float)
        self._queue.extend([row, None] for row in batch)

    def _evaluate_queue(self, first_iteration: int) -> None:
        """Run the episodes of queued actions that have none yet, together."""
        todo = [k for k, (_, ev) in enumerate(self._queue) if ev is None]
        if not todo or self.problem is None:
            return
        gains = np.stack([self._queue[k][0] for k in todo])
        iterations = [first_iteration + k for k in todo]
        if isinstance(self.problem, Problem):
            evaluations = self.problem.evaluate_batch(gains, iterations)
        else:
            evaluations = [
                self.problem(g, iteration=i) for g, i in zip(gains, iterations, strict=True)
            ]
        for k, ev in zip(todo, evaluations, strict=True):
            self._queue[k][1] = ev

    def _replay(self, records: list[dict[str, Any]]) -> None:
        # Completed records are written only once every record replayed: a store damaged
        # anywhere is refused before anything in it changes.
        rewrite: list[IterationRecord] = []
        for raw in records:
            try:
                record = IterationRecord.from_dict(raw)
            except (TypeError, KeyError, ValueError, AttributeError) as exc:
                raise StoreError(f"Record {len(self.history)} is damaged ({exc}).") from exc
            if not self._queue:
                self._ask()
            self._replace_banned()
            asked = self._queue.pop(0)[0]
            self._replaced.pop(record.iteration, None)
            if not np.allclose(asked, record.gains, rtol=1e-9, atol=1e-12):
                raise StoreError(
                    f"Replaying iteration {record.iteration}: the tuner asks {asked.tolist()} but "
                    f"the store recorded {record.gains}; the store was made by another tuner, "
                    f"seed or gains-gym version."
                )
            if record.failure is not None:
                self._skip(record)
                continue
            feedback = feedback_from_dict(record.feedback)
            completed = record.best is not None
            recorded_box = record.box
            self._learn(record, feedback, dict(record.timings))
            if completed and not _same_box(recorded_box, record.box):
                raise StoreError(
                    f"Replaying iteration {record.iteration}: the tuner's search box is "
                    f"{record.box} but the store recorded {recorded_box}; the store was made "
                    f"by another tuner configuration or gains-gym version."
                )
            if self.store is not None and not completed:
                rewrite.append(record)
        for record in rewrite:
            self.store.put_record(record.iteration, record.to_dict(), replace=True)

    def run(
        self,
        iterations: int | None = None,
        *,
        callback: Callable[[IterationRecord], None] | None = None,
    ) -> History:
        """Run until ``iterations`` in total (default: the configuration's); the history."""
        total = (
            iterations
            if iterations is not None
            else (self.config.iterations if self.config else None)
        )
        if total is None:
            raise InvalidConfiguration("run() needs iterations when there is no configuration.")
        total = values.integer("iterations", total, minimum=0)
        if self.store is not None:
            self.store.claim_runner()
        try:
            while self.iteration < total:
                record = self.step()
                if callback is not None:
                    callback(record)
            if self.store is not None:
                self.store.set_meta(
                    "status", {"completed": self.iteration, "finished": time.time()}
                )
        finally:
            if self.store is not None:
                self.store.release_runner()
        return self.history

    def close(self) -> None:
        if self.store is not None:
            self.store.close()
        if isinstance(self.problem, Problem):
            self.problem.close()


def _same_box(a: Mapping[str, Any] | None, b: Mapping[str, Any] | None) -> bool:
    """Whether two recorded search boxes are the same (``None``: no box)."""
    if a is None or b is None:
        return a is b
    return set(a) == set(b) and all(
        np.shape(a[k]) == np.shape(b[k]) and np.allclose(a[k], b[k], rtol=1e-9, atol=1e-12)
        for k in a
    )


def run_experiment(
    tuner: Any,
    operator: Any,
    iterations: int,
    *,
    evaluate: Problem | Evaluate | None = None,
    store: ExperimentStore | None = None,
    callback: Callable[[IterationRecord], None] | None = None,
) -> History:
    """Run ``tuner`` against ``operator`` for ``iterations`` and return the :class:`History`.

    Args:
        evaluate: a :class:`Problem` or ``f(gains, iteration=...) -> Evaluation``; ``None``
            when the operator judges the action alone (the paper's check).
        store: records are written there after every iteration (and replayed if present).
    """
    return Experiment(tuner, operator, evaluate, store=store).run(iterations, callback=callback)
