"""Walking and push recovery of the paper's learned gains against the box's all-low corner.

For ``--robot cassie`` or ``amber``, under the default hardware model (``--hardware``):

* **walks**: the learned gains walk ``--duration`` s episodes with ``--seeds`` episode
  seeds (IMU noise and bias on Cassie, the operator's launch on AMBER) on each command
  (Cassie: standing in place, 0.5 m/s forward, 0.2 m/s sideways and the default joystick
  schedule; AMBER: its gait): how many of them without a fall, and their outcome
  (``cassie_outcome`` / ``amber_outcome``);
* **pushes**: one push of each ``--impulses`` size [N s] (0.1 s long; 0: no push, the
  baseline) in each ``--directions`` direction [deg from forward] at a time drawn from the
  episode's seed in 2.5-3.5 s (a whole step, so that the push meets every phase of the
  gait) of a 6 s episode (Cassie walking in place, AMBER walking), ``--push-seeds`` seeds:
  the fraction survived (no fall within 2 s of the push, or at all for impulse 0) by the
  learned gains and by the all-low corner, per direction and over all directions, and
  paired (the same push on both, from the same seed): the pushes only the learned gains
  survived against those only the corner survived, and the mean paired difference of the
  survival with its standard error. ``--push-seeds`` defaults to 20 (80 pushes a size over
  four directions, a standard error of about 0.06 on the difference): 6 seeds gave
  +0.25 +- 0.11 at 20 N s on Cassie where 20 seeds give -0.09 +- 0.06.

Prints the tables and writes JSON (``--json``). Run::

    python -m benchmarks.robustness --robot cassie [--seeds 10] [--workers 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

CASSIE_COMMANDS = {
    "in place": (0.0, 0.0),
    "0.5 m/s forward": (0.5, 0.0),
    "0.2 m/s sideways": (0.0, 0.2),
    "default schedule": None,
}


def _env(robot: str, duration: float, hardware: str, command=None, pushes=None):
    if robot == "cassie":
        from gains_gym.envs.cassie import DEFAULT_COMMAND, CassieGainsEnv

        return CassieGainsEnv(
            duration=duration, hardware=hardware, pushes=pushes,
            command=DEFAULT_COMMAND if command is None else command,
        )  # fmt: skip
    from gains_gym.envs.amber import AmberGainsEnv

    return AmberGainsEnv(duration=duration, hardware=hardware, pushes=pushes)


def _gains(robot: str):
    if robot == "cassie":
        from gains_gym.envs.cassie import BAD_GAINS, PAPER_GAINS_IN_BOX

        return {"learned": PAPER_GAINS_IN_BOX, "all-low corner": BAD_GAINS}
    from gains_core.spaces import amber_space
    from gains_gym.envs.amber import PAPER_GAINS

    return {"learned": PAPER_GAINS, "all-low corner": amber_space().low}


def _outcome(robot: str, metrics: dict) -> str:
    if robot == "cassie":
        from gains_gym.envs.cassie import cassie_outcome

        return cassie_outcome(metrics)
    from gains_gym.envs.amber import amber_outcome

    return amber_outcome(metrics)


def _walk(args):
    robot, hardware, duration, command, seed = args
    import numpy as np

    env = _env(robot, duration, hardware, command)
    env.reset(seed=seed)
    *_, info = env.step(np.asarray(_gains(robot)["learned"]))
    m = info["metrics"]
    return {
        "fell": bool(m["fell"] or m["diverged"]),
        "outcome": _outcome(robot, m),
        "walked_time": m["walked_time"],
        "tracking": m.get("tuned_rms", m.get("tracking_rms")),
    }


def _push(args):
    robot, hardware, name, impulse, direction, seed = args
    import numpy as np

    plan = {"impulse": float(impulse), "window": [2.5, 3.5], "directions": [float(direction)]}
    command = (0.0, 0.0) if robot == "cassie" else None
    env = _env(robot, 6.0, hardware, command, plan if impulse > 0 else None)
    env.reset(seed=seed)
    *_, info = env.step(np.asarray(_gains(robot)[name]))
    m = info["metrics"]
    return {"survived": bool(m["push_survival"] == 1.0 and not m["fell"])}


def paired_survival(first: list[bool], second: list[bool]) -> dict:
    """Paired push outcomes (the same pushes, in the same order): how many only ``first``
    survived, how many only ``second``, and the mean difference of survival (1/0) with its
    standard error (``nan`` for fewer than two pushes)."""
    import numpy as np

    if len(first) != len(second):
        raise ValueError(f"paired outcomes need equal lengths, got {len(first)} and {len(second)}")
    d = np.asarray(first, dtype=float) - np.asarray(second, dtype=float)
    se = float(d.std(ddof=1) / np.sqrt(d.size)) if d.size > 1 else float("nan")
    return {
        "only_first": int(np.sum(d > 0)),
        "only_second": int(np.sum(d < 0)),
        "pushes": int(d.size),
        "mean_difference": float(d.mean()) if d.size else float("nan"),
        "se": se,
    }


def _map(fn, jobs, workers):
    from benchmarks._parallel import parallel_map

    preload = ("gains_gym.envs.cassie", "gains_gym.envs.amber")
    return parallel_map(fn, jobs, workers=workers, preload=preload)


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count, index, seconds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", choices=("cassie", "amber"), default="cassie")
    parser.add_argument("--hardware", default="lab")
    parser.add_argument("--seeds", type=count, default=10)
    parser.add_argument("--first-seed", type=index, default=100)
    parser.add_argument("--duration", type=seconds, default=10.0)
    parser.add_argument("--impulses", type=float, nargs="+", default=None)
    parser.add_argument("--directions", type=float, nargs="+", default=None)
    parser.add_argument("--push-seeds", type=index, default=20)
    parser.add_argument("--workers", type=count, default=2)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.push_seeds < 0 or args.duration <= 0 or args.workers < 1:
        parser.error("need seeds >= 1, push-seeds >= 0, duration > 0, workers >= 1")
    cassie = args.robot == "cassie"
    impulses = args.impulses or ([0.0, 10.0, 20.0, 30.0] if cassie else [0.0, 5.0, 10.0, 15.0])
    directions = args.directions or ([0.0, 90.0, 180.0, 270.0] if cassie else [0.0, 180.0])
    commands = CASSIE_COMMANDS if cassie else {"gait": None}
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    t0 = time.perf_counter()
    walk_jobs = [(args.robot, args.hardware, args.duration, c, s) for c in commands.values()
                 for s in seeds]  # fmt: skip
    walks = _map(_walk, walk_jobs, args.workers)
    push_seeds = list(range(args.first_seed, args.first_seed + args.push_seeds))
    names = list(_gains(args.robot))
    push_jobs = [(args.robot, args.hardware, n, i, dr, s) for n in names for i in impulses
                 for dr in directions for s in push_seeds]  # fmt: skip
    pushes = _map(_push, push_jobs, args.workers)
    wall = time.perf_counter() - t0

    walk_table = {}
    for k, name in enumerate(commands):
        rows = walks[k * len(seeds) : (k + 1) * len(seeds)]
        walk_table[name] = {
            "episodes": len(rows),
            "without_fall": sum(not r["fell"] for r in rows),
            "outcomes": {
                o: sum(r["outcome"] == o for r in rows) for o in {r["outcome"] for r in rows}
            },
        }
    push_table: dict = {n: {} for n in names}
    survived: dict = {n: {} for n in names}  # per impulse, over directions and seeds
    it = iter(pushes)
    for n in names:
        for i in impulses:
            for dr in directions:
                rows = [next(it) for _ in push_seeds]
                push_table[n].setdefault(f"{i:g}", {})[f"{dr:g}"] = (
                    sum(r["survived"] for r in rows) / len(rows) if rows else float("nan")
                )
                survived[n].setdefault(f"{i:g}", []).extend(r["survived"] for r in rows)
    paired = {
        f"{i:g}": paired_survival(survived[names[0]][f"{i:g}"], survived[names[1]][f"{i:g}"])
        for i in impulses
        if i > 0
    }
    overall = {
        n: {f"{i:g}": sum(push_table[n][f"{i:g}"].values()) / len(directions) for i in impulses}
        for n in names
    }
    largest = {
        n: {
            f"{dr:g}": max(
                [i for i in impulses if push_table[n][f"{i:g}"][f"{dr:g}"] == 1.0], default=0.0
            )
            for dr in directions
        }
        for n in names
    }
    print(f"{args.robot}, hardware {args.hardware}: {wall:.0f} s wall")
    print(f"learned gains, {args.duration:g} s episodes, seeds {seeds[0]}..{seeds[-1]}:")
    for name, row in walk_table.items():
        falls = f"{row['without_fall']}/{row['episodes']} without a fall"
        print(f"  {name:18s} {falls}, {row['outcomes']}")
    print(f"pushes at 2.5-3.5 s (0.1 s long), survived fraction over {args.push_seeds} seeds:")
    header = " ".join(f"{dr:>6g}deg" for dr in directions)
    for n in names:
        print(f"  {n}:  impulse [N s] {header}")
        for i in impulses:
            row = push_table[n][f"{i:g}"]
            print(f"  {'':16s}{i:8g} " + " ".join(f"{row[f'{dr:g}']:9.2f}" for dr in directions))
        print(f"  {'':16s}over all directions: " + ", ".join(
            f"{i} N s {v:.2f}" for i, v in overall[n].items()))  # fmt: skip
        print(f"  {'':16s}largest survived in every seed: {largest[n]}")
    print(f"  paired, the same pushes: {names[0]} - {names[1]}")
    for i, p in paired.items():
        print(
            f"  {'':16s}{i:>4s} N s: only {names[0]} survived {p['only_first']}, only "
            f"{names[1]} {p['only_second']} of {p['pushes']}; survival difference "
            f"{p['mean_difference']:+.2f} ± {p['se']:.2f}"
        )
    out = {"robot": args.robot, "hardware": args.hardware, "seeds": seeds, "walks": walk_table,
           "pushes": push_table, "push_survival_overall": overall, "paired": paired,
           "largest_survived": largest, "wall_s": wall}  # fmt: skip
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return out


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
