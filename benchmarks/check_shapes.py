"""Tuners on checks of several shapes: normalised regret of the best guess per shape.

The paper's check has one shape (``-||u - u*||``); :mod:`gains_gym.check_shapes` adds
``multimodal`` (traps), ``irrelevant`` (3 of 12 gains matter), ``scales`` (gain weights
spread over 30x), ``one-label`` (labels nearly all "very good") and ``narrow`` (a sharp peak
on a weak slope). Problems ``check-12`` / ``check-12-<shape>`` (12 gains, d = 8, 100
iterations) or, with ``--space 6``, ``check-6`` / ``check-6-<shape>`` (AMBER-shaped, 50
iterations); synthetic operator "correct with probability 0.9" (``flip_probability =
0.1`` on preferences and ordinal labels; ``--noise-free`` for none), each shape's own label
thresholds.

Tuners (label: registered name and options): ``ordinal`` (default) -- the CLI's default
tuner with no options; ``paper`` -- ordinal with the paper's rule and model (Thompson
sampling, fixed hyperparameters, no label lapse);
``preference``; ``botorch`` (only where ``import botorch`` works and the tuner is
registered; an unknown or unimportable tuner is skipped with a note); ``random``. A label
whose tuner configuration (defaults filled in) equals an earlier one's is not run twice
(it is skipped with a note). The JSON records each tuner's full configuration.

Normalised regret = ``-f(best guess) / regret_normaliser``: 0 at the optimum, about 1 for a
median random action (``check-12``'s raw distance is divided by its median random
distance). Prints per shape the final regret (mean ± standard error over seeds) and the
median tuner time per iteration (ask + tell, ms), the best guess's jumps per run (iterations
after the 10th where its regret rises by more than 0.25, as when one flipped answer
promotes an isolated action: :data:`JUMP`) and the share of asked actions whose utility is
below the operator's "very good" threshold (in the first 10 iterations and after: how much
the labels can say); paired differences at the last
iteration, ``A - B`` of regret per seed (negative: A better; wins = seeds where A's regret
is lower, losses = higher), and of each run's mean regret over its iterations (the area
under its learning curve: how fast it learns), for ``ordinal - botorch``, ``ordinal -
paper``, ``ordinal - preference`` and each tuner ``- random``; the time ratio botorch /
ordinal per iteration. Writes ``check_shapes.json`` (everything, every seed's curve) and
``check_shapes.png`` (one panel per shape, regret vs iteration with standard-error bands)
into ``--out``; finished cells are kept in ``sweep_check-<space>.sqlite`` there (keyed by
configuration, not code: ``--fresh`` after changing a tuner), so an interrupted run
resumes. Run::

    python -m benchmarks.check_shapes [--space 12] [--seeds 40] [--first-seed 0]
                                      [--shapes ...] [--tuners ...] [--noise-free]
                                      [--workers 2] [--out results/check_shapes]

``--quick`` runs 3 seeds of 20 iterations (a smoke test). On this project's 2-core machine
a 12-gain cell (100 iterations) takes about 1.5 s for ordinal and 0.5 s for preference, so
100 seeds of the six shapes take about 11 minutes with 2 workers; botorch's cells take
about 70 s (12 gains) and 8-20 s (6 gains).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

#: Iterations per space (number of gains).
ITERATIONS = {12: 100, 6: 50}
#: The first iterations, where a tuner still explores: jumps are counted after them, and
#: the asked actions' labels are counted in them and after them apart.
EARLY = 10
#: A best-guess jump: its normalised regret rises by more than this from one iteration to
#: the next (a quarter of a median random action) after the first :data:`EARLY`
#: iterations, e.g. when a flipped answer promotes an isolated action.
JUMP = 0.25
#: What the report's ``jumps/run`` and ``not very good`` columns count.
COLUMNS = (
    f"jumps/run: iterations after the {EARLY}th where the best guess's normalised regret "
    f"rises by more than {JUMP} (jumps_per_run: mean, se over seeds); not very good: the "
    f"share of asked actions below the operator's 'very good' threshold (before flips), "
    f"iterations 1-{EARLY} and after (asked_not_very_good)"
)
#: ``--quick``: seeds and iterations.
QUICK_SEEDS, QUICK_ITERATIONS = 3, 20

#: label -> (tuner name, options).
TUNERS = {
    "ordinal": ("ordinal", {}),
    "paper": ("ordinal", {"acquisition": "thompson", "learn": [], "ordinal_lapse": 0.0}),
    "preference": ("preference", {}),
    "botorch": ("botorch", {}),
    "random": ("random", {}),
}
#: How a label is shown in tables.
DISPLAY = {"ordinal": "ordinal (default)", "paper": "paper (thompson)"}
#: Tuners that need an extra package, with its import name.
NEEDS = {"botorch": "botorch"}

OPERATORS = {"90%-correct": {"flip_probability": 0.1}, "noise-free": {}}


def problem_name(space: int, shape: str) -> str:
    """The registered check problem of ``shape`` on the ``space``-gain space."""
    from gains_gym.problems import check_problem_name

    return check_problem_name(space, shape)


def available_tuners(labels: list[str]) -> tuple[list[str], list[str]]:
    """``(kept, notes)``: the labels whose tuner is registered and importable (and whose
    extra package imports), and why each other one is skipped."""
    import importlib

    from tuners.base import TUNERS as REGISTERED

    kept, notes = [], []
    for label in labels:
        name = TUNERS[label][0]
        try:
            if label in NEEDS:
                importlib.import_module(NEEDS[label])
            REGISTERED.get(name)
        except Exception as exc:  # noqa: BLE001 - any failure to load means: skip it
            notes.append(f"skipped tuner {label!r} ({name}): {type(exc).__name__}: {exc}")
            continue
        kept.append(label)
    return kept, notes


def effective_configs(labels: list[str], space: int) -> dict[str, dict]:
    """Each label's tuner configuration with its defaults filled in (``Tuner.config``),
    JSON-ready, as built on the ``space``-gain check."""
    from gains_core.spaces import make_space
    from tuners.base import make_tuner

    gains = make_space("cassie" if space == 12 else "amber")
    out = {}
    for label in labels:
        name, options = TUNERS[label]
        config = make_tuner(name, gains, seed=0, **options).config
        out[label] = json.loads(json.dumps(config, default=str))
    return out


def drop_duplicates(labels: list[str], configs: dict[str, dict]) -> tuple[list[str], list[str]]:
    """``(kept, notes)``: a label whose tuner and configuration equal an earlier label's is
    not run twice (``paper`` when the default ordinal tuner already uses Thompson sampling)."""
    kept, notes = [], []
    for label in labels:
        same = [
            k for k in kept if TUNERS[k][0] == TUNERS[label][0] and configs[k] == configs[label]
        ]
        if same:
            notes.append(
                f"skipped tuner {label!r}: its configuration is that of "
                f"{DISPLAY.get(same[0], same[0])!r} (read its results)"
            )
            continue
        kept.append(label)
    return kept, notes


def _spec(space: int, shapes, tuners, seeds, iterations, operator):
    from gains_gym.sweep import SweepSpec, Variant

    return SweepSpec(
        problems=[problem_name(space, s) for s in shapes],
        tuners=Variant.from_table(TUNERS, tuners),
        operators=[Variant("synthetic", operator, OPERATORS[operator])],
        seeds=list(seeds),
        iterations=iterations,
    )


def _mean_se(x):
    import numpy as np

    x = np.asarray(x, dtype=float)
    se = x.std(axis=0, ddof=1) / np.sqrt(len(x)) if len(x) > 1 else np.zeros(x.shape[1:])
    return x.mean(axis=0), se


def _at_checkpoints(per_seed, at) -> list[list[float]]:
    """``[[mean, standard error], ...]`` over seeds of curves ``(seeds, n)`` at the
    1-based iterations ``at``."""
    mean, se = _mean_se(per_seed)
    return [[float(mean[i - 1]), float(se[i - 1])] for i in at]


def _mean_over_run(per_seed) -> list[float]:
    """``[mean, standard error]`` over seeds of each curve's mean over its iterations (the
    area under the learning curve), from curves ``(seeds, n)``."""
    import numpy as np

    mean, se = _mean_se(np.asarray(per_seed, dtype=float).mean(axis=1))
    return [float(mean), float(se)]


def regret_rises(per_seed, threshold: float, after: int = 0):
    """Where a best guess jumps: ``(seeds, iterations - 1)`` booleans, column ``j`` true when
    the regret (``per_seed``, ``(seeds, iterations)``) rises by more than ``threshold`` from
    iteration ``j + 1`` to ``j + 2``; rises into the first ``after`` iterations are False."""
    import numpy as np

    rises = np.diff(np.asarray(per_seed, dtype=float), axis=1) > threshold
    rises[:, : max(after - 1, 0)] = False
    return rises


def _jumps_per_run(per_seed) -> list[float]:
    """Mean and standard error over seeds of each run's best-guess jumps (:data:`JUMP`,
    after the first :data:`EARLY` iterations): ``per_seed`` ``(seeds, iterations)`` of
    normalised regret."""
    mean, se = _mean_se(regret_rises(per_seed, JUMP, after=EARLY).sum(axis=1))
    return [float(mean), float(se)]


def _asked_not_very_good(runs: list) -> list[float | None]:
    """The share of asked actions below the "very good" threshold in the first
    :data:`EARLY` iterations and after, over ``runs`` (``[share, below (k,)]`` each);
    ``None`` where there is nothing to count (no thresholds, or no later iterations)."""
    import numpy as np

    if not runs:
        return [None, None]
    early, late = zip(*runs, strict=True)
    late = np.concatenate(late)
    return [float(np.mean(early)), float(late.mean()) if late.size else None]


def _run_cells(spec, store, workers: int) -> dict:
    """Run the cells of ``spec`` (kept in the sweep store ``store``) with a one-line count
    on stderr; the sweep's results by cell key."""
    from gains_gym.sweep import run_sweep

    total, done = len(spec.cells()), [0]

    def progress(cell, result):
        done[0] += 1
        print(f"\r{done[0]}/{total} cells".ljust(20), end="", file=sys.stderr, flush=True)

    results = run_sweep(spec, store, workers=workers, callback=progress)
    print(file=sys.stderr)
    return results


def _curves(spec, results, by_problem: dict[str, str]) -> dict:
    """``{name: {tuner: entry}}``: per seed normalised regret curves and tuner times, each
    problem under its name in ``by_problem`` (problem -> name, e.g. its shape)."""
    import numpy as np

    from gains_gym.problems import make_problem

    normaliser: dict = {}
    very_good: dict = {}  # the operator's "very good" threshold (utility units)
    out: dict = {}
    for cell in spec.cells():
        shape = by_problem[cell.problem]
        key = (cell.problem, cell.seed)
        if key not in normaliser:
            problem = make_problem(cell.problem, seed=cell.seed)
            normaliser[key] = problem.regret_normaliser
            thresholds = problem.describe().get("label_thresholds")  # None: no labels known
            very_good[key] = None if thresholds is None else float(thresholds[-1])
        r = results[cell.key]
        regret = -np.asarray(r.best_utilities, dtype=float) / normaliser[key]
        utilities = np.asarray(r.utilities, dtype=float)
        below = None if very_good[key] is None else utilities < very_good[key]
        entry = out.setdefault(shape, {}).setdefault(
            cell.tuner,
            {
                "seeds": [],
                "per_seed": [],
                "ms_per_iteration": [],
                "regret_normaliser": [],
                "asked_not_very_good": [],
            },
        )
        entry["seeds"].append(cell.seed)
        entry["per_seed"].append(regret.tolist())
        entry["ms_per_iteration"].append(1e3 * r.tuner_seconds)
        entry["regret_normaliser"].append(normaliser[key])
        if below is not None:
            entry["asked_not_very_good"].append([below[:EARLY].mean(), below[EARLY:]])
    for by_tuner in out.values():
        for entry in by_tuner.values():
            mean, se = _mean_se(entry["per_seed"])
            entry["mean"], entry["se"] = mean.tolist(), se.tolist()
            entry["final_mean"], entry["final_se"] = float(mean[-1]), float(se[-1])
            entry["median_ms_per_iteration"] = float(np.median(entry["ms_per_iteration"]))
            entry["jumps_per_run"] = _jumps_per_run(entry["per_seed"])
            entry["asked_not_very_good"] = _asked_not_very_good(entry.pop("asked_not_very_good"))
    return out


#: Paired comparisons ``(A, B)`` reported when both ran (then each tuner against random).
PAIRS = (("ordinal", "botorch"), ("ordinal", "paper"), ("ordinal", "preference"))


def _pairs(labels: list[str]) -> list[tuple[str, str]]:
    pairs = [(a, b) for a, b in PAIRS if a in labels and b in labels]
    if "random" in labels:
        pairs += [(t, "random") for t in labels if t != "random"]
    return pairs


def _paired(curves: dict, labels: list[str], pairs=None, *, over_run: bool = False) -> list[dict]:
    """Paired differences ``A - B`` per shape (negative: A better) of the final regret, or
    with ``over_run`` of each run's mean regret over its iterations (the area under the
    learning curve: how fast a tuner learns, where the final regret says where it ends),
    for ``pairs`` (default: :data:`PAIRS` where both ran, then each tuner against random)."""
    import numpy as np

    rows = []
    for shape, by_tuner in curves.items():
        for a, b in _pairs(labels) if pairs is None else pairs:
            ea, eb = by_tuner[a], by_tuner[b]
            assert ea["seeds"] == eb["seeds"]
            ra, rb = np.array(ea["per_seed"]), np.array(eb["per_seed"])
            d = ra.mean(axis=1) - rb.mean(axis=1) if over_run else ra[:, -1] - rb[:, -1]
            rows.append({"shape": shape, "tuner": a, "versus": b, **_paired_stats(d)})
    return rows


def _paired_stats(d) -> dict:
    """Mean, standard error (0 for one seed), wins (``d < 0``), losses, ties and seeds of
    paired differences ``d`` ``(seeds,)``."""
    import numpy as np

    d = np.asarray(d, dtype=float)
    return {
        "mean_difference": float(d.mean()),
        "se": float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else 0.0,
        "wins": int(np.sum(d < 0)),
        "losses": int(np.sum(d > 0)),
        "ties": int(np.sum(d == 0)),
        "seeds": len(d),
    }


def _time_ratio(curves: dict, a: str = "botorch", b: str = "ordinal") -> dict | None:
    """Median ms per iteration of ``a`` over that of ``b``, per shape and over all cells."""
    import numpy as np

    shapes = [s for s, by_tuner in curves.items() if a in by_tuner and b in by_tuner]
    if not shapes:
        return None
    per_shape = {
        s: curves[s][a]["median_ms_per_iteration"] / curves[s][b]["median_ms_per_iteration"]
        for s in shapes
    }
    all_a = np.concatenate([curves[s][a]["ms_per_iteration"] for s in shapes])
    all_b = np.concatenate([curves[s][b]["ms_per_iteration"] for s in shapes])
    return {
        "tuner": a,
        "versus": b,
        "per_shape": per_shape,
        "overall": float(np.median(all_a) / np.median(all_b)),
    }


def _plot(curves: dict, path: Path, title: str) -> None:
    """One panel per shape: mean normalised regret and standard-error band per tuner."""
    import numpy as np
    from matplotlib.figure import Figure

    from gains_gym.plots import draw_learning_curves

    n = len(curves)
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig = Figure(figsize=(5.0 * cols, 3.8 * rows))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, (shape, by_tuner) in zip(axes, curves.items(), strict=False):
        per_seed = {DISPLAY.get(t, t): np.array(entry["per_seed"]) for t, entry in by_tuner.items()}
        styles = {DISPLAY.get("paper", "paper"): "--", "random": ":"}
        draw_learning_curves(ax, per_seed, optimum=0.0, linestyles=styles)
        seeds = len(next(iter(per_seed.values())))
        ax.set_title(f"{shape} ({seeds} seeds)")
        ax.set_xlabel("iteration")
        ax.set_ylabel("normalised regret of the best guess")
        ax.set_ylim(bottom=-0.02)
        ax.legend(loc="upper right", fontsize=7)
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _parser() -> argparse.ArgumentParser:
    from benchmarks._cli import count, index
    from gains_gym.check_shapes import CHECK_SHAPES

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--space",
        type=int,
        default=12,
        choices=sorted(ITERATIONS, reverse=True),
        help="12: Cassie-shaped check (100 iterations); 6: AMBER-shaped (50 iterations)",
    )
    parser.add_argument("--shapes", nargs="+", default=list(CHECK_SHAPES), choices=CHECK_SHAPES)
    parser.add_argument("--tuners", nargs="+", default=list(TUNERS), choices=list(TUNERS))
    parser.add_argument("--seeds", type=count, default=None, help="number of seeds (default 40)")
    parser.add_argument(
        "--first-seed",
        type=index,
        default=0,
        help="seeds FIRST .. FIRST+N-1 (default 0); the tuners' defaults are chosen on seeds "
        "100 and up, which are not reported",
    )
    parser.add_argument(
        "--iterations", type=count, default=None, help="default 100 (--space 12) or 50 (6)"
    )
    parser.add_argument("--noise-free", action="store_true", help="no flipped answers")
    parser.add_argument("--workers", type=count, default=1, choices=(1, 2))
    parser.add_argument("--out", default="results/check_shapes")
    parser.add_argument(
        "--fresh", action="store_true", help="discard finished cells kept from earlier runs"
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"{QUICK_SEEDS} seeds of {QUICK_ITERATIONS} iterations (unless given)",
    )
    return parser


def main(argv: list[str] | None = None) -> dict:
    args = _parser().parse_args(argv)
    seeds = args.seeds if args.seeds is not None else (QUICK_SEEDS if args.quick else 40)
    iterations = args.iterations or (QUICK_ITERATIONS if args.quick else ITERATIONS[args.space])
    if seeds < 1 or iterations < 1:
        from gains_core.errors import InvalidConfiguration

        raise InvalidConfiguration(
            f"--seeds and --iterations must be >= 1, got {seeds}, {iterations}."
        )
    operator = "noise-free" if args.noise_free else "90%-correct"
    labels, notes = available_tuners(list(dict.fromkeys(args.tuners)))
    configs = effective_configs(labels, args.space)
    labels, same = drop_duplicates(labels, configs)
    notes += same
    for note in notes:
        print(note, file=sys.stderr)
    if not labels:
        raise SystemExit("no tuner left to run")

    from gains_gym.sweep import run_sweep

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    spec = _spec(
        args.space,
        args.shapes,
        labels,
        range(args.first_seed, args.first_seed + seeds),
        iterations,
        operator,
    )
    store = out / f"sweep_check-{args.space}.sqlite"
    if args.fresh and store.exists():
        store.unlink()
    total, done = len(spec.cells()), [0]

    def progress(cell, result):
        done[0] += 1
        print(
            f"\r{done[0]}/{total} cells ({cell.problem}, {cell.tuner}, seed {cell.seed}: "
            f"{result.wall_seconds:.1f} s)".ljust(90),
            end="",
            file=sys.stderr,
            flush=True,
        )

    t0 = time.perf_counter()
    results = run_sweep(spec, store, workers=args.workers, callback=progress)
    print(file=sys.stderr)
    curves = _curves(spec, results, {problem_name(args.space, s): s for s in args.shapes})
    report = {
        "space": args.space,
        "operator": operator,
        "operator_options": OPERATORS[operator],
        "iterations": iterations,
        "seeds": list(spec.seeds),
        "tuners": {
            t: {"name": TUNERS[t][0], "options": TUNERS[t][1], "config": configs[t]} for t in labels
        },
        "skipped": notes,
        "spec": spec.to_dict(),
        "regret": "normalised regret = -utility(best guess) / regret_normaliser",
        "paired_sign": "A - B of final normalised regret (paired) or of its mean over the run "
        "(paired_over_run); negative: A better; wins: A lower",
        "curves": curves,
        "paired": _paired(curves, labels),
        "paired_over_run": _paired(curves, labels, over_run=True),
        "columns": COLUMNS,
        "time_ratio": _time_ratio(curves),
        "wall_seconds": time.perf_counter() - t0,
    }
    (out / "check_shapes.json").write_text(json.dumps(report, indent=1))
    title = f"check-{args.space}, {operator} feedback, {iterations} iterations"
    _plot(curves, out / "check_shapes.png", title)
    print(format_report(report))
    print(
        f"\nwrote {out / 'check_shapes.json'} and {out / 'check_shapes.png'}; "
        f"{report['wall_seconds']:.0f} s with {args.workers} worker(s)"
    )
    return report


def format_report(report: dict) -> str:
    """The report's tables as text."""
    n = report["iterations"]
    lines = [
        f"check-{report['space']}, {report['operator']} feedback: normalised regret of the "
        f"best guess at iteration {n} (mean ± standard error over {len(report['seeds'])} "
        f"seeds; 0 = optimum, 1 = a median random action) and median tuner time",
    ]
    for shape, by_tuner in report["curves"].items():
        lines += [
            "",
            f"{shape}",
            f"  {'tuner':<22}{'regret':>9}{'se':>8}{'ms/it':>9}{'jumps/run':>11}"
            f"{'not very good':>18}",
        ]
        for tuner, e in by_tuner.items():
            jumps = e.get("jumps_per_run", [float("nan")])[0]
            early, late = (
                float("nan") if x is None else x for x in e.get("asked_not_very_good", [None, None])
            )
            lines.append(
                f"  {DISPLAY.get(tuner, tuner):<22}{e['final_mean']:>9.3f}{e['final_se']:>8.3f}"
                f"{e['median_ms_per_iteration']:>9.1f}{jumps:>11.2f}{early:>10.3f}{late:>8.3f}"
            )
    for key, what in (
        ("paired", "final regret"),
        ("paired_over_run", "the regret's mean over the run (how fast each learns)"),
    ):
        lines += [
            "",
            f"paired differences of {what}, A - B (negative: A better; wins/losses = seeds "
            "where A's regret is lower/higher)",
            f"  {'shape':<12}{'A - B':<40}{'mean':>9}{'se':>8}   wins/losses",
        ]
        for r in report.get(key, []):
            a, b = (DISPLAY.get(r[k], r[k]) for k in ("tuner", "versus"))
            pair = f"{a} - {b}"
            lines.append(
                f"  {r['shape']:<12}{pair:<40}{r['mean_difference']:>+9.3f}{r['se']:>8.3f}"
                f"   {r['wins']}/{r['losses']}"
            )
    ratio = report["time_ratio"]
    if ratio is not None:
        lines += ["", "time per iteration, botorch / ordinal (ratio of medians)"]
        lines += [f"  {s:<12}{v:>8.1f}x" for s, v in ratio["per_shape"].items()]
        lines.append(f"  {'all':<12}{ratio['overall']:>8.1f}x")
    lines += ["", COLUMNS]
    for note in report["skipped"]:
        lines.append(f"note: {note}")
    return "\n".join(lines)


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
