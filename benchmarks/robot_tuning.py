"""The paper's robot experiments in simulation: a tuner against random search on a robot.

Each cell is one tuning experiment on a robot's gains environment with the synthetic
operator whose hidden utility is the environment's ``default_utility_weights`` over episode
metrics ("walks without falling, tracks well, no chatter"), 90%-correct answers. AMBER:
ordinal vs random, 50 iterations (the paper's AMBER experiment); Cassie: 100 iterations.
After the sweep, the final best guess of every cell is walked once more (the reference
episode) to report whether it walks. Prints the table (mean and standard error of the best
guess's true utility at the middle and last iteration, paired differences against random)
and, per cell, the final gains' steps, fall flag and speed; writes ``robot_tuning_<robot>.json``
and keeps finished cells in ``sweep_<robot>.sqlite`` in ``--out`` (an interrupted run
resumes). Run::

    python -m benchmarks.robot_tuning --robot amber [--seeds 3] [--iterations 50]
                                      [--workers 2] [--out results/robot_tuning]
                                      [--problem-option library=path/to/gait_library.npz]
                                      [--tuners ordinal/eubo random]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

ITERATIONS = {"amber": 50, "cassie": 100}


def main(argv: list[str] | None = None) -> int:
    from benchmarks._cli import count, seconds
    from benchmarks.learning_curves import TUNERS as VARIANTS  # label -> (tuner, options)
    from gains_gym.problems import make_problem
    from gains_gym.sweep import SweepSpec, Variant, format_report, run_sweep, sweep_report

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robot", default="amber", choices=sorted(ITERATIONS))
    parser.add_argument(
        "--tuners",
        nargs="+",
        default=["ordinal", "random"],
        help=f"registered tuner names, or {sorted(VARIANTS)} (tuners with options)",
    )
    parser.add_argument("--seeds", type=count, default=3)
    parser.add_argument("--iterations", type=count)
    parser.add_argument("--workers", type=count, default=2)
    parser.add_argument("--duration", type=seconds, help="episode length [s] (default: the env's)")
    parser.add_argument(
        "--problem-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="another option of the environment (repeatable; VALUE parsed as JSON if it can be)",
    )
    parser.add_argument("--out", default="results/robot_tuning")
    args = parser.parse_args(argv)

    iterations = args.iterations or ITERATIONS[args.robot]
    from gains_gym.cli import _parse_options

    problem_options = _parse_options(args.problem_option)
    if args.duration is not None:
        problem_options["duration"] = args.duration
    spec = SweepSpec(
        problems=[args.robot],
        tuners=[
            Variant(VARIANTS[t][0], t, VARIANTS[t][1]) if t in VARIANTS else t for t in args.tuners
        ],
        operators=[
            {"name": "synthetic", "label": "90%-correct", "options": {"flip_probability": 0.1}}
        ],
        seeds=list(range(args.seeds)),
        iterations=iterations,
        problem_options=problem_options,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    def progress(cell, result):
        print(
            f"  {cell.tuner:<12} seed {cell.seed}: best utility {result.best_utilities[-1]:+.3f}"
            f" ({result.wall_seconds:.0f} s)",
            flush=True,
        )

    results = run_sweep(
        spec, out / f"sweep_{args.robot}.sqlite", workers=args.workers, callback=progress
    )
    wall = time.perf_counter() - t0
    report = sweep_report(spec, results, at=[iterations // 2, iterations])
    print(format_report(report))

    finals = []
    for cell in spec.cells():
        problem = make_problem(args.robot, seed=cell.seed, **problem_options)
        evaluation = problem.evaluate(results[cell.key].final_best, iteration=None)
        problem.close()
        m = evaluation.metrics
        finals.append(
            {
                "tuner": cell.tuner,
                "seed": cell.seed,
                "gains": problem.space.as_dict(results[cell.key].final_best),
                "steps": m.get("steps"),
                "fell": m.get("fell"),
                "speed": m.get("speed"),
                "tracking_rms": m.get("tracking_rms"),
                "utility": results[cell.key].best_utilities[-1],
            }
        )
    print(f"\nfinal best guesses (reference episode), sweep wall time {wall:.0f} s")
    print(f"{'tuner':<16}{'seed':>5}{'utility':>10}{'steps':>7}{'fell':>6}{'speed':>8}  gains")
    for f in finals:
        gains = ", ".join(f"{v:.4g}" for v in f["gains"].values())
        print(
            f"{f['tuner']:<16}{f['seed']:>5}{f['utility']:>+10.3f}{f['steps']:>7.0f}"
            f"{f['fell']:>6.0f}{f['speed']:>8.3f}  [{gains}]"
        )
    (out / f"robot_tuning_{args.robot}.json").write_text(
        json.dumps(
            {
                "spec": spec.to_dict(),
                "wall_seconds": wall,
                "table": report["table"],
                "paired": report["paired"],
                "curves": report["curves"],
                "finals": finals,
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
