"""The experiment store: one embedded SQLite file per experiment.

It holds the experiment's configuration and one record per iteration (the action asked,
the operator's feedback, metrics, the tuner's best guess, true utilities, timings).
Every record is committed (``synchronous=FULL``) before the experiment goes on, so a killed
process loses at most the iteration it was computing and never feedback already given.
A file that is not a gains-gym store, or has another format version, is refused with
:class:`~gains_core.errors.StoreError`.

Tables:

* ``meta`` -- format, version, configuration, status and other JSON values;
* ``iterations`` -- one JSON record per finished iteration (never overwritten by accident);
* ``answers`` -- a person's raw answers (web operator), committed the moment they are
  given, before the experiment uses them, so an answer survives a crash of the tuning
  process;
* ``artifacts`` -- files (videos, plots) that belong to an iteration, by name.

Besides the records, the store is the channel between a tuning process and the operator's
web page: the process posts the *pending query* (:meth:`ExperimentStore.set_pending`), the
page's server commits the answer against it (:meth:`ExperimentStore.put_answer`), and the
process reads it back. The process running the experiment claims it
(:meth:`ExperimentStore.claim_runner`) so that no second process runs it at once.

One store may be used from several threads (calls are serialized) and several processes
(SQLite locks the file).
"""

from __future__ import annotations

import json
import os
import secrets
import socket
import sqlite3
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gains_core import values
from gains_core.errors import InvalidConfiguration, StoreError

__all__ = ["ExperimentStore", "STORE_FORMAT", "STORE_VERSION", "runner_alive"]

STORE_FORMAT = "gains-gym-experiment"
STORE_VERSION = 1


RESERVED_META = ("format", "version", "config", "pending_query", "runner", "web_token")

_ANSWERS_TABLE = (
    "CREATE TABLE IF NOT EXISTS answers (iteration INTEGER PRIMARY KEY, query_id TEXT NOT NULL, "
    "answer TEXT NOT NULL, created REAL NOT NULL)"
)


def _dumps(value: Any) -> str:
    return json.dumps(value, allow_nan=True, sort_keys=True)


#: Seconds between refreshes of a running process's heartbeat in the store.
HEARTBEAT_SECONDS = 10.0
#: A claim whose heartbeat is older than this (seconds) is stale: its process is gone (or
#: hung). Only a claim from another host needs it; this host's processes are looked up.
STALE_AFTER = 60.0


def _proc_stat(pid: int) -> list[str] | None:
    """The fields of ``/proc/PID/stat`` after the command name (state first), if readable."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[-1].split()


def _process_start(pid: int) -> str | None:
    """Start time of process ``pid`` (clock ticks since boot, from ``/proc``), if known."""
    fields = _proc_stat(pid)
    return None if fields is None or len(fields) < 20 else fields[19]


def _process_alive(pid: int, started: str | None) -> bool:
    """Whether process ``pid`` (of this host) lives: it exists, is not a zombie (killed but
    not yet reaped by its parent: it runs nothing any more) and, when ``started`` is known,
    is the same process (not a new one with a reused pid)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    except OverflowError:
        return False
    fields = _proc_stat(pid)
    if fields is not None and fields[0] in ("Z", "X", "x"):
        return False
    now = None if fields is None or len(fields) < 20 else fields[19]
    return started is None or now is None or now == started


def runner_alive(info: Mapping[str, Any], *, now: float | None = None) -> bool:
    """Whether the process of a stored claim (``{"pid", "host", "started", "heartbeat"}``)
    still runs the experiment.

    A claim of this host is alive while its process lives (a zombie does not). A claim of
    another host (a container, another node) cannot be looked up: it is alive only while its
    heartbeat (refreshed every :data:`HEARTBEAT_SECONDS` by the running process; ``since``
    for claims without one) is younger than :data:`STALE_AFTER` seconds.
    """
    now = time.time() if now is None else now
    try:
        if info.get("host") == socket.gethostname():
            return _process_alive(int(info["pid"]), info.get("started"))
        beat = float(info.get("heartbeat", info.get("since", 0.0)))
    except (KeyError, TypeError, ValueError):
        return False  # a damaged claim holds nothing
    return now - beat < STALE_AFTER


class ExperimentStore:
    """An experiment's durable record.

    Use :meth:`create` for a new experiment and :meth:`open` for an existing one.
    """

    def __init__(self, path: str | Path, connection: sqlite3.Connection):
        self.path = Path(path)
        self._db = connection
        self._lock = threading.RLock()
        self._heartbeat: threading.Thread | None = None
        self._heartbeat_stop = threading.Event()

    # ------------------------------------------------------------------ opening
    @staticmethod
    def _connect(path: Path) -> sqlite3.Connection:
        db = sqlite3.connect(str(path), timeout=30.0, isolation_level=None, check_same_thread=False)
        db.execute("PRAGMA synchronous=FULL")
        return db

    @classmethod
    def create(cls, path: str | Path, config: Mapping[str, Any]) -> ExperimentStore:
        """Create a new store at ``path`` (a ``.sqlite`` file; parents are created).

        Raises:
            StoreError: ``path`` exists already.
        """
        path = Path(path)
        if path.exists():
            raise StoreError(
                f"{path} exists already; resume it with `gains-gym resume {path}` or choose "
                f"another output."
            )
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            db = cls._connect(path)
        except (OSError, sqlite3.Error) as exc:
            raise StoreError(f"Cannot create the experiment store {path}: {exc}") from exc
        try:  # it will hold the operator page's token: this user's only
            os.chmod(path, 0o600)
        except OSError:
            pass
        try:
            db.execute("BEGIN")
            db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
            db.execute(
                "CREATE TABLE iterations (iteration INTEGER PRIMARY KEY, record TEXT NOT NULL)"
            )
            db.execute(
                "CREATE TABLE artifacts (iteration INTEGER, name TEXT, path TEXT, "
                "PRIMARY KEY (iteration, name))"
            )
            db.execute(_ANSWERS_TABLE)
            meta = {
                "format": STORE_FORMAT,
                "version": str(STORE_VERSION),
                "config": _dumps(dict(config)),
                "created": str(time.time()),
            }
            db.executemany("INSERT INTO meta VALUES (?, ?)", meta.items())
            db.execute("COMMIT")
        except sqlite3.Error as exc:
            db.close()
            raise StoreError(f"Cannot create the experiment store {path}: {exc}") from exc
        return cls(path, db)

    @classmethod
    def open(cls, path: str | Path) -> ExperimentStore:
        """Open an existing store.

        Raises:
            StoreError: missing, not SQLite, not a gains-gym store, another version, or
                tables missing (a damaged file).
        """
        path = Path(path)
        if not path.is_file():
            raise StoreError(f"No experiment store at {path}.")
        try:
            db = cls._connect(path)
            rows = dict(db.execute("SELECT key, value FROM meta").fetchall())
        except sqlite3.DatabaseError as exc:
            raise StoreError(
                f"{path} is not a gains-gym experiment store (not a readable SQLite file: {exc})."
            ) from exc
        if rows.get("format") != STORE_FORMAT:
            db.close()
            raise StoreError(f"{path} is an SQLite file but not a gains-gym experiment store.")
        if rows.get("version") != str(STORE_VERSION):
            db.close()
            raise StoreError(
                f"{path} has store version {rows.get('version')}; this gains-gym reads "
                f"version {STORE_VERSION}."
            )
        try:
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            missing = {"iterations", "artifacts"} - tables
            if missing:
                raise StoreError(
                    f"{path}: the store has no {', '.join(sorted(missing))} table; it is damaged."
                )
            if "answers" not in tables:  # made before answers were kept: add the table
                db.execute(_ANSWERS_TABLE)
        except (sqlite3.DatabaseError, StoreError) as exc:
            db.close()
            if isinstance(exc, StoreError):
                raise
            raise StoreError(f"{path}: cannot read the store ({exc}).") from exc
        store = cls(path, db)
        _ = store.config  # parse now so corruption is reported at open time
        return store

    def close(self) -> None:
        self._stop_heartbeat()
        with self._lock:
            self._db.close()

    def __enter__(self) -> ExperimentStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ low level
    def _execute(self, sql: str, params: tuple = ()) -> list[tuple]:
        with self._lock:
            try:
                return self._db.execute(sql, params).fetchall()
            except sqlite3.IntegrityError:
                raise
            except sqlite3.DatabaseError as exc:
                raise StoreError(
                    f"{self.path}: the store cannot be read or written ({exc})."
                ) from exc

    def _transaction(self, body: Any) -> Any:
        """Run ``body(db)`` inside ``BEGIN IMMEDIATE`` .. ``COMMIT`` (rolled back on error)."""
        with self._lock:
            try:
                self._db.execute("BEGIN IMMEDIATE")
            except sqlite3.DatabaseError as exc:
                raise StoreError(f"{self.path}: the store is locked or damaged ({exc}).") from exc
            try:
                result = body(self._db)
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")
            return result

    # ------------------------------------------------------------------ contents
    def _meta(self, key: str) -> str | None:
        rows = self._execute("SELECT value FROM meta WHERE key = ?", (key,))
        return rows[0][0] if rows else None

    @property
    def config(self) -> dict[str, Any]:
        """The experiment configuration given at creation."""
        raw = self._meta("config")
        try:
            return json.loads(raw) if raw is not None else {}
        except json.JSONDecodeError as exc:
            raise StoreError(f"{self.path}: the stored configuration is corrupt ({exc}).") from exc

    def extend(self, iterations: int) -> None:
        """Raise the experiment's configured iterations to ``iterations``: a finished (or
        running-out) experiment continues where it stopped, its records untouched. Each
        extension is kept in the meta ``"extensions"`` (``{"from", "to", "time"}``).

        Raises:
            InvalidConfiguration: ``iterations`` is not an integer, or is fewer than
                configured (an experiment runs longer, never shorter).
        """
        config = self.config
        experiment = dict(config.get("experiment") or {})
        old = int(experiment.get("iterations", 0) or 0)
        new = values.integer("iterations", iterations, minimum=1)
        if new < old:
            raise InvalidConfiguration(
                f"--iterations {new} is fewer than the experiment's {old}: an experiment can "
                f"be continued for more iterations, not cut short."
            )
        if new == old:
            return
        experiment["iterations"] = new
        extension = {"from": old, "to": new, "time": time.time()}
        extensions = [*self.get_meta("extensions", []), extension]

        def write(db) -> None:
            db.execute(
                "UPDATE meta SET value = ? WHERE key = 'config'",
                (_dumps({**config, "experiment": experiment}),),
            )
            db.execute(
                "INSERT OR REPLACE INTO meta VALUES ('extensions', ?)", (_dumps(extensions),)
            )

        self._transaction(write)

    def set_meta(self, key: str, value: Any) -> None:
        """Store an extra JSON value under ``key`` (e.g. ``"status"``)."""
        if key in RESERVED_META:
            raise StoreError(f"meta key {key!r} is reserved.")
        self._execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, _dumps(value)))

    def get_meta(self, key: str, default: Any = None) -> Any:
        raw = self._meta(key)
        if raw is None:
            return default
        try:
            return json.loads(raw)
        except json.JSONDecodeError as exc:
            raise StoreError(f"{self.path}: meta value {key!r} is corrupt ({exc}).") from exc

    def put_record(
        self, iteration: int, record: Mapping[str, Any], *, replace: bool = False
    ) -> None:
        """Commit the record of ``iteration``; refuses to overwrite unless ``replace``."""
        verb = "INSERT OR REPLACE" if replace else "INSERT"
        try:
            self._execute(
                f"{verb} INTO iterations VALUES (?, ?)", (int(iteration), _dumps(dict(record)))
            )
        except sqlite3.IntegrityError as exc:
            raise StoreError(
                f"{self.path}: iteration {iteration} is recorded already; feedback is never "
                f"overwritten."
            ) from exc

    def records(self) -> list[dict[str, Any]]:
        """Every iteration record, in order; refuses gaps (a corrupt store)."""
        rows = self._execute("SELECT iteration, record FROM iterations ORDER BY iteration")
        out = []
        for expected, (iteration, raw) in enumerate(rows):
            if iteration != expected:
                raise StoreError(
                    f"{self.path}: iteration {expected} is missing; the store is corrupt."
                )
            try:
                out.append(json.loads(raw))
            except json.JSONDecodeError as exc:
                raise StoreError(f"{self.path}: record {iteration} is corrupt ({exc}).") from exc
        return out

    def __len__(self) -> int:
        return int(self._execute("SELECT COUNT(*) FROM iterations")[0][0])

    # ------------------------------------------------------------------ artifacts
    def add_artifact(self, iteration: int, name: str, path: str | Path) -> None:
        """Remember a file (video, plot) that belongs to ``iteration``.

        A file inside the store's folder is remembered relative to it, so the folder can
        be moved.
        """
        path = Path(path).resolve()
        try:
            stored = str(path.relative_to(self.path.resolve().parent))
        except ValueError:
            stored = str(path)
        self._execute(
            "INSERT OR REPLACE INTO artifacts VALUES (?, ?, ?)", (int(iteration), name, stored)
        )

    def _resolve(self, stored: str) -> str:
        p = Path(stored)
        return str(p if p.is_absolute() else self.path.resolve().parent / p)

    def artifacts(self, iteration: int | None = None) -> list[tuple[int, str, str]]:
        """``(iteration, name, absolute path)`` of the remembered files, by iteration."""
        if iteration is None:
            rows = self._execute(
                "SELECT iteration, name, path FROM artifacts ORDER BY iteration, name"
            )
        else:
            rows = self._execute(
                "SELECT iteration, name, path FROM artifacts WHERE iteration = ? ORDER BY name",
                (int(iteration),),
            )
        return [(int(i), str(n), self._resolve(p)) for i, n, p in rows]

    def artifact_path(self, iteration: int, name: str) -> Path | None:
        """The file remembered as ``name`` of ``iteration``, or ``None``."""
        rows = self._execute(
            "SELECT path FROM artifacts WHERE iteration = ? AND name = ?", (int(iteration), name)
        )
        return Path(self._resolve(rows[0][0])) if rows else None

    # ------------------------------------------------------------------ a person's answers
    def set_pending(self, query: Mapping[str, Any] | None) -> None:
        """Post the query the operator is asked now (JSON with ``query_id``, ``iteration``
        and ``state``), or ``None`` when nothing is asked."""
        if query is None:
            self._execute("DELETE FROM meta WHERE key = 'pending_query'")
            return
        for key in ("query_id", "iteration", "state"):
            if key not in query:
                raise StoreError(f"A pending query needs {key!r}.")
        self._execute(
            "INSERT OR REPLACE INTO meta VALUES ('pending_query', ?)", (_dumps(dict(query)),)
        )

    def pending(self) -> dict[str, Any] | None:
        """The posted query, or ``None``."""
        raw = self._meta("pending_query")
        return None if raw is None else json.loads(raw)

    def put_answer(self, iteration: int, query_id: str, answer: Mapping[str, Any]) -> None:
        """Commit a person's answer to the pending query, atomically.

        The answer is accepted only if the pending query has this ``query_id`` and
        ``iteration``, is waiting, and that iteration has no answer or record yet; then it
        is committed (durably) and the query is marked answered.

        Raises:
            StoreError: a stale or repeated answer (nothing is changed).
        """

        def body(db: sqlite3.Connection) -> None:
            row = db.execute("SELECT value FROM meta WHERE key = 'pending_query'").fetchone()
            pending = None if row is None else json.loads(row[0])
            if pending is None or pending.get("state") != "waiting":
                raise StoreError("No query is waiting for an answer; this answer is stale.")
            if pending["query_id"] != query_id or int(pending["iteration"]) != int(iteration):
                raise StoreError(
                    f"Stale answer: it is for query {query_id!r} (iteration {iteration}) but "
                    f"the query asked now is {pending['query_id']!r} "
                    f"(iteration {pending['iteration']})."
                )
            done = db.execute(
                "SELECT 1 FROM answers WHERE iteration = ? UNION ALL "
                "SELECT 1 FROM iterations WHERE iteration = ?",
                (int(iteration), int(iteration)),
            ).fetchone()
            if done is not None:
                raise StoreError(
                    f"Iteration {iteration} is answered already; answers are never replaced."
                )
            db.execute(
                "INSERT INTO answers VALUES (?, ?, ?, ?)",
                (int(iteration), str(query_id), _dumps(dict(answer)), time.time()),
            )
            pending["state"] = "answered"
            db.execute(
                "INSERT OR REPLACE INTO meta VALUES ('pending_query', ?)", (_dumps(pending),)
            )

        self._transaction(body)

    def answer(self, iteration: int) -> dict[str, Any] | None:
        """The answer committed for ``iteration`` (with ``query_id``), or ``None``."""
        rows = self._execute(
            "SELECT query_id, answer FROM answers WHERE iteration = ?", (int(iteration),)
        )
        if not rows:
            return None
        return {**json.loads(rows[0][1]), "query_id": rows[0][0]}

    def answers(self) -> list[dict[str, Any]]:
        """Every committed answer, by iteration (each with ``iteration`` and ``query_id``)."""
        rows = self._execute("SELECT iteration, query_id, answer FROM answers ORDER BY iteration")
        return [{**json.loads(a), "iteration": int(i), "query_id": q} for i, q, a in rows]

    # ------------------------------------------------------------------ the page's token
    def web_token(self) -> str:
        """The experiment's secret for its operator page (made once, at the first call):
        every server of this experiment, in any process, requires it in the page's URL."""
        raw = self._meta("web_token")
        if raw is not None:
            return str(json.loads(raw))

        def body(db: sqlite3.Connection) -> str:
            row = db.execute("SELECT value FROM meta WHERE key = 'web_token'").fetchone()
            if row is not None:  # another process made it meanwhile
                return str(json.loads(row[0]))
            token = secrets.token_urlsafe(24)
            db.execute("INSERT INTO meta VALUES ('web_token', ?)", (_dumps(token),))
            return token

        return self._transaction(body)

    # ------------------------------------------------------------------ integrity
    def verify(self) -> int:
        """Check every record, answer and the pending query before anything is replayed or
        written (a store damaged anywhere is refused as a whole); the records' count.

        Raises:
            StoreError: a missing iteration, a record or answer that is not a JSON object of
                the expected form, an answer without a ``gains`` list.
        """
        records = self.records()
        for k, record in enumerate(records):
            gains = record.get("gains") if isinstance(record, dict) else None
            if (
                not isinstance(record, dict)
                or record.get("iteration") != k
                or not isinstance(gains, list)
                or not all(isinstance(g, (int, float)) for g in gains)
                or not isinstance(record.get("feedback", {}), (dict, type(None)))
            ):
                raise StoreError(
                    f"{self.path}: record {k} is damaged (not an iteration record); the store "
                    f"is corrupt and is not resumed."
                )
        rows = self._execute("SELECT iteration, answer FROM answers ORDER BY iteration")
        for iteration, raw in rows:
            try:
                answer = json.loads(raw)
            except json.JSONDecodeError as exc:
                raise StoreError(f"{self.path}: answer {iteration} is corrupt ({exc}).") from exc
            if not isinstance(answer, dict) or not isinstance(answer.get("gains"), list):
                raise StoreError(f"{self.path}: answer {iteration} is damaged.")
        try:
            self.pending()
        except json.JSONDecodeError as exc:
            raise StoreError(f"{self.path}: the pending query is corrupt ({exc}).") from exc
        return len(records)

    # ------------------------------------------------------------------ who runs it
    def _claim(self) -> dict[str, Any] | None:
        raw = self._meta("runner")
        if raw is None:
            return None
        try:
            info = json.loads(raw)
        except json.JSONDecodeError:
            return None  # a damaged claim holds nothing
        return info if isinstance(info, dict) else None

    def runner(self) -> dict[str, Any] | None:
        """The process that claimed the experiment, if it still runs it
        (:func:`runner_alive`: a dead or zombie process of this host, or a claim of another
        host whose heartbeat is stale, runs nothing)."""
        info = self._claim()
        return info if info is not None and runner_alive(info) else None

    def claim_runner(self, *, force: bool = False) -> dict[str, Any] | None:
        """Mark this process as the one running the experiment and keep its heartbeat fresh
        (a background thread, every :data:`HEARTBEAT_SECONDS`, until
        :meth:`release_runner` or :meth:`close`).

        Args:
            force: take the experiment over even from a process that looks alive (the
                person knows it is gone: another machine, a hung process).

        Returns:
            The claim taken over from another process (live, for ``force``; or a stale
            one), else ``None``.

        Raises:
            StoreError: another live process runs it (and not ``force``).
        """
        now = time.time()
        me = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": _process_start(os.getpid()),
            "since": now,
            "heartbeat": now,
        }

        def body(db: sqlite3.Connection) -> dict[str, Any] | None:
            row = db.execute("SELECT value FROM meta WHERE key = 'runner'").fetchone()
            other = None
            if row is not None:
                try:
                    other = json.loads(row[0])
                except json.JSONDecodeError:
                    other = None
                if not isinstance(other, dict):
                    other = None
            if other is not None:
                mine = other.get("pid") == me["pid"] and other.get("host") == me["host"]
                if mine:
                    me["since"] = other.get("since", now)
                    other = None
                elif runner_alive(other, now=now) and not force:
                    raise StoreError(
                        f"{self.path} is being run by process {other.get('pid')} on "
                        f"{other.get('host')}; wait for it to finish or stop it first (if it "
                        f"is gone, `gains-gym resume --force` takes the experiment over)."
                    )
            db.execute("INSERT OR REPLACE INTO meta VALUES ('runner', ?)", (_dumps(me),))
            return other

        taken = self._transaction(body)
        self._start_heartbeat()
        return taken

    def _beat(self) -> None:
        def body(db: sqlite3.Connection) -> None:
            row = db.execute("SELECT value FROM meta WHERE key = 'runner'").fetchone()
            if row is None:
                return
            info = json.loads(row[0])
            if info.get("pid") == os.getpid() and info.get("host") == socket.gethostname():
                info["heartbeat"] = time.time()
                db.execute("INSERT OR REPLACE INTO meta VALUES ('runner', ?)", (_dumps(info),))

        self._transaction(body)

    def _start_heartbeat(self) -> None:
        if self._heartbeat is not None and self._heartbeat.is_alive():
            return
        self._heartbeat_stop = stop = threading.Event()

        def loop() -> None:
            while not stop.wait(HEARTBEAT_SECONDS):
                try:
                    self._beat()
                except Exception:  # a busy or closed store: the next beat tries again
                    pass

        self._heartbeat = threading.Thread(target=loop, name="gains-gym-heartbeat", daemon=True)
        self._heartbeat.start()

    def _stop_heartbeat(self) -> None:
        self._heartbeat_stop.set()
        thread, self._heartbeat = self._heartbeat, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5)

    def release_runner(self) -> None:
        """Drop this process's claim (no-op if another process holds it)."""
        self._stop_heartbeat()

        def body(db: sqlite3.Connection) -> None:
            row = db.execute("SELECT value FROM meta WHERE key = 'runner'").fetchone()
            if row is None:
                return
            try:
                info = json.loads(row[0])
            except json.JSONDecodeError:
                info = {}
            if (
                isinstance(info, dict)
                and info.get("pid") == os.getpid()
                and info.get("host") == socket.gethostname()
            ):
                db.execute("DELETE FROM meta WHERE key = 'runner'")

        self._transaction(body)
