"""Rules for the best guess after a flipped answer: the same runs, several rules.

With 10 % of answers flipped, the default tuner's best guess (the visited action of
highest posterior mean) sometimes jumps to the newest action right after a wrong answer
made it win. This benchmark runs the default tuner (``ordinal``) on check problems and,
after every iteration, applies each rule below to the same posterior, so the rules are
compared on identical runs (paired; the tuner's own incumbent, which steers its next
query, is the ``mean`` rule's throughout):

``mean``
    the visited action of highest posterior mean (the tuners' ``best()``).
``lcb-<k>``
    the visited action of highest ``mean - k sd`` (a lower confidence bound).
``sticky-<p>``
    the previous guess is kept unless the highest-mean action beats it with posterior
    probability above ``p``, ``Phi((m_a - m_b) / sd(f_a - f_b))`` from the joint
    posterior of the two.

Prints, per shape and rule: the final normalised regret (0 = optimum, 1 = a median random
action), its paired difference with ``mean`` (mean ± standard error, wins/losses), the
mean regret over the run (its paired difference too), and the "jumps": iterations where
the guess's regret rises by more than 0.1, and how many of them come right after a wrong
answer. Run::

    python -m benchmarks.best_guess_rules [--space 12] [--shapes distance multimodal narrow]
        [--seeds 20] [--first-seed 100] [--noise-free] [--workers 2] [--iterations N]

The default seeds (100-119) are tuning seeds, apart from those the closing notes report
for the tuners (0-39).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

ITERATIONS = {12: 100, 6: 50}
LCB = (0.5, 1.0)
STICKY = (0.7, 0.8, 0.9)
#: A rise of the guess's regret by more than this in one iteration is a jump.
JUMP = 0.1


def rules() -> list[str]:
    return ["mean"] + [f"lcb-{k:g}" for k in LCB] + [f"sticky-{p:g}" for p in STICKY]


def _choose(rule: str, mean, sd, posterior, current: int | None) -> int:
    """Index (row of the visited actions) the rule picks; ``current`` is its last pick."""
    import numpy as np
    from scipy.stats import norm

    top = int(np.argmax(mean))
    if rule == "mean":
        return top
    kind, value = rule.split("-")
    if kind == "lcb":
        return int(np.argmax(mean - float(value) * sd))
    if current is None or current == top:
        return top
    _, cov = posterior.predict(posterior.X[[top, current]], full_cov=True)
    spread = np.sqrt(max(cov[0, 0] + cov[1, 1] - 2.0 * cov[0, 1], 1e-12))
    return top if norm.cdf((mean[top] - mean[current]) / spread) > float(value) else current


def run_one(args: tuple) -> dict:
    """One run of the default tuner; every rule's regret after each iteration."""
    import numpy as np

    from gains_gym.experiment import Experiment, ExperimentConfig
    from gains_gym.problems import check_problem_name

    space, shape, seed, flip, iterations = args
    config = ExperimentConfig(
        problem=check_problem_name(space, shape),
        tuner="ordinal",
        operator="synthetic",
        iterations=iterations,
        seed=seed,
        operator_options={"flip_probability": flip} if flip else {},
    )
    experiment = Experiment.from_config(config)
    problem, tuner = experiment.problem, experiment.tuner
    normaliser = problem.regret_normaliser
    names = rules()
    regret: dict[str, list[float]] = {name: [] for name in names}
    picked: dict[str, tuple | None] = dict.fromkeys(names)
    wrong: list[bool] = []
    reported: list[float] = []  # the tuner's own best(), for checking the "mean" rule
    try:
        for _ in range(config.iterations):
            experiment.step()
            feedback = tuner.feedback[-1]
            pref = feedback.preference
            wrong.append(
                pref is not None
                and not pref.is_tie
                and problem.utility(np.asarray(pref.winner))
                < problem.utility(np.asarray(pref.loser))
            )
            reported.append(-problem.utility(tuner.best()) / normaliser)
            posterior = tuner.posterior()
            visited = tuner.visited
            mean, var = posterior.predict(posterior.X)
            sd = np.sqrt(var)
            rows = {tuple(v): i for i, v in enumerate(visited.tolist())}
            for name in names:
                current = None if picked[name] is None else rows.get(picked[name])
                j = _choose(name, mean, sd, posterior, current)
                picked[name] = tuple(visited[j].tolist())
                gains = tuner.space.index_to_value(visited[j])
                regret[name].append(-problem.utility(gains) / normaliser)
    finally:
        experiment.close()
    return {"shape": shape, "seed": seed, "regret": regret, "wrong": wrong, "best": reported}


def summarise(results: list[dict], shapes: list[str]) -> str:
    import numpy as np

    from benchmarks.check_shapes import regret_rises

    def pm(x) -> str:
        x = np.asarray(x, dtype=float)
        se = x.std(ddof=1) / np.sqrt(len(x)) if len(x) > 1 else 0.0
        return f"{x.mean():+.3f} ± {se:.3f}"

    lines = [
        "rule           final   final - mean (w/l)       run mean - mean"
        "        jumps/run  after wrong"
    ]
    for shape in shapes:
        runs = [r for r in results if r["shape"] == shape]
        if not runs:
            continue
        lines.append(f"{shape} ({len(runs)} seeds)")
        base = np.array([r["regret"]["mean"] for r in runs])
        for name in rules():
            R = np.array([r["regret"][name] for r in runs])
            final = R[:, -1] - base[:, -1]
            overall = R.mean(axis=1) - base.mean(axis=1)
            rises = regret_rises(R, JUMP)
            after_wrong = sum(
                int(np.sum(rises[k] & np.asarray(r["wrong"][1:]))) for k, r in enumerate(runs)
            )
            wins, losses = int(np.sum(final < 0)), int(np.sum(final > 0))
            lines.append(
                f"  {name:11s} {R[:, -1].mean():6.3f}   {pm(final)} ({wins}/{losses})"
                f"   {pm(overall)}   {rises.sum(axis=1).mean():8.2f}  "
                f"{after_wrong}/{int(rises.sum())}"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> list[dict]:
    from concurrent.futures import ProcessPoolExecutor

    from benchmarks._cli import count, index

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--space", type=int, default=12, choices=sorted(ITERATIONS))
    parser.add_argument("--shapes", nargs="+", default=["distance", "multimodal", "narrow"])
    parser.add_argument("--seeds", type=count, default=20)
    parser.add_argument("--first-seed", type=index, default=100)
    parser.add_argument("--noise-free", action="store_true")
    parser.add_argument("--workers", type=count, default=2)
    parser.add_argument("--iterations", type=count, default=None, help="default: 100 / 50")
    args = parser.parse_args(argv)
    flip = 0.0 if args.noise_free else 0.1
    iterations = args.iterations or ITERATIONS[args.space]
    jobs = [
        (args.space, shape, seed, flip, iterations)
        for shape in args.shapes
        for seed in range(args.first_seed, args.first_seed + args.seeds)
    ]
    t0 = time.perf_counter()
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(run_one, jobs))
    else:
        results = [run_one(job) for job in jobs]
    feedback = "noise-free" if args.noise_free else "10 % flipped answers"
    print(
        f"best-guess rules on check-{args.space}, {feedback}, seeds "
        f"{args.first_seed}-{args.first_seed + args.seeds - 1}, {iterations} "
        f"iterations (regret: 0 = optimum, 1 = median random action; differences: negative "
        f"= the rule is better than mean)"
    )
    print(summarise(results, args.shapes))
    print(f"{time.perf_counter() - t0:.0f} s with {args.workers} worker(s)")
    return results


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
