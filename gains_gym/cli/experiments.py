"""``gains-gym tune``, ``resume`` and ``serve``: create or resume an experiment, run it to
its end (serving the operator's page for the web operator), or only serve its page."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from gains_core.errors import OperatorClosed
from gains_gym.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    STORE_NAME,
    Progress,
    _has_robot,
    _make_problem,
    _parse_options,
    _say,
)
from gains_gym.cli.results import _outputs, _print_summary, _summary


def _store_path(path: Path) -> Path:
    return path / STORE_NAME if path.is_dir() else path


def _video_mode(requested: str, operator: str) -> str:
    if requested == "auto":
        return "all" if operator == "web" else "none"
    return requested


def _best_info(record: Any) -> str:
    best = record.best_utility
    if best is None or best != best:
        return ""
    return f"best utility {best:+.3f}"


def _warn_if_public(host: str) -> None:
    if host not in ("127.0.0.1", "localhost", "::1"):
        _say(
            f"Warning: the page is served on {host}, so other machines can reach it and anyone "
            f"who does can answer; use the default 127.0.0.1 unless that is what you want."
        )


def _run(experiment: Any, out_dir: Path, args: argparse.Namespace) -> int:
    """Run ``experiment`` to its end (serving the page for a web operator) and write its
    outputs; the exit code."""
    from gains_gym.operators.web import WebOperator

    store = experiment.store
    settings = store.get_meta("cli", {}) if store is not None else {}
    video = settings.get("video", "none")
    plots = settings.get("plots", True)
    if video == "all" and experiment.recorder is None:
        if _has_robot(experiment.problem):
            from gains_gym.video import EpisodeRecorder

            experiment.recorder = EpisodeRecorder(
                experiment.problem, out_dir / "videos", rerun=experiment.batch_size > 1
            )
        elif not args.quiet:
            _say(f"{experiment.config.problem} has no robot: no videos; the page shows metrics.")
    total = experiment.config.iterations
    callback = None
    if not args.quiet:
        progress = Progress(total, start=experiment.iteration)
        callback = lambda record: progress.update(record.iteration + 1, _best_info(record))  # noqa: E731
    server = None
    try:
        if isinstance(experiment.operator, WebOperator):
            from gains_gym.web.server import OperatorServer

            _warn_if_public(args.host)
            server = OperatorServer(store.path, host=args.host, port=args.port).start()
            _say(
                f"Operator page: {server.url}  (Ctrl-C stops; "
                f"`gains-gym resume {out_dir}` continues)"
            )
        experiment.run(callback=callback)
        files = _outputs(experiment, out_dir, plots=plots, video=video)
        summary = _summary(experiment, out_dir, files)
        if server is not None and args.linger > 0:
            time.sleep(args.linger)  # let the page show the finished experiment
    except (KeyboardInterrupt, OperatorClosed) as exc:
        why = f" ({exc})" if isinstance(exc, OperatorClosed) else ""
        _say(
            f"\nInterrupted after {experiment.iteration} iterations{why}; continue with "
            f"`gains-gym resume {out_dir}`."
        )
        return EXIT_INTERRUPTED
    finally:
        if server is not None:
            server.close()
        experiment.close()
    if not args.quiet:
        _print_summary(summary, out_dir)
    return EXIT_OK


def cmd_tune(args: argparse.Namespace) -> int:
    from gains_gym.experiment import Experiment, ExperimentConfig

    problem_options = _parse_options(args.problem_option)
    if args.duration is not None:
        problem_options["duration"] = args.duration
    if getattr(args, "space", None) is not None:
        problem_options["space"] = str(Path(args.space).resolve())
    if getattr(args, "dry_run", False):
        problem_options["dry_run"] = True
    config = ExperimentConfig(
        problem=args.robot,
        tuner=args.tuner,
        operator=args.operator,
        iterations=args.iterations,
        seed=args.seed,
        batch_size=args.batch_size,
        problem_options=problem_options,
        tuner_options=_parse_options(args.tuner_option),
        operator_options=_parse_options(args.operator_option),
    )
    # Names and option names first: a typo is refused before anything is built or written.
    config.check_options()
    out_dir = Path(args.out or f"runs/{config.problem}-{config.tuner}-seed{config.seed}")
    if (out_dir / STORE_NAME).exists():
        Experiment.create(config, out_dir / STORE_NAME)  # refuses, saying how to resume
    _make_problem(config.problem, config.seed, dict(config.problem_options)).close()
    experiment = Experiment.create(config, out_dir / STORE_NAME)
    experiment.store.set_meta(
        "cli", {"video": _video_mode(args.video, config.operator), "plots": not args.no_plots}
    )
    return _run(experiment, out_dir, args)


def cmd_resume(args: argparse.Namespace) -> int:
    from gains_gym.experiment import Experiment

    path = _store_path(Path(args.path))
    experiment = Experiment.resume(path)
    if not args.quiet:
        _say(f"Resuming {path} at iteration {experiment.iteration}.")
    return _run(experiment, path.parent, args)


def cmd_serve(args: argparse.Namespace) -> int:
    from gains_gym.store import ExperimentStore

    path = _store_path(Path(args.path))
    with ExperimentStore.open(path) as store:
        config = store.config.get("experiment", {})
        unfinished = len(store) < int(config.get("iterations", 0))
        running = store.runner()
    if unfinished and config.get("operator") == "web" and running is None and not args.no_resume:
        _say(f"{path}: no process runs this experiment; resuming it here.")
        return cmd_resume(args)
    from gains_gym.web.server import OperatorServer

    _warn_if_public(args.host)
    server = OperatorServer(path, host=args.host, port=args.port, verbose=args.verbose)
    if running is not None:
        note = f"run by process {running['pid']}"
    else:
        note = "unfinished; continue with `gains-gym resume`" if unfinished else "finished"
    _say(f"Operator page: {server.url}  ({path}, {note}; Ctrl-C stops)")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        return EXIT_OK
    finally:
        server.close()
    return EXIT_OK
