"""The AMBER CLF-QP+ gain landscape over a documented sample of the paper's 6-D grid.

The paper's grid has 4 * 4 * 5 * 5 * 4 * 5 = 8000 actions (``amber_space()``). The sample:
the 64 corners of the box, ``--samples`` further grid actions drawn uniformly without
replacement with ``numpy.random.default_rng(--seed)``, and the paper's learned gains
(off the grid: epsilon 0.125). Each runs one ``--duration`` s episode of
``gains_gym/AmberGains-v0`` (realistic hardware, default initial state) and is classed:

* ``fall``: the robot fell or the simulation diverged;
* ``chatter``: it walked, but the torque's second difference has an RMS above
  ``--chatter`` N m (default 10, about twice the learned gains') or a torque sat at its
  limit more than 10% of the time;
* ``walk``: otherwise.

Prints the fractions, the distribution of every metric (percentiles), the learned gains
against the corners, and writes every record as JSON (``--json``). Run::

    python benchmarks/amber_landscape.py [--samples 200] [--workers 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

SATURATION_LIMIT = 0.1


def sample_actions(samples: int, seed: int):
    """``(values (n, 6), kinds (n,))``: corners, random grid actions, the learned gains."""
    import itertools

    import numpy as np

    from gains_gym.envs.amber import PAPER_GAINS
    from gains_gym.spaces import amber_space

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
    if m["fell"] or m["diverged"]:
        return "fall"
    if m["torque_chatter"] > chatter or m["saturation_fraction"] > SATURATION_LIMIT:
        return "chatter"
    return "walk"


def _episode(args):
    gains, duration = args
    import numpy as np

    from gains_gym.envs.amber import AmberGainsEnv
    from gains_gym.utilities import MetricUtility

    env = AmberGainsEnv(duration=duration)
    env.reset(seed=0)
    t0 = time.perf_counter()
    _, reward, _, _, info = env.step(np.asarray(gains))
    m = info["metrics"]
    return {
        "gains": [float(g) for g in gains],
        "metrics": m,
        "reward": reward,
        "utility": MetricUtility(env.default_utility_weights)(gains, m),
        "wall_s": time.perf_counter() - t0,
    }


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--chatter", type=float, default=10.0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)

    import numpy as np

    values, kinds = sample_actions(args.samples, args.seed)
    jobs = [(g, args.duration) for g in values]
    t0 = time.perf_counter()
    if args.workers > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(args.workers) as pool:
            records = pool.map(_episode, jobs, chunksize=4)
    else:
        records = [_episode(j) for j in jobs]
    wall = time.perf_counter() - t0
    for r, kind in zip(records, kinds, strict=True):
        r["kind"] = kind
        r["class"] = classify(r["metrics"], args.chatter)

    grid = [r for r in records if r["kind"] != "learned"]
    learned = next(r for r in records if r["kind"] == "learned")
    fractions = {
        c: float(np.mean([r["class"] == c for r in grid])) for c in ("fall", "chatter", "walk")
    }
    names = sorted(grid[0]["metrics"])
    dist = {}
    for name in names:
        x = np.array([r["metrics"][name] for r in grid])
        dist[name] = {f"p{p}": float(np.percentile(x, p)) for p in (0, 10, 25, 50, 75, 90, 100)}
    corners = [r for r in grid if r["kind"] == "corner"]
    worst = min(corners, key=lambda r: r["utility"])
    best = max(grid, key=lambda r: r["utility"])
    rank = 1 + sum(r["utility"] > learned["utility"] for r in grid)
    summary = {
        "actions": len(grid),
        "duration_s": args.duration,
        "seed": args.seed,
        "chatter_threshold": args.chatter,
        "fractions": fractions,
        "corner_fractions": {
            c: float(np.mean([r["class"] == c for r in corners])) for c in fractions
        },
        "learned": {k: learned[k] for k in ("gains", "class", "utility", "reward")}
        | {"metrics": learned["metrics"], "utility_rank": rank},
        "worst_corner": {k: worst[k] for k in ("gains", "class", "utility", "reward")},
        "best_sampled": {k: best[k] for k in ("gains", "class", "utility", "reward")},
        "corners_worse_than_learned": int(sum(r["utility"] < learned["utility"] for r in corners)),
        "metric_percentiles": dist,
        "wall_s": wall,
    }
    print(
        f"{len(grid)} grid actions ({len(corners)} corners), {args.duration:g} s each, "
        f"{wall:.0f} s wall"
    )
    print("fractions:", {k: round(v, 3) for k, v in fractions.items()})
    print("corners:  ", {k: round(v, 3) for k, v in summary["corner_fractions"].items()})
    lm = learned["metrics"]
    print(
        f"learned {learned['gains']}: {learned['class']}, utility {learned['utility']:.3f} "
        f"(rank {rank} of {len(grid) + 1}), steps {lm['steps']:.0f}, "
        f"tracking {lm['tracking_rms']:.4f} rad, chatter {lm['torque_chatter']:.2f} N m"
    )
    print(f"worst corner {worst['gains']}: {worst['class']}, utility {worst['utility']:.3f}")
    print(f"best sampled {best['gains']}: {best['class']}, utility {best['utility']:.3f}")
    print(f"corners worse than the learned gains: {summary['corners_worse_than_learned']}/64")
    print(
        f"{'metric':>22} "
        + " ".join(f"{p:>9}" for p in ("p0", "p10", "p25", "p50", "p75", "p90", "p100"))
    )
    for name in names:
        row = dist[name]
        print(f"{name:>22} " + " ".join(f"{row[p]:9.4g}" for p in row))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"summary": summary, "records": records}, fh, indent=1)
    return summary


if __name__ == "__main__":
    main()
