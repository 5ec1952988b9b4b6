"""The operator's HTTP server (standard library only).

Routes::

    GET  /                           the page (index.html, app.js, style.css)
    GET  /api/state                  the experiment as JSON (gains_gym.web.state)
    POST /api/answer                 an answer (gains_gym.web.answers), "unsafe, stop"
                                     included; replies
                                     200 {"accepted": true, ...} once it is committed,
                                     400 malformed or out of range, 409 stale or repeated,
                                     413 too large
    GET  /artifacts/<iteration>/<name>   a file the store registered (videos; byte ranges)

Every error reply is JSON ``{"error": message}``. Only files the store registered are
served, so nothing else on the machine can be read through the server.
"""

from __future__ import annotations

import json
import math
import re
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

from gains_core.errors import GainsGymError, InvalidConfiguration, InvalidFeedback, StoreError
from gains_gym.store import ExperimentStore
from gains_gym.web.answers import MAX_ANSWER_BYTES, parse_answer
from gains_gym.web.state import experiment_state

__all__ = ["OperatorServer", "DEFAULT_HOST", "DEFAULT_PORT"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765

_STATIC = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/style.css": ("style.css", "text/css; charset=utf-8"),
}
_CONTENT_TYPES = {".mp4": "video/mp4", ".png": "image/png", ".json": "application/json"}
_ARTIFACT = re.compile(r"^/artifacts/(\d+)/([^/]+)$")
_RANGE = re.compile(r"^bytes=(\d*)-(\d*)$")


def _clean(value: Any) -> Any:
    """``value`` with non-finite floats as ``None`` (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def _static(name: str) -> bytes:
    return resources.files("gains_gym.web").joinpath(name).read_bytes()


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 (stdlib name)
        if self.server.verbose:
            super().log_message(format, *args)

    # ------------------------------------------------------------------ replies
    def _send(self, status: int, body: bytes, content_type: str, extra: dict | None = None):
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, value: Any) -> None:
        body = json.dumps(_clean(value), allow_nan=False, default=str).encode("utf-8")
        self._send(status, body, "application/json")

    def _error(self, status: int, message: str) -> None:
        self._json(status, {"error": message})

    # ------------------------------------------------------------------ GET
    def do_GET(self) -> None:  # noqa: N802 (stdlib name)
        path = urlsplit(self.path).path
        try:
            if path in _STATIC:
                name, ctype = _STATIC[path]
                self._send(HTTPStatus.OK, _static(name), ctype)
            elif path == "/favicon.ico":
                self._send(HTTPStatus.NO_CONTENT, b"", "image/x-icon")
            elif path == "/api/state":
                self._json(HTTPStatus.OK, self.server.state())
            elif (m := _ARTIFACT.match(path)) is not None:
                self._artifact(int(m.group(1)), unquote(m.group(2)))
            else:
                self._error(HTTPStatus.NOT_FOUND, f"Nothing at {path}.")
        except GainsGymError as exc:
            self._error(HTTPStatus.INTERNAL_SERVER_ERROR, str(exc))

    do_HEAD = do_GET

    def _artifact(self, iteration: int, name: str) -> None:
        path = self.server.store.artifact_path(iteration, name)
        if path is None or not path.is_file():
            self._error(HTTPStatus.NOT_FOUND, f"Episode {iteration + 1} has no {name!r}.")
            return
        data = Path(path).read_bytes()
        ctype = _CONTENT_TYPES.get(Path(path).suffix.lower(), "application/octet-stream")
        size = len(data)
        header = self.headers.get("Range")
        m = _RANGE.match(header.strip()) if header else None
        if m is None or (not m.group(1) and not m.group(2)):
            self._send(HTTPStatus.OK, data, ctype, {"Accept-Ranges": "bytes"})
            return
        if m.group(1):
            start = int(m.group(1))
            end = min(int(m.group(2)), size - 1) if m.group(2) else size - 1
        else:  # the last N bytes
            start, end = max(0, size - int(m.group(2))), size - 1
        if start >= size or start > end:
            self._send(
                HTTPStatus.REQUESTED_RANGE_NOT_SATISFIABLE,
                b"",
                ctype,
                {"Content-Range": f"bytes */{size}"},
            )
            return
        self._send(
            HTTPStatus.PARTIAL_CONTENT,
            data[start : end + 1],
            ctype,
            {"Accept-Ranges": "bytes", "Content-Range": f"bytes {start}-{end}/{size}"},
        )

    # ------------------------------------------------------------------ POST
    def do_POST(self) -> None:  # noqa: N802 (stdlib name)
        path = urlsplit(self.path).path
        if path != "/api/answer":
            self._error(HTTPStatus.NOT_FOUND, f"Nothing to post at {path}.")
            return
        try:
            length = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            self._error(HTTPStatus.BAD_REQUEST, "Content-Length must be a number.")
            return
        if length > MAX_ANSWER_BYTES:
            self.close_connection = True
            self._error(
                HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                f"An answer is at most {MAX_ANSWER_BYTES} bytes of JSON.",
            )
            return
        body = self.rfile.read(max(0, length))
        store = self.server.store
        with self.server.answer_lock:
            try:
                iteration, query_id, answer = parse_answer(body, store.pending())
                store.put_answer(iteration, query_id, answer)
            except InvalidFeedback as exc:
                self._error(HTTPStatus.BAD_REQUEST, str(exc))
                return
            except StoreError as exc:
                self._error(HTTPStatus.CONFLICT, str(exc))
                return
        # Committed: only now is the page told.
        self._json(HTTPStatus.OK, {"accepted": True, "iteration": iteration, "query_id": query_id})


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, address: tuple[str, int], store: ExperimentStore, verbose: bool):
        self.store = store
        self.verbose = verbose
        self.answer_lock = threading.Lock()
        super().__init__(address, _Handler)

    def state(self) -> dict[str, Any]:
        return experiment_state(self.store)


class OperatorServer:
    """The operator's page for the experiment stored at ``store_path``.

    Args:
        store_path: the experiment's ``experiment.sqlite``.
        host: address to bind (default 127.0.0.1: only this machine can reach the page).
        port: TCP port (0: any free port; see :attr:`url`).
        verbose: log every request to stderr.

    Raises:
        StoreError: the store cannot be opened.
        InvalidConfiguration: the address cannot be bound (port in use, bad host).
    """

    def __init__(
        self,
        store_path: str | Path,
        *,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        verbose: bool = False,
    ):
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise InvalidConfiguration(f"port must be an integer in 0..65535, got {port!r}.")
        self.store = ExperimentStore.open(store_path)
        try:
            self._server = _Server((host, port), self.store, verbose)
        except OSError as exc:
            self.store.close()
            raise InvalidConfiguration(
                f"Cannot serve the page on {host}:{port} ({exc.strerror or exc}); choose "
                f"another --port (0 picks a free one)."
            ) from exc
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host, port = self._server.server_address[:2]
        shown = f"[{host}]" if ":" in str(host) else host
        return f"http://{shown}:{port}/"

    def start(self) -> OperatorServer:
        """Serve in a background (daemon) thread; returns ``self``."""
        self._thread = threading.Thread(
            target=self._server.serve_forever, name="gains-gym-web", daemon=True
        )
        self._thread.start()
        return self

    def serve_forever(self) -> None:
        """Serve in this thread until :meth:`close` (or Ctrl-C)."""
        self._server.serve_forever()

    def close(self) -> None:
        """Stop serving and close the store connection."""
        if self._thread is not None:
            self._server.shutdown()
            self._thread.join(timeout=5)
            self._thread = None
        self._server.server_close()
        self.store.close()

    def __enter__(self) -> OperatorServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
