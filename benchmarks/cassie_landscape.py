"""The Cassie ID-CLF-QP+ gain landscape: fall / chatter / wander / walk over the paper's box.

The sample: ``--samples`` grid actions of the paper's 12-gain box (8 levels each,
``cassie_space()``) drawn uniformly with ``numpy.random.default_rng(--seed)``, ``--corners``
corners of the box (the all-low and all-high corners first, then corners drawn with the
same generator), and the paper's learned gains (clipped into the box: its a2 lies below
the box). Each runs one ``--duration`` s episode of ``gains_gym/CassieGainsEnv`` on the
default velocity schedule, with the hardware model (``--hardware``, default ``lab``) and
without it (``ideal``), and is classed by :func:`gains_gym.envs.cassie.cassie_outcome`:
``fall``, ``chatter`` (torque chatter above ``CHATTER_THRESHOLD`` or a motor at its bound
more than ``SATURATION_LIMIT`` of the time), ``wander`` (a person had to recenter it),
``walk``.

Prints the fractions per hardware model, the learned gains against the all-low and
all-high corners (tuned-output RMS, chatter), metric percentiles, and writes every record
as JSON (``--json``) and a plot (``--plot``). Run::

    python benchmarks/cassie_landscape.py [--samples 100] [--workers 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

#: Metrics summarized in the percentile table.
SUMMARY = (
    "tuned_rms",
    "torque_chatter",
    "saturation_fraction",
    "recenters",
    "base_drift",
    "velocity_error",
    "impact_velocity",
    "walked_time",
)


def sample_actions(samples: int, corners: int, seed: int):
    """``(values (n, 12), kinds (n,))``: corners, random grid actions, the learned gains."""
    import numpy as np

    from gains_core.spaces import cassie_space
    from gains_gym.envs.cassie import PAPER_GAINS_IN_BOX

    space = cassie_space()
    rng = np.random.default_rng(seed)
    levels = np.asarray(space.levels)
    chosen = [np.zeros(12, dtype=int), levels - 1]
    while len(chosen) < corners:
        bits = rng.integers(0, 2, 12)
        c = bits * (levels - 1)
        if not any(np.array_equal(c, x) for x in chosen):
            chosen.append(c)
    corner_index = np.array(chosen[:corners]).reshape(-1, 12)
    picks = rng.integers(0, levels, size=(samples, 12))
    index = np.vstack([corner_index, picks])
    values = np.vstack([space.index_to_value(index), PAPER_GAINS_IN_BOX[None]])
    kinds = (
        ["low corner", "high corner"][: len(corner_index)]
        + ["corner"] * max(len(corner_index) - 2, 0)
        + ["random"] * samples
        + ["learned"]
    )
    return values, kinds


def _episode(args):
    gains, duration, hardware = args
    import numpy as np

    from gains_gym.envs.cassie import CassieGainsEnv, cassie_outcome
    from gains_gym.utilities import MetricUtility

    env = CassieGainsEnv(duration=duration, hardware=hardware)
    env.reset(seed=0)
    t0 = time.perf_counter()
    _, reward, _, _, info = env.step(np.asarray(gains))
    m = info["metrics"]
    return {
        "gains": [float(g) for g in gains],
        "hardware": hardware,
        "metrics": m,
        "class": cassie_outcome(m),
        "reward": reward,
        "utility": MetricUtility(env.default_utility_weights)(gains, m),
        "wall_s": time.perf_counter() - t0,
    }


def summarize(records: list[dict], kinds: list[str]) -> dict:
    """Fractions, the learned gains against the corners, metric percentiles."""
    import numpy as np

    from gains_gym.envs.cassie import OUTCOMES

    sampled = [r for r, k in zip(records, kinds, strict=True) if k != "learned"]
    by_kind = {k: r for r, k in zip(records, kinds, strict=True) if k != "random"}
    fractions = {c: float(np.mean([r["class"] == c for r in sampled])) for c in OUTCOMES}
    failing = 1.0 - fractions["walk"]
    learned, low, high = by_kind["learned"], by_kind.get("low corner"), by_kind.get("high corner")

    def pick(r):
        return {
            "class": r["class"],
            "utility": r["utility"],
            **{k: r["metrics"][k] for k in ("tuned_rms", "torque_chatter", "saturation_fraction")},
        }

    out = {
        "actions": len(sampled),
        "fractions": fractions,
        "failure_fraction": failing,
        "learned": pick(learned),
        "low_corner": pick(low) if low else None,
        "high_corner": pick(high) if high else None,
        "percentiles": {
            name: {
                f"p{p}": float(np.percentile([r["metrics"][name] for r in sampled], p))
                for p in (0, 10, 25, 50, 75, 90, 100)
            }
            for name in SUMMARY
        },
    }
    if low:
        out["low_over_learned_tuned_rms"] = low["metrics"]["tuned_rms"] / max(
            learned["metrics"]["tuned_rms"], 1e-12
        )
    if high:
        out["learned_chatter_below_high"] = bool(
            learned["metrics"]["torque_chatter"] < high["metrics"]["torque_chatter"]
        )
    return out


def plot(summaries: dict, records: dict, path: str) -> None:
    """Outcome fractions per hardware model and tuned RMS against chatter."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gains_gym.envs.cassie import CHATTER_THRESHOLD, OUTCOMES

    colors = {"walk": "tab:green", "chatter": "tab:orange", "wander": "tab:purple",
              "fall": "tab:red"}  # fmt: skip
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    names = list(summaries)
    bottom = [0.0] * len(names)
    for c in OUTCOMES:
        vals = [summaries[n]["fractions"][c] for n in names]
        axes[0].bar(names, vals, bottom=bottom, color=colors[c], label=c)
        bottom = [b + v for b, v in zip(bottom, vals, strict=True)]
    axes[0].set_ylabel("fraction of sampled actions")
    axes[0].set_title("outcomes over the paper's box")
    axes[0].legend(loc="upper right")
    for n, marker in zip(names, ("o", "x", "s"), strict=False):
        recs = records[n]
        for c in OUTCOMES:
            pts = [r for r in recs if r["class"] == c]
            axes[1].scatter(
                [r["metrics"]["torque_chatter"] for r in pts],
                [r["metrics"]["tuned_rms"] * 1e3 for r in pts],
                c=colors[c], marker=marker, s=18, label=f"{n}: {c}" if pts else None,
            )  # fmt: skip
    axes[1].axvline(CHATTER_THRESHOLD, color="k", lw=0.8, ls="--", label="chatter threshold")
    axes[1].set_xlabel("torque chatter [N m]")
    axes[1].set_ylabel("tuned-output RMS [mrad or mm]")
    axes[1].set_title("tracking against chatter")
    axes[1].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count, index, seconds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=index, default=100)
    parser.add_argument("--corners", type=index, default=16)
    parser.add_argument("--seed", type=index, default=0)
    parser.add_argument("--duration", type=seconds, default=10.0)
    parser.add_argument("--hardware", nargs="+", default=["lab", "ideal"])
    parser.add_argument("--workers", type=count, default=1)
    parser.add_argument("--json", default=None)
    parser.add_argument("--plot", default=None)
    args = parser.parse_args(argv)
    if args.samples < 0 or args.corners < 2 or args.duration <= 0 or args.workers < 1:
        parser.error("need samples >= 0, corners >= 2, duration > 0, workers >= 1")
    from robots.cassie.hardware import PRESETS

    for h in args.hardware:
        if h not in PRESETS:
            parser.error(f"unknown hardware preset {h!r}; choose from {sorted(PRESETS)}")

    values, kinds = sample_actions(args.samples, args.corners, args.seed)
    jobs = [(g, args.duration, h) for h in args.hardware for g in values]
    t0 = time.perf_counter()
    if args.workers > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(args.workers) as pool:
            flat = pool.map(_episode, jobs, chunksize=2)
    else:
        flat = [_episode(j) for j in jobs]
    wall = time.perf_counter() - t0
    records = {
        h: flat[i * len(values) : (i + 1) * len(values)] for i, h in enumerate(args.hardware)
    }
    for recs in records.values():
        for r, kind in zip(recs, kinds, strict=True):
            r["kind"] = kind
    summaries = {h: summarize(records[h], kinds) for h in args.hardware}
    print(
        f"{len(values) - 1} sampled actions ({args.corners} corners) + the learned gains, "
        f"{args.duration:g} s each, hardware {args.hardware}, {wall:.0f} s wall"
    )
    for h, s in summaries.items():
        print(f"[{h}] fractions:", {k: round(v, 3) for k, v in s["fractions"].items()},
              f"failing {s['failure_fraction']:.3f}")  # fmt: skip
        for name in ("learned", "low_corner", "high_corner"):
            r = s[name]
            if r:
                print(
                    f"    {name:12s} {r['class']:8s} tuned RMS {r['tuned_rms'] * 1e3:.2f} "
                    f"chatter {r['torque_chatter']:.2f} N m saturation "
                    f"{r['saturation_fraction']:.3f} utility {r['utility']:.3f}"
                )
        if "low_over_learned_tuned_rms" in s:
            print(f"    low corner / learned tuned RMS: {s['low_over_learned_tuned_rms']:.2f}")
        print(f"    {'metric':>20} " + " ".join(f"{p:>8}" for p in ("p0", "p10", "p25", "p50",
              "p75", "p90", "p100")))  # fmt: skip
        for name, row in s["percentiles"].items():
            print(f"    {name:>20} " + " ".join(f"{row[p]:8.4g}" for p in row))
    result = {"summaries": summaries, "wall_s": wall, "args": vars(args)}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({**result, "records": records}, fh, indent=1)
    if args.plot:
        plot(summaries, records, args.plot)
    return result


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
