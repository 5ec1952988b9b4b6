# ruff: noqa: E501  (the tables of hostile requests read best one per line)
"""The operator's server answers only its person: each hostile request gets a 4xx JSON
reply, the server stays up and the store stays as it was (issue 15)."""

from __future__ import annotations

import json
import socket
import time
from urllib.parse import urlsplit

import pytest

from gains_gym.experiment import Experiment, ExperimentConfig
from gains_gym.web.server import OperatorServer


@pytest.fixture
def served(tmp_path):
    """A web experiment waiting for its first answer, its page served (1 s request
    timeout); yields the server, and checks at the end that the store is unchanged."""
    config = ExperimentConfig(
        problem="check-6", tuner="random", operator="web", iterations=3, seed=0,
        operator_options={"poll_interval": 0.02, "timeout": 60},
    )  # fmt: skip
    path = tmp_path / "exp.sqlite"
    experiment = Experiment.create(config, path)
    server = OperatorServer(path, port=0, request_timeout=1.0).start()
    query = {"query_id": "0-abcdef", "iteration": 0, "state": "waiting", "gains": [0.0] * 6,
             "asks_preference": False, "n_levels": 3}  # fmt: skip
    experiment.store.set_pending(query)
    before = _contents(experiment.store)
    yield server
    assert _alive(server)
    assert _contents(experiment.store) == before, "a refused request changed the store"
    server.close()
    experiment.close()


def _contents(store):
    return store.records(), store.answers(), store.pending()


def _raw(server, request: bytes, *, read_timeout: float = 5.0) -> tuple[int, dict, bytes]:
    """Send ``request`` as is; ``(status, JSON body, raw reply)``."""
    split = urlsplit(server.url)
    with socket.create_connection((split.hostname, split.port), timeout=read_timeout) as s:
        s.sendall(request)
        data = b""
        while True:
            try:
                chunk = s.recv(65536)
            except TimeoutError:
                break
            if not chunk:
                break
            data += chunk
            head, sep, body = data.partition(b"\r\n\r\n")
            if sep:
                length = [
                    int(line.split(b":", 1)[1])
                    for line in head.split(b"\r\n")
                    if line.lower().startswith(b"content-length:")
                ]
                if length and len(body) >= length[0]:
                    break
    head, _, body = data.partition(b"\r\n\r\n")
    status = int(head.split(b" ", 2)[1])
    assert b"application/json" in head.lower(), data[:500]
    return status, json.loads(body), data


def _request(server, method="GET", path="api/state", *, headers=None, body=b"", token=True):
    split = urlsplit(server.url)
    host = f"127.0.0.1:{split.port}"
    target = (split.path if token else "/") + path
    lines = [f"{method} {target} HTTP/1.1", f"Host: {host}", "Connection: close"]
    hdrs = dict(headers or {})
    if body and "Content-Length" not in hdrs and "Transfer-Encoding" not in hdrs:
        hdrs["Content-Length"] = str(len(body))
    lines += [f"{k}: {v}" for k, v in hdrs.items() if v is not None]
    return (("\r\n".join(lines) + "\r\n\r\n").encode() + body).replace(
        b"Host: " + host.encode(), b"Host: " + hdrs.pop("Host", host).encode()
    )


def _alive(server) -> bool:
    status, state, _ = _raw(server, _request(server))
    return status == 200 and "completed" in state


def _answer(**extra) -> bytes:
    return json.dumps({"query_id": "0-abcdef", "iteration": 0, "level": 2, **extra}).encode()


JSON = {"Content-Type": "application/json"}


def test_the_printed_url_carries_a_token_that_every_server_of_the_experiment_shares(served):
    token = urlsplit(served.url).path.strip("/")
    assert len(token) >= 24 and token == served.token
    with OperatorServer(served.store.path, port=0) as other:  # e.g. `gains-gym serve`
        assert other.token == token and other.url != served.url
    # The page without its token loads, and says where the right address is.
    reply = _raw_html(served, b"GET / HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nConnection: close\r\n\r\n")
    assert reply.startswith(b"HTTP/1.1 403") and b"address" in reply and token.encode() not in reply
    # With the token, as a path, a header or a query: the state.
    assert _raw(served, _request(served))[0] == 200
    req = _request(served, headers={"X-Gains-Token": token}, token=False)
    assert _raw(served, req)[0] == 200
    assert _raw(served, _request(served, path=f"api/state?token={token}", token=False))[0] == 200


def _raw_html(server, request: bytes) -> bytes:
    port = urlsplit(server.url).port
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.sendall(request.replace(b"%d", str(port).encode()) if b"%d" in request else request)
        data = b""
        while chunk := s.recv(65536):
            data += chunk
    return data


@pytest.mark.parametrize(
    "name, kwargs, expected",
    [
        ("no token", dict(token=False), 403),
        ("wrong token", dict(token=False, headers={"X-Gains-Token": "x" * 32}), 403),
        ("wrong host", dict(headers={"Host": "attacker.example"}), 421),
        ("wrong port", dict(headers={"Host": "127.0.0.1:1"}), 421),
        ("another origin", dict(headers={"Origin": "http://127.0.0.1:1"}), 403),
        ("null origin", dict(headers={"Origin": "null"}), 403),
        ("no token, artifact", dict(token=False, path="artifacts/0/video"), 403),
        ("huge artifact id", dict(path="artifacts/99999999999999999999999/video"), 400),
        ("digits artifact id", dict(path="artifacts/" + "9" * 5000 + "/video"), 400),
        ("odd artifact id", dict(path="artifacts/-1/video"), 400),
        ("huge range", dict(path="artifacts/0/video", headers={"Range": "bytes=" + "9" * 500 + "-"}), 404),
        ("put", dict(method="PUT", body=_answer(), headers=JSON), 405),
        ("delete", dict(method="DELETE"), 405),
        ("patch", dict(method="PATCH", body=_answer(), headers=JSON), 405),
        ("options", dict(method="OPTIONS"), 405),
        ("trace", dict(method="TRACE"), 405),
        ("made-up method", dict(method="BREW"), 405),
    ],
)  # fmt: skip
def test_hostile_gets_are_refused_with_json(served, name, kwargs, expected):
    status, reply, _ = _raw(served, _request(served, **kwargs))
    assert status == expected, (name, reply)
    assert reply.get("error"), name


@pytest.mark.parametrize(
    "name, kwargs, expected",
    [
        ("cross-origin text/plain form", dict(body=_answer(), headers={"Content-Type": "text/plain", "Origin": "http://127.0.0.1:9"}), 403),
        ("text/plain form of this origin", dict(body=_answer(), headers={"Content-Type": "text/plain"}), 415),
        ("urlencoded form", dict(body=b"level=2", headers={"Content-Type": "application/x-www-form-urlencoded"}), 415),
        ("no token", dict(token=False, body=_answer(), headers=JSON), 403),
        ("wrong token", dict(token=False, body=_answer(), headers={**JSON, "X-Gains-Token": "nope"}), 403),
        ("wrong host", dict(body=_answer(), headers={**JSON, "Host": "attacker.example:80"}), 421),
        ("huge level", dict(body=b'{"query_id": "0-abcdef", "iteration": 0, "level": ' + b"9" * 5000 + b"}", headers=JSON), 400),
        ("huge iteration", dict(body=_answer(iteration=10**30), headers=JSON), 400),
        ("negative level", dict(body=_answer(level=-(10**12)), headers=JSON), 400),
        ("huge float level", dict(body=_answer(level=1e308), headers=JSON), 400),
        ("deep nesting", dict(body=b'{"notes": ' + b"[" * 100000 + b"]" * 100000 + b"}", headers=JSON), 413),
        ("huge Content-Length", dict(body=_answer(), headers={**JSON, "Content-Length": "9" * 5000}), 413),
        ("negative Content-Length", dict(body=_answer(), headers={**JSON, "Content-Length": "-5"}), 400),
        ("no Content-Length", dict(headers=JSON), 411),
        ("chunked body", dict(body=b"5\r\nhello\r\n0\r\n\r\n", headers={**JSON, "Transfer-Encoding": "chunked"}), 411),
        ("another route", dict(path="api/state", body=_answer(), headers=JSON), 404),
    ],
)  # fmt: skip
def test_hostile_posts_are_refused_with_json_and_commit_nothing(served, name, kwargs, expected):
    status, reply, _ = _raw(
        served, _request(served, "POST", path=kwargs.pop("path", "api/answer"), **kwargs)
    )
    assert status == expected, (name, reply)
    assert reply.get("error"), name


def test_a_body_shorter_than_its_content_length_holds_no_thread(served):
    request = _request(
        served, "POST", "api/answer", body=_answer(), headers={**JSON, "Content-Length": "2000"}
    )
    t0 = time.monotonic()
    status, reply, _ = _raw(served, request)
    assert status in (400, 408) and reply["error"]
    assert time.monotonic() - t0 < 4  # the server's 1 s timeout, not forever
    # A request that never finishes its headers is dropped too.
    port = urlsplit(served.url).port
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n")
        t0 = time.monotonic()
        try:
            while s.recv(1024):
                pass
        except TimeoutError:
            pass
        assert time.monotonic() - t0 < 4


def test_a_chunked_body_is_never_taken_for_a_second_request(served):
    smuggled = _request(served, "POST", "api/answer", body=_answer(), headers=JSON)
    body = b"%x\r\n" % len(smuggled) + smuggled + b"\r\n0\r\n\r\n"
    request = _request(
        served, "POST", "api/answer", body=body, headers={**JSON, "Transfer-Encoding": "chunked"}
    )
    status, _, raw = _raw(served, request)
    assert status == 411 and raw.count(b"HTTP/1.1 ") == 1  # one reply; the connection closed


def test_garbage_request_lines_get_json(served):
    for request in (b"\x00\xff garbage\r\n\r\n", b"GET /" + b"a" * 70000 + b" HTTP/1.1\r\n\r\n"):
        status, reply, _ = _raw(served, request)
        assert 400 <= status < 500 and reply["error"]


def test_a_failure_inside_a_request_is_one_line_and_500_json(served, monkeypatch, capfd):
    def broken():
        raise RuntimeError("boom")

    monkeypatch.setattr(served._server, "state", broken)
    status, reply, _ = _raw(served, _request(served))
    assert status == 500 and "boom" in reply["error"]
    err = capfd.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1 and "boom" in err
    monkeypatch.undo()


def test_the_right_answer_is_still_accepted(served):
    """The checks refuse only hostile requests: the page's own answer gets through (then
    the fixture's unchanged-store check would fail, so the query is reset afterwards)."""
    store = served.store
    status, reply, _ = _raw(
        served, _request(served, "POST", "api/answer", body=_answer(), headers={**JSON, "Origin": f"http://127.0.0.1:{urlsplit(served.url).port}"})
    )  # fmt: skip
    assert status == 200 and reply["accepted"] is True
    store._execute("DELETE FROM answers")
    pending = store.pending()
    pending["state"] = "waiting"
    store.set_pending(pending)
