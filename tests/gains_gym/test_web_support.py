"""Helpers of the web tests (no tests here): `gains-gym` serving the page, JSON over HTTP."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--headless",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def chromium_path() -> str:
    path = shutil.which("chromium")
    if path is None:
        raise RuntimeError(
            "The browser tests need Debian's chromium: apt-get install -y chromium "
            "(.ci/run installs it)."
        )
    return path


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class ServingProcess:
    """``gains-gym ARGS`` in a subprocess; :attr:`url` is the page it announces."""

    def __init__(self, args: list[str], *, timeout: float = 60.0):
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "gains_gym.cli", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            # Ctrl-C reaches it as in a terminal, even when the test run itself was started
            # in the background (a shell starts background jobs with SIGINT ignored, and
            # children inherit that).
            preexec_fn=_default_sigint,
        )
        self.lines: list[str] = []
        self._out: list[str] = []
        threading.Thread(
            target=self._drain, args=(self.proc.stderr, self.lines), daemon=True
        ).start()
        threading.Thread(
            target=self._drain, args=(self.proc.stdout, self._out), daemon=True
        ).start()
        self.url = self._wait_for_url(timeout)

    @staticmethod
    def _drain(stream, sink: list[str]) -> None:
        for line in stream:
            sink.append(line)

    def _wait_for_url(self, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.lines):
                m = re.search(r"Operator page: (http://\S+)", line)
                if m:
                    return m.group(1)
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        self.kill()
        raise RuntimeError("gains-gym did not announce its page:\n" + "".join(self.lines))

    @property
    def stdout(self) -> str:
        return "".join(self._out)

    def wait(self, timeout: float = 60.0) -> int:
        return self.proc.wait(timeout=timeout)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(timeout=10)


def get_json(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=10) as reply:
        return json.loads(reply.read())


def post(url: str, body: bytes | str | dict) -> tuple[int, dict]:
    """POST ``body`` (a dict is sent as JSON); ``(status, JSON reply)`` whatever the status."""
    data = json.dumps(body).encode() if isinstance(body, dict) else body
    data = data.encode() if isinstance(data, str) else data
    request = urllib.request.Request(
        url, data=data, method="POST", headers={"Content-Type": "application/json"}
    )
    try:
        with urllib.request.urlopen(request, timeout=10) as reply:
            return reply.status, json.loads(reply.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read() or b"{}")


def wait_for_query(base: str, iteration: int, timeout: float = 60.0) -> dict:
    """The state once the query for ``iteration`` is waiting."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        state = get_json(base + "api/state")
        q = state.get("query")
        if q and q["state"] == "waiting" and q["iteration"] == iteration:
            return state
        time.sleep(0.05)
    raise TimeoutError(f"No query for iteration {iteration} within {timeout} s.")


def store_path(folder: Path) -> Path:
    return folder / "experiment.sqlite"
