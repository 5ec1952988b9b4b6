"""A person answering through the operator's web page.

The web operator does not answer itself: for each episode it posts a query to the
experiment's store (:meth:`~gains_gym.store.ExperimentStore.set_pending`) and waits until
the page's server has committed the person's answer
(:meth:`~gains_gym.store.ExperimentStore.put_answer`). Because the answer is durable before
the experiment goes on, a crash of the tuning process loses nothing: on resume the
operator finds the committed answer and uses it without asking again.

The server (``gains_gym.web.server``) may run in the same process (``gains-gym tune
--operator web``) or in another one (``gains-gym serve``): they meet only in the store.

An answer, as committed by the server, is ``{"gains": [...], "preference": "more" | "less" |
"none" | None, "level": 1..n_levels, "n_levels": n, "notes": "...", "unsafe": false}``:
"more" means the person prefers the current episode to the one it is compared with: the
previous one (the paper's ``a_i`` over ``a_{i-1}``) or, when the tuner compares with its
best guess (``compare_with="best"``), the episode of the best guess so far; the query
names which (``compared_with``) and the iteration of that episode
(``reference_iteration``), so that the page shows and names the right one. "Unsafe, stop"
is ``{"gains": [...], "unsafe": true, "notes": "...", "n_levels": n}`` (no preference or
level): it is told to the tuner as the lowest level (very bad) and, when there is a
previous episode, a preference for the previous one;
:meth:`WebOperator.respond` returns it with ``unsafe=True`` so that the experiment stops
sending these gains.

**k-way questions** (tuner option ``question_size``, :mod:`gains_core.questions`): when the
experiment passes ``shown`` (the earlier episodes shown with the current one), the query
asks "Which of these k episodes is best?" (``"asks_choice": true``, ``"asks_preference":
false``) and names each episode shown with it: ``"shown": [{"gains": [...], "metrics":
{...} | None, "iteration": j | None}, ...]``, in the order of ``shown`` (position ``1..k-1``;
the current episode is position 0). Every query of such an experiment also carries
``"asks_choice"``, ``"shown"`` (``None`` when only the label is asked), ``"question_size"``
and ``"question_rounds"``; the queries of a pairwise experiment are as they always were.
The committed answer is ``{"gains": [...], "options": [[...], ...], "choice": 0..k-1 |
None, "level": 1..n_levels, "n_levels": n, "notes": "...", "unsafe": false}``: ``options``
the gains of the ``k`` episodes as asked (the current one first), ``choice`` the position
of the one picked as best (``None``: no preference). It becomes a
:class:`~gains_core.feedback.Choice` over the current action and ``shown``; an answer whose
``options`` are not those (a store made by another tuner, seed or question rule) is
refused. "Unsafe, stop" on a choice query is, by analogy with the pairwise rule (the
person prefers any other episode to this one), the lowest level and a choice of
:data:`UNSAFE_CHOICE`, the first episode shown with this one (the most recent other episode;
with ``compare_with="best"`` the best guess's, the reference of the pairwise rule).
"""

from __future__ import annotations

import math
import secrets
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import fields
from typing import Any

import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration, InvalidFeedback, StoreError
from gains_core.feedback import (
    NO_PREFERENCE,
    ORDINAL_NAMES,
    PREFER_FIRST,
    PREFER_SECOND,
    Choice,
    Feedback,
    OrdinalLabel,
    Preference,
)
from gains_gym.operators.base import Response, Shown

__all__ = [
    "WebOperator",
    "PREFERENCE_ANSWERS",
    "UNSAFE_CHOICE",
    "feedback_from_answer",
    "response_from_answer",
]

#: The page's answers to "Do you prefer this behavior more or less than the last?".
PREFERENCE_ANSWERS = {"more": PREFER_FIRST, "less": PREFER_SECOND, "none": NO_PREFERENCE}
#: The position an "unsafe, stop" answer to a k-way question picks: the first episode
#: shown with the current one (the person prefers any other episode to this one).
UNSAFE_CHOICE = 1


def _shown_gains(shown: Sequence[Shown | np.ndarray] | None) -> list[np.ndarray] | None:
    """The gains of the episodes ``shown`` with the current one (``Shown`` or gain arrays),
    ``None`` for none."""
    if not shown:
        return None
    return [np.asarray(getattr(s, "gains", s), dtype=float) for s in shown]


def feedback_from_answer(
    answer: Mapping[str, Any],
    gains: np.ndarray,
    previous: np.ndarray | None,
    shown: Sequence[Shown | np.ndarray] | None = None,
) -> Feedback:
    """The :class:`Feedback` a committed answer gives about ``gains`` (vs ``previous``, or
    the best of ``gains`` and the episodes ``shown`` with it).

    An unsafe answer (``"unsafe": true``) is the lowest level, 1 of ``n_levels``, and, when
    there is a ``previous`` action, a preference for the previous one; with ``shown``, a
    choice of :data:`UNSAFE_CHOICE` (the first episode shown with this one).

    Args:
        answer: the answer as the store keeps it (see the module docstring).
        gains: the current action ``(v,)``.
        previous: the action it is compared with (pairwise), or ``None``.
        shown: the earlier episodes shown with it in a k-way question (:class:`Shown` or
            their gains; ``previous`` is then ``None``), or ``None``.

    Raises:
        InvalidFeedback: the answer is about other gains or other episodes shown, is a
            choice where a pairwise answer is due (or the reverse), or its labels are
            unusable.
        StoreError: the answer is not a mapping with the expected fields (a damaged store).
        InvalidConfiguration: both ``previous`` and ``shown`` given.
    """
    others = _shown_gains(shown)
    if others is not None and previous is not None:
        raise InvalidConfiguration("An answer is about previous or shown episodes, not both.")
    try:
        asked = np.asarray(answer["gains"], dtype=float)
        unsafe = answer.get("unsafe", False)
        n_levels = int(answer.get("n_levels", len(ORDINAL_NAMES)))
        level = 1 if unsafe is True else answer["level"]
        preference = "less" if unsafe is True else answer.get("preference")
        options = answer.get("options")
        options = None if options is None else np.asarray(options, dtype=float)
        picked = UNSAFE_CHOICE if unsafe is True else answer.get("choice")
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise StoreError(f"A stored answer is damaged: {answer!r}") from exc
    if not isinstance(unsafe, bool):
        raise StoreError(f"A stored answer is damaged (unsafe {unsafe!r}): {answer!r}")
    if asked.shape != np.shape(gains) or not np.allclose(asked, gains, rtol=1e-9, atol=1e-12):
        raise InvalidFeedback(
            f"The stored answer is about gains {asked.tolist()}, but this episode's gains are "
            f"{np.asarray(gains).tolist()}; the store was made by another tuner or seed."
        )
    if others is not None:
        expected = np.array([np.asarray(gains, dtype=float), *others])
        if options is None:
            raise InvalidFeedback(
                f"The stored answer is a pairwise one (or a label alone), but this episode is "
                f"asked which of {len(expected)} is best; the store was made with another "
                f"question_size."
            )
        if options.shape != expected.shape or not np.allclose(
            options, expected, rtol=1e-9, atol=1e-12
        ):
            raise InvalidFeedback(
                f"The stored answer picks among episodes with gains {options.tolist()}, but "
                f"this episode is shown with {expected.tolist()}; the store was made by "
                f"another tuner, seed or question rule."
            )
        choice = Choice(tuple(tuple(o) for o in expected), picked)
        label = OrdinalLabel(tuple(gains), level, n_levels)
        return Feedback(tuple(gains), choice=choice, ordinal=label)
    if options is not None:
        raise InvalidFeedback(
            f"The stored answer picks the best of {len(options)} episodes, but this episode "
            f"is asked a pairwise question (or none); the store was made with another "
            f"question_size."
        )
    pref = None
    if previous is not None:
        if preference not in PREFERENCE_ANSWERS:
            raise InvalidFeedback(
                f"An answer about a second episode needs a preference "
                f"({', '.join(PREFERENCE_ANSWERS)}), got {preference!r}."
            )
        pref = Preference(tuple(gains), tuple(previous), PREFERENCE_ANSWERS[preference])
    label = OrdinalLabel(tuple(gains), level, n_levels)
    return Feedback(tuple(gains), preference=pref, ordinal=label)


def _shown_metrics(metrics: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """Metrics as the page shows them: numbers as floats, anything else as text."""
    if metrics is None:
        return None
    out: dict[str, Any] = {}
    for k, v in metrics.items():
        try:
            out[str(k)] = float(v)
        except (TypeError, ValueError):
            out[str(k)] = str(v)
    return out


def _sent_at(experiment: Any, default: float) -> float:
    """When this episode's gains went to the robot (epoch seconds): the problem's
    ``sent_at`` where it keeps one (a problem that sends gains to hardware), else now (the
    query is posted right after the episode)."""
    value = getattr(getattr(experiment, "problem", None), "sent_at", None)
    try:
        value = float(value)
    except (TypeError, ValueError):
        return default
    return value if math.isfinite(value) and 0 < value <= default + 1 else default


def response_from_answer(
    answer: Mapping[str, Any],
    gains: np.ndarray,
    previous: np.ndarray | None,
    shown: Sequence[Shown | np.ndarray] | None = None,
) -> Response:
    """The operator's :class:`Response` for a committed answer: its feedback
    (:func:`feedback_from_answer`), ``unsafe`` and the person's ``notes``."""
    feedback = feedback_from_answer(answer, gains, previous, shown)
    notes = answer.get("notes") or ""
    extra = {"unsafe": answer.get("unsafe") is True, "notes": str(notes)}
    known = {f.name for f in fields(Response)}
    return Response(feedback=feedback, **{k: v for k, v in extra.items() if k in known})


class WebOperator:
    """Answers come from a person, through the operator's web page.

    Args:
        utility: ignored (a person's utility is unknown; accepted so that every operator
            is built the same way).
        seed: ignored (a person is not seeded).
        n_levels: ordinal categories offered (3: very bad, neutral, very good).
        poll_interval: seconds between looks at the store for the answer (at most 1: an
            "unsafe, stop" answer must reach the experiment within a second).
        timeout: seconds to wait for an answer before giving up with ``TimeoutError``
            (``None``: wait as long as it takes).

    The operator must be bound to a stored experiment (:meth:`bind`; the experiment does
    it when built). It answers k-way questions (``answers_choices``): the page shows the
    episodes of the question together and asks which is best.
    """

    #: The page asks k-way questions too (:mod:`gains_core.questions`).
    answers_choices = True

    def __init__(
        self,
        utility: Any = None,
        *,
        seed: int | None = None,
        n_levels: int = 3,
        poll_interval: float = 0.1,
        timeout: float | None = None,
    ):
        self.n_levels = values.integer("n_levels", n_levels, minimum=2)
        poll_interval = values.real("poll_interval [s]", poll_interval)
        if not 0 < poll_interval <= 1:
            raise InvalidConfiguration(
                f"poll_interval must be > 0 and at most 1 second (an unsafe answer is acted "
                f"on within a second), got {poll_interval}."
            )
        self.poll_interval = poll_interval
        self.timeout = (
            None if timeout is None else values.real("timeout [s]", timeout, low=0.0, low_open=True)
        )
        self._experiment: Any = None
        # the posterior after the latest learned answer: (records then, posterior)
        self._latest: tuple[int, dict[str, Any] | None] | None = None

    def bind(self, experiment: Any) -> None:
        """Attach the experiment whose store carries the queries and answers."""
        self._experiment = experiment

    def _reference_iteration(self, iteration: int, previous: np.ndarray | None) -> int | None:
        """The iteration whose episode the current one is compared with: the latest earlier
        one that ran ``previous`` (the experiment's comparison reference), or ``None``."""
        if previous is None:
            return None
        record = self._experiment.latest_episode(previous, before=iteration)
        return None if record is None else int(record.iteration)

    @property
    def level_names(self) -> list[str]:
        if self.n_levels == len(ORDINAL_NAMES):
            return list(ORDINAL_NAMES)
        return [f"level {k}" for k in range(1, self.n_levels + 1)]

    def _store(self):
        store = None if self._experiment is None else self._experiment.store
        if store is None:
            raise InvalidConfiguration(
                "The web operator needs a stored experiment: run it with "
                "`gains-gym tune --operator web` (or Experiment.create(...))."
            )
        return store

    def _query(
        self,
        iteration: int,
        gains: np.ndarray,
        previous: np.ndarray | None,
        metrics: Mapping[str, float] | None,
        previous_metrics: Mapping[str, float] | None,
        shown: Sequence[Shown] | None = None,
    ) -> dict[str, Any]:
        """The query posted for ``iteration`` (see the module docstring): a pairwise one
        (``previous``), a k-way one (``shown``), or the label alone."""
        experiment = self._experiment
        config = experiment.config
        now = time.time()
        query = {
            "query_id": f"{iteration}-{secrets.token_hex(6)}",
            "iteration": int(iteration),
            "state": "waiting",
            "since": now,
            "sent_at": _sent_at(experiment, now),
            "total": None if config is None else int(config.iterations),
            "gains": np.asarray(gains, dtype=float).tolist(),
            "previous": None if previous is None else np.asarray(previous, dtype=float).tolist(),
            "compared_with": getattr(experiment.tuner, "compare_with", "previous"),
            "reference_iteration": self._reference_iteration(iteration, previous),
            "metrics": _shown_metrics(metrics),
            "previous_metrics": _shown_metrics(previous_metrics),
            "asks_preference": previous is not None,
            "n_levels": self.n_levels,
            "level_names": self.level_names,
            "posterior": self._posterior(),
        }
        rule = getattr(experiment.tuner, "question_rule", None)
        if shown or (rule is not None and rule.is_choice):
            # a k-way experiment: which episodes the question shows, or none (only the
            # label is asked: the first episode, or one inside a round)
            query.update(
                asks_choice=bool(shown),
                shown=[
                    {
                        "gains": np.asarray(s.gains, dtype=float).tolist(),
                        "metrics": _shown_metrics(s.metrics),
                        "iteration": None if s.iteration is None else int(s.iteration),
                    }
                    for s in shown
                ]
                if shown
                else None,
                question_size=None if rule is None else int(rule.size),
                question_rounds=None if rule is None else bool(rule.rounds),
            )
        return query

    def learned(self) -> None:
        """Called by the experiment once the tuner has learned from an answer: the page's
        posterior (store meta ``"posterior"``) is the one after the latest answer, also
        after the last one, when no further question is posted."""
        records = self._experiment.history.records
        posterior = self._compute_posterior()
        self._latest = (len(records), posterior)
        if posterior is not None:
            answered = sum(r.failure is None for r in records)
            self._store().set_meta("posterior", {**posterior, "answers": answered})

    def _posterior(self) -> dict[str, Any] | None:
        """The posterior for a query: the one :meth:`learned` computed when the tuner has
        learned nothing since (each is computed once), else computed now (after a resume)."""
        if self._latest is not None and self._latest[0] == len(self._experiment.history.records):
            return self._latest[1]
        return self._compute_posterior()

    def _compute_posterior(self) -> dict[str, Any] | None:
        """The tuner's utility posterior mean along each gain around its best guess."""
        from gains_gym.plots import posterior_slices

        experiment = self._experiment
        if not experiment.history.records:
            return None
        best = np.asarray(experiment.history.records[-1].best, dtype=float)
        try:
            return posterior_slices(experiment.tuner, best)
        except Exception as exc:  # a view must never stop the experiment
            warnings.warn(
                f"The page shows no posterior: {type(experiment.tuner).__name__}'s posterior "
                f"failed ({exc}).",
                RuntimeWarning,
                stacklevel=2,
            )
            return None

    def respond(
        self,
        gains: np.ndarray,
        previous: np.ndarray | None = None,
        metrics: Mapping[str, float] | None = None,
        *,
        iteration: int | None = None,
        previous_metrics: Mapping[str, float] | None = None,
        shown: Sequence[Shown] | None = None,
    ) -> Response:
        """Post the query for ``iteration`` and wait for the person's committed answer.

        With ``shown`` (a k-way question; ``previous`` is then ``None``) the page shows the
        current episode with those and asks which is best; the feedback carries a
        :class:`~gains_core.feedback.Choice` over ``(gains, *shown)``.

        An answer already committed for ``iteration`` (given before a crash) is used at
        once. The true utility is unknown (NaN). The response carries the person's
        ``notes`` and, for "unsafe, stop", ``unsafe=True`` (lowest level, previous
        preferred; in a k-way question, the first episode shown picked).

        Raises:
            InvalidConfiguration: not bound to a stored experiment, no iteration given, or
                both ``previous`` and ``shown``.
            InvalidFeedback: a committed answer that does not fit this question (a store
                made by another tuner, seed or question rule).
            TimeoutError: no answer within ``timeout`` seconds.
        """
        if iteration is None:
            raise InvalidConfiguration("The web operator needs the iteration of each query.")
        shown = list(shown) if shown else None
        if shown is not None and previous is not None:
            raise InvalidConfiguration("respond() takes previous or shown, not both.")
        store = self._store()
        gains = np.asarray(gains, dtype=float)
        answer = store.answer(iteration)
        if answer is None:
            store.set_pending(
                self._query(iteration, gains, previous, metrics, previous_metrics, shown)
            )
            start = time.monotonic()
            while answer is None:
                if self.timeout is not None and time.monotonic() - start > self.timeout:
                    raise TimeoutError(
                        f"No answer to episode {iteration + 1} within {self.timeout:g} s; the "
                        f"experiment can be resumed later, nothing is lost."
                    )
                time.sleep(self.poll_interval)
                answer = store.answer(iteration)
        response = response_from_answer(answer, gains, previous, shown)
        total = None if self._experiment.config is None else self._experiment.config.iterations
        next_state = "finishing" if total is not None and iteration + 1 >= total else "simulating"
        store.set_pending(
            {
                "query_id": None,
                "iteration": iteration + 1,
                "state": next_state,
                "since": time.time(),
            }
        )
        return response
