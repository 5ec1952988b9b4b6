"""Comparison protocols: each new action compared with the previous one (the paper's) or
with the tuner's best guess (the incumbent).

The default ``ordinal`` tuner, ``compare_with="previous"`` against ``compare_with="best"``
(its EUBO's reference follows), on the paper's checks ``check-6`` (AMBER's grid, 50
iterations) and ``check-12`` (12 gains, d = 8, 100 iterations), with the synthetic operator
"correct with probability 0.9" (10 % of preferences and labels flipped). Each iteration is
one answer in both protocols (a preference and a label; a label alone when the incumbent
itself is asked again), so regret per iteration is regret per answer.

Prints per space the normalised regret of the best guess at a quarter, half and all of the
iterations (mean ± standard error over seeds), its mean over all iterations (the area under
the learning curve), and paired differences ``best - previous`` of the final regret and of
that mean (negative: the incumbent protocol better; wins/losses over seeds). Writes
``comparison_protocols.json`` and a plot per space into ``--out``; finished cells are kept
in ``sweep_compare-<space>.sqlite`` there. Run::

    python -m benchmarks.comparison_protocols [--space 6 12] [--seeds 40] [--first-seed 0]
                                              [--iterations N] [--workers 2]
                                              [--out results/comparison]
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

#: Iterations per space (number of gains), as in the paper's checks.
ITERATIONS = {6: 50, 12: 100}
#: label -> options of the ``ordinal`` tuner.
PROTOCOLS = {"previous": {}, "best": {"compare_with": "best"}}
OPERATOR = {"flip_probability": 0.1}


def _spec(space: int, seeds, iterations: int):
    from gains_gym.sweep import SweepSpec, Variant

    return SweepSpec(
        problems=[f"check-{space}"],
        tuners=[Variant("ordinal", label, options) for label, options in PROTOCOLS.items()],
        operators=[Variant("synthetic", "90%-correct", OPERATOR)],
        seeds=list(seeds),
        iterations=iterations,
    )


def _summary(entries: dict) -> dict:
    """Checkpoints, area under the curve and paired differences ``best - previous``."""
    import numpy as np

    from benchmarks.check_shapes import _at_checkpoints, _mean_over_run, _paired_stats

    curves = {label: np.array(e["per_seed"]) for label, e in entries.items()}
    n = curves["previous"].shape[1]
    at = [max(1, n // 4), n // 2, n]
    out: dict = {"checkpoints": at, "tuners": {}, "paired": {}}
    for label, c in curves.items():
        out["tuners"][label] = {
            "regret_at": _at_checkpoints(c, at),
            "mean_over_iterations": _mean_over_run(c),
        }
    for what, values in (
        ("final", lambda c: c[:, -1]),
        ("mean_over_iterations", lambda c: c.mean(1)),
    ):
        out["paired"][what] = _paired_stats(values(curves["best"]) - values(curves["previous"]))
    return out


def format_report(report: dict) -> str:
    lines = [
        "comparison protocols, ordinal tuner, 90%-correct feedback: normalised regret of the "
        f"best guess (mean ± standard error over {len(report['seeds'])} seeds)"
    ]
    for space, s in report["spaces"].items():
        at = s["checkpoints"]
        lines += [
            "",
            f"check-{space}",
            "  protocol  " + "".join(f"{'at ' + str(i):>16}" for i in at),
        ]
        lines[-1] += f"{'mean over its':>18}"
        for label, t in s["tuners"].items():
            row = "".join(f"{m:>9.3f} ± {se:.3f}" for m, se in t["regret_at"])
            m, se = t["mean_over_iterations"]
            lines.append(f"  {label:<10}{row}{m:>11.3f} ± {se:.3f}")
        for what, p in s["paired"].items():
            lines.append(
                f"  best - previous, {what:<22}{p['mean_difference']:>+8.3f} ± {p['se']:.3f}"
                f"   wins/losses {p['wins']}/{p['losses']}"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count, index
    from benchmarks.check_shapes import _curves, _plot, _run_cells

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--space", type=int, nargs="+", default=[6, 12], choices=sorted(ITERATIONS))
    parser.add_argument("--seeds", type=count, default=40)
    parser.add_argument("--first-seed", type=index, default=0)
    parser.add_argument("--iterations", type=count, default=None, help="default: per space")
    parser.add_argument("--workers", type=count, default=1, choices=(1, 2))
    parser.add_argument("--out", default="results/comparison")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        raise SystemExit("--seeds must be >= 1")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    report: dict = {"seeds": list(seeds), "operator_options": OPERATOR, "protocols": PROTOCOLS}
    report["spaces"] = {}
    for space in args.space:
        spec = _spec(space, seeds, args.iterations or ITERATIONS[space])
        results = _run_cells(spec, out / f"sweep_compare-{space}.sqlite", args.workers)
        curves = _curves(spec, results, {f"check-{space}": f"check-{space}"})
        report["spaces"][str(space)] = _summary(curves[f"check-{space}"])
        _plot(curves, out / f"comparison_protocols_{space}.png", f"check-{space}, 90%-correct")
    report["wall_seconds"] = time.perf_counter() - t0
    (out / "comparison_protocols.json").write_text(json.dumps(report, indent=1))
    print(format_report(report))
    print(f"\nwrote {out / 'comparison_protocols.json'}; {report['wall_seconds']:.0f} s")
    return report


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
