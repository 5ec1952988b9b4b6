"""Moving bounds: a tuner whose box moves against one whose box is fixed, and one that
searches the hard limits whole.

Problems ``box-<space>-outside`` (the optimum lies beyond the initial box, inside the hard
limits) and ``box-<space>-inside`` (inside it) of :mod:`gains_gym.box_checks`; synthetic
operator "correct with probability 0.9" (10 % of preferences and labels flipped). Tuners
(the default ``ordinal`` tuner in each):

* ``fixed``: asks only in the initial box (the paper's fixed action space);
* ``moving``: starts in the same box, ``move_box=True`` (:mod:`tuners.gp.box`);
* ``whole``: asks anywhere in the hard limits from the start (a box as wide as the limits,
  the other way to "not know the bounds").

Prints per problem the final normalised regret of the best guess (0 at the optimum, 1 for a
median random action of the initial box; mean ± standard error over seeds), the fraction of
seeds that end within :data:`NEAR` of the optimum, and paired differences at the last
iteration ``moving - fixed`` and ``moving - whole`` (negative: moving better; wins/losses =
seeds where moving's regret is lower/higher). Writes ``moving_bounds.json`` and
``moving_bounds.png`` into ``--out``; finished cells are kept in
``sweep_box-<space>.sqlite`` there (``--fresh`` after changing a tuner). Run::

    python -m benchmarks.moving_bounds [--space 6|12] [--seeds 40] [--first-seed 0]
                                       [--workers 2] [--out results/moving_bounds]

The moving rule's constants were chosen on seeds 100-139; the reported seeds are 0-39.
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
#: A best guess "ends near the optimum" at a normalised regret at most this.
NEAR = 0.2
#: Where the optimum lies.
WHERE = ("outside", "inside")
#: Paired comparisons reported, ``A - B``.
PAIRS = (("moving", "fixed"), ("moving", "whole"))
OPERATOR = {"flip_probability": 0.1}


def tuner_variants(space: int) -> dict[str, dict]:
    """label -> options of the ``ordinal`` tuner."""
    from gains_gym.box_checks import initial_box

    box = initial_box(space)
    return {"fixed": {"box": box}, "moving": {"box": box, "move_box": True}, "whole": {}}


def _spec(space: int, seeds, iterations: int):
    from gains_gym.problems import box_check_name
    from gains_gym.sweep import SweepSpec, Variant

    return SweepSpec(
        problems=[box_check_name(space, w) for w in WHERE],
        tuners=[Variant("ordinal", t, o) for t, o in tuner_variants(space).items()],
        operators=[Variant("synthetic", "90%-correct", OPERATOR)],
        seeds=list(seeds),
        iterations=iterations,
    )


def _near(curves: dict) -> dict:
    """``{where: {tuner: fraction of seeds whose final regret <= NEAR}}``."""
    return {
        where: {
            t: sum(curve[-1] <= NEAR for curve in e["per_seed"]) / len(e["per_seed"])
            for t, e in by_tuner.items()
        }
        for where, by_tuner in curves.items()
    }


def format_report(report: dict) -> str:
    """The report's tables as text."""
    n = report["iterations"]
    lines = [
        f"box-{report['space']}, 90%-correct feedback: normalised regret of the best guess at "
        f"iteration {n} (mean ± standard error over {len(report['seeds'])} seeds; 0 = optimum, "
        f"1 = a median random action of the initial box); near = seeds ending at regret "
        f"<= {NEAR}",
    ]
    for where, by_tuner in report["curves"].items():
        lines += ["", f"optimum {where} the box", f"  {'tuner':<10}{'regret':>9}{'se':>8}"]
        lines[-1] += f"{'near':>8}{'ms/it':>9}"
        for t, e in by_tuner.items():
            lines.append(
                f"  {t:<10}{e['final_mean']:>9.3f}{e['final_se']:>8.3f}"
                f"{report['near'][where][t]:>8.0%}{e['median_ms_per_iteration']:>9.1f}"
            )
    lines += ["", "paired differences of final regret, A - B (negative: A better)"]
    for r in report["paired"]:
        lines.append(
            f"  {r['shape']:<9}{r['tuner'] + ' - ' + r['versus']:<18}"
            f"{r['mean_difference']:>+9.3f} ± {r['se']:.3f}   wins/losses {r['wins']}/{r['losses']}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count, index
    from benchmarks.check_shapes import _curves, _paired, _plot, _run_cells
    from gains_gym.problems import box_check_name

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--space", type=int, default=6, choices=sorted(ITERATIONS))
    parser.add_argument("--seeds", type=count, default=40)
    parser.add_argument("--first-seed", type=index, default=0)
    parser.add_argument("--iterations", type=count, default=None)
    parser.add_argument("--workers", type=count, default=1, choices=(1, 2))
    parser.add_argument("--out", default="results/moving_bounds")
    parser.add_argument("--fresh", action="store_true", help="discard kept cells")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        raise SystemExit("--seeds must be >= 1")
    iterations = args.iterations or ITERATIONS[args.space]
    spec = _spec(args.space, range(args.first_seed, args.first_seed + args.seeds), iterations)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    store = out / f"sweep_box-{args.space}.sqlite"
    if args.fresh and store.exists():
        store.unlink()
    t0 = time.perf_counter()
    results = _run_cells(spec, store, args.workers)
    curves = _curves(spec, results, {box_check_name(args.space, w): w for w in WHERE})
    labels = list(tuner_variants(args.space))
    report = {
        "space": args.space,
        "iterations": iterations,
        "seeds": list(spec.seeds),
        "operator_options": OPERATOR,
        "tuners": {
            t: {"name": "ordinal", "options": o} for t, o in tuner_variants(args.space).items()
        },
        "near": None,
        "curves": curves,
        "paired": _paired(curves, labels, PAIRS),
        "wall_seconds": time.perf_counter() - t0,
    }
    report["near"] = _near(curves)
    (out / "moving_bounds.json").write_text(json.dumps(report, indent=1))
    _plot(curves, out / "moving_bounds.png", f"box-{args.space}, 90%-correct, {iterations} it.")
    print(format_report(report))
    print(f"\nwrote {out / 'moving_bounds.json'}; {report['wall_seconds']:.0f} s")
    return report


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
