"""Validation of the answers the page sends.

An answer is a JSON object::

    {"query_id": "3-1a2b3c4d5e6f", "iteration": 3, "preference": "more", "level": 3,
     "notes": "left knee chatters"}

``preference`` answers "Do you prefer this behavior more or less than the last?" with
``"more"``, ``"less"`` or ``"none"`` (no preference); it is ``null`` (or absent) on the first
episode, which has nothing to compare with. ``level`` answers "very bad / neutral / very
good?" as ``1 .. n_levels``. ``notes`` (optional, at most :data:`MAX_NOTES` characters) is
the person's free text, stored with the answer.

"Unsafe, stop" is the answer ``{"query_id": ..., "iteration": ..., "unsafe": true, "notes":
...}``: it needs no preference and no level (and takes none); the operator records it as
the lowest level, with the previous action preferred
(:func:`gains_gym.operators.web.feedback_from_answer`).

The store keeps ``{"gains", "preference", "level", "n_levels", "notes", "unsafe",
"received"}`` (``preference`` and ``level`` are ``null`` in an unsafe answer).

A **k-way question** (the query has ``"asks_choice": true`` and ``"shown"``, the ``k - 1``
earlier episodes shown with this one) is answered with ``choice`` in place of
``preference``::

    {"query_id": "3-1a2b3c4d5e6f", "iteration": 3, "choice": 2, "level": 3}

``choice`` answers "Which of these k episodes is best?" with the position of the one picked,
``0 .. k-1`` (0: this episode, then the ``shown`` ones in their order), or ``null`` for no
preference; it must be sent (``null`` included) and a ``preference`` must not. A query
that asks no choice (a pairwise one, or the label alone) refuses any ``choice``, ``null``
included. "Unsafe, stop" takes no choice either: the operator records it as the lowest
level with the first episode shown picked (:data:`gains_gym.operators.web.UNSAFE_CHOICE`).
The store keeps ``{"gains", "options", "choice", "level", "n_levels", "notes", "unsafe",
"received"}``: ``options`` the gains of the ``k`` episodes asked about, this one first
(``choice`` and ``level`` are ``null`` in an unsafe answer).
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from typing import Any

from gains_core.errors import InvalidFeedback, StoreError
from gains_gym.operators.web import PREFERENCE_ANSWERS

__all__ = ["parse_answer", "ANSWER_FIELDS", "MAX_ANSWER_BYTES", "MAX_NOTES", "MAX_ITERATION"]

ANSWER_FIELDS = ("query_id", "iteration", "preference", "choice", "level", "notes", "unsafe")
#: The longest ``notes`` (characters).
MAX_NOTES = 2000
#: Larger bodies are refused before they are read (room for the longest notes, every
#: character escaped as JSON ``\\uXXXX`` pairs).
MAX_ANSWER_BYTES = 32_768
#: The largest iteration (and integer of any kind) an answer or a URL may name.
MAX_ITERATION = 10**9


def _json_int(text: str) -> int:
    """JSON integers of at most 15 digits (a 5000-digit one is refused, not converted)."""
    if len(text.lstrip("-")) > 15:
        raise InvalidFeedback(f"Integers in an answer have at most 15 digits, got {len(text)}.")
    return int(text)


def _integer(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        text = repr(value)
        text = text if len(text) <= 40 else text[:40] + "…"
        raise InvalidFeedback(f"{name} must be an integer, got {text}.")
    if not 0 <= value <= MAX_ITERATION:
        raise InvalidFeedback(f"{name} must lie in 0..{MAX_ITERATION}, got {value}.")
    return int(value)


def _notes(value: Any) -> str:
    if value is None:
        return ""
    if not isinstance(value, str):
        raise InvalidFeedback(f"notes must be a string, got {type(value).__name__}.")
    if len(value) > MAX_NOTES:
        raise InvalidFeedback(
            f"notes must be at most {MAX_NOTES} characters, got {len(value)}; shorten them."
        )
    return value


def parse_answer(body: bytes, pending: Mapping[str, Any] | None) -> tuple[int, str, dict[str, Any]]:
    """Check an answer against the query asked now.

    Args:
        body: the request body (UTF-8 JSON).
        pending: the store's pending query (``None`` when nothing is asked).

    Returns:
        ``(iteration, query_id, answer)`` with the answer as the store keeps it.

    Raises:
        InvalidFeedback: malformed JSON, unknown or missing fields, wrong types, labels out
            of range, notes too long, ``unsafe`` not a boolean, an unsafe answer with a
            preference, choice or level, a choice outside ``0..k-1``, a choice to a query
            that asks none or a preference to one that asks a choice (HTTP 400).
        StoreError: a stale or repeated answer: no query waiting, or another query or
            iteration (HTTP 409).
    """
    try:
        data = json.loads(body.decode("utf-8"), parse_int=_json_int)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InvalidFeedback(f"The answer is not valid JSON ({exc}).") from exc
    if not isinstance(data, dict):
        raise InvalidFeedback("The answer must be a JSON object.")
    unknown = sorted(set(data) - set(ANSWER_FIELDS))
    if unknown:
        raise InvalidFeedback(
            f"Unknown answer fields: {', '.join(unknown)}; expected {', '.join(ANSWER_FIELDS)}."
        )
    unsafe = data.get("unsafe", False)
    if not isinstance(unsafe, bool):
        raise InvalidFeedback(f"unsafe must be true or false, got {unsafe!r}.")
    for name in ("query_id", "iteration") if unsafe else ("query_id", "iteration", "level"):
        if name not in data:
            raise InvalidFeedback(f"The answer has no {name!r}.")
    query_id = data["query_id"]
    if not isinstance(query_id, str) or not query_id:
        raise InvalidFeedback(f"query_id must be a non-empty string, got {query_id!r}.")
    iteration = _integer(data["iteration"], "iteration")
    notes = _notes(data.get("notes"))
    preference = data.get("preference")
    has_choice = "choice" in data
    choice = data.get("choice")
    if choice is not None and (isinstance(choice, bool) or not isinstance(choice, int)):
        text = repr(choice)
        text = text if len(text) <= 40 else text[:40] + "…"
        raise InvalidFeedback(
            f"choice must be the position (an integer) of the episode picked as best, or "
            f"null for no preference; got {text}."
        )
    if unsafe:
        given = [k for k in ("preference", "choice", "level") if data.get(k) is not None]
        if given:
            raise InvalidFeedback(
                f"An unsafe answer takes no {' or '.join(given)}: it is recorded as the "
                f"lowest level with the previous episode preferred (in a question among "
                f"several episodes, the first one shown with this one)."
            )
        level = None
    else:
        level = _integer(data["level"], "level")
        if preference is not None and not isinstance(preference, str):
            raise InvalidFeedback(f"preference must be a string or null, got {preference!r}.")

    if pending is None or pending.get("state") != "waiting":
        raise StoreError("No episode is waiting for an answer; this answer is stale or repeated.")
    if query_id != pending.get("query_id") or iteration != pending.get("iteration"):
        raise StoreError(
            f"Stale answer: it is for episode {iteration + 1} (query {query_id!r}); the episode "
            f"asked now is {int(pending['iteration']) + 1} (query {pending['query_id']!r})."
        )
    n_levels = int(pending.get("n_levels", 3))
    if not unsafe and not 1 <= level <= n_levels:
        raise InvalidFeedback(f"level must lie in 1..{n_levels}, got {level}.")
    if pending.get("asks_choice"):
        checked = {"level": level, "n_levels": n_levels, "notes": notes, "unsafe": unsafe}
        return iteration, query_id, _choice_answer(pending, choice, has_choice, preference, checked)
    if has_choice:
        raise InvalidFeedback(
            "This episode is not asked which of several episodes is best (it is compared "
            "with one other episode, or only labelled): send preference, not choice."
        )
    if not unsafe:
        if pending.get("asks_preference"):
            if preference not in PREFERENCE_ANSWERS:
                raise InvalidFeedback(
                    f"preference must be one of {', '.join(PREFERENCE_ANSWERS)}, got "
                    f"{preference!r}."
                )
        elif preference is not None:
            raise InvalidFeedback(
                "The first episode has nothing to compare with: send preference null."
            )
    answer = {
        "gains": list(pending["gains"]),
        "preference": preference,
        "level": level,
        "n_levels": n_levels,
        "notes": notes,
        "unsafe": unsafe,
        "received": time.time(),
    }
    return iteration, query_id, answer


def _choice_answer(
    pending: Mapping[str, Any],
    choice: int | None,
    has_choice: bool,
    preference: Any,
    rest: Mapping[str, Any],
) -> dict[str, Any]:
    """The stored answer to a k-way question (``pending`` asks a choice): ``choice`` checked
    against the ``k`` episodes it shows; ``rest`` the checked level, notes and unsafe."""
    try:
        options = [list(pending["gains"])] + [list(s["gains"]) for s in pending["shown"]]
    except (KeyError, TypeError) as exc:
        raise StoreError(
            "The query asked now is damaged (its episodes shown are unreadable)."
        ) from exc
    k = len(options)
    if not rest["unsafe"]:
        if preference is not None:
            raise InvalidFeedback(
                f"This episode asks which of these {k} episodes is best: send choice (a "
                f"position 0..{k - 1}, 0: this episode; null: no preference), not preference."
            )
        if not has_choice:
            raise InvalidFeedback(
                f"This episode asks which of these {k} episodes is best: the answer has no "
                f"choice (a position 0..{k - 1}, 0: this episode; null: no preference)."
            )
        if choice is not None and not 0 <= choice < k:
            raise InvalidFeedback(
                f"choice must be a position 0..{k - 1} among the {k} episodes shown (0: this "
                f"episode), or null for no preference; got {choice}."
            )
    return {
        "gains": options[0],
        "options": options,
        "choice": None if rest["unsafe"] else choice,
        "level": rest["level"],
        "n_levels": rest["n_levels"],
        "notes": rest["notes"],
        "unsafe": rest["unsafe"],
        "received": time.time(),
    }
