"""Benchmark sweeps: problems x tuners x operators x seeds, run anywhere, gathered in one store.

A :class:`SweepSpec` expands into cells, one experiment each. :func:`run_sweep` runs the
cells that its store does not hold yet -- in this process, on local worker processes, or on
a Ray cluster -- and commits each result as it arrives, so an interrupted sweep resumes
without rerunning finished cells. Cells are deterministic functions of their configuration,
so every backend gives identical numbers. :func:`sweep_report` turns the results into
tables (mean and standard error per tuner, paired differences against a baseline tuner
across seeds) and learning curves.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration, MissingDependency, StoreError
from gains_gym.experiment import Experiment, ExperimentConfig

__all__ = [
    "Variant",
    "SweepSpec",
    "Cell",
    "CellResult",
    "SweepStore",
    "run_cell",
    "run_sweep",
    "sweep_report",
]

SWEEP_FORMAT = "gains-gym-sweep"
SWEEP_VERSION = 1


@dataclass(frozen=True)
class Variant:
    """A named entry of a sweep axis: a registered name plus options.

    Attributes:
        name: registered tuner / operator name.
        label: how the variant is called in results (default: ``name``).
        options: keyword options.
    """

    name: str
    label: str = ""
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "label", self.label or self.name)
        object.__setattr__(self, "options", dict(self.options))

    @classmethod
    def coerce(cls, value: str | Mapping[str, Any] | Variant) -> Variant:
        if isinstance(value, Variant):
            return value
        if isinstance(value, str):
            return cls(value)
        try:
            return cls(**dict(value))
        except TypeError as exc:
            raise InvalidConfiguration(f"Not a sweep variant: {value!r}") from exc

    @classmethod
    def from_table(
        cls, table: Mapping[str, tuple[str, Mapping[str, Any]]], labels: Sequence[str]
    ) -> list[Variant]:
        """The variants ``labels`` of ``table`` (``{label: (registered name, options)}``),
        in the order of ``labels``."""
        return [cls(table[label][0], label, table[label][1]) for label in labels]


@dataclass(frozen=True)
class Cell:
    """One experiment of a sweep."""

    problem: str
    tuner: str
    operator: str
    seed: int
    config: ExperimentConfig

    @property
    def key(self) -> str:
        """Stable identifier: labels plus a hash of the full configuration."""
        digest = hashlib.sha1(
            json.dumps(self.config.to_dict(), sort_keys=True).encode()
        ).hexdigest()[:10]
        return f"{self.problem}/{self.tuner}/{self.operator}/seed{self.seed}/{digest}"


@dataclass(frozen=True)
class SweepSpec:
    """Problems x tuners x operators x seeds, each run for ``iterations``.

    Attributes:
        problems: registered problem names (``"check-12"``, ``"amber"``, ...).
        tuners: tuner variants (names or ``{"name", "label", "options"}``).
        operators: operator variants (default: one noise-free synthetic operator).
        seeds: seeds; cell ``seed`` seeds its problem, tuner and operator.
        iterations: episodes per cell.
        problem_options: options of every problem.
    """

    problems: Sequence[str]
    tuners: Sequence[str | Mapping[str, Any] | Variant]
    seeds: Sequence[int]
    iterations: int
    operators: Sequence[str | Mapping[str, Any] | Variant] = ("synthetic",)
    problem_options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "tuners", tuple(Variant.coerce(t) for t in self.tuners))
        object.__setattr__(self, "operators", tuple(Variant.coerce(o) for o in self.operators))
        object.__setattr__(self, "problems", tuple(self.problems))
        object.__setattr__(
            self, "seeds", tuple(values.integer("seed", s, minimum=0) for s in self.seeds)
        )
        object.__setattr__(
            self, "iterations", values.integer("iterations", self.iterations, minimum=1)
        )
        for axis in ("problems", "tuners", "operators", "seeds"):
            if not getattr(self, axis):
                raise InvalidConfiguration(f"A sweep needs at least one entry in {axis}.")
        for axis in ("problems", "seeds"):
            entries = getattr(self, axis)
            if len(set(entries)) != len(entries):
                raise InvalidConfiguration(f"Sweep {axis} must be unique, got {list(entries)}.")
        for axis in ("tuners", "operators"):
            labels = [v.label for v in getattr(self, axis)]
            if len(set(labels)) != len(labels):
                raise InvalidConfiguration(f"Sweep {axis} labels must be unique, got {labels}.")

    def cells(self) -> list[Cell]:
        out = []
        for problem in self.problems:
            for operator in self.operators:
                for tuner in self.tuners:
                    for seed in self.seeds:
                        config = ExperimentConfig(
                            problem=problem,
                            tuner=tuner.name,
                            operator=operator.name,
                            iterations=self.iterations,
                            seed=seed,
                            problem_options=dict(self.problem_options),
                            tuner_options=dict(tuner.options),
                            operator_options=dict(operator.options),
                        )
                        out.append(Cell(problem, tuner.label, operator.label, seed, config))
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "problems": list(self.problems),
            "tuners": [asdict(t) for t in self.tuners],
            "operators": [asdict(o) for o in self.operators],
            "seeds": list(self.seeds),
            "iterations": self.iterations,
            "problem_options": dict(self.problem_options),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SweepSpec:
        try:
            return cls(**dict(data))
        except TypeError as exc:
            raise InvalidConfiguration(f"Not a sweep description: {exc}") from exc

    @classmethod
    def from_file(cls, path: str | Path) -> SweepSpec:
        """Load a JSON sweep description."""
        try:
            return cls.from_dict(json.loads(Path(path).read_text()))
        except (OSError, json.JSONDecodeError) as exc:
            raise InvalidConfiguration(f"Cannot read the sweep description {path}: {exc}") from exc


@dataclass(frozen=True)
class CellResult:
    """What one cell produced.

    Attributes:
        key: the cell's key.
        best_utilities: true utility of the best guess per iteration ``(iterations,)``.
        utilities: true utility of each asked action ``(iterations,)``.
        final_best: the last best guess ``(v,)``.
        tuner_seconds: median ask + tell time per iteration [s].
        wall_seconds: wall time of the cell [s].
    """

    key: str
    best_utilities: list[float]
    utilities: list[float]
    final_best: list[float]
    tuner_seconds: float
    wall_seconds: float


def run_cell(config: Mapping[str, Any], key: str) -> CellResult:
    """Run one cell's experiment (in whatever process calls it)."""
    t0 = time.perf_counter()
    experiment = Experiment.from_config(ExperimentConfig.from_dict(config))
    try:
        history = experiment.run()
    finally:
        experiment.close()
    tuner_time = history.timings("ask") + history.timings("tell")
    return CellResult(
        key=key,
        best_utilities=history.best_utilities().tolist(),
        utilities=history.utilities().tolist(),
        final_best=history.final_best().tolist(),
        tuner_seconds=float(np.median(tuner_time)),
        wall_seconds=time.perf_counter() - t0,
    )


class SweepStore:
    """An SQLite file of a sweep's description and finished cells."""

    def __init__(self, path: str | Path, spec: SweepSpec | None = None):
        self.path = Path(path)
        exists = self.path.exists()
        if not exists and spec is None:
            raise StoreError(f"No sweep store at {self.path}.")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._db = sqlite3.connect(str(self.path), timeout=30.0, isolation_level=None)
            self._db.execute("PRAGMA synchronous=FULL")
            if not exists:
                self._db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
                self._db.execute(
                    "CREATE TABLE cells (key TEXT PRIMARY KEY, labels TEXT NOT NULL, "
                    "result TEXT NOT NULL)"
                )
                self._db.executemany(
                    "INSERT INTO meta VALUES (?, ?)",
                    [("format", SWEEP_FORMAT), ("version", str(SWEEP_VERSION))],
                )
            meta = dict(self._db.execute("SELECT key, value FROM meta").fetchall())
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path} is not a gains-gym sweep store ({exc}).") from exc
        if meta.get("format") != SWEEP_FORMAT or meta.get("version") != str(SWEEP_VERSION):
            raise StoreError(
                f"{self.path} is not a gains-gym sweep store of version {SWEEP_VERSION}."
            )

    def close(self) -> None:
        self._db.close()

    def finished(self) -> dict[str, CellResult]:
        rows = self._db.execute("SELECT key, result FROM cells").fetchall()
        return {k: CellResult(**json.loads(v)) for k, v in rows}

    def put(self, cell: Cell, result: CellResult) -> None:
        labels = {
            "problem": cell.problem,
            "tuner": cell.tuner,
            "operator": cell.operator,
            "seed": cell.seed,
        }
        self._db.execute(
            "INSERT OR REPLACE INTO cells VALUES (?, ?, ?)",
            (cell.key, json.dumps(labels), json.dumps(asdict(result))),
        )


def _tuner_modules(cells: list[Cell]) -> list[str]:
    """Modules that define the cells' tuners (registered as lazy ``"module:Class"``)."""
    from tuners.base import TUNERS

    modules = set()
    for cell in cells:
        target = TUNERS.target(cell.config.tuner)
        if isinstance(target, str):
            modules.add(target.split(":", 1)[0])
    return sorted(modules)


def _iter_local(cells: list[Cell], workers: int) -> Iterable[CellResult]:
    if workers <= 1:
        for cell in cells:
            yield run_cell(cell.config.to_dict(), cell.key)
        return
    from gains_gym.worker_pool import worker_pool

    # Workers fork from a server that has imported the experiment code and the cells'
    # tuner modules once, so starting them costs little (and, unlike "fork", no thread of
    # this process is forked); they end with this process.
    preload = ["gains_gym.experiment", "gains_gym.sweep", *_tuner_modules(cells)]
    with worker_pool(workers, preload) as pool:
        futures = [pool.submit(run_cell, c.config.to_dict(), c.key) for c in cells]
        for future in as_completed(futures):
            yield future.result()


def _iter_ray(cells: list[Cell], workers: int, address: str | None) -> Iterable[CellResult]:
    try:
        import ray
    except ImportError as exc:
        raise MissingDependency(
            "Ray sweeps need ray: pip install 'gains-gym[ray]' (or pip install ray)."
        ) from exc
    started = False
    if not ray.is_initialized():
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(run_cell)
        pending = [remote.remote(c.config.to_dict(), c.key) for c in cells]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started:
            ray.shutdown()


def run_sweep(
    spec: SweepSpec,
    store: str | Path | None = None,
    *,
    workers: int = 1,
    backend: str = "local",
    ray_address: str | None = None,
    callback: Callable[[Cell, CellResult], None] | None = None,
) -> dict[str, CellResult]:
    """Run every cell of ``spec`` not yet in ``store``; return all results by cell key.

    Args:
        store: SQLite file that gathers the results (``None``: keep them in memory).
        workers: parallel processes (local) or CPUs requested (local Ray instance).
        backend: ``"local"`` (processes) or ``"ray"``.
        ray_address: address of an existing Ray cluster (``ray.init(address=...)``).
    """
    if backend not in ("local", "ray"):
        from gains_core.errors import UnknownName

        raise UnknownName("sweep backend", backend, ("local", "ray"))
    if int(workers) != workers or workers < 1:
        raise InvalidConfiguration(f"workers must be a positive integer, got {workers}.")
    cells = spec.cells()
    for cell in cells:  # a misspelled option fails here, before any cell runs
        cell.config.check_options()
    by_key = {c.key: c for c in cells}
    db = None if store is None else SweepStore(store, spec)
    try:
        results = {} if db is None else {k: r for k, r in db.finished().items() if k in by_key}
        todo = [c for c in cells if c.key not in results]
        stream = (
            _iter_local(todo, workers)
            if backend == "local"
            else _iter_ray(todo, workers, ray_address)
        )
        for result in stream:
            cell = by_key[result.key]
            results[result.key] = result
            if db is not None:
                db.put(cell, result)
            if callback is not None:
                callback(cell, result)
    finally:
        if db is not None:
            db.close()
    return {c.key: results[c.key] for c in cells}


def _mean_se(x: np.ndarray) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    se = float(np.std(x, ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0
    return float(np.mean(x)), se


def sweep_report(
    spec: SweepSpec,
    results: Mapping[str, CellResult],
    *,
    at: Sequence[int] | None = None,
    baseline: str | None = None,
) -> dict[str, Any]:
    """Tables of a finished sweep.

    Args:
        at: iterations (1-based) to report (default: the middle and the last).
        baseline: tuner label for paired differences (default: ``"random"`` if present).

    Returns:
        ``{"curves": {problem: {operator: {tuner: (seeds, iterations) list}}},
        "table": [rows of mean/se per problem, operator, tuner, iteration],
        "paired": [rows of the mean paired difference against the baseline, its standard
        error and the number of seeds where the tuner did better]}``.
    """
    at = list(at) if at is not None else sorted({max(1, spec.iterations // 2), spec.iterations})
    labels = [t.label for t in spec.tuners]
    if baseline is None:
        baseline = "random" if "random" in labels else None
    curves: dict[str, dict[str, dict[str, list[list[float]]]]] = {}
    for cell in spec.cells():
        result = results[cell.key]
        curves.setdefault(cell.problem, {}).setdefault(cell.operator, {}).setdefault(
            cell.tuner, []
        ).append(result.best_utilities)
    table, paired = [], []
    for problem, by_op in curves.items():
        for operator, by_tuner in by_op.items():
            for tuner, rows in by_tuner.items():
                arr = np.array(rows)
                for it in at:
                    m, se = _mean_se(arr[:, it - 1])
                    table.append(
                        {
                            "problem": problem,
                            "operator": operator,
                            "tuner": tuner,
                            "iteration": it,
                            "mean": m,
                            "se": se,
                            "seeds": len(arr),
                        }
                    )
                    if baseline is not None and tuner != baseline:
                        diff = arr[:, it - 1] - np.array(by_tuner[baseline])[:, it - 1]
                        dm, dse = _mean_se(diff)
                        paired.append(
                            {
                                "problem": problem,
                                "operator": operator,
                                "tuner": tuner,
                                "baseline": baseline,
                                "iteration": it,
                                "mean_difference": dm,
                                "se": dse,
                                "wins": int(np.sum(diff > 0)),
                                "seeds": len(diff),
                            }
                        )
    return {"curves": curves, "table": table, "paired": paired, "at": at, "baseline": baseline}


def format_report(report: Mapping[str, Any]) -> str:
    """The report's tables as text."""
    lines = [f"{'problem':<10}{'operator':<14}{'tuner':<18}{'iter':>6}{'mean':>10}{'se':>8}"]
    for r in report["table"]:
        lines.append(
            f"{r['problem']:<10}{r['operator']:<14}{r['tuner']:<18}{r['iteration']:>6d}"
            f"{r['mean']:>10.3f}{r['se']:>8.3f}"
        )
    if report["paired"]:
        lines.append("")
        lines.append(f"paired difference against {report['baseline']} (mean, se, wins/seeds)")
        for r in report["paired"]:
            lines.append(
                f"{r['problem']:<10}{r['operator']:<14}{r['tuner']:<18}{r['iteration']:>6d}"
                f"{r['mean_difference']:>+10.3f}{r['se']:>8.3f}   {r['wins']}/{r['seeds']}"
            )
    return "\n".join(lines)
