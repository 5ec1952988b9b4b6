"""What every ``gains-gym`` sub-command shares: exit codes, the store's file name,
``KEY=VALUE`` option parsing, messages on stderr, the progress bar, two-column tables
and making a problem by name."""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from gains_core.errors import InvalidConfiguration

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_ERROR = 3
EXIT_BENCH_FAILED = 4
EXIT_INTERRUPTED = 130

STORE_NAME = "experiment.sqlite"
VIDEO_CHOICES = ("auto", "none", "final", "all")


def _parse_options(items: Sequence[str] | None) -> dict[str, Any]:
    """``["key=value", ...]`` -> dict, values parsed as JSON when possible.

    Only the form is checked here; the names are checked against what the tuner, operator
    or problem takes (an empty name too, ``=3``) where the options are used, so that the
    message can list the valid ones.
    """
    out: dict[str, Any] = {}
    for item in items or ():
        if "=" not in item:
            raise InvalidConfiguration(f"Options look like key=value, got {item!r}.")
        key, raw = item.split("=", 1)
        key = key.strip()
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw
    return out


def check_output_folder(folder: Path, given: Any, what: str) -> None:
    """Refuse a folder that ``what`` (``"an experiment"``, ``"a video"``) cannot be written
    into, before anything runs: a system folder, a file in the way, or no write access to
    the nearest existing folder. ``given`` is the ``--out`` as the user wrote it."""
    resolved = folder.resolve()
    if resolved.parts[1:2] in (("proc",), ("sys",), ("dev",)):
        raise InvalidConfiguration(
            f"--out {given}: {resolved.parts[1]} is no place for {what}; choose a folder of "
            f"your own."
        )
    nearest = next(p for p in (resolved, *resolved.parents) if p.exists())
    if not nearest.is_dir():
        raise InvalidConfiguration(
            f"--out {given}: {nearest} is a file, not a folder; choose another output."
        )
    if not os.access(nearest, os.W_OK | os.X_OK):
        raise InvalidConfiguration(
            f"--out {given}: {nearest} is not writable; choose another output."
        )


def _say(text: str) -> None:
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


class Progress:
    """A progress bar on ``stream``: redrawn in place on a terminal; elsewhere (a log
    file, CI) one line at every tenth of the work and at the end.

    Args:
        total: units of work.
        label: what is counted (``"iterations"``).
        start: units already done (a resumed experiment).
    """

    def __init__(
        self, total: int, *, label: str = "iterations", start: int = 0, stream: TextIO | None = None
    ):
        self.total = max(1, int(total))
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.begin = time.perf_counter()
        self.start = int(start)
        self._tenth = (10 * self.start) // self.total

    def _eta(self, done: int) -> str:
        elapsed = time.perf_counter() - self.begin
        new = done - self.start
        if new <= 0 or done >= self.total:
            return f"{elapsed:6.1f}s"
        left = elapsed / new * (self.total - done)
        return f"{elapsed:6.1f}s, ~{left:.0f}s left"

    def update(self, done: int, info: str = "") -> None:
        """Report ``done`` units finished (``info``: a short status, e.g. the best utility)."""
        done = min(int(done), self.total)
        if self.tty:
            width = 30
            filled = int(width * done / self.total)
            parts = [f"{done}/{self.total} {self.label}", info, self._eta(done).strip()]
            bar = f"[{'#' * filled}{'.' * (width - filled)}]"
            self.stream.write(f"\r{bar} " + "  ".join(p for p in parts if p) + "\033[K")
            if done >= self.total:
                self.stream.write("\n")
            self.stream.flush()
            return
        tenth = (10 * done) // self.total
        if tenth > self._tenth or done >= self.total:
            self._tenth = tenth
            pct = 100 * done // self.total
            parts = [f"{done}/{self.total} {self.label} ({pct}%)", info, self._eta(done).strip()]
            self.stream.write("  ".join(p for p in parts if p) + "\n")
            self.stream.flush()


def _table(
    rows: Sequence[tuple[str, str]], header: tuple[str, str] | None = None, *, align: str = ">"
) -> str:
    """Two text columns; values right-aligned (numbers) or, with ``align="<"``, left."""
    allrows = ([header] if header else []) + list(rows)
    width = max(len(r[0]) for r in allrows) + 2
    vwidth = max(len(r[1]) for r in allrows)
    lines = [f"{k:<{width}}{v:{align}{vwidth}}".rstrip() for k, v in allrows]
    if header:
        lines.insert(1, "-" * (width + vwidth))
    return "\n".join(lines)


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return "n/a" if not math.isfinite(value) else f"{value:.6g}"
    return str(value)


def _make_problem(name: str, seed: int, options: dict[str, Any]) -> Any:
    from gains_gym.problems import make_problem

    try:
        return make_problem(name, seed=seed, **options)
    except TypeError as exc:  # the names are checked: a value of the wrong type
        raise InvalidConfiguration(
            f"An option value of problem {name} does not fit ({options}): {exc}."
        ) from exc


def _has_robot(problem: Any) -> bool:
    return getattr(problem, "env", None) is not None
