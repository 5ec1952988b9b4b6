"""k-way questions against the paper's pairwise protocol, per iteration and per answer.

The default ``ordinal`` tuner under five question rules (:mod:`gains_core.questions`), on
the paper's checks ``check-6`` (AMBER's grid, 50 iterations) and ``check-12`` (12 gains,
d = 8, 100 iterations), with the synthetic operator "correct with probability 0.9" (10 %
of preferences, choices and labels wrong; a wrong choice is another of the ``k`` at random):

* ``previous`` -- the paper's: each episode against the one before it;
* ``best`` -- each episode against the tuner's best guess (the incumbent);
* ``3-way`` -- each episode shown with the 2 latest distinct ones before it, best of 3;
* ``3-way-best`` -- each episode shown with the incumbent and the latest other one;
* ``3-round`` -- rounds of 3 new episodes, best of each round (qEUBO's protocol; the
  round's actions chosen greedily given those before them in the round).

Every episode gets an ordinal label in every rule. The comparison answers differ: one per
episode in the first four (none on the first episode), one per 3 episodes in ``3-round``,
which therefore runs 1.5 times the iterations so that it reaches half as many answers.

Prints per space the normalised regret of the best guess (the median random action
scores 1) at a quarter, half and all of the iterations and its mean over the run, then
**per answer**: the regret after ``A`` comparison answers (``A`` = the answers ``3-round``
reached) for every rule, and paired differences of each rule minus ``previous`` (mean ±
standard error over seeds, wins/losses) per iteration (final) and per answer. Writes
``kway_questions.json`` and a plot per space into ``--out``; finished cells are kept in
``sweep_kway-<space>.sqlite`` there. Run::

    python -m benchmarks.kway_questions [--space 6 12] [--seeds 40] [--first-seed 0]
                                        [--iterations N] [--workers 2]
                                        [--out results/kway]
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
#: label -> options of the ``ordinal`` tuner; one comparison answer per episode.
PER_EPISODE = {
    "previous": {},
    "best": {"compare_with": "best"},
    "3-way": {"question_size": 3},
    "3-way-best": {"question_size": 3, "compare_with": "best"},
}
#: label -> (options, episodes per answer); run for :data:`ROUNDS_LONGER` times as long.
ROUNDS = {"3-round": ({"question_size": 3, "question_rounds": True}, 3)}
ROUNDS_LONGER = 1.5
OPERATOR = {"flip_probability": 0.1}


def _spec(space: int, seeds, iterations: int, protocols: dict):
    from gains_gym.sweep import SweepSpec, Variant

    return SweepSpec(
        problems=[f"check-{space}"],
        tuners=[Variant("ordinal", label, options) for label, options in protocols.items()],
        operators=[Variant("synthetic", "90%-correct", OPERATOR)],
        seeds=list(seeds),
        iterations=iterations,
    )


def answers_after(label: str, iterations: int) -> int:
    """Comparison answers given after ``iterations`` episodes under rule ``label``."""
    if label in ROUNDS:
        return iterations // ROUNDS[label][1]
    return max(iterations - 1, 0)


def regret_after_answers(label: str, per_seed, answers: int):
    """``(seeds,)`` regret of the best guess once ``answers`` comparison answers were
    given (after the episode that brought the last of them)."""
    import numpy as np

    per_seed = np.asarray(per_seed, dtype=float)
    if label in ROUNDS:
        episodes = answers * ROUNDS[label][1]
    else:
        episodes = answers + 1
    if episodes > per_seed.shape[1]:
        raise ValueError(f"{label}: {answers} answers need {episodes} episodes.")
    return per_seed[:, episodes - 1]


def _summary(entries: dict, iterations: int) -> dict:
    """Checkpoints per iteration and per answer, and paired differences against
    ``previous``."""
    import numpy as np

    from benchmarks.check_shapes import _at_checkpoints, _mean_over_run, _paired_stats

    curves = {label: np.array(e["per_seed"]) for label, e in entries.items()}
    at = [max(1, iterations // 4), iterations // 2, iterations]
    answers = min(answers_after(label, c.shape[1]) for label, c in curves.items())
    out: dict = {"checkpoints": at, "answers": answers, "tuners": {}, "paired": {}}
    for label, c in curves.items():
        per_answer = regret_after_answers(label, c, answers)
        out["tuners"][label] = {
            "regret_at": _at_checkpoints(c[:, :iterations], at),
            "mean_over_iterations": _mean_over_run(c[:, :iterations]),
            "regret_after_answers": [
                float(per_answer.mean()),
                float(per_answer.std(ddof=1) / np.sqrt(len(per_answer)))
                if len(per_answer) > 1
                else 0.0,
            ],
            "median_ms_per_iteration": entries[label]["median_ms_per_iteration"],
        }
    base = curves["previous"]
    for label, c in curves.items():
        if label == "previous":
            continue
        out["paired"][label] = {
            "final": _paired_stats(c[:, iterations - 1] - base[:, iterations - 1]),
            "per_answer": _paired_stats(
                regret_after_answers(label, c, answers)
                - regret_after_answers("previous", base, answers)
            ),
        }
    return out


def format_report(report: dict) -> str:
    lines = [
        "k-way questions, ordinal tuner, 90%-correct feedback: normalised regret of the best "
        f"guess (mean ± standard error over {len(report['seeds'])} seeds)"
    ]
    for space, s in report["spaces"].items():
        at = s["checkpoints"]
        lines += [
            "",
            f"check-{space}: per iteration, and after {s['answers']} comparison answers",
            "  rule        "
            + "".join(f"{'at ' + str(i):>16}" for i in at)
            + f"{'mean over its':>18}{'after ' + str(s['answers']) + ' answers':>20}{'ms/it':>8}",
        ]
        for label, t in s["tuners"].items():
            row = "".join(f"{m:>9.3f} ± {se:.3f}" for m, se in t["regret_at"])
            m, se = t["mean_over_iterations"]
            a, ase = t["regret_after_answers"]
            lines.append(
                f"  {label:<12}{row}{m:>11.3f} ± {se:.3f}{a:>13.3f} ± {ase:.3f}"
                f"{t['median_ms_per_iteration']:>8.1f}"
            )
        for label, p in s["paired"].items():
            for what, d in p.items():
                lines.append(
                    f"  {label} - previous, {what:<11}{d['mean_difference']:>+8.3f} ± "
                    f"{d['se']:.3f}   wins/losses {d['wins']}/{d['losses']}"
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
    parser.add_argument("--out", default="results/kway")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        raise SystemExit("--seeds must be >= 1")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    report: dict = {
        "seeds": list(seeds),
        "operator_options": OPERATOR,
        "protocols": {**PER_EPISODE, **{k: v[0] for k, v in ROUNDS.items()}},
        "spaces": {},
    }
    for space in args.space:
        iterations = args.iterations or ITERATIONS[space]
        specs = [
            _spec(space, seeds, iterations, PER_EPISODE),
            _spec(
                space,
                seeds,
                int(round(ROUNDS_LONGER * iterations)),
                {k: v[0] for k, v in ROUNDS.items()},
            ),
        ]
        entries: dict = {}
        for part, spec in enumerate(specs):
            results = _run_cells(spec, out / f"sweep_kway-{space}-{part}.sqlite", args.workers)
            curves = _curves(spec, results, {f"check-{space}": f"check-{space}"})
            entries.update(curves[f"check-{space}"])
        report["spaces"][str(space)] = _summary(entries, iterations)
        shown = {f"check-{space}": {k: _truncated(v, iterations) for k, v in entries.items()}}
        _plot(shown, out / f"kway_questions_{space}.png", f"check-{space}, 90%-correct")
    report["wall_seconds"] = time.perf_counter() - t0
    (out / "kway_questions.json").write_text(json.dumps(report, indent=1))
    print(format_report(report))
    print(f"\nwrote {out / 'kway_questions.json'}; {report['wall_seconds']:.0f} s")
    return report


def _truncated(entry: dict, iterations: int) -> dict:
    """A curve entry cut to the first ``iterations`` (the plot is per iteration)."""
    return {
        **entry,
        "mean": entry["mean"][:iterations],
        "se": entry["se"][:iterations],
        "per_seed": [c[:iterations] for c in entry["per_seed"]],
    }


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
