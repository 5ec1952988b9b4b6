"""Real-time factor of a 10 s Cassie episode (one core), with the time split.

Real-time factor = simulated time / wall time (> 1: faster than real time). The split is
the trajectory's timings: dynamics (Pinocchio, outputs, QP assembly), qp (the solve),
simulation (MuJoCo steps); the rest is bookkeeping. Run::

    python benchmarks/cassie_episode.py [--duration 10] [--vx 0.5] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main() -> None:
    from benchmarks._cli import seconds

    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=seconds, default=10.0)
    parser.add_argument("--vx", type=float, default=0.0)
    parser.add_argument("--vy", type=float, default=0.0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    from robots.cassie.controller import PAPER_GAINS
    from robots.cassie.gait_library import GaitLibrary
    from robots.cassie.simulate import simulate

    lib = GaitLibrary.load()
    t0 = time.perf_counter()
    traj = simulate(PAPER_GAINS, duration=args.duration, command=(args.vx, args.vy), library=lib)
    wall = time.perf_counter() - t0
    res = {
        "simulated_s": traj.duration,
        "wall_s": wall,
        "real_time_factor": traj.duration / wall,
        "fell": bool(traj.fell),
        **{f"{k}_s": v for k, v in traj.timings.items()},
        "other_s": wall - sum(traj.timings.values()),
        **{f"{k}_us_per_tick": 1e6 * v / max(len(traj.t), 1) for k, v in traj.timings.items()},
    }
    for k, v in res.items():
        print(f"{k:>26}: {v:.3f}" if isinstance(v, float) else f"{k:>26}: {v}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
