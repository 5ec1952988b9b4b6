"""Time of one tuner iteration (posterior update + acquisition) at iteration 100 of the
12-gain check, on one core.

For each tuner variant and seed, the check (``check-12``, 90 %-correct synthetic operator)
is run for 99 iterations; then the 100th iteration's ``tell`` (Laplace posterior update,
warm-started Newton) followed by the next ``ask`` (decision subset + acquisition) is timed
``--repeats`` times on deep copies of the tuner. Prints the median and 90th percentile
over all seeds and repeats, and the split into tell and ask. A tuner that learns its
hyperparameters (``learn``) refits them every ``learn_every`` tells: the tell and ask are
timed without the refit, the refit at iteration 100 (from the values of the previous
refit) is timed apart (``refit``), and its share per iteration (``refit / learn_every``)
is added to the median (``amortised``). Run::

    python -m benchmarks.tuner_timing [--seeds 5] [--repeats 15] [--json out.json]

The requirement is a median of at most 50 ms (the paper reports up to 0.5 s).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

VARIANTS = {
    "default": ("ordinal", {}),
    "preference": ("preference", {}),
    "preference/thompson": ("preference", {"acquisition": "thompson"}),
    "ordinal/thompson": ("ordinal", {"acquisition": "thompson"}),
    "metric-bo/ei": ("metric-bo", {}),
    "botorch": ("botorch", {}),
}


def time_variant(name: str, options: dict, seeds: int, repeats: int, iteration: int = 100):
    import numpy as np

    from gains_gym.experiment import Experiment
    from gains_gym.operators.synthetic import SyntheticOperator
    from gains_gym.problems import CheckProblem
    from tuners import make_tuner

    tell, ask, total, newton, subset, refit = [], [], [], [], [], []
    learn_every = None
    for seed in range(seeds):
        problem = CheckProblem("cassie", seed=seed)
        operator = SyntheticOperator(problem.utility, seed=seed, flip_probability=0.1)
        tuner = make_tuner(name, problem.space, seed=seed, **options)
        experiment = Experiment(tuner, operator, problem)
        experiment.run(iteration - 1)
        # The 100th feedback, as the loop would produce it.
        gains = tuner.ask()
        evaluation = problem.evaluate(gains, iteration=iteration - 1)
        response = operator.respond(
            gains, np.asarray(experiment.history.records[-1].gains), iteration=iteration - 1
        )
        from gains_core.feedback import Feedback, MetricReport

        fb = Feedback(
            response.feedback.gains,
            preference=response.feedback.preference,
            ordinal=response.feedback.ordinal,
            metrics=MetricReport(gains, evaluation.metrics, evaluation.score),
        )
        learns = bool(getattr(tuner, "learn", None))
        try:
            copy.deepcopy(tuner)
            copies = repeats
        except TypeError:  # botorch's tuner holds modules: time the tuner itself, once
            copies = 0
        for _ in range(max(copies, 1)):
            t = copy.deepcopy(tuner) if copies else tuner
            if learns:  # a tell off the refit schedule; the refit is timed below
                t.learn = []
            t0 = time.perf_counter()
            t.tell(fb)
            t1 = time.perf_counter()
            t.ask()
            t2 = time.perf_counter()
            tell.append(t1 - t0)
            ask.append(t2 - t1)
            total.append(t2 - t0)
        post = t.posterior()
        newton.append(getattr(post, "n_iter", 0))
        subset.append(len(getattr(t, "visited", ())))
        if learns:  # the refit a scheduled tell adds, from the last refit's values
            learn_every = tuner.learn_every
            for _ in range(max(1, repeats // 3)):
                t = copy.deepcopy(tuner)
                t.learn = []
                t.tell(fb)
                t.learn = list(tuner.learn)
                t0 = time.perf_counter()
                t._posterior = t._learn_hyperparameters(t.posterior())
                refit.append(time.perf_counter() - t0)
    ms = lambda x, q: 1e3 * float(np.percentile(x, q))  # noqa: E731
    refit_ms = ms(refit, 50) if refit else 0.0
    return {
        "median_ms": ms(total, 50),
        "refit_ms": refit_ms,
        "learn_every": learn_every,
        "amortised_ms": ms(total, 50) + (refit_ms / learn_every if learn_every else 0.0),
        "p90_ms": ms(total, 90),
        "tell_median_ms": ms(tell, 50),
        "ask_median_ms": ms(ask, 50),
        "newton_iterations_median": float(np.median(newton)) if newton else 0.0,
        "data_points_median": float(np.median(subset)),
        "samples": len(total),
    }


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=count, default=5)
    parser.add_argument("--repeats", type=count, default=15)
    parser.add_argument(
        "--variants",
        nargs="+",
        default=[v for v in VARIANTS if v != "botorch"],
        choices=list(VARIANTS),
        help="default: all but botorch (about 1 s an iteration; name it to include it)",
    )
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"tell + ask at iteration 100 of check-12 (one core; load average {load:.1f})")
    print(
        f"{'variant':<22}{'median':>9}{'p90':>9}{'tell':>9}{'ask':>9}{'refit':>9}"
        f"{'amortised':>11}{'newton':>8}{'points':>8}"
    )
    out = {"load_average": load, "variants": {}}
    for label in args.variants:
        name, options = VARIANTS[label]
        r = time_variant(name, options, args.seeds, args.repeats)
        out["variants"][label] = r
        print(
            f"{label:<22}{r['median_ms']:>7.1f}ms{r['p90_ms']:>7.1f}ms{r['tell_median_ms']:>7.1f}ms"
            f"{r['ask_median_ms']:>7.1f}ms{r['refit_ms']:>7.1f}ms{r['amortised_ms']:>9.1f}ms"
            f"{r['newton_iterations_median']:>8.0f}"
            f"{r['data_points_median']:>8.0f}"
        )
    own = {k: r for k, r in out["variants"].items() if k != "botorch"}
    worst = max(r["amortised_ms"] for r in own.values()) if own else float("nan")
    verdict = "met" if worst <= 50.0 else "NOT met"
    print(f"slowest amortised median (the project's tuners) {worst:.1f} ms vs <= 50 ms: {verdict}")
    if "botorch" in out["variants"] and "default" in out["variants"]:
        ratio = out["variants"]["botorch"]["median_ms"] / out["variants"]["default"]["amortised_ms"]
        out["botorch_over_default"] = ratio
        print(f"botorch / default time per iteration: {ratio:.1f}x (issue: >= 10x)")
    out["slowest_median_ms"] = worst
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return out


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
