"""What every benchmark command shares at its command line: argument types that refuse
counts below 1 and durations that are not positive (argparse's usage error, exit status
2), and :func:`run_command`, which turns a gains-gym error into one line on stderr instead of a
traceback (exit 2 for a bad configuration, 3 for any other gains-gym error, 130 when
interrupted), as the ``gains-gym`` command does.

A count of 0 used to be read as "the default" where a benchmark wrote ``args.iterations
or DEFAULT``: ``--iterations 0`` ran the full default experiment.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["count", "index", "seconds", "run_command"]


def _number(text: str, kind: type, what: str, ok: Callable[[Any], bool]):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    if not ok(value):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return value


def count(text: str) -> int:
    """An argparse type: an integer >= 1 (seeds, iterations, workers, repeats)."""
    return _number(text, int, "an integer >= 1", lambda v: v >= 1)


def index(text: str) -> int:
    """An argparse type: an integer >= 0 (a first seed, a number that may be none)."""
    return _number(text, int, "an integer >= 0", lambda v: v >= 0)


def seconds(text: str) -> float:
    """An argparse type: a finite duration > 0 [s]."""
    return _number(text, float, "a finite number of seconds > 0", lambda v: 0 < v < float("inf"))


def run_command(main: Callable[[], Any]) -> None:
    """Run a benchmark's ``main()`` as a command and exit with its status: an ``int`` it
    returns, else 0; a gains-gym error is one line on stderr (see the module docstring)."""
    from gains_core.errors import GainsGymError, InvalidConfiguration, UnknownName

    prog = f"python -m benchmarks.{Path(sys.argv[0]).stem}"
    try:
        result = main()
    except (InvalidConfiguration, UnknownName) as exc:
        sys.stderr.write(f"{prog}: error: {exc}\n")
        raise SystemExit(2) from None
    except GainsGymError as exc:
        sys.stderr.write(f"{prog}: {exc}\n")
        raise SystemExit(3) from None
    except KeyboardInterrupt:
        sys.stderr.write(f"{prog}: interrupted\n")
        raise SystemExit(130) from None
    raise SystemExit(result if isinstance(result, int) and not isinstance(result, bool) else 0)
