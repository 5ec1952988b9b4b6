"""Sweep scaling: the same sweep on 1 and 2 local workers and on Ray, and SB3 against random.

The sweep is 4 tuners (preference, ordinal, random, sb3 = PPO on the metric score) x 10
seeds on the paper's 12-gain check (``check-12``, 90%-correct operator, 100 iterations).
It runs three times -- one local process, two local worker processes, a local Ray instance
with two CPUs -- checks that all three give identical numbers, and prints the wall times
and the 2-worker / 1-worker ratio (the goal is at most 0.6), then the report table (mean and
standard error of the best guess's true utility at iterations 50 and 100, paired
differences against random). Writes ``sweep_scaling.json`` into ``--out``. Run::

    python -m benchmarks.sweep_scaling [--seeds 10] [--iterations 100] [--out results/sweep]

Measure on an otherwise idle machine: the ratio is meaningless when other work shares the
two cores.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

TUNERS = [
    {"name": "preference"},
    {"name": "ordinal"},
    {"name": "random"},
    {"name": "sb3", "label": "sb3-ppo", "options": {"algorithm": "PPO", "reward": "metric"}},
]


def main(argv: list[str] | None = None) -> int:
    from benchmarks._cli import count
    from gains_gym.sweep import SweepSpec, format_report, run_sweep, sweep_report

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=count, default=10)
    parser.add_argument("--iterations", type=count, default=100)
    parser.add_argument("--out", default="results/sweep")
    parser.add_argument("--skip-ray", action="store_true", help="only the local backends")
    args = parser.parse_args(argv)

    spec = SweepSpec(
        problems=["check-12"],
        tuners=TUNERS,
        operators=[
            {"name": "synthetic", "label": "90%-correct", "options": {"flip_probability": 0.1}}
        ],
        seeds=list(range(args.seeds)),
        iterations=args.iterations,
    )
    runs = {"local x1": dict(workers=1), "local x2": dict(workers=2)}
    if not args.skip_ray:
        runs["ray x2"] = dict(workers=2, backend="ray")
    walls, results = {}, {}
    for label, kwargs in runs.items():
        t0 = time.perf_counter()
        results[label] = run_sweep(spec, **kwargs)
        walls[label] = time.perf_counter() - t0
        print(f"{label:<10} {len(results[label])} cells in {walls[label]:7.1f} s", flush=True)
    reference = results["local x1"]
    identical = {
        label: all(res[k].best_utilities == reference[k].best_utilities for k in reference)
        for label, res in results.items()
    }
    ratio = walls["local x2"] / walls["local x1"]
    print(f"\n2-worker / 1-worker wall time: {ratio:.2f} (goal <= 0.60)")
    if "ray x2" in walls:
        print(f"Ray 2-worker / 1-worker wall time: {walls['ray x2'] / walls['local x1']:.2f}")
    print("identical numbers: " + ", ".join(f"{k}: {v}" for k, v in identical.items()))
    report = sweep_report(spec, reference, at=[args.iterations // 2, args.iterations])
    print()
    print(format_report(report))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep_scaling.json").write_text(
        json.dumps(
            {
                "spec": spec.to_dict(),
                "wall_seconds": walls,
                "ratio_2_over_1": ratio,
                "identical": identical,
                "table": report["table"],
                "paired": report["paired"],
            },
            indent=2,
        )
    )
    return 0 if all(identical.values()) else 1


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
