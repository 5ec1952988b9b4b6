"""``gains-gym tune``, ``resume`` and ``serve``: create or resume an experiment, run it to
its end (serving the operator's page for the web operator), or only serve its page."""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path
from typing import Any

from gains_core.errors import GainsGymError, InvalidConfiguration, OperatorClosed, StoreError
from gains_gym.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    STORE_NAME,
    Progress,
    _has_robot,
    _make_problem,
    _parse_options,
    _say,
    check_output_folder,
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


def _say_taken_over(path: Path, taken: dict[str, Any] | None, forced: bool) -> None:
    if taken is None:
        return
    beat = taken.get("heartbeat", taken.get("since"))
    try:
        age = f", last heartbeat {time.time() - float(beat):.0f} s ago"
    except (TypeError, ValueError):
        age = ""
    who = f"process {taken.get('pid')} on {taken.get('host')}{age}"
    if forced:
        _say(
            f"Warning: --force takes {path} over from {who}. If that process still runs, stop "
            f"it now: two processes running one experiment ask and record at the same time."
        )


def _started_store(path: Path) -> None:
    """Remove what a start that failed before its first iteration created (the store)."""
    for suffix in ("", "-journal", "-wal", "-shm"):
        Path(f"{path}{suffix}").unlink(missing_ok=True)


def _run(experiment: Any, out_dir: Path, args: argparse.Namespace) -> int:
    """Run ``experiment`` to its end (serving the page for a web operator) and write its
    outputs; the exit code.

    The experiment is claimed (the lock, ``--force`` to take it over) before the page is
    served, so a refused run prints no page address. A page that cannot be served (port in
    use) raises :class:`InvalidConfiguration` marked ``not_started``."""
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
        if store is not None:
            force = bool(getattr(args, "force", False))
            _say_taken_over(store.path, store.claim_runner(force=force), force)
        if isinstance(experiment.operator, WebOperator):
            from gains_gym.web.server import OperatorServer

            _warn_if_public(args.host)
            try:
                server = OperatorServer(store.path, host=args.host, port=args.port).start()
            except InvalidConfiguration as exc:
                exc.not_started = True  # type: ignore[attr-defined]
                raise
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
        done = experiment.iteration
        if store is not None:
            try:
                done = len(store)  # what the store holds: what resume continues from
            except Exception:
                pass
        _say(
            f"\nInterrupted after {done} iterations{why}; continue with "
            f"`gains-gym resume {out_dir}`."
        )
        return EXIT_INTERRUPTED
    finally:
        if server is not None:
            server.close()
        if store is not None:
            try:
                store.release_runner()
            except Exception:
                pass
        experiment.close()
    if not args.quiet:
        _print_summary(summary, out_dir)
    return EXIT_OK


def cmd_tune(args: argparse.Namespace) -> int:
    from gains_gym.experiment import Experiment, ExperimentConfig

    problem_options = _parse_options(args.problem_option)
    operator_options = _parse_options(args.operator_option)
    if getattr(args, "persona", None) is not None:
        if args.operator != "synthetic":
            raise InvalidConfiguration(
                f"--persona is a synthetic operator; it cannot be used with --operator "
                f"{args.operator}."
            )
        from gains_gym.personas import persona_options

        persona_problem, persona_operator = persona_options(args.persona, args.robot)
        problem_options = {**persona_problem, **problem_options}
        operator_options = {**persona_operator, **operator_options}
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
        operator_options=operator_options,
    )
    # Names and option names first: a typo is refused before anything is built or written.
    config.check_options()
    out_dir = Path(args.out or f"runs/{config.problem}-{config.tuner}-seed{config.seed}")
    if (out_dir / STORE_NAME).exists():
        Experiment.create(config, out_dir / STORE_NAME)  # refuses, saying how to resume
    check_output_folder(out_dir, out_dir, "an experiment")  # before anything is built
    _make_problem(config.problem, config.seed, dict(config.problem_options)).close()
    existed = out_dir.exists()
    try:
        experiment = Experiment.create(config, out_dir / STORE_NAME)
    except GainsGymError:
        raise
    except (TypeError, ValueError, OverflowError) as exc:  # an option's value (not its name)
        raise InvalidConfiguration(
            f"An option value does not fit (tuner {config.tuner} {config.tuner_options}, "
            f"operator {config.operator} {config.operator_options}, problem "
            f"{config.problem} {config.problem_options}): {exc}"
        ) from exc
    try:
        experiment.store.set_meta(
            "cli", {"video": _video_mode(args.video, config.operator), "plots": not args.no_plots}
        )
        return _run(experiment, out_dir, args)
    except InvalidConfiguration as exc:
        if getattr(exc, "not_started", False):  # nothing ran: leave nothing behind
            experiment.close()
            _started_store(out_dir / STORE_NAME)
            if not existed:
                shutil.rmtree(out_dir, ignore_errors=True)
            else:
                for sub in ("videos", "plots"):
                    try:
                        (out_dir / sub).rmdir()  # only when empty
                    except OSError:
                        pass
        raise


def cmd_resume(args: argparse.Namespace) -> int:
    from gains_gym.experiment import Experiment
    from gains_gym.store import ExperimentStore

    path = _store_path(Path(args.path))
    force = bool(getattr(args, "force", False))
    # Before anything is replayed or written: the whole store is checked, then the lock.
    more = getattr(args, "iterations", None)  # `serve` resumes without the option
    with ExperimentStore.open(path) as store:
        done = store.verify()
        runner = store.runner()
        total = int(store.config.get("experiment", {}).get("iterations", 0) or 0)
        if runner is not None and not force:
            raise StoreError(
                f"{path} is being run by process {runner.get('pid')} on {runner.get('host')}; "
                f"wait for it to finish or stop it first (if it is gone, `gains-gym resume "
                f"--force` takes the experiment over)."
            )
        if more is not None and more != total:
            store.extend(more)  # refuses fewer iterations than configured
            if not args.quiet:
                _say(f"{path}: continued to {more} iterations (configured: {total}).")
            total = more
    if total and done >= total and (path.parent / "summary.json").is_file():
        _say(
            f"{path} is already finished ({done} of {total} iterations); nothing to resume. "
            f"Its results are in {path.parent}."
        )
        return EXIT_OK
    experiment = Experiment.resume(path)
    if not args.quiet:
        _say(f"Resuming {path} at iteration {experiment.iteration} of {total}.")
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
