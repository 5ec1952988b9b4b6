"""The experiment store: one embedded SQLite file per experiment.

It holds the experiment's configuration and one record per iteration (the action asked,
the operator's feedback, metrics, the tuner's best guess, true utilities, timings).
Every record is committed (``synchronous=FULL``) before the experiment goes on, so a killed
process loses at most the iteration it was computing and never feedback already given.
A file that is not a gains-gym store, or has another format version, is refused with
:class:`~gains_gym.errors.StoreError`.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gains_gym.errors import StoreError

__all__ = ["ExperimentStore", "STORE_FORMAT", "STORE_VERSION"]

STORE_FORMAT = "gains-gym-experiment"
STORE_VERSION = 1


def _dumps(value: Any) -> str:
    return json.dumps(value, allow_nan=True, sort_keys=True)


class ExperimentStore:
    """An experiment's durable record.

    Use :meth:`create` for a new experiment and :meth:`open` for an existing one.
    """

    def __init__(self, path: str | Path, connection: sqlite3.Connection):
        self.path = Path(path)
        self._db = connection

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
        path.parent.mkdir(parents=True, exist_ok=True)
        db = cls._connect(path)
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
            StoreError: missing, not SQLite, not a gains-gym store, or another version.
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
        store = cls(path, db)
        store.config  # parse now so corruption is reported at open time
        return store

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> ExperimentStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ contents
    def _meta(self, key: str) -> str | None:
        row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else row[0]

    @property
    def config(self) -> dict[str, Any]:
        """The experiment configuration given at creation."""
        raw = self._meta("config")
        try:
            return json.loads(raw) if raw is not None else {}
        except json.JSONDecodeError as exc:
            raise StoreError(f"{self.path}: the stored configuration is corrupt ({exc}).") from exc

    def set_meta(self, key: str, value: Any) -> None:
        """Store an extra JSON value under ``key`` (e.g. ``"status"``)."""
        if key in ("format", "version", "config"):
            raise StoreError(f"meta key {key!r} is reserved.")
        self._db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, _dumps(value)))

    def get_meta(self, key: str, default: Any = None) -> Any:
        raw = self._meta(key)
        return default if raw is None else json.loads(raw)

    def put_record(self, iteration: int, record: Mapping[str, Any], *, replace: bool = False) -> None:
        """Commit the record of ``iteration``; refuses to overwrite unless ``replace``."""
        verb = "INSERT OR REPLACE" if replace else "INSERT"
        try:
            self._db.execute(
                f"{verb} INTO iterations VALUES (?, ?)", (int(iteration), _dumps(dict(record)))
            )
        except sqlite3.IntegrityError as exc:
            raise StoreError(
                f"{self.path}: iteration {iteration} is recorded already; feedback is never "
                f"overwritten."
            ) from exc

    def records(self) -> list[dict[str, Any]]:
        """Every iteration record, in order; refuses gaps (a corrupt store)."""
        rows = self._db.execute("SELECT iteration, record FROM iterations ORDER BY iteration")
        out = []
        for expected, (iteration, raw) in enumerate(rows.fetchall()):
            if iteration != expected:
                raise StoreError(f"{self.path}: iteration {expected} is missing; the store is corrupt.")
            try:
                out.append(json.loads(raw))
            except json.JSONDecodeError as exc:
                raise StoreError(f"{self.path}: record {iteration} is corrupt ({exc}).") from exc
        return out

    def __len__(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM iterations").fetchone()[0])

    def add_artifact(self, iteration: int, name: str, path: str | Path) -> None:
        """Remember a file (video, plot) that belongs to ``iteration``."""
        self._db.execute(
            "INSERT OR REPLACE INTO artifacts VALUES (?, ?, ?)", (int(iteration), name, str(path))
        )

    def artifacts(self, iteration: int | None = None) -> list[tuple[int, str, str]]:
        if iteration is None:
            q = self._db.execute("SELECT iteration, name, path FROM artifacts ORDER BY iteration")
        else:
            q = self._db.execute(
                "SELECT iteration, name, path FROM artifacts WHERE iteration = ?", (int(iteration),)
            )
        return [tuple(r) for r in q.fetchall()]
