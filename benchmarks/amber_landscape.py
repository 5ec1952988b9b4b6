"""The AMBER CLF-QP+ gain landscape over a documented sample of the paper's 6-D grid.

The paper's grid has 4 * 4 * 5 * 5 * 4 * 5 = 8000 actions (``amber_space()``). The sample:
the 64 corners of the box, ``--samples`` further grid actions drawn uniformly without
replacement with ``numpy.random.default_rng(--seed)``, and the paper's learned gains
(off the grid: epsilon 0.125). Each runs one ``--duration`` s episode of
``gains_gym/AmberGains-v0`` under each hardware preset of ``--hardware`` (default
``lab ideal``; the episode seed is the action's index, which draws the operator's launch)
and is classed by :func:`gains_gym.envs.amber.amber_outcome`:

* ``fall`` / ``trip``: the robot fell or the simulation diverged (a trip: within a step
  of a swing-foot scuff);
* ``stall``: it stopped stepping;
* ``chatter``: it walked, but the torque's second difference has an RMS above
  ``--chatter`` N m (default ``CHATTER_THRESHOLD``, 10: about twice the learned gains') or
  a torque sat at its limit more than ``SATURATION_LIMIT`` (10 %) of the time;
* ``walk``: otherwise (walking unassisted).

Prints the fractions per preset, the distribution of every metric (percentiles), the
learned gains against the corners and over ``--learned-starts`` seeded starts, and writes
every record as JSON (``--json``). Run::

    python benchmarks/amber_landscape.py [--samples 200] [--workers 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def sample_actions(samples: int, seed: int):
    """``(values (n, 6), kinds (n,))``: corners, random grid actions, the learned gains."""
    import itertools

    import numpy as np

    from gains_core.spaces import amber_space
    from gains_gym.envs.amber import PAPER_GAINS

    space = amber_space()
    levels = space.levels
    corners = np.array(list(itertools.product(*[(0, d - 1) for d in levels])))
    corner_flat = set(space.ravel(corners).tolist())
    rng = np.random.default_rng(seed)
    pool = np.array([i for i in range(space.size) if i not in corner_flat])
    picks = rng.choice(pool, size=min(samples, pool.size), replace=False)
    index = np.vstack([corners, space.unravel(picks)])
    values = np.vstack([space.index_to_value(index), PAPER_GAINS[None]])
    kinds = ["corner"] * len(corners) + ["random"] * len(picks) + ["learned"]
    return values, kinds


def classify(m: dict, chatter: float) -> str:
    from gains_gym.envs.amber import amber_outcome

    return amber_outcome(m, chatter_threshold=chatter)


def _episode(args):
    gains, duration, hardware, seed = args
    import numpy as np

    from gains_gym.envs.amber import AmberGainsEnv
    from gains_gym.utilities import MetricUtility

    env = AmberGainsEnv(duration=duration, hardware=hardware)
    env.reset(seed=int(seed))
    t0 = time.perf_counter()
    _, reward, _, _, info = env.step(np.asarray(gains))
    m = info["metrics"]
    return {
        "gains": [float(g) for g in gains],
        "hardware": hardware,
        "seed": int(seed),
        "metrics": m,
        "reward": reward,
        "utility": MetricUtility(env.default_utility_weights)(gains, m),
        "wall_s": time.perf_counter() - t0,
    }


def summarize(records: list[dict], chatter: float) -> dict:
    """Fractions of the sampled grid actions, corners, the learned gains' starts, metrics."""
    import numpy as np

    from gains_gym.envs.amber import OUTCOMES

    grid = [r for r in records if r["kind"] in ("corner", "random")]
    random = [r for r in records if r["kind"] == "random"]
    corners = [r for r in grid if r["kind"] == "corner"]
    starts = [r for r in records if r["kind"] == "learned"]
    learned = starts[0]

    def frac(rs):
        return {c: float(np.mean([r["class"] == c for r in rs])) if rs else 0.0 for c in OUTCOMES}

    names = sorted(grid[0]["metrics"])
    dist = {}
    for name in names:
        x = np.array([r["metrics"][name] for r in grid])
        dist[name] = {f"p{p}": float(np.percentile(x, p)) for p in (0, 10, 25, 50, 75, 90, 100)}
    worst = min(corners, key=lambda r: r["utility"])
    best = max(grid, key=lambda r: r["utility"])
    rank = 1 + sum(r["utility"] > learned["utility"] for r in grid)
    return {
        "actions": len(grid),
        "chatter_threshold": chatter,
        "fractions": frac(grid),
        "random_fractions": frac(random),
        "corner_fractions": frac(corners),
        "learned": {k: learned[k] for k in ("gains", "class", "utility", "reward")}
        | {"metrics": learned["metrics"], "utility_rank": rank},
        "learned_starts": {
            "starts": len(starts),
            "walks": int(sum(r["class"] == "walk" for r in starts)),
            "outcomes": {c: int(sum(r["class"] == c for r in starts)) for c in OUTCOMES},
            "tracking_rms": [r["metrics"]["tracking_rms"] for r in starts],
            "torque_chatter": [r["metrics"]["torque_chatter"] for r in starts],
            "step_time": [
                r["metrics"]["walked_time"] / max(r["metrics"]["steps"], 1) for r in starts
            ],
        },
        "worst_corner": {k: worst[k] for k in ("gains", "class", "utility", "reward")},
        "best_sampled": {k: best[k] for k in ("gains", "class", "utility", "reward")},
        "corners_worse_than_learned": int(sum(r["utility"] < learned["utility"] for r in corners)),
        "metric_percentiles": dist,
    }


def report(summary: dict, hardware: str) -> None:
    def pct(d):
        return {k: round(v, 3) for k, v in d.items()}

    print(f"[{hardware}] {summary['actions']} grid actions")
    print("  fractions:       ", pct(summary["fractions"]))
    print("  random actions:  ", pct(summary["random_fractions"]))
    print("  corners:         ", pct(summary["corner_fractions"]))
    ls = summary["learned_starts"]
    lm = summary["learned"]["metrics"]
    print(
        f"  learned gains: {summary['learned']['class']} on the first start, walks on "
        f"{ls['walks']}/{ls['starts']} seeded starts {ls['outcomes']}; tracking "
        f"{lm['tracking_rms']:.4f} rad, chatter {lm['torque_chatter']:.2f} N m, utility "
        f"{summary['learned']['utility']:.3f} (rank {summary['learned']['utility_rank']})"
    )
    print(
        f"  worst corner {summary['worst_corner']['gains']}: {summary['worst_corner']['class']};"
        f" best sampled {summary['best_sampled']['gains']}: {summary['best_sampled']['class']}"
    )
    print(f"  corners worse than the learned gains: {summary['corners_worse_than_learned']}/64")
    print(
        f"  {'metric':>22} "
        + " ".join(f"{p:>9}" for p in ("p0", "p10", "p25", "p50", "p75", "p90", "p100"))
    )
    for name, row in summary["metric_percentiles"].items():
        print(f"  {name:>22} " + " ".join(f"{row[p]:9.4g}" for p in row))


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count, index, seconds
    from gains_gym.envs.amber import CHATTER_THRESHOLD
    from robots.amber.hardware import PRESETS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=index, default=200)
    parser.add_argument("--seed", type=index, default=0)
    parser.add_argument("--duration", type=seconds, default=10.0)
    parser.add_argument("--chatter", type=float, default=CHATTER_THRESHOLD)
    parser.add_argument("--hardware", nargs="+", default=["lab", "ideal"], choices=sorted(PRESETS))
    parser.add_argument("--learned-starts", type=count, default=10)
    parser.add_argument("--workers", type=count, default=1)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if args.samples < 0 or args.duration <= 0 or args.workers < 1 or args.learned_starts < 1:
        parser.error("need samples >= 0, duration > 0, workers >= 1, learned-starts >= 1")

    import numpy as np

    values, kinds = sample_actions(args.samples, args.seed)
    # the learned gains from --learned-starts seeded starts (seeds 1000, 1001, ...)
    extra = args.learned_starts - 1
    values = np.vstack([values, np.repeat(values[-1:], extra, axis=0)])
    kinds = kinds + ["learned"] * extra
    seeds = list(range(len(kinds) - args.learned_starts)) + [
        1000 + i for i in range(args.learned_starts)
    ]
    jobs = [
        (g, args.duration, h, s) for h in args.hardware for g, s in zip(values, seeds, strict=True)
    ]
    t0 = time.perf_counter()
    if args.workers > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(args.workers) as pool:
            flat = pool.map(_episode, jobs, chunksize=4)
    else:
        flat = [_episode(j) for j in jobs]
    wall = time.perf_counter() - t0
    out: dict = {"duration_s": args.duration, "seed": args.seed, "wall_s": wall, "presets": {}}
    all_records = {}
    for i, h in enumerate(args.hardware):
        records = flat[i * len(values) : (i + 1) * len(values)]
        for r, kind in zip(records, kinds, strict=True):
            r["kind"] = kind
            r["class"] = classify(r["metrics"], args.chatter)
        out["presets"][h] = summarize(records, args.chatter)
        all_records[h] = records
    print(
        f"{args.samples} random + 64 corner grid actions and the learned gains "
        f"({args.learned_starts} starts), {args.duration:g} s each, presets "
        f"{args.hardware}: {wall:.0f} s wall"
    )
    for h in args.hardware:
        report(out["presets"][h], h)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({**out, "records": all_records}, fh, indent=1)
    return out


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
