"""``gains-gym play``: one episode with one gain vector (given as JSON, a JSON file or an
experiment folder), its metrics table, video and, on request, plots."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from gains_core.errors import GainsGymError, InvalidConfiguration
from gains_gym.cli.common import (
    EXIT_OK,
    STORE_NAME,
    _fmt,
    _has_robot,
    _make_problem,
    _parse_options,
    _say,
    _table,
    check_output_folder,
)


def _load_gains(spec: str, space: Any) -> Any:
    """Gains from a JSON object, a JSON file, or an experiment folder's final gains."""
    text = spec
    path = Path(spec)
    if path.is_dir():
        path = path / "final_gains.json"
    if path.is_file():
        text = path.read_text()
    elif not spec.lstrip().startswith(("{", "[")):
        raise InvalidConfiguration(
            f"--gains {spec!r} is neither a JSON object, a JSON file nor an experiment folder."
        )
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise InvalidConfiguration(f"--gains is not valid JSON ({exc}).") from exc
    values = (
        data.items()
        if isinstance(data, dict)
        else enumerate(data)
        if isinstance(data, list)
        else ()
    )
    for name, value in values:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            shown = repr(value) if len(repr(value)) <= 40 else repr(value)[:40] + "…"
            raise InvalidConfiguration(f"--gains: {name} must be a number, got {shown}.")
    try:
        return space.validate(data)
    except GainsGymError:
        raise
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidConfiguration(f"--gains cannot be used ({exc}).") from exc


def _experiment_of(spec: str | None) -> tuple[Path | None, dict[str, Any]]:
    """The experiment folder ``spec`` names (or ``None``) and its stored configuration."""
    if not spec or not Path(spec).is_dir() or not (Path(spec) / STORE_NAME).is_file():
        return None, {}
    from gains_gym.store import ExperimentStore

    with ExperimentStore.open(Path(spec) / STORE_NAME) as store:
        return Path(spec), dict(store.config.get("experiment", {}))


def cmd_play(args: argparse.Namespace) -> int:
    folder, stored = _experiment_of(args.gains)
    robot = args.robot or stored.get("problem") or "amber"
    # An experiment's own problem options (e.g. its duration) unless given here.
    options = dict(stored.get("problem_options", {})) if robot == stored.get("problem") else {}
    options.update(_parse_options(args.problem_option))
    if args.duration is not None:
        options["duration"] = args.duration
    problem = _make_problem(robot, args.seed, options)
    default = folder / "videos" / "play.mp4" if folder is not None else Path("play.mp4")
    out = Path(args.out) if args.out else default
    if out.suffix.lower() != ".mp4":
        out = out / "play.mp4"
    try:
        if _has_robot(problem):  # before the episode: a video that cannot be written
            check_output_folder(out.parent, args.out or out, "a video")
        gains = _load_gains(args.gains, problem.space) if args.gains else None
        if gains is None:
            gains = problem.space.index_to_value((problem.space.levels - 1) // 2)
            _say("No --gains given: playing the centre of the grid.")
        t0 = time.perf_counter()
        evaluation = problem.evaluate(gains, iteration=None)
        seconds = time.perf_counter() - t0
        print(
            _table(
                [(n, f"{v:.6g}") for n, v in problem.space.as_dict(gains).items()],
                ("gain", "value"),
            )
        )
        print()
        rows = [(k, _fmt(float(v))) for k, v in evaluation.metrics.items()]
        rows += [("score", _fmt(float(evaluation.score))), ("episode seconds", f"{seconds:.2f}")]
        print(_table(rows, ("metric", "value")))
        if not _has_robot(problem):
            _say(f"{robot} has no robot: no video.")
            return EXIT_OK
        from gains_gym.video import episode_video

        written = episode_video(
            problem.env,
            out,
            gains=problem.space.as_dict(gains),
            metrics=evaluation.metrics,
            title=robot,
        )
        if args.plots:
            from gains_gym.plots import plot_episode

            traj = problem.env.unwrapped.last_trajectory
            for name, path in plot_episode(traj, out.parent, prefix=out.stem).items():
                print(f"{name}: {path}")
        if written is None:
            _say(f"{robot}'s environment rendered no frames: no video.")
        else:
            size = written.stat().st_size
            print(f"\nvideo: {written} ({size / 1024:.0f} KiB)")
    finally:
        problem.close()
    return EXIT_OK
