"""The operator's HTTP server (standard library only).

Routes (``/TOKEN/`` is the experiment's secret, :meth:`ExperimentStore.web_token`: the URL
the command prints, :attr:`OperatorServer.url`)::

    GET  /TOKEN/                     the page (index.html; app.js and style.css need no token)
    GET  /TOKEN/api/state            the experiment as JSON (gains_gym.web.state)
    POST /TOKEN/api/answer           an answer (gains_gym.web.answers), "unsafe, stop"
                                     and the pick of a k-way question included; replies
                                     200 {"accepted": true, ...} once it is committed,
                                     400 malformed or out of range, 409 stale or repeated,
                                     413 too large
    GET  /TOKEN/artifacts/<iteration>/<name>   a file the store registered (byte ranges)

The token may instead come as the header ``X-Gains-Token`` or the query ``?token=``. The
server answers only its person:

* ``Host`` must name this machine (127.0.0.1, localhost, [::1]; or the address it was told
  to bind) with the server's port, else 421 (DNS rebinding);
* ``Origin``, when sent, must be the page's own origin, else 403 (another site's form);
* every API call and artifact needs the token, else 403; the page without it says where
  the right address is;
* a POST needs ``Content-Type: application/json`` (415) and a ``Content-Length`` (411;
  chunked bodies are refused); a body that does not arrive within :attr:`timeout` seconds
  gets 408;
* integers in paths, ranges and answers are bounded (400);
* other methods get 405; anything unexpected is logged in one line and answered 500.

Every error reply is JSON ``{"error": message}`` (the tokenless page is the one HTML
reply). Only files the store registered are served, so nothing else on the machine can be
read through the server.
"""

from __future__ import annotations

import hmac
import json
import math
import re
import sys
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

from gains_core.errors import GainsGymError, InvalidConfiguration, InvalidFeedback, StoreError
from gains_gym.store import ExperimentStore
from gains_gym.web.answers import MAX_ANSWER_BYTES, MAX_ITERATION, parse_answer
from gains_gym.web.state import experiment_state

__all__ = ["OperatorServer", "DEFAULT_HOST", "DEFAULT_PORT", "REQUEST_TIMEOUT"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
#: Seconds a request may take to arrive (headers and body) before it is dropped.
REQUEST_TIMEOUT = 10.0
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")

_CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".wasm": "application/wasm",
    ".svg": "image/svg+xml",
    ".mp4": "video/mp4",
    ".png": "image/png",
    ".json": "application/json",
}
# The page's own files (no token needed; nothing secret): web/NAME or web/DIR/NAME.
_STATIC_FILE = re.compile(r"^/((?:[A-Za-z0-9_-]+/)*[A-Za-z0-9_-]+\.(?:js|mjs|css|wasm|svg|png))$")
_ARTIFACT = re.compile(r"^/artifacts/([^/]+)/([^/]+)$")
_RANGE = re.compile(r"^bytes=(\d{0,15})-(\d{0,15})$")
_TOKEN_SEGMENT = re.compile(r"^/([A-Za-z0-9_-]{16,64})(/.*)$")
_ALLOWED = "GET, HEAD, POST"
_NO_TOKEN_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>gains-gym: open the printed address</title>
<style>body{{font:16px/1.5 system-ui,sans-serif;max-width:40em;margin:4em auto;padding:0 1em}}
code{{background:#eee;padding:0 .3em}}</style></head>
<body><h1>This page needs its address</h1>
<p>The operator's page of an experiment answers only at the address <code>gains-gym</code>
printed when it started (<code>Operator page: {base}…/</code>, with the experiment's
token). Open that address; <code>gains-gym serve FOLDER</code> prints it again.</p>
</body></html>
"""


class _Refused(Exception):
    """A request refused with ``status`` and a JSON error."""

    def __init__(self, status: int, message: str, *, close: bool = False):
        super().__init__(message)
        self.status = int(status)
        self.close = close


def _clean(value: Any) -> Any:
    """``value`` with non-finite floats as ``None`` (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def _static(name: str) -> bytes | None:
    try:
        return resources.files("gains_gym.web").joinpath(name).read_bytes()
    except (OSError, ValueError):
        return None


def _bounded(text: str, what: str, limit: int = MAX_ITERATION) -> int:
    """A non-negative decimal integer of at most ``limit`` (400 otherwise)."""
    if not (text.isascii() and text.isdigit()) or len(text) > len(str(limit)):
        raise _Refused(HTTPStatus.BAD_REQUEST, f"{what} must be an integer in 0..{limit}.")
    value = int(text)
    if value > limit:
        raise _Refused(HTTPStatus.BAD_REQUEST, f"{what} must be an integer in 0..{limit}.")
    return value


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    protocol_version = "HTTP/1.1"

    def setup(self) -> None:
        self.timeout = self.server.request_timeout  # a request that stalls is dropped
        super().setup()

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 (stdlib name)
        if self.server.verbose:
            super().log_message(format, *args)

    def _log_line(self, text: str) -> None:
        sys.stderr.write(f"gains-gym page: {text}\n")
        sys.stderr.flush()

    # ------------------------------------------------------------------ replies
    def _send(self, status: int, body: bytes, content_type: str, extra: dict | None = None):
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Referrer-Policy", "no-referrer")  # the token stays in this page
        if self.close_connection:
            self.send_header("Connection", "close")
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)
        self._replied = True

    def _json(self, status: int, value: Any, extra: dict | None = None) -> None:
        body = json.dumps(_clean(value), allow_nan=False, default=str).encode("utf-8")
        self._send(status, body, "application/json", extra)

    def _error(self, status: int, message: str, extra: dict | None = None) -> None:
        self._json(status, {"error": message}, extra)

    def send_error(self, code: int, message: str | None = None, explain: str | None = None):
        """The standard library's own errors (bad request line, unknown method, headers
        too long) as JSON; an unknown method is 405."""
        if code == HTTPStatus.NOT_IMPLEMENTED:
            code, message = HTTPStatus.METHOD_NOT_ALLOWED, f"Only {_ALLOWED} are served."
        self.close_connection = True
        try:
            status = HTTPStatus(code)
            text = message or status.phrase
        except ValueError:
            text = message or "error"
        if not getattr(self, "command", None):
            self.command = "GET"  # the request line was unreadable; a body is sent
        if not str(getattr(self, "request_version", "")).startswith("HTTP/1."):
            self.request_version = "HTTP/1.1"  # a status line and headers, never bare HTTP/0.9
        self._error(code, text, {"Allow": _ALLOWED} if code == 405 else None)

    # ------------------------------------------------------------------ every request
    def _checked(self, method: str) -> None:
        """Run one request: its checks, then its route; every failure is a JSON reply."""
        self._replied = False
        try:
            self._check_host_and_origin()
            if self.headers.get("Transfer-Encoding") is not None:
                raise _Refused(
                    HTTPStatus.LENGTH_REQUIRED,
                    "Chunked bodies are not accepted: send a Content-Length.",
                    close=True,
                )
            if method in ("GET", "HEAD") and self.headers.get("Content-Length", "0") != "0":
                self.close_connection = True  # its body is not read: never a next request
            getattr(self, f"_{method.lower()}")()
        except _Refused as exc:
            if exc.close:
                self.close_connection = True
            if not self._replied:
                self._error(
                    exc.status, str(exc), {"Allow": _ALLOWED} if exc.status == 405 else None
                )
        except (BrokenPipeError, ConnectionResetError):
            self.close_connection = True
        except TimeoutError:
            self.close_connection = True
            if not self._replied:
                self._error(HTTPStatus.REQUEST_TIMEOUT, "The request did not arrive in time.")
        except Exception as exc:  # never a traceback in the person's terminal
            self.close_connection = True
            self._log_line(
                f"{self.command} {urlsplit(self.path).path[:80]!r} failed: "
                f"{type(exc).__name__}: {str(exc)[:200]}"
            )
            if not self._replied:
                try:
                    self._error(HTTPStatus.INTERNAL_SERVER_ERROR, f"The server failed ({exc}).")
                except OSError:
                    pass

    def do_GET(self) -> None:  # noqa: N802 (stdlib name)
        self._checked("GET")

    def do_HEAD(self) -> None:  # noqa: N802 (stdlib name)
        self._checked("GET")

    def do_POST(self) -> None:  # noqa: N802 (stdlib name)
        self._checked("POST")

    def _not_allowed(self) -> None:
        self.close_connection = True
        self._error(
            HTTPStatus.METHOD_NOT_ALLOWED, f"Only {_ALLOWED} are served.", {"Allow": _ALLOWED}
        )

    do_PUT = do_DELETE = do_PATCH = do_OPTIONS = do_TRACE = do_CONNECT = _not_allowed

    def _check_host_and_origin(self) -> None:
        host = self.headers.get("Host")
        allowed = self.server.allowed_hosts
        if host is None or (allowed is not None and host.lower() not in allowed):
            raise _Refused(
                HTTPStatus.MISDIRECTED_REQUEST,
                f"This server answers only at {self.server.base_url} (Host {host!r} refused).",
                close=True,
            )
        origin = self.headers.get("Origin")
        if origin is not None and origin.lower() != f"http://{host.lower()}":
            raise _Refused(
                HTTPStatus.FORBIDDEN,
                f"Requests from another page ({origin[:100]!r}) are refused.",
                close=True,
            )

    def _token(self) -> tuple[bool, str]:
        """Whether the request carries the token, and its path without the token."""
        split = urlsplit(self.path)
        path = split.path
        token = self.server.token
        m = _TOKEN_SEGMENT.match(path)
        if m is not None and hmac.compare_digest(m.group(1), token):
            return True, m.group(2)
        given = self.headers.get("X-Gains-Token")
        if given is None:
            given = (parse_qs(split.query).get("token") or [None])[0]
        ok = given is not None and hmac.compare_digest(given.encode(), token.encode())
        return ok, path

    # ------------------------------------------------------------------ GET
    def _get(self) -> None:
        if hmac.compare_digest(urlsplit(self.path).path, f"/{self.server.token}"):
            self._send(
                HTTPStatus.MOVED_PERMANENTLY,
                b"",
                "text/plain",
                {"Location": f"/{self.server.token}/"},
            )
            return
        ok, path = self._token()
        if path in ("/", "/index.html"):
            if ok:
                page = _static("index.html") or b""
                self._send(HTTPStatus.OK, page, _CONTENT_TYPES[".html"])
            else:
                page = _NO_TOKEN_PAGE.format(base=self.server.base_url).encode()
                self._send(HTTPStatus.FORBIDDEN, page, _CONTENT_TYPES[".html"])
            return
        if path == "/favicon.ico":
            self._send(HTTPStatus.NO_CONTENT, b"", "image/x-icon")
            return
        if (m := _STATIC_FILE.match(path)) is not None:
            data = _static(m.group(1))
            if data is not None:
                ctype = _CONTENT_TYPES[Path(m.group(1)).suffix]
                self._send(HTTPStatus.OK, data, ctype)
                return
        if not ok:
            raise _Refused(
                HTTPStatus.FORBIDDEN,
                "This server answers only its page: open the address gains-gym printed "
                "(Operator page: …), which carries the experiment's token.",
            )
        try:
            if path == "/api/state":
                self._json(HTTPStatus.OK, self.server.state())
            elif (m := _ARTIFACT.match(path)) is not None:
                iteration = _bounded(m.group(1), "The artifact's iteration")
                name = unquote(m.group(2))
                if len(name) > 200:
                    raise _Refused(HTTPStatus.BAD_REQUEST, "The artifact's name is too long.")
                self._artifact(iteration, name)
            else:
                raise _Refused(HTTPStatus.NOT_FOUND, f"Nothing at {path[:200]}.")
        except GainsGymError as exc:
            self._error(HTTPStatus.INTERNAL_SERVER_ERROR, str(exc))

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
    def _post(self) -> None:
        # Nothing of the body is read before it is known to be wanted: a refused request
        # closes the connection so that its body is never taken for a next request.
        ok, path = self._token()
        if not ok:
            raise _Refused(
                HTTPStatus.FORBIDDEN,
                "This server answers only its page: the experiment's token is missing or wrong.",
                close=True,
            )
        if path != "/api/answer":
            raise _Refused(HTTPStatus.NOT_FOUND, f"Nothing to post at {path[:200]}.", close=True)
        ctype = (self.headers.get("Content-Type") or "").split(";")[0].strip().lower()
        if ctype != "application/json":
            raise _Refused(
                HTTPStatus.UNSUPPORTED_MEDIA_TYPE,
                "An answer is sent as Content-Type: application/json.",
                close=True,
            )
        raw = self.headers.get("Content-Length")
        if raw is None:
            raise _Refused(
                HTTPStatus.LENGTH_REQUIRED, "An answer needs a Content-Length.", close=True
            )
        raw = raw.strip()
        if not (raw.isascii() and raw.isdigit()):
            raise _Refused(HTTPStatus.BAD_REQUEST, "Content-Length must be a number.", close=True)
        if len(raw) > 9 or int(raw) > MAX_ANSWER_BYTES:
            raise _Refused(
                HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                f"An answer is at most {MAX_ANSWER_BYTES} bytes of JSON.",
                close=True,
            )
        length = int(raw)
        body = self.rfile.read(length)  # the socket's timeout bounds the wait
        if len(body) < length:
            raise _Refused(
                HTTPStatus.BAD_REQUEST, "The body is shorter than its Content-Length.", close=True
            )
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

    def __init__(
        self,
        address: tuple[str, int],
        store: ExperimentStore,
        verbose: bool,
        *,
        token: str,
        request_timeout: float,
    ):
        self.store = store
        self.verbose = verbose
        self.token = token
        self.request_timeout = float(request_timeout)
        self.answer_lock = threading.Lock()
        super().__init__(address, _Handler)
        host, port = self.server_address[:2]
        shown = f"[{host}]" if ":" in str(host) else str(host)
        self.base_url = f"http://{shown}:{port}/"
        self.allowed_hosts = _allowed_hosts(address[0], int(port))

    def state(self) -> dict[str, Any]:
        return experiment_state(self.store, base=f"/{self.token}/")

    def handle_error(self, request: Any, client_address: Any) -> None:
        """One line, never a traceback (a client that vanished, a stalled request)."""
        exc = sys.exc_info()[1]
        if isinstance(exc, (ConnectionError, TimeoutError)):
            return
        sys.stderr.write(f"gains-gym page: a request failed: {type(exc).__name__}: {exc}\n")


def _allowed_hosts(bound: str, port: int) -> frozenset[str] | None:
    """The ``Host`` headers this server answers (``None``: any, when bound to every
    address; the token still guards it)."""
    if bound in ("", "0.0.0.0", "::"):
        return None
    names = set(LOCAL_HOSTS) | {bound.lower()}
    out = set()
    for name in names:
        shown = f"[{name}]" if ":" in name else name
        out.add(f"{shown}:{port}")
        if port == 80:
            out.add(shown)
    return frozenset(out)


class OperatorServer:
    """The operator's page for the experiment stored at ``store_path``.

    Args:
        store_path: the experiment's ``experiment.sqlite``.
        host: address to bind (default 127.0.0.1: only this machine can reach the page).
        port: TCP port (0: any free port; see :attr:`url`).
        verbose: log every request to stderr.
        request_timeout: seconds a request may take to arrive (a stalled one is dropped).

    The page is at :attr:`url`, which carries the experiment's token (made once and kept
    in the store, so every server of the experiment, in any process, has the same URL).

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
        request_timeout: float = REQUEST_TIMEOUT,
    ):
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise InvalidConfiguration(f"port must be an integer in 0..65535, got {port!r}.")
        if not (isinstance(request_timeout, (int, float)) and 0 < request_timeout <= 3600):
            raise InvalidConfiguration(
                f"request_timeout must be in (0, 3600] seconds, got {request_timeout!r}."
            )
        self.store = ExperimentStore.open(store_path)
        try:
            token = self.store.web_token()
            self._server = _Server(
                (host, port), self.store, verbose, token=token, request_timeout=request_timeout
            )
        except GainsGymError:
            self.store.close()
            raise
        except OSError as exc:
            self.store.close()
            raise InvalidConfiguration(
                f"Cannot serve the page on {host}:{port} ({exc.strerror or exc}); choose "
                f"another --port (0 picks a free one)."
            ) from exc
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address, with the experiment's token: ``http://HOST:PORT/TOKEN/``
        (API calls and artifacts are under it)."""
        return f"{self._server.base_url}{self._server.token}/"

    @property
    def token(self) -> str:
        """The experiment's token (also accepted as header ``X-Gains-Token``)."""
        return self._server.token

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
