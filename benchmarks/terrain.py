"""Both robots on every arena: how the paper's learned gains cope with the ground.

For each robot and each terrain (``robots.arenas``: flat, a slope, rough ground, a step
and a curb, at the sizes below), one ``--duration`` s episode per ``--seeds`` seed under
the default hardware model, with the paper's learned gains (Cassie on its default joystick
schedule, which walks about 1.2 m forward; AMBER on its gait, about 5 m), and the metrics
that say how the walk coped: fell, walked time, tracking (AMBER ``tracking_rms``, Cassie
``tuned_rms``), ``slips``, ``slip_distance``, ``scuffs``, ``speed_kept``. The controllers
assume flat ground, as on the real robots. Prints a table and writes JSON (``--json``)::

    python -m benchmarks.terrain [--robots amber cassie] [--seeds 3] [--duration 10]
                                 [--workers 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

#: The terrains, by label: the ``terrain=`` option of both environments.
TERRAINS = {
    "flat": "flat",
    "slope +3 deg": {"kind": "slope", "angle": 3.0, "start": 0.8},
    "slope -3 deg": {"kind": "slope", "angle": -3.0, "start": 0.8},
    "rough 1 cm": {"kind": "rough", "amplitude": 0.01, "wavelength": 0.5},
    "rough 2 cm": {"kind": "rough", "amplitude": 0.02, "wavelength": 0.5},
    "step 3 cm": {"kind": "step", "height": 0.03, "start": 0.8},
    "curb 4 cm": {"kind": "step", "height": 0.04, "start": 0.8, "length": 0.3},
}
KEYS = ("fell", "walked_time", "tracking", "slips", "slip_distance", "scuffs", "speed_kept")


def _episode(job):
    robot, label, seed, duration = job
    import gymnasium as gym

    import gains_gym  # noqa: F401  (registers the environments)

    terrain = TERRAINS[label]
    if isinstance(terrain, dict) and terrain["kind"] == "rough":
        terrain = {**terrain, "seed": seed}  # each seed its own ground
    if robot == "cassie":
        from gains_gym.envs.cassie import PAPER_GAINS_IN_BOX as gains

        env = gym.make("gains_gym/CassieGains-v0", duration=duration, terrain=terrain)
        tracking = "tuned_rms"
    else:
        from gains_gym.envs.amber import PAPER_GAINS as gains

        env = gym.make("gains_gym/AmberGains-v0", duration=duration, terrain=terrain)
        tracking = "tracking_rms"
    env.reset(seed=seed)
    t0 = time.perf_counter()
    info = env.step(gains)[-1]
    m = info["metrics"]
    out = {k: float(m[k]) for k in KEYS if k != "tracking"}
    out["tracking"] = float(m[tracking])
    out["wall_s"] = time.perf_counter() - t0
    return out


def main(argv=None) -> dict:
    from benchmarks._cli import count, seconds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["amber", "cassie"])
    parser.add_argument("--seeds", type=count, default=3)
    parser.add_argument("--duration", type=seconds, default=10.0)
    parser.add_argument("--workers", type=count, default=1)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    from benchmarks._parallel import parallel_map

    jobs = [
        (robot, label, seed, args.duration)
        for robot in args.robots
        for label in TERRAINS
        for seed in range(args.seeds)
    ]
    results = parallel_map(
        _episode, jobs, workers=args.workers, preload=("numpy", "mujoco", "pinocchio")
    )
    table: dict = {}
    for (robot, label, _, _), r in zip(jobs, results, strict=True):
        table.setdefault(robot, {}).setdefault(label, []).append(r)
    summary: dict = {}
    for robot, rows in table.items():
        print(f"\n{robot}: {args.seeds} seeds x {args.duration:g} s, paper's learned gains")
        print(f"{'terrain':14s} {'fell':>5s} {'walked s':>9s} {'tracking':>9s} {'slips':>6s}"
              f" {'slip m':>7s} {'scuffs':>7s} {'speed kept':>11s}")  # fmt: skip
        summary[robot] = {}
        for label, runs in rows.items():
            mean = {k: sum(r[k] for r in runs) / len(runs) for k in (*KEYS, "wall_s")}
            mean["fell"] = sum(r["fell"] for r in runs)
            summary[robot][label] = {"mean": mean, "runs": runs}
            print(f"{label:14s} {int(mean['fell']):>2d}/{len(runs):<2d} {mean['walked_time']:9.2f}"
                  f" {mean['tracking']:9.4f} {mean['slips']:6.1f} {mean['slip_distance']:7.3f}"
                  f" {mean['scuffs']:7.1f} {mean['speed_kept']:11.2f}")  # fmt: skip
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"terrains": TERRAINS, "args": vars(args), "results": summary}, f, indent=1)
    return summary


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
