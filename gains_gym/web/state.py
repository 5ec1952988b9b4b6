"""What the page shows, read from an experiment's store as one JSON-ready dict."""

from __future__ import annotations

import math
import time
from typing import Any
from urllib.parse import quote

import numpy as np

from gains_gym.store import ExperimentStore

__all__ = ["experiment_state", "artifact_url"]


def artifact_url(iteration: int, name: str, base: str = "/") -> str:
    """The page's URL of an artifact the store registered (``base``: the page's path, with
    its token)."""
    return f"{base}artifacts/{int(iteration)}/{quote(name)}"


def _artifact(store: ExperimentStore, iteration: int, name: str, base: str) -> str | None:
    """The page's URL of episode ``iteration``'s artifact ``name`` (``"video"``,
    ``"poses"``), or ``None`` when it has none (yet)."""
    path = store.artifact_path(iteration, name) if iteration >= 0 else None
    return artifact_url(iteration, name, base) if path is not None and path.is_file() else None


def _finite(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _history(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for r in records:
        feedback = r.get("feedback") or {}
        pref = feedback.get("preference")
        ordinal = feedback.get("ordinal")
        choice = feedback.get("choice")
        out.append(
            {
                "iteration": int(r["iteration"]),
                "gains": r.get("gains"),
                "best": r.get("best"),
                "level": None if ordinal is None else ordinal.get("level"),
                "preference": None if pref is None else pref.get("outcome"),
                # a k-way question: the position picked (None: no preference), of how many
                "choice": None
                if choice is None
                else {"chosen": choice.get("chosen"), "size": len(choice.get("options") or [])},
                "utility": _finite(r.get("utility")),
                "best_utility": _finite(r.get("best_utility")),
                "score": _finite(r.get("score")),
                "failure": r.get("failure"),
                "unsafe": bool(r.get("unsafe", False)),
            }
        )
    return out


def _expected_seconds(records: list[dict[str, Any]]) -> float | None:
    """Median seconds from one answer to the next query (tell, ask, episode, video)."""
    spans = []
    for r in records[-10:]:
        t = r.get("timings") or {}
        span = sum(float(t.get(k, 0.0)) for k in ("tell", "best", "ask", "evaluate", "record"))
        if span > 0:
            spans.append(span)
    return float(np.median(spans)) if spans else None


def experiment_state(store: ExperimentStore, *, base: str = "/") -> dict[str, Any]:
    """The experiment as the page sees it (``base``: the page's path, with its token, under
    which artifact URLs lie).

    Returns:
        ``experiment`` (problem, tuner, operator, iterations, seed), ``space`` (gain names,
        bounds, units) or ``None``, ``completed`` (recorded iterations), ``finished``,
        ``running`` (a live process runs it), ``query`` (the pending query with the URLs of
        this episode's video and of the one it is compared with, or, in a k-way question,
        of each episode in its ``shown``; or ``None``), ``history`` (per iteration: gains,
        best guess, label, preference or choice, utilities, ``failure`` when
        the gains were refused or the robot failed, ``unsafe``), ``posterior`` (the tuner's
        posterior mean along each gain after the latest answer, with ``answers``, when the
        tuner has one), ``expected_seconds``,
        ``now`` (the server's clock, epoch seconds: the page's timer since the gains were
        sent, the query's ``sent_at`` or else ``since``, does not depend on the browser's
        clock).
    """
    config = dict(store.config.get("experiment", {}))
    records = store.records()
    total = config.get("iterations")
    space = store.get_meta("space")
    pending = store.pending()
    query = None
    if pending is not None:
        query = dict(pending)
        i = int(pending["iteration"])
        if pending.get("asks_choice"):
            # a k-way question: this episode's files and those of each episode shown with it
            query["shown"] = [dict(s) for s in pending.get("shown") or []]
            for key, it in (("video", i), ("poses", i)):
                query[key] = _artifact(store, it, key, base)
            for s in query["shown"]:
                it = s.get("iteration")
                for key in ("video", "poses"):
                    s[key] = None if it is None else _artifact(store, int(it), key, base)
        else:
            # the episode compared with: the previous one, or the best guess's (compare_with)
            ref = pending.get("reference_iteration")
            ref = i - 1 if ref is None else int(ref)
            for key, it in (("video", i), ("previous_video", ref)):
                query[key] = _artifact(store, it, "video", base)
            for key, it in (("poses", i), ("previous_poses", ref)):  # viewer.js
                query[key] = _artifact(store, it, "poses", base)
            if query.get("previous") is None and 0 < i <= len(records):
                query["previous"] = records[i - 1]["gains"]
    completed = len(records)
    return {
        "experiment": {
            k: config.get(k) for k in ("problem", "tuner", "operator", "iterations", "seed")
        },
        "path": str(store.path),
        "space": None
        if space is None
        else {
            "names": [g["name"] for g in space["gains"]],
            "low": [g["low"] for g in space["gains"]],
            "high": [g["high"] for g in space["gains"]],
            "units": [g.get("unit", "") for g in space["gains"]],
        },
        "completed": completed,
        "finished": total is not None and completed >= int(total),
        "running": store.runner() is not None,
        "query": query,
        "history": _history(records),
        "posterior": store.get_meta("posterior")
        or (None if pending is None else pending.get("posterior")),
        "expected_seconds": _expected_seconds(records),
        "now": time.time(),
    }
