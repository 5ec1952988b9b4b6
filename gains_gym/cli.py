"""The ``gains-gym`` command.

Sub-commands::

    gains-gym tune    run a tuning experiment (robot or check problem, tuner, operator)
    gains-gym resume  continue an interrupted experiment from its store
    gains-gym list    registered problems, tuners and operators

Exit codes: 0 success, 2 bad usage, configuration or unknown name, 3 a gains-gym error (bad store,
invalid gains, ...), 130 interrupted (the store keeps every finished iteration).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from gains_gym.errors import GainsGymError, InvalidConfiguration, UnknownName

__all__ = ["main"]

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_ERROR = 3
EXIT_INTERRUPTED = 130

STORE_NAME = "experiment.sqlite"


def _parse_options(items: Sequence[str] | None) -> dict[str, Any]:
    """``["key=value", ...]`` -> dict, values parsed as JSON when possible."""
    out: dict[str, Any] = {}
    for item in items or ():
        if "=" not in item:
            raise InvalidConfiguration(f"Options look like key=value, got {item!r}.")
        key, raw = item.split("=", 1)
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw
    return out


def _progress(total: int, start: float):
    def callback(record) -> None:
        done = record.iteration + 1
        width = 30
        filled = int(width * done / total)
        best = record.best_utility
        best_s = "n/a" if best is None or best != best else f"{best:+.3f}"
        elapsed = time.perf_counter() - start
        sys.stderr.write(
            f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total}  best utility {best_s}"
            f"  {elapsed:6.1f}s"
        )
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return callback


def _summary(experiment, out_dir: Path) -> dict[str, Any]:
    history = experiment.history
    space = experiment.tuner.space
    best = history.final_best()
    summary = {
        "config": experiment.config.to_dict() if experiment.config else None,
        "iterations": len(history),
        "final_best": space.as_dict(best),
        "final_best_utility": history.records[-1].best_utility,
        "best_utility_curve": history.best_utilities().tolist(),
        "median_tuner_seconds": float(
            sorted(r.timings.get("ask", 0) + r.timings.get("tell", 0) for r in history.records)[
                len(history) // 2
            ]
        ),
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    (out_dir / "final_gains.json").write_text(json.dumps(space.as_dict(best), indent=2))
    return summary


def _print_summary(summary: dict[str, Any], out_dir: Path) -> None:
    print(f"\nExperiment: {out_dir}")
    print(f"{'gain':<24}{'best value':>14}")
    for name, value in summary["final_best"].items():
        print(f"{name:<24}{value:>14.6g}")
    u = summary["final_best_utility"]
    if u is not None and u == u:
        print(f"{'true utility of best':<24}{u:>14.4f}")
    print(f"{'iterations':<24}{summary['iterations']:>14d}")


def _run(experiment, out_dir: Path, quiet: bool) -> int:
    total = experiment.config.iterations
    callback = None if quiet else _progress(total, time.perf_counter())
    try:
        experiment.run(callback=callback)
    except KeyboardInterrupt:
        sys.stderr.write(
            f"\nInterrupted after {experiment.iteration} iterations; continue with "
            f"`gains-gym resume {out_dir}`.\n"
        )
        return EXIT_INTERRUPTED
    finally:
        experiment.close()
    summary = _summary(experiment, out_dir)
    if not quiet:
        _print_summary(summary, out_dir)
    return EXIT_OK


def cmd_tune(args: argparse.Namespace) -> int:
    from gains_gym.experiment import Experiment, ExperimentConfig

    config = ExperimentConfig(
        problem=args.robot,
        tuner=args.tuner,
        operator=args.operator,
        iterations=args.iterations,
        seed=args.seed,
        problem_options=_parse_options(args.problem_option),
        tuner_options=_parse_options(args.tuner_option),
        operator_options=_parse_options(args.operator_option),
    )
    out_dir = Path(args.out or f"runs/{config.problem}-{config.tuner}-seed{config.seed}")
    experiment = Experiment.create(config, out_dir / STORE_NAME)
    return _run(experiment, out_dir, args.quiet)


def _store_path(path: Path) -> Path:
    return path / STORE_NAME if path.is_dir() else path


def cmd_resume(args: argparse.Namespace) -> int:
    from gains_gym.experiment import Experiment

    path = _store_path(Path(args.path))
    experiment = Experiment.resume(path)
    if not args.quiet:
        sys.stderr.write(f"Resuming {path} at iteration {experiment.iteration}.\n")
    return _run(experiment, path.parent, args.quiet)


def cmd_list(args: argparse.Namespace) -> int:
    from gains_gym.operators import OPERATORS
    from gains_gym.problems import PROBLEMS
    from tuners import list_tuners

    print("robots/problems: " + ", ".join(PROBLEMS.names()))
    print("tuners:          " + ", ".join(list_tuners()))
    print("operators:       " + ", ".join(OPERATORS.names()))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gains-gym",
        description="Tune the gains of bipedal walking controllers from preferences.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    tune = sub.add_parser("tune", help="run a tuning experiment", description="Run a tuning experiment.")
    tune.add_argument(
        "--robot",
        "--problem",
        default="amber",
        help="robot or problem to tune: amber, cassie, check-12, check-6 (default: amber)",
    )
    tune.add_argument("--tuner", default="ordinal", help="tuner name (default: ordinal)")
    tune.add_argument(
        "--operator", default="synthetic", help="who answers: synthetic (default) or web"
    )
    tune.add_argument("--iterations", type=int, default=50, help="episodes to run (default: 50)")
    tune.add_argument("--seed", type=int, default=0, help="seed of everything random (default: 0)")
    tune.add_argument(
        "--out",
        help="output folder for the store and results (default: runs/<robot>-<tuner>-seed<seed>)",
    )
    for part in ("problem", "tuner", "operator"):
        tune.add_argument(
            f"--{part}-option",
            action="append",
            metavar="KEY=VALUE",
            help=f"an option of the {part} (repeatable; VALUE is parsed as JSON if it can be)",
        )
    tune.add_argument("--quiet", action="store_true", help="no progress bar or summary table")
    tune.set_defaults(func=cmd_tune)

    resume = sub.add_parser(
        "resume", help="continue an interrupted experiment", description="Continue an experiment."
    )
    resume.add_argument("path", help="experiment folder or its experiment.sqlite")
    resume.add_argument("--quiet", action="store_true", help="no progress bar or summary table")
    resume.set_defaults(func=cmd_resume)

    lst = sub.add_parser("list", help="registered robots, tuners and operators")
    lst.set_defaults(func=cmd_list)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (InvalidConfiguration, UnknownName) as exc:
        sys.stderr.write(f"gains-gym: {exc}\n")
        return EXIT_USAGE
    except GainsGymError as exc:
        sys.stderr.write(f"gains-gym: {exc}\n")
        return EXIT_ERROR


if __name__ == "__main__":
    sys.exit(main())
