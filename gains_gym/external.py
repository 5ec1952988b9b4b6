"""Your own robot as a problem: ``gains-gym tune --robot external --space my_robot.toml``.

The gain space and its safety limits come from a space file (:mod:`gains_core.space_file`).
Each gain vector goes to the robot as one JSON object::

    {"gains": {"kp_knee": 400.0, ...}, "iteration": 3, "purpose": "episode"}

``purpose`` is ``"episode"`` (run the robot with these gains; the person then answers),
``"safe"`` (the safe starting gains of the space file: sent before anything else by each
process, and at once after an "unsafe, stop" answer, held to the hard limits but not to
``max_change``, since they are the way back to safety; ``iteration`` is that of the episode
it follows or precedes, ``null`` at the start) or ``"ramp"`` (an intermediate vector on the
way to the next episode's gains, so that no gain changes more than its ``max_change``
between two vectors sent; apply it, run nothing). Every vector passes the
:class:`~gains_gym.safety.SafetyGuard` first; a refused one is never sent.

Ways out (option ``send``):

* ``command`` (default): the command line ``command`` runs once per vector with the JSON on
  its standard input; a zero exit status and, optionally, a JSON object on its standard
  output (the metrics: its numbers, or the numbers of its ``"metrics"`` object) make the
  result. A non-zero exit raises :class:`~gains_core.errors.RobotError` with the tail of
  its standard error (the experiment records the iteration as failed).
* ``file``: the JSON is written atomically (a temporary file renamed) to ``file``; with
  ``result_file`` given, that file is removed before an episode's gains are written and
  waited for (at most ``timeout`` seconds): a JSON object of metrics, as above.
* ``http``: the JSON is POSTed to ``url`` (``http://127.0.0.1:PORT/gains``); a 2xx answer's
  JSON body gives the metrics, as above.

``dry_run=true`` prints each JSON object (and where it would go) on standard output and
sends nothing. The episode's score is its metric named ``score`` (option ``score``), NaN
when absent; a synthetic operator's hidden utility is ``utility_weights`` over the
metrics (default ``{"score": 1}``). No reference episode is ever run on the robot: the
true utility of a best guess is NaN.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gains_core.errors import InvalidConfiguration, RobotError
from gains_core.space_file import limits_config, load_space_file
from gains_gym.problems import Evaluation, Problem
from gains_gym.safety import SafetyGuard
from gains_gym.utilities import MetricUtility

__all__ = ["ExternalProblem", "SEND_WAYS", "parse_metrics"]

SEND_WAYS = ("command", "file", "http")
_TAIL = 2000


def _tail(text: str | bytes | None) -> str:
    if text is None:
        return ""
    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    text = text.strip()
    return text if len(text) <= _TAIL else "..." + text[-_TAIL:]


def parse_metrics(text: str, where: str) -> tuple[dict[str, float], dict[str, Any]]:
    """The metrics (finite numbers) and the rest of the robot's JSON answer ``text`` (an
    object, or its ``"metrics"`` object); empty text gives no metrics.

    Raises:
        RobotError: the text is not a JSON object.
    """
    if not text.strip():
        return {}, {}
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise RobotError(
            f"{where} did not answer a JSON object of metrics ({exc}): {_tail(text)}"
        ) from exc
    if not isinstance(data, dict):
        raise RobotError(
            f"{where} answered {type(data).__name__}, not a JSON object: {_tail(text)}"
        )
    source = data.get("metrics", data)
    if not isinstance(source, dict):
        raise RobotError(f"{where}: 'metrics' is not an object: {_tail(text)}")
    metrics: dict[str, float] = {}
    extra: dict[str, Any] = (
        {k: v for k, v in data.items() if k != "metrics"} if source is not data else {}
    )
    for key, value in source.items():
        if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
            metrics[str(key)] = float(value)
        else:
            extra[str(key)] = value
    return metrics, extra


class ExternalProblem(Problem):
    """Gains sent to a robot outside gains-gym; the person running it answers.

    Args:
        space: path of the space file (TOML, :mod:`gains_core.space_file`).
        space_text: the space file's text (the store keeps it so that ``resume`` builds the
            same space even if the file changed; when given, the file is not read).
        send: ``"command"``, ``"file"`` or ``"http"``.
        command: the robot's command line (``send=command``): a string split like a shell
            does, or a list of arguments.
        file: the file the robot's software watches (``send=file``).
        result_file: the file the robot writes its metrics to (``send=file``, optional).
        url: the robot's endpoint (``send=http``).
        timeout: seconds a command, a result file or an HTTP answer may take.
        dry_run: print what would be sent; send nothing.
        ramp: reach gains beyond a ``max_change`` through intermediate ``"ramp"`` vectors
            (``False``: refuse them, the iteration is recorded as refused).
        score: the metric used as the episode's score.
        utility_weights: the synthetic operator's hidden utility over the metrics.
        seed: unused (the robot is not seeded); taken for the registry's sake.
    """

    name = "external"
    #: No episode is run on a robot only to score a best guess.
    reference_episodes = False

    def __init__(
        self,
        space: str | None = None,
        *,
        space_text: str | None = None,
        send: str = "command",
        command: str | Sequence[str] | None = None,
        file: str | None = None,
        result_file: str | None = None,
        url: str | None = None,
        timeout: float = 300.0,
        dry_run: bool = False,
        ramp: bool = True,
        score: str = "score",
        utility_weights: Mapping[str, float] | None = None,
        seed: int = 0,
    ):
        if space is None and space_text is None:
            raise InvalidConfiguration(
                "The external problem needs a space file: --space my_robot.toml (or "
                "--problem-option space=my_robot.toml)."
            )
        if send not in SEND_WAYS:
            raise InvalidConfiguration(f"send must be one of {', '.join(SEND_WAYS)}, got {send!r}.")
        for flag, value in (("dry_run", dry_run), ("ramp", ramp)):
            if not isinstance(value, bool):
                raise InvalidConfiguration(f"{flag} must be true or false, got {value!r}.")
        if not isinstance(timeout, int | float) or isinstance(timeout, bool) or not timeout > 0:
            raise InvalidConfiguration(f"timeout must be a number of seconds > 0, got {timeout!r}.")
        if not isinstance(score, str) or not score:
            raise InvalidConfiguration(f"score must be a metric name, got {score!r}.")
        needed = {"command": ("command", command), "file": ("file", file), "http": ("url", url)}
        option, value = needed[send]
        if not value:
            raise InvalidConfiguration(
                f"send={send} needs the option {option} (--problem-option {option}=...)."
            )
        for other, given in (("command", command), ("file", file), ("url", url)):
            if given is not None and other != option:
                raise InvalidConfiguration(f"Option {other} does not go with send={send}.")
        if result_file is not None and send != "file":
            raise InvalidConfiguration("Option result_file goes with send=file only.")
        if isinstance(command, str):
            argv = shlex.split(command)
        elif command is not None:
            if not all(isinstance(a, str) for a in command):
                raise InvalidConfiguration(f"command must be a string or strings, got {command!r}.")
            argv = list(command)
        else:
            argv = []
        if send == "command" and not argv:
            raise InvalidConfiguration("command is empty.")
        if url is not None and not str(url).startswith(("http://", "https://")):
            raise InvalidConfiguration(f"url must start with http:// or https://, got {url!r}.")
        self.space_path = None if space is None else str(space)
        self.space_file = load_space_file(self.space_path or "<stored space file>", text=space_text)
        if space_text is not None and self.space_path and Path(self.space_path).is_file():
            try:
                current = Path(self.space_path).read_text(encoding="utf-8")
            except OSError:
                current = space_text
            if current != space_text:
                sys.stderr.write(
                    f"gains-gym: {self.space_path} changed since the experiment was created; "
                    f"the stored space file is used.\n"
                )
        self.space = self.space_file.space
        self.guard = SafetyGuard(self.space_file.limits)
        self.send = send
        self.argv = argv
        self.file = None if file is None else Path(file)
        self.result_file = None if result_file is None else Path(result_file)
        self.url = url
        self.timeout = float(timeout)
        self.dry_run = dry_run
        self.ramp = ramp
        self.score_metric = score
        self.utility = MetricUtility(dict(utility_weights or {score: 1.0}))
        self.sent_count = 0
        self._last_iteration: int | None = None

    # ------------------------------------------------------------------ the problem
    def stored_options(self) -> dict[str, Any]:
        """Options the store keeps beyond those given: the space file's text."""
        return {"space_text": self.space_file.text}

    def evaluate(self, gains: np.ndarray, *, iteration: int | None = None) -> Evaluation:
        """Send ``gains`` for one episode (after the safe gains if nothing was sent yet, and
        the ramp toward them) and return the robot's metrics.

        Raises:
            UnsafeGains: the gains are refused (nothing of this episode is sent).
            RobotError: the robot failed.
        """
        x = np.asarray(gains, dtype=float)
        if self.guard.last_sent is None:
            self.send_safe(iteration=iteration)
        if self.ramp:
            self.guard.check(x, change=False)  # no ramp toward gains beyond a hard limit
            for step in self.guard.ramp(x):
                self._send(step, "ramp", iteration)
        metrics, extra = self._send(x, "episode", iteration)
        value = metrics.get(self.score_metric, math.nan)
        return Evaluation(
            metrics=metrics, score=float(value), info={"robot": extra} if extra else {}
        )

    def send_safe(self, *, iteration: int | None = None) -> None:
        """Send the safe starting gains of the space file (``purpose: "safe"``)."""
        it = self._last_iteration if iteration is None else iteration
        self._send(self.guard.safe, "safe", it)

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "space_file": self.space_path,
            "limits": limits_config(self.space_file.limits),
            "send": self.send,
            "dry_run": self.dry_run,
        }

    # ------------------------------------------------------------------ the one way out
    def message(self, gains: np.ndarray, purpose: str, iteration: int | None) -> dict[str, Any]:
        """The JSON object the robot receives."""
        return {
            "gains": self.space.as_dict(gains),
            "iteration": None if iteration is None else int(iteration),
            "purpose": purpose,
        }

    def _send(
        self, gains: np.ndarray, purpose: str, iteration: int | None
    ) -> tuple[dict[str, float], dict[str, Any]]:
        """Every vector leaves through here: checked by the guard, then sent."""
        # The safe starting gains are the stop: held to the hard limits, not to max_change.
        x = self.guard.check(gains, change=purpose != "safe")
        payload = json.dumps(self.message(x, purpose, iteration))
        self._last_iteration = iteration
        if self.dry_run:
            target = {
                "command": " ".join(shlex.quote(a) for a in self.argv),
                "file": str(self.file),
                "http": str(self.url),
            }[self.send]
            sys.stdout.write(f"dry run, would send to {self.send} {target}: {payload}\n")
            sys.stdout.flush()
            self.guard.sent(x)
            self.sent_count += 1
            return {}, {}
        if self.send == "command":
            result = self._run_command(payload)
        elif self.send == "file":
            result = self._write_file(payload, wait=purpose == "episode")
        else:
            result = self._post(payload)
        self.guard.sent(x)
        self.sent_count += 1
        return result if purpose == "episode" else ({}, {})

    def _run_command(self, payload: str) -> tuple[dict[str, float], dict[str, Any]]:
        where = f"The robot's command ({' '.join(self.argv)})"
        try:
            done = subprocess.run(
                self.argv,
                input=payload + "\n",
                capture_output=True,
                text=True,
                timeout=self.timeout,
                check=False,
            )
        except FileNotFoundError as exc:
            raise RobotError(f"{where} cannot be run: {exc}") from exc
        except subprocess.TimeoutExpired as exc:
            raise RobotError(
                f"{where} took more than {self.timeout:g} s; stderr: {_tail(exc.stderr)}"
            ) from exc
        if done.returncode != 0:
            raise RobotError(
                f"{where} exited with status {done.returncode}; stderr: {_tail(done.stderr)}"
            )
        return parse_metrics(done.stdout, where)

    def _write_file(self, payload: str, *, wait: bool) -> tuple[dict[str, float], dict[str, Any]]:
        assert self.file is not None
        waiting = wait and self.result_file is not None
        if waiting:
            self.result_file.unlink(missing_ok=True)  # type: ignore[union-attr]
        self.file.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.file.parent, prefix=f".{self.file.name}.")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(payload + "\n")
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.file)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        if not waiting:
            return {}, {}
        deadline = time.monotonic() + self.timeout
        where = f"The robot's result file {self.result_file}"
        while True:
            try:
                text = self.result_file.read_text(encoding="utf-8")  # type: ignore[union-attr]
                return parse_metrics(text, where)
            except (OSError, RobotError) as exc:
                if time.monotonic() > deadline:
                    raise RobotError(
                        f"{where} did not appear with a JSON object within {self.timeout:g} s"
                        f" ({exc})."
                    ) from exc
            time.sleep(0.05)

    def _post(self, payload: str) -> tuple[dict[str, float], dict[str, Any]]:
        where = f"The robot's endpoint {self.url}"
        request = urllib.request.Request(
            str(self.url),
            data=payload.encode("utf-8"),
            headers={"Content-Type": "application/json"},
            method="POST",
        )
        try:
            with urllib.request.urlopen(request, timeout=self.timeout) as answer:
                body = answer.read().decode("utf-8", "replace")
        except urllib.error.HTTPError as exc:
            raise RobotError(f"{where} answered HTTP {exc.code}: {_tail(exc.read())}") from exc
        except (urllib.error.URLError, OSError) as exc:
            raise RobotError(f"{where} cannot be reached: {exc}") from exc
        return parse_metrics(body, where)
