"""The ``gains-gym`` argument parser (every sub-command, its options and help) and
:func:`main`, which runs a sub-command and maps errors to exit codes."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from gains_core.errors import GainsGymError, InvalidConfiguration, UnknownName
from gains_gym.cli.benchmarks import cmd_bench, cmd_list
from gains_gym.cli.common import (
    EXIT_ERROR,
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    VIDEO_CHOICES,
    _say,
)
from gains_gym.cli.experiments import cmd_resume, cmd_serve, cmd_tune
from gains_gym.cli.play import cmd_play


def _add_web_options(p: argparse.ArgumentParser) -> None:
    from gains_gym.web.server import DEFAULT_HOST, DEFAULT_PORT

    p.add_argument(
        "--host",
        default=DEFAULT_HOST,
        help=f"address the operator's page is served on (default: {DEFAULT_HOST}: this machine "
        "only)",
    )
    p.add_argument(
        "--port",
        type=int,
        default=DEFAULT_PORT,
        help=f"TCP port of the page (default: {DEFAULT_PORT}; 0 picks a free one and prints it)",
    )


def _add_run_options(p: argparse.ArgumentParser) -> None:
    _add_web_options(p)
    p.add_argument(
        "--linger",
        type=float,
        default=10.0,
        help="with the web operator: seconds the page stays up after the last answer so it can "
        "show the result (default: 10)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary table")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gains-gym",
        description="Tune the gains of bipedal walking controllers from preferences.",
        epilog="Exit codes: 0 ok; 2 bad usage, unknown name or invalid option; 3 gains-gym "
        "error (store, gains, simulation); 4 a benchmark failed; 130 interrupted (the store "
        "keeps everything answered).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    tune = sub.add_parser(
        "tune",
        help="run a tuning experiment",
        description="Run a tuning experiment: each iteration the tuner asks a gain vector, one "
        "episode is simulated, the operator compares it with the previous one and labels it, "
        "and the tuner learns. Everything is stored in OUT/experiment.sqlite as it happens; "
        "at the end OUT gets summary.json, final_gains.json and plots/.",
    )
    tune.add_argument(
        "--robot",
        "--problem",
        default="amber",
        help="robot or problem to tune: amber, cassie, check-12, check-6 (and their shapes, "
        "e.g. check-12-multimodal), external (your own robot, with --space), gym:ID (any "
        "Gymnasium environment with a Box action space) (default: amber); `gains-gym list` "
        "shows all",
    )
    tune.add_argument(
        "--space",
        metavar="FILE",
        help="the gain space file (TOML) of --robot external: gains, grid, safe start, hard "
        "limits, largest change (stored with the experiment; resume uses the stored one)",
    )
    tune.add_argument(
        "--dry-run",
        action="store_true",
        help="--robot external: print each gain vector that would be sent; send nothing",
    )
    tune.add_argument("--tuner", default="ordinal", help="tuner name (default: ordinal)")
    tune.add_argument(
        "--operator",
        default="synthetic",
        help="who answers: synthetic (a simulated person with a hidden utility; default), web "
        "(you, on the operator's page) or terminal (you, at prompts on this terminal)",
    )
    tune.add_argument(
        "--persona",
        help="the synthetic operator as a persona of gains_gym.personas: expert, naive or "
        "default (its own utility over the robot's metrics and its own answer noise; "
        "--problem-option/--operator-option given as well override it)",
    )
    tune.add_argument("--iterations", type=int, default=50, help="episodes to run (default: 50)")
    tune.add_argument("--seed", type=int, default=0, help="seed of everything random (default: 0)")
    tune.add_argument(
        "--batch-size",
        type=int,
        default=1,
        help="actions asked at once and simulated together (default: 1)",
    )
    tune.add_argument(
        "--out",
        help="output folder for the store and results (default: runs/<robot>-<tuner>-seed<seed>); "
        "it must not hold an experiment already",
    )
    tune.add_argument(
        "--duration",
        type=float,
        help="simulated seconds per episode (the robot environment's `duration` option)",
    )
    for part in ("problem", "tuner", "operator"):
        tune.add_argument(
            f"--{part}-option",
            action="append",
            metavar="KEY=VALUE",
            help=f"an option of the {part} (repeatable; VALUE is parsed as JSON if it can be)",
        )
    tune.add_argument(
        "--video",
        choices=VIDEO_CHOICES,
        default="auto",
        help="episode videos (robots only): all (every episode, shown on the page), final (the "
        "final best guess), none; auto (default) is all for the web operator, else none",
    )
    tune.add_argument("--no-plots", action="store_true", help="write no plots at the end")
    _add_run_options(tune)
    tune.set_defaults(func=cmd_tune)

    resume = sub.add_parser(
        "resume",
        help="continue an interrupted experiment",
        description="Continue an interrupted experiment: its records are replayed into a fresh "
        "tuner (same seed, same asks) and it runs on to its configured iterations (or to "
        "--iterations), with the same operator (the page is served again for the web "
        "operator).",
    )
    resume.add_argument("path", help="experiment folder or its experiment.sqlite")
    resume.add_argument(
        "--iterations",
        type=int,
        metavar="N",
        help="run on to N iterations in all: more than configured continues an experiment "
        "that has finished (its records and answers kept; the store notes the extension)",
    )
    resume.add_argument(
        "--force",
        action="store_true",
        help="take the experiment over from the process that claimed it (one that is gone "
        "but still looks alive, e.g. on another machine); warns which process it was",
    )
    _add_run_options(resume)
    resume.set_defaults(func=cmd_resume)

    play = sub.add_parser(
        "play",
        help="run one gain vector: metrics and a video",
        description="Simulate one episode with one gain vector (the reference episode, seeded "
        "by --seed), print its metrics and write its video (robots only).",
    )
    play.add_argument(
        "--robot",
        "--problem",
        help="robot or problem (default: the experiment's when --gains is an experiment "
        "folder, else amber)",
    )
    play.add_argument(
        "--gains",
        help="a JSON object {gain: value}, a JSON file of one, or an experiment folder (its "
        "final_gains.json); default: the centre of the grid",
    )
    play.add_argument("--seed", type=int, default=0, help="seed of the episode (default: 0)")
    play.add_argument(
        "--duration", type=float, help="simulated seconds (the environment's `duration`)"
    )
    play.add_argument(
        "--problem-option",
        action="append",
        metavar="KEY=VALUE",
        help="an option of the problem (repeatable; VALUE is parsed as JSON if it can be)",
    )
    play.add_argument(
        "--out",
        help="video file (.mp4) or folder for play.mp4 (default: FOLDER/videos/play.mp4 when "
        "--gains is an experiment folder, else ./play.mp4)",
    )
    play.add_argument(
        "--plots", action="store_true", help="also write the episode's plots beside the video"
    )
    play.set_defaults(func=cmd_play)

    serve = sub.add_parser(
        "serve",
        help="the operator's web page for an experiment",
        description="Serve the operator's page for a stored experiment. An unfinished web-operator "
        "experiment that no process runs is resumed here (the page asks its questions); one run "
        "by another process is shown and answered through the store; a finished one is shown.",
    )
    serve.add_argument("path", help="experiment folder or its experiment.sqlite")
    serve.add_argument(
        "--no-resume", action="store_true", help="only serve the page; never resume the experiment"
    )
    serve.add_argument("--verbose", action="store_true", help="log every request")
    _add_run_options(serve)
    serve.set_defaults(func=cmd_serve)

    bench = sub.add_parser(
        "bench",
        help="run benchmarks by name",
        description="Run benchmark commands (benchmarks/NAME.py) one after the other; they print "
        "their figures and write JSON and plots. Without a name, list them. Arguments after "
        "`--` go to every benchmark.",
    )
    bench.add_argument("names", nargs="*", help="benchmarks to run (file names without .py)")
    bench.add_argument(
        "--list", action="store_true", help="list the benchmarks and what they measure"
    )
    bench.add_argument("--dir", help="benchmark folder (default: ./benchmarks, else the project's)")
    bench.set_defaults(func=cmd_bench)

    lst = sub.add_parser(
        "list",
        help="registered robots, tuners, operators and benchmarks",
        description="List the registered robots/problems, tuners, operators and the benchmarks.",
    )
    lst.set_defaults(func=cmd_list)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from gains_gym.video import configure_rendering

    configure_rendering()  # before anything imports MuJoCo
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    extra: list[str] = []
    if argv[:1] == ["bench"] and "--" in argv:
        cut = argv.index("--")
        argv, extra = argv[:cut], argv[cut + 1 :]
    args = parser.parse_args(argv)
    args.extra = extra
    try:
        return int(args.func(args))
    except (InvalidConfiguration, UnknownName) as exc:
        _say(f"gains-gym: {exc}")
        return EXIT_USAGE
    except (GainsGymError, TimeoutError) as exc:
        _say(f"gains-gym: {exc}")
        return EXIT_ERROR
    except KeyboardInterrupt:
        _say("\ngains-gym: interrupted.")
        return EXIT_INTERRUPTED
