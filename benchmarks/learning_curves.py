"""The paper's simulated learning check ("Expected Learning Behavior", Fig. of 10 runs).

Utility ``f(a) = -||u(a) - u(a*)||`` in unit coordinates with ``a*`` a random grid action
per seed (problems ``check-12``: Cassie-shaped, 12 gains, d = 8, 100 iterations;
``check-6``: AMBER-shaped, d = [4, 4, 5, 5, 4, 5], 50 iterations). Synthetic operator with
its default thresholds (-1.2, -0.6), noise-free or "correct with probability 0.9"
(``flip_probability = 0.1`` on preferences and ordinal labels). Tuners: random,
preference and ordinal with Thompson sampling (the paper's rule) and with EUBO (their
default), metric-bo (EI and UCB) on the problem's noisy distance measurement, and
``botorch`` (BoTorch's PairwiseGP + EUBO) when BoTorch is installed (about 1 s an
iteration at iteration 100: it adds about 25 minutes).

Prints a table of the true utility of the best guess (mean and standard error over seeds)
at the middle and last iteration, paired differences (ordinal - preference, each tuner -
random) and the sample-efficiency targets; writes ``learning_curves.json`` (every curve,
mean, standard error and per seed) and ``learning_curves_<problem>.png`` (standard-error
bands) into ``--out``. Finished cells are kept in ``sweep_<problem>.sqlite`` there, so an
interrupted run resumes; the cells are keyed by their configuration, not by the code, so
pass ``--fresh`` after changing a tuner. Run::

    python -m benchmarks.learning_curves [--problems check-12 check-6] [--seeds 10]
                                         [--first-seed 0]
                                         [--workers 2] [--out results/learning]

Takes about 5 minutes for both problems with 2 workers on an idle 2-core machine.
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

ITERATIONS = {"check-12": 100, "check-6": 50}

#: label -> (tuner name, options); defaults are each tuner's own (EUBO since issue 14).
TUNERS = {
    "random": ("random", {}),
    "preference/thompson": ("preference", {"acquisition": "thompson"}),
    "preference/eubo": ("preference", {}),
    "ordinal/thompson": ("ordinal", {"acquisition": "thompson"}),
    "ordinal/eubo": ("ordinal", {}),
    "metric-bo/ei": ("metric-bo", {}),
    "metric-bo/ucb": ("metric-bo", {"acquisition": "ucb"}),
    "botorch": ("botorch", {}),
}


def _installed(label: str) -> bool:
    """Whether the tuner of ``label`` can run here (BoTorch is an optional extra)."""
    if TUNERS[label][0] != "botorch":
        return True
    import importlib.util

    return importlib.util.find_spec("botorch") is not None


OPERATORS = {
    "noise-free": {},
    "90%-correct": {"flip_probability": 0.1},
}

#: The figures to chase (best tuner, iteration 100 of check-12).
TARGETS = {"noise-free": -0.12, "90%-correct": -0.25}


def _spec(problem: str, tuners: list[str], seeds: int, iterations: int | None, first_seed: int = 0):
    from gains_gym.sweep import SweepSpec, Variant

    return SweepSpec(
        problems=[problem],
        tuners=[Variant(TUNERS[t][0], t, TUNERS[t][1]) for t in tuners],
        operators=[Variant("synthetic", label, opts) for label, opts in OPERATORS.items()],
        seeds=list(range(first_seed, first_seed + seeds)),
        iterations=iterations or ITERATIONS[problem],
    )


def _summaries(spec, results) -> dict:
    import numpy as np

    out: dict = {}
    for cell in spec.cells():
        r = results[cell.key]
        entry = out.setdefault(cell.operator, {}).setdefault(
            cell.tuner, {"per_seed": [], "tuner_seconds": [], "seeds": []}
        )
        entry["per_seed"].append(r.best_utilities)
        entry["tuner_seconds"].append(r.tuner_seconds)
        entry["seeds"].append(cell.seed)
    for by_tuner in out.values():
        for entry in by_tuner.values():
            arr = np.array(entry["per_seed"], dtype=float)
            entry["mean"] = arr.mean(0).tolist()
            entry["se"] = (
                (arr.std(0, ddof=1) / np.sqrt(len(arr))).tolist()
                if len(arr) > 1
                else [0.0] * arr.shape[1]
            )
            entry["median_tuner_seconds"] = float(np.median(entry.pop("tuner_seconds")))
    return out


def _paired(curves: dict, at: list[int]) -> list[dict]:
    import numpy as np

    rows = []
    for operator, by_tuner in curves.items():
        pairs = []
        for acq in ("thompson", "eubo"):
            a, b = f"ordinal/{acq}", f"preference/{acq}"
            if a in by_tuner and b in by_tuner:
                pairs.append((a, b))
        if "botorch" in by_tuner:
            pairs += [(t, "botorch") for t in ("ordinal/eubo", "preference/eubo") if t in by_tuner]
        if "random" in by_tuner:
            pairs += [(t, "random") for t in by_tuner if t != "random"]
        for a, b in pairs:
            x, y = np.array(by_tuner[a]["per_seed"]), np.array(by_tuner[b]["per_seed"])
            for it in at:
                d = x[:, it - 1] - y[:, it - 1]
                se = float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else 0.0
                rows.append(
                    {
                        "operator": operator,
                        "tuner": a,
                        "versus": b,
                        "iteration": it,
                        "mean_difference": float(d.mean()),
                        "se": se,
                        "wins": int(np.sum(d > 0)),
                        "losses": int(np.sum(d < 0)),
                        "seeds": len(d),
                    }
                )
    return rows


def _plot(problem: str, curves: dict, path: Path) -> None:
    """One panel per operator, mean and standard-error band per tuner."""
    import numpy as np
    from matplotlib.figure import Figure

    from gains_gym.plots import draw_learning_curves

    fig = Figure(figsize=(6.0 * len(curves), 4.2))
    axes = fig.subplots(1, len(curves), sharey=True, squeeze=False)[0]
    for ax, (operator, by_tuner) in zip(axes, curves.items(), strict=True):
        per_seed = {tuner: np.array(entry["per_seed"]) for tuner, entry in by_tuner.items()}
        styles = {tuner: "--" if tuner.endswith("thompson") else "-" for tuner in per_seed}
        draw_learning_curves(ax, per_seed, optimum=0.0, linestyles=styles)
        seeds = len(next(iter(per_seed.values())))
        ax.set_title(f"{problem}, {operator} feedback ({seeds} seeds)")
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("true utility of the best guess  (-||x - x*||, unit coords)")
    axes[-1].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def _table(problem: str, curves: dict, at: list[int]) -> list[dict]:
    rows = []
    for operator, by_tuner in curves.items():
        for tuner, entry in by_tuner.items():
            for it in at:
                rows.append(
                    {
                        "problem": problem,
                        "operator": operator,
                        "tuner": tuner,
                        "iteration": it,
                        "mean": entry["mean"][it - 1],
                        "se": entry["se"][it - 1],
                        "seeds": len(entry["per_seed"]),
                        "median_tuner_seconds": entry["median_tuner_seconds"],
                    }
                )
    return rows


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count, index

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", nargs="+", default=list(ITERATIONS), choices=list(ITERATIONS))
    parser.add_argument(
        "--tuners",
        nargs="+",
        default=[t for t in TUNERS if _installed(t)],
        choices=list(TUNERS),
        help="default: every tuner whose packages are installed (botorch is optional)",
    )
    parser.add_argument("--seeds", type=count, default=10, help="number of seeds")
    parser.add_argument(
        "--first-seed",
        type=index,
        default=0,
        help="seeds FIRST .. FIRST+N-1 (default 0; the tuners' defaults were chosen on 100-159)",
    )
    parser.add_argument("--iterations", type=count, default=None, help="override per problem")
    parser.add_argument("--workers", type=count, default=1, choices=(1, 2))
    parser.add_argument("--out", default="results/learning")
    parser.add_argument(
        "--fresh", action="store_true", help="discard finished cells kept from earlier runs"
    )
    args = parser.parse_args(argv)

    from gains_gym.sweep import run_sweep

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report: dict = {"problems": {}, "table": [], "paired": [], "targets": {}}
    t_start = time.perf_counter()
    for problem in args.problems:
        spec = _spec(problem, args.tuners, args.seeds, args.iterations, args.first_seed)
        done = [0]
        total = len(spec.cells())

        def progress(cell, result, done=done, total=total, problem=problem):
            done[0] += 1
            print(
                f"\r{problem}: {done[0]}/{total} cells ({cell.tuner}, {cell.operator}, "
                f"seed {cell.seed}: {result.wall_seconds:.1f} s)".ljust(90),
                end="",
                file=sys.stderr,
                flush=True,
            )

        store = out / f"sweep_{problem}.sqlite"
        if args.fresh and store.exists():
            store.unlink()
        t0 = time.perf_counter()
        results = run_sweep(spec, store, workers=args.workers, callback=progress)
        print(file=sys.stderr)
        curves = _summaries(spec, results)
        n = spec.iterations
        at = sorted({max(1, n // 2), n})
        report["problems"][problem] = {
            "iterations": n,
            "seeds": list(spec.seeds),
            "spec": spec.to_dict(),
            "curves": curves,
            "wall_seconds": time.perf_counter() - t0,
        }
        report["table"] += _table(problem, curves, at)
        report["paired"] += [{"problem": problem, **r} for r in _paired(curves, at)]
        _plot(problem, curves, out / f"learning_curves_{problem}.png")
        if problem == "check-12":
            for operator, target in TARGETS.items():
                if operator not in curves:
                    continue
                finals = {t: e["mean"][n - 1] for t, e in curves[operator].items()}
                # metric-bo measures the distance itself (no preference noise): listed apart.
                human = {t: v for t, v in finals.items() if not t.startswith("metric-bo")}
                for scope, pool in (("preferences/labels", human), ("any feedback", finals)):
                    if not pool:
                        continue
                    best = max(pool, key=pool.get)
                    report["targets"].setdefault(operator, {})[scope] = {
                        "target": target,
                        "best_tuner": best,
                        "value": pool[best],
                        "se": curves[operator][best]["se"][n - 1],
                        "met": bool(pool[best] >= target),
                        "iteration": n,
                    }
    report["wall_seconds"] = time.perf_counter() - t_start
    (out / "learning_curves.json").write_text(json.dumps(report, indent=1))
    print(_format(report))
    print(
        f"\nwrote {out / 'learning_curves.json'} and the plots; "
        f"{report['wall_seconds']:.0f} s with {args.workers} worker(s)"
    )
    return report


def _format(report: dict) -> str:
    lines = ["true utility of the best guess (mean ± standard error over seeds)", ""]
    head = (
        f"{'problem':<10}{'feedback':<13}{'tuner':<21}{'iter':>5}{'mean':>9}{'se':>7}{'ms/it':>8}"
    )
    lines.append(head)
    for r in report["table"]:
        lines.append(
            f"{r['problem']:<10}{r['operator']:<13}{r['tuner']:<21}{r['iteration']:>5d}"
            f"{r['mean']:>9.3f}{r['se']:>7.3f}{1e3 * r['median_tuner_seconds']:>8.1f}"
        )
    lines += ["", "paired differences (mean ± se over seeds; wins/losses)"]
    for r in report["paired"]:
        lines.append(
            f"{r['problem']:<10}{r['operator']:<13}{r['tuner'] + ' - ' + r['versus']:<40}"
            f"{r['iteration']:>5d}{r['mean_difference']:>+9.3f}{r['se']:>7.3f}"
            f"   {r['wins']}/{r['losses']}"
        )
    if report["targets"]:
        lines += ["", "targets (check-12, best tuner at the last iteration)"]
        for operator, scopes in report["targets"].items():
            for scope, t in scopes.items():
                verdict = "met" if t["met"] else "NOT met"
                lines.append(
                    f"  {operator:<13} {scope:<20} {t['best_tuner']:<21} {t['value']:.3f}"
                    f" ± {t['se']:.3f} vs >= {t['target']}  {verdict}"
                )
    return "\n".join(lines)


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
