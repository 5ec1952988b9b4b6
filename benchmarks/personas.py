"""Tuners across synthetic people of different skill: the expert and the naïve user.

The paper ran Cassie with a domain expert and with a naïve user. This runs the paper's
AMBER experiment (``amber`` problem, ``lab`` hardware, 10 s episodes, 50 iterations) with
each persona of :mod:`gains_gym.personas` as the operator (its own hidden utility over the
episode's metrics and its own answer noise), for the tuners ``ordinal`` (the default),
``hybrid`` (answers and the episode's score), ``preference`` (preferences only) and
``random``, on the same seeds for every persona and tuner (paired).

Prints one table: per persona and tuner, the best guess's utility under that persona at
iteration 25 and 50 (mean ± standard error over seeds), its rank within the persona, the
fraction of runs whose final best guess walks (its reference episode classed by
:func:`gains_gym.envs.amber.amber_outcome`), and paired differences against ``random``;
then, per seed, the final utility of every tuner. Utilities of different personas are on
different scales: ranks compare within a persona. Writes ``personas.json`` into ``--out``;
runs are kept in ``cells/`` there (an interrupted run resumes). Run::

    python -m benchmarks.personas [--personas expert naive] [--seeds 6] [--first-seed 0]
                                  [--tuners ordinal hybrid preference random]
                                  [--iterations 50] [--duration 10] [--workers 2]
                                  [--out results/personas]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

TUNERS = ("ordinal", "hybrid", "preference", "random")
HARDWARE = "lab"


def _spec(persona: str, tuners, seeds, iterations: int, duration: float):
    from gains_gym.personas import persona_options
    from gains_gym.sweep import SweepSpec, Variant

    problem_options, operator_options = persona_options(persona, "amber")
    return SweepSpec(
        problems=["amber"],
        tuners=[Variant(t, t, {}) for t in tuners],
        operators=[Variant("synthetic", persona, operator_options)],
        seeds=list(seeds),
        iterations=iterations,
        problem_options={"duration": duration, "hardware": HARDWARE, **problem_options},
    )


def _persona_summary(runs: dict, iterations: int) -> dict:
    """Per tuner: utility at the middle and the end, rank, final walking, paired vs random."""
    import numpy as np

    mid = max(1, iterations // 2)
    final = {
        t: np.array([r["iterations"][-1]["best_utility"] for r in rs]) for t, rs in runs.items()
    }
    middle = {
        t: np.array([r["iterations"][mid - 1]["best_utility"] for r in rs])
        for t, rs in runs.items()
    }
    order = sorted(final, key=lambda t: -final[t].mean())
    out: dict = {"tuners": {}, "checkpoints": [mid, iterations]}
    for t, rs in runs.items():
        k = len(rs)
        out["tuners"][t] = {
            "seeds": [r["seed"] for r in rs],
            "utility_at": [
                [float(a.mean()), float(a.std(ddof=1) / k**0.5)] for a in (middle[t], final[t])
            ],
            "final_per_seed": final[t].tolist(),
            "rank": order.index(t) + 1,
            "final_walks": int(sum(r["iterations"][-1].get("best_outcome") == "walk" for r in rs)),
        }
        if "random" in final and t != "random":
            out["tuners"][t]["minus_random"] = minus_random(final[t], final["random"])
    return out


def minus_random(tuner, random) -> dict:
    """Paired ``tuner - random`` of final utilities by seed (higher is better): mean,
    standard error, wins (the tuner higher), losses and ties
    (:func:`benchmarks.check_shapes._paired_stats` of ``random - tuner``, whose wins are
    the seeds where that is negative)."""
    import numpy as np

    from benchmarks.check_shapes import _paired_stats

    stats = _paired_stats(np.asarray(random, dtype=float) - np.asarray(tuner, dtype=float))
    stats["mean_difference"] = -stats["mean_difference"]
    return stats


def format_report(report: dict) -> str:
    n = report["iterations"]
    lines = [
        f"personas on AMBER ({HARDWARE}, {report['duration']:g} s, {n} iterations, "
        f"seeds {report['seeds'][0]}-{report['seeds'][-1]}): the best guess's utility under "
        "the persona (mean ± standard error), rank within the persona, final best guesses "
        "that walk, and tuner - random (positive: better; wins/losses)"
    ]
    for persona, s in report["personas"].items():
        mid, end = s["checkpoints"]
        lines += [
            "",
            f"{persona}: {report['operator_options'][persona]}",
            f"  {'tuner':<12}{'at ' + str(mid):>17}{'at ' + str(end):>17}{'rank':>6}"
            f"{'walks':>8}   tuner - random",
        ]
        for t, e in sorted(s["tuners"].items(), key=lambda kv: kv[1]["rank"]):
            row = "".join(f"{m:>10.3f} ± {se:.3f}" for m, se in e["utility_at"])
            k = len(e["seeds"])
            diff = e.get("minus_random")
            extra = (
                f"{diff['mean_difference']:+.3f} ± {diff['se']:.3f} "
                f"({diff['wins']}/{diff['losses']})"
                if diff
                else ""
            )
            lines.append(f"  {t:<12}{row}{e['rank']:>6}{e['final_walks']:>5}/{k:<3}  {extra}")
        lines.append(
            "  final utility per seed: "
            + ", ".join(
                f"{t} [{' '.join(f'{v:.2f}' for v in e['final_per_seed'])}]"
                for t, e in s["tuners"].items()
            )
        )
    lines.append(
        "\nrank of each tuner per persona: "
        + "; ".join(
            f"{t}: " + "/".join(str(s["tuners"][t]["rank"]) for s in report["personas"].values())
            for t in report["tuners"]
        )
        + f"  ({' / '.join(report['personas'])})"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count, index, seconds
    from benchmarks.amber_experiment import _run_cells
    from gains_gym.personas import PERSONAS, persona_options

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--personas", nargs="+", default=["expert", "naive"], choices=sorted(PERSONAS)
    )
    parser.add_argument("--tuners", nargs="+", default=list(TUNERS))
    parser.add_argument("--seeds", type=count, default=6)
    parser.add_argument("--first-seed", type=index, default=0)
    parser.add_argument("--iterations", type=count, default=50)
    parser.add_argument("--duration", type=seconds, default=10.0, help="episode length [s]")
    parser.add_argument("--workers", type=count, default=2, choices=(1, 2))
    parser.add_argument("--out", default="results/personas")
    args = parser.parse_args(argv)
    if args.seeds < 2 or args.iterations < 1 or not args.duration > 0:
        parser.error("--seeds must be >= 2, --iterations >= 1 and --duration > 0")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    t0 = time.perf_counter()
    report: dict = {
        "seeds": seeds,
        "iterations": args.iterations,
        "duration": args.duration,
        "tuners": list(args.tuners),
        "operator_options": {p: persona_options(p, "amber")[1] for p in args.personas},
        "utility_weights": {p: persona_options(p, "amber")[0] for p in args.personas},
        "personas": {},
    }
    run_args = argparse.Namespace(preset=HARDWARE, fresh=False, workers=args.workers)
    for persona in args.personas:
        spec = _spec(persona, args.tuners, seeds, args.iterations, args.duration)
        runs = _run_cells(spec, run_args, out)
        report["personas"][persona] = _persona_summary(runs, args.iterations)
    report["wall_seconds"] = time.perf_counter() - t0
    (out / "personas.json").write_text(json.dumps(report, indent=1))
    print(format_report(report))
    print(f"\nwrote {out / 'personas.json'}; {report['wall_seconds']:.0f} s")
    return report


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
