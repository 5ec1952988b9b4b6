"""Adaptive granularity against a fixed coarse grid and a fixed fine grid.

The ``ordinal`` tuner (the default) in three configurations, on AMBER's 6-gain grid made 4
times finer (``fine-6`` problems, :class:`gains_gym.problems.FineCheckFactory`: 13-17 levels
per gain, the optimum a fine grid action, most often between AMBER's levels):

* ``adaptive``: ``coarse_step=4, refine=True``: asks on AMBER's grid, and on a finer one
  where the posterior is confident the optimum lies (:mod:`tuners.gp.lattice`);
* ``coarse``: ``coarse_step=4``: AMBER's grid only (the paper's);
* ``fine``: the fine grid everywhere.

Two utilities: ``fine-6`` (the paper's distance check) and ``fine-6-narrow`` (a sharp peak
on a weak slope, :mod:`gains_gym.check_shapes`). The synthetic operator is "correct with
probability 0.9" (10 % of preferences and labels flipped), 50 iterations. Prints the
normalised regret of the best guess at iterations 15, 30 and 50 (mean ± standard error over
seeds), the fraction of seeds ending within 0.1 of the optimum, and paired differences
``adaptive - coarse`` and ``adaptive - fine`` of the final regret (negative: adaptive
better; wins/losses). Writes ``granularity.json`` and a plot per problem into ``--out``;
finished cells are kept in ``sweep_granularity.sqlite`` there. The rule's constants were
chosen on seeds 100-115 (``tuners.gp.lattice.CONFIDENCE``); report other seeds. Run::

    python -m benchmarks.granularity [--seeds 40] [--first-seed 0] [--iterations 50]
                                     [--workers 2] [--out results/granularity]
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

PROBLEMS = ("fine-6", "fine-6-narrow")
VARIANTS = {
    "adaptive": {"coarse_step": 4, "refine": True},
    "coarse": {"coarse_step": 4},
    "fine": {},
}
OPERATOR = {"flip_probability": 0.1}
NEAR = 0.1


def _spec(seeds, iterations: int):
    from gains_gym.sweep import SweepSpec, Variant

    return SweepSpec(
        problems=list(PROBLEMS),
        tuners=[Variant("ordinal", label, options) for label, options in VARIANTS.items()],
        operators=[Variant("synthetic", "90%-correct", OPERATOR)],
        seeds=list(seeds),
        iterations=iterations,
    )


def _summary(entries: dict, iterations: int) -> dict:
    import numpy as np

    from benchmarks.check_shapes import _at_checkpoints, _paired_stats

    curves = {label: np.array(e["per_seed"]) for label, e in entries.items()}
    at = sorted({max(1, (iterations * 3) // 10), (iterations * 3) // 5 or 1, iterations})
    out: dict = {"checkpoints": at, "tuners": {}, "paired_final": {}}
    for label, c in curves.items():
        out["tuners"][label] = {
            "regret_at": _at_checkpoints(c, at),
            "near_fraction": float(np.mean(c[:, -1] <= NEAR)),
            "median_ms_per_iteration": entries[label]["median_ms_per_iteration"],
        }
    for other in ("coarse", "fine"):
        out["paired_final"][other] = _paired_stats(curves["adaptive"][:, -1] - curves[other][:, -1])
    return out


def format_report(report: dict) -> str:
    lines = [
        "adaptive granularity, ordinal tuner, 90%-correct feedback: normalised regret of the "
        f"best guess (mean ± standard error over {len(report['seeds'])} seeds)"
    ]
    for problem, s in report["problems"].items():
        lines += [
            "",
            problem,
            "  grid      " + "".join(f"{'at ' + str(i):>16}" for i in s["checkpoints"]),
        ]
        lines[-1] += f"{'near (<= ' + str(NEAR) + ')':>14}{'ms/iter':>9}"
        for label, t in s["tuners"].items():
            row = "".join(f"{m:>9.3f} ± {se:.3f}" for m, se in t["regret_at"])
            near, ms = t["near_fraction"], t["median_ms_per_iteration"]
            lines.append(f"  {label:<10}{row}{near:>12.0%}{ms:>11.1f}")
        for other, p in s["paired_final"].items():
            lines.append(
                f"  adaptive - {other:<8} final {p['mean_difference']:>+8.3f} ± {p['se']:.3f}"
                f"   wins/losses {p['wins']}/{p['losses']}"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count, index
    from benchmarks.check_shapes import _curves, _plot, _run_cells

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=count, default=40)
    parser.add_argument("--first-seed", type=index, default=0)
    parser.add_argument("--iterations", type=count, default=50)
    parser.add_argument("--workers", type=count, default=1, choices=(1, 2))
    parser.add_argument("--out", default="results/granularity")
    args = parser.parse_args(argv)
    if args.seeds < 2 or args.iterations < 1:
        parser.error("--seeds must be >= 2 and --iterations >= 1")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    spec = _spec(seeds, args.iterations)
    results = _run_cells(spec, out / "sweep_granularity.sqlite", args.workers)
    curves = _curves(spec, results, {p: p for p in PROBLEMS})
    report: dict = {
        "seeds": list(seeds),
        "iterations": args.iterations,
        "variants": VARIANTS,
        "operator_options": OPERATOR,
        "problems": {p: _summary(curves[p], args.iterations) for p in PROBLEMS},
    }
    _plot(curves, out / "granularity.png", "fine-6 checks, 90%-correct")
    report["wall_seconds"] = time.perf_counter() - t0
    (out / "granularity.json").write_text(json.dumps(report, indent=1))
    print(format_report(report))
    print(f"\nwrote {out / 'granularity.json'}; {report['wall_seconds']:.0f} s")
    return report


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
