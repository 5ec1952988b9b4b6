"""The hybrid tuner (answers and the episode's score together) against answers alone and
the score alone.

Tuners: ``hybrid`` (:mod:`tuners.hybrid`), ``ordinal`` (preferences and labels, the
default), ``preference`` (preferences only) and ``metric-bo`` (the score only), each with its
defaults, against the synthetic operator "correct with probability 0.9" (10 % of preferences
and labels flipped).

* ``checks``: 50 iterations on AMBER's 6-gain grid, ``--check-seeds`` seeds, three problems:
  ``check-6`` (the paper's check: the score is the person's utility plus noise),
  ``metric-6-blind`` (the score sees only half of the gains the person cares about) and
  ``metric-6-misleading`` (the score's optimum is elsewhere; :mod:`gains_gym.metric_checks`).
  Prints the normalised regret of the best guess at iterations 10, 25 and 50 and its mean
  over the run, and paired differences ``hybrid - other`` (negative: hybrid better).
* ``amber``: the paper's AMBER experiment (``amber`` problem, ``lab`` hardware, 10 s
  episodes, 50 iterations), ``--amber-seeds`` seeds, the operator's utility over the
  episode's metrics (``DEFAULT_UTILITY_WEIGHTS``). For every iteration the best guess's
  reference episode is classed by :func:`gains_gym.envs.amber.amber_outcome`; reported per
  tuner: the first iteration whose best guess walks (``first walk``), the iteration from
  which every best guess walks to the end (``walks from``; a run that never gets there counts
  as ``iterations + 1``), how many runs end walking, the final utility, and paired
  differences ``hybrid - other`` of both iteration counts.

  A best guess "walks" when it walks in a majority of ``--judge-episodes`` (default 5)
  episodes of its own, seeded apart from every tuning episode (sensor noise, the
  experiment's start; :func:`judge_best_guesses`). The experiment's single reference
  episode is one draw of the sensor noise under ``lab``: marginal gains walk in one draw and
  chatter in another, and nearby gains share a draw's luck, so one reference episode can
  call a whole region of walking gains "chatter" for a whole run (seen on tuning seeds: a
  run whose sampled actions walked 37 times out of 50 never had a "walking" best guess).
  The single-reference counts are reported beside (``reference``); ``--judge-episodes 0``
  uses them alone. Only the best guesses the two counts depend on are judged (those up to
  the first walking one and those from the end back to the last non-walking one,
  :func:`walk_counts`), in rounds; the counts are those of judging every best guess.
* ``cassie``: the same on Cassie (``cassie`` problem, ``lab`` hardware, 10 s episodes,
  ``--cassie-iterations`` iterations, default the paper's 100), ``--cassie-seeds`` seeds,
  classed by :func:`gains_gym.envs.cassie.cassie_outcome` (walk / chatter / wander / fall).

``--tuners`` also takes ``hybrid-thompson`` and ``preference-thompson`` (:data:`VARIANTS`:
the same tuners asking by the paper's Thompson sampling); ``--base`` names the hybrid variant
the paired differences subtract the others from (``hybrid - other`` above).

Writes ``hybrid_tuning.json`` into ``--out``; finished check cells are kept in
``sweep_hybrid-checks.sqlite``, robot runs in ``cells/`` and judging episodes in
``judged.json`` there (an interrupted run resumes). Run::

    python -m benchmarks.hybrid_tuning [--part checks amber cassie] [--check-seeds 40]
                                       [--amber-seeds 10] [--cassie-seeds 6]
                                       [--cassie-iterations 100] [--first-seed 0]
                                       [--workers 2] [--judge-episodes 5]
                                       [--tuners hybrid ordinal preference metric-bo]
                                       [--base hybrid]
                                       [--out results/hybrid]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

TUNERS = ("hybrid", "ordinal", "preference", "metric-bo")
#: Every tuner the benchmark can run, by label: ``(registered name, options)``; the
#: ``-thompson`` ones ask by the paper's Thompson sampling instead of the default EUBO.
VARIANTS = {
    **{t: (t, {}) for t in TUNERS},
    "hybrid-thompson": ("hybrid", {"acquisition": "thompson"}),
    "preference-thompson": ("preference", {"acquisition": "thompson"}),
}
CHECKS = ("check-6", "metric-6-blind", "metric-6-misleading")
ITERATIONS = 50
OPERATOR = {"flip_probability": 0.1}
AMBER_OPTIONS = {"duration": 10.0, "hardware": "lab"}
#: The robot parts: their iterations (the paper's: 50 on AMBER, 100 on Cassie) and options.
ROBOTS = {
    "amber": {"iterations": ITERATIONS, "options": AMBER_OPTIONS},  # --iterations sets it
    "cassie": {"iterations": 100, "options": {"duration": 10.0, "hardware": "lab"}},
}
#: Episode index of the first judging episode of a best guess (episodes of the robot's
#: problem of seed 0; the tuning runs use indices below their iterations, of their own seeds).
JUDGE_START = 10_000
#: Undecided best guesses judged per round from each end of a run (:func:`walk_counts`).
JUDGE_LOOKAHEAD = 4


def _check_spec(seeds, iterations: int, tuners=TUNERS):
    from gains_gym.sweep import SweepSpec, Variant

    return SweepSpec(
        problems=list(CHECKS),
        tuners=Variant.from_table(VARIANTS, tuners),
        operators=[Variant("synthetic", "90%-correct", OPERATOR)],
        seeds=list(seeds),
        iterations=iterations,
    )


def _robot_spec(robot: str, seeds, iterations: int, duration: float, tuners=TUNERS):
    from gains_gym.sweep import SweepSpec, Variant

    return SweepSpec(
        problems=[robot],
        tuners=Variant.from_table(VARIANTS, tuners),
        operators=[Variant("synthetic", "synthetic", OPERATOR)],
        seeds=list(seeds),
        iterations=iterations,
        problem_options={**ROBOTS[robot]["options"], "duration": duration},
    )


def _paired_against(values: dict, tuner: str = "hybrid") -> dict:
    """``{other: paired stats of values[tuner] - values[other]}`` (arrays by seed; ``tuner``:
    the hybrid label the others are compared with)."""
    from benchmarks.check_shapes import _paired_stats

    return {o: _paired_stats(values[tuner] - values[o]) for o in values if o != tuner}


def run_checks(
    seeds, iterations: int, workers: int, out: Path, tuners=TUNERS, base: str = "hybrid"
) -> dict:
    """The check part: ``{problem: {"tuners": {...}, "paired_final": ..., "paired_mean": ...}}``
    (paired: ``base`` minus each other tuner)."""
    import numpy as np

    from benchmarks.check_shapes import _at_checkpoints, _curves, _mean_over_run
    from gains_gym.sweep import run_sweep

    spec = _check_spec(seeds, iterations, tuners)
    total, done = len(spec.cells()), [0]

    def progress(cell, result):
        done[0] += 1
        print(f"\r{done[0]}/{total} check cells".ljust(24), end="", file=sys.stderr, flush=True)

    results = run_sweep(
        spec, out / "sweep_hybrid-checks.sqlite", workers=workers, callback=progress
    )
    print(file=sys.stderr)
    curves = _curves(spec, results, {p: p for p in CHECKS})
    report: dict = {}
    for problem, by_tuner in curves.items():
        c = {t: np.array(e["per_seed"]) for t, e in by_tuner.items()}
        at = sorted({min(10, iterations), max(1, iterations // 2), iterations})
        entry: dict = {"tuners": {}}
        for t, a in c.items():
            entry["tuners"][t] = {
                "regret_at": dict(zip(map(str, at), _at_checkpoints(a, at), strict=True)),
                "mean_over_iterations": _mean_over_run(a),
                "median_ms_per_iteration": by_tuner[t]["median_ms_per_iteration"],
            }
        entry["paired_final"] = _paired_against({t: a[:, -1] for t, a in c.items()}, base)
        entry["paired_mean"] = _paired_against({t: a.mean(1) for t, a in c.items()}, base)
        report[problem] = entry
    return report


def walk_iterations(run: dict, iterations: int, walks=None) -> tuple[int, int]:
    """``(first walk, walks from)``: the first 1-based iteration whose best guess walks, and
    the one from which every best guess walks to the end (``iterations + 1``: never).

    ``walks``: whether each iteration's best guess walks (default: its reference episode's
    ``best_outcome`` is ``"walk"``)."""
    if walks is None:
        walks = [e.get("best_outcome") == "walk" for e in run["iterations"]]
    counts, _ = walk_counts(list(range(len(walks))), lambda i: bool(walks[i]), iterations)
    return counts


def judge_episodes(job: dict) -> list[dict]:
    """The judging episodes of one gain vector: ``job["gains"]`` on one ``job["robot"]``
    problem of seed 0, each episode of ``job["episodes"]`` (its seed's sensor noise, the
    experiment's start), ``job``'s duration [s] and hardware; returns
    ``[{"gains", "episode", "outcome"}]`` in that order."""
    import numpy as np

    from benchmarks._amber_runs import outcome_function
    from gains_gym.problems import make_problem

    classify = outcome_function(job["robot"])
    gains = np.asarray(job["gains"], dtype=float)
    problem = make_problem(
        job["robot"], seed=0, duration=float(job["duration"]), hardware=job["hardware"]
    )
    try:
        return [
            {"gains": job["gains"], "episode": k,
             "outcome": classify(problem.evaluate(gains, iteration=k).metrics)}
            for k in job["episodes"]
        ]  # fmt: skip
    finally:
        problem.close()


def majority_walks(outcomes: list[str]) -> bool:
    """Whether a strict majority of a best guess's judging ``outcomes`` walk."""
    return bool(outcomes) and 2 * outcomes.count("walk") > len(outcomes)


def best_guesses(run: dict) -> list[tuple[float, ...] | None]:
    """Each iteration's best guess of ``run`` as a hashable gain tuple (``None``: none yet)."""
    return [
        None if e.get("best") is None else tuple(float(g) for g in e["best"])
        for e in run["iterations"]
    ]


def walk_counts(best: list, verdict, iterations: int, lookahead: int = 1):
    """``((first walk, walks from), set())`` as :func:`walk_iterations` counts them when the
    ``verdict`` (``gains -> True / False``, ``None``: not judged yet) of every best guess
    they depend on is known; otherwise ``(None, pending)``, the best guesses whose verdict is
    needed next: up to ``lookahead`` undecided ones from each end (more than one a round
    saves rounds where runs keep changing their best guess, at the cost of judging a few that
    turn out not to matter). Only the best guesses up to the first walking one and those from
    the end back to the last non-walking one decide the counts; with ``lookahead`` 1 no
    others are asked for."""
    pending: set = set()
    first, since = iterations + 1, iterations + 1
    for i, g in enumerate(best):
        v = False if g is None else verdict(g)
        if v is None:
            pending.add(g)
            if len(pending) >= lookahead:
                break
        elif v:
            if not pending:
                first = i + 1
            break
    back = set()
    for i in range(len(best) - 1, -1, -1):
        g = best[i]
        v = False if g is None else verdict(g)
        if v is None:
            back.add(g)
            if len(back) >= lookahead:
                break
        elif not v:
            break
        elif not back:
            since = i + 1
    pending |= back
    return (None, pending) if pending else ((first, since), pending)


def judge_best_guesses(
    robot: str, runs: dict, episodes: int, duration: float, workers: int, out: Path
) -> dict[tuple[float, ...], list[str]]:
    """``{gains: [outcome of each judging episode]}`` for the best guesses of ``runs``
    (``{tuner: [run]}``) that the walk counts depend on (:func:`walk_counts`; judged in
    rounds, each round the next :data:`JUDGE_LOOKAHEAD` undecided best guesses of every run
    from either end):
    ``episodes`` episodes of the ``robot`` problem of seed 0 (:func:`judge_episodes`, indices
    ``JUDGE_START ...``), the same ones for every gain vector and tuner. Kept in
    ``judged.json`` in ``out`` after every round, under the robot, its preset, the duration
    and what kept runs depend on (the preset's values, the gait)."""
    from benchmarks._amber_runs import PRELOAD
    from benchmarks._parallel import parallel_map
    from benchmarks.amber_experiment import _fingerprint

    if episodes == 0:
        return {}
    file = out / "judged.json"
    kept: dict = json.loads(file.read_text()) if file.exists() else {}
    preset = ROBOTS[robot]["options"]["hardware"]
    print_tag = json.dumps(_fingerprint(preset, robot), sort_keys=True)
    tag = f"{robot}-{preset}-{duration:g}s-{hashlib.sha1(print_tag.encode()).hexdigest()[:12]}"
    table: dict[str, list] = kept.get(tag, {})

    def key(g) -> str:
        return json.dumps([float(x) for x in g])

    def outcomes(g) -> list[str] | None:
        rows = table.get(key(g), [])
        return [o for _, o in sorted(rows)[:episodes]] if len(rows) >= episodes else None

    def verdict(g):
        o = outcomes(g)
        return None if o is None else majority_walks(o)

    bests = [best_guesses(r) for rs in runs.values() for r in rs]
    iterations = max((len(b) for b in bests), default=0)
    distinct = {g for b in bests for g in b if g is not None}
    while True:
        pending = sorted(
            set().union(*(walk_counts(b, verdict, iterations, JUDGE_LOOKAHEAD)[1] for b in bests))
        )
        if not pending:
            break
        jobs = []
        for g in pending:
            done = len(table.get(key(g), []))
            jobs.append(
                {"robot": robot, "gains": list(g), "duration": duration, "hardware": preset,
                 "episodes": [JUDGE_START + k for k in range(done, episodes)]}
            )  # fmt: skip
        count = sum(len(job["episodes"]) for job in jobs)
        print(f"{count} judging episodes ({len(jobs)} best guesses)", flush=True)
        for rows in parallel_map(judge_episodes, jobs, workers=workers, preload=PRELOAD):
            for r in rows:
                table.setdefault(key(r["gains"]), []).append([r["episode"], r["outcome"]])
        kept[tag] = table
        file.write_text(json.dumps(kept))
    judged = {g: outcomes(g) for g in distinct}
    judged = {g: o for g, o in judged.items() if o is not None}
    print(f"{len(judged)} of {len(distinct)} distinct best guesses judged", flush=True)
    return judged


def _mean_se(x) -> list[float]:
    """``[mean, standard error]`` of ``x`` ``(seeds,)`` (:func:`benchmarks._amber_summary.
    mean_se` as a pair)."""
    from benchmarks._amber_summary import mean_se

    m = mean_se(x)
    return [m["mean"], m["se"]]


def run_robot(
    robot: str,
    seeds,
    iterations: int,
    duration: float,
    workers: int,
    out: Path,
    tuners=TUNERS,
    judge_episodes: int = 5,
    base: str = "hybrid",
) -> dict:
    """A robot part (``amber`` or ``cassie``): per tuner the iteration counts and the paired
    differences ``base`` minus each other tuner (judged on ``judge_episodes`` episodes per
    best guess, and on the single reference episode)."""
    import numpy as np

    from benchmarks.amber_experiment import _run_cells

    spec = _robot_spec(robot, seeds, iterations, duration, tuners)
    preset = ROBOTS[robot]["options"]["hardware"]
    args = argparse.Namespace(preset=preset, fresh=False, workers=workers)
    runs = _run_cells(spec, args, out)
    judged = judge_best_guesses(robot, runs, judge_episodes, duration, workers, out)

    def verdict(g):
        return majority_walks(judged[g]) if g in judged else None

    report: dict = {"iterations": iterations, "judge_episodes": judge_episodes, "tuners": {}}
    counts_by: dict[str, dict] = {"judged": {}, "reference": {}}
    for tuner, by_seed in runs.items():
        reference = np.array([walk_iterations(r, iterations) for r in by_seed])
        counts_by["reference"][tuner] = reference
        counts = reference
        if judge_episodes:
            counts = np.array(
                [walk_counts(best_guesses(r), verdict, iterations)[0] for r in by_seed]
            )
            counts_by["judged"][tuner] = counts
        final = np.array([r["iterations"][-1]["best_utility"] for r in by_seed])

        entry = {
            "seeds": [r["seed"] for r in by_seed],
            "first_walk": counts[:, 0].tolist(),
            "walks_from": counts[:, 1].tolist(),
            "first_walk_mean": _mean_se(counts[:, 0]),
            "walks_from_mean": _mean_se(counts[:, 1]),
            "ends_walking": int(np.sum(counts[:, 1] <= iterations)),
            "reference": {
                "first_walk": reference[:, 0].tolist(),
                "first_walk_mean": _mean_se(reference[:, 0]),
                "walks_from_mean": _mean_se(reference[:, 1]),
                "ends_walking": int(np.sum(reference[:, 1] <= iterations)),
            },
            "final_utility": _mean_se(final),
            "wall_seconds": [float(r["wall_seconds"]) for r in by_seed],
        }
        if judge_episodes:
            last = [judged.get(best_guesses(r)[-1], []).count("walk") for r in by_seed]
            entry["final_best_walk_episodes"] = last
        report["tuners"][tuner] = entry
    chosen = counts_by["judged"] if judge_episodes else counts_by["reference"]
    report["paired_first_walk"] = _paired_against({t: c[:, 0] for t, c in chosen.items()}, base)
    report["paired_walks_from"] = _paired_against({t: c[:, 1] for t, c in chosen.items()}, base)
    ref = {t: c[:, 0] for t, c in counts_by["reference"].items()}
    report["reference_paired_first_walk"] = _paired_against(ref, base)
    return report


def _base_and_width(report: dict) -> tuple[str, int]:
    """The hybrid label the others are compared with, and the width of a tuner column."""
    return report.get("base", "hybrid"), max(12, 1 + max(map(len, report["tuners"])))


def _format_robot(robot: str, report: dict) -> list[str]:
    a = report[robot]
    n = a.get("iterations", report["iterations"])
    base, width = _base_and_width(report)
    judge = a.get("judge_episodes", 0)
    rule = f"in a majority of {judge} judging episodes" if judge else "in its reference episode"
    lines = [
        f"\n{robot} ({len(report[robot + '_seeds'])} seeds, "
        f"{report[robot + '_options']['hardware']}, {report[robot + '_options']['duration']:g} s, "
        f"{n} iterations): iterations until the best guess walks {rule} ({n + 1} = never)",
        f"  {'tuner':<{width}}{'first walk':>16}{'walks from':>16}{'ends walking':>14}"
        f"{'final utility':>20}{'reference: first walk':>26}",
    ]
    for t, e in a["tuners"].items():
        (fm, fse), (sm, sse) = e["first_walk_mean"], e["walks_from_mean"]
        um, use = e["final_utility"]
        rm, rse = e["reference"]["first_walk_mean"]
        lines.append(
            f"  {t:<{width}}{fm:>9.1f} ± {fse:<4.1f}{sm:>11.1f} ± {sse:<4.1f}"
            f"{e['ends_walking']:>8}/{len(e['seeds'])}{um:>13.3f} ± {use:.3f}"
            f"{rm:>17.1f} ± {rse:.1f}"
        )
    for what in ("paired_first_walk", "paired_walks_from", "reference_paired_first_walk"):
        for other, p in a[what].items():
            lines.append(
                f"  {base} - {other:<{width}}{what.replace('paired_', ''):<22}"
                f"{p['mean_difference']:>+7.1f} ± {p['se']:.1f}   wins/losses "
                f"{p['wins']}/{p['losses']}"
            )
    return lines


def format_report(report: dict) -> str:
    lines = ["hybrid tuning, 90%-correct operator"]  # each part says its own iterations
    base, width = _base_and_width(report)
    if "checks" in report:
        lines.append(
            f"\nchecks ({len(report['check_seeds'])} seeds, {report['iterations']} iterations): "
            "normalised regret of the best guess (mean ± standard error)"
        )
        for problem, entry in report["checks"].items():
            lines.append(f"\n{problem}")
            at = next(iter(entry["tuners"].values()))["regret_at"]
            lines.append(
                f"  {'tuner':<{width}}"
                + "".join(f"{'at ' + i:>16}" for i in at)
                + f"{'mean over run':>18}"
            )
            for t, e in entry["tuners"].items():
                row = "".join(f"{m:>9.3f} ± {se:.3f}" for m, se in e["regret_at"].values())
                m, se = e["mean_over_iterations"]
                lines.append(f"  {t:<{width}}{row}{m:>11.3f} ± {se:.3f}")
            for what in ("final", "mean"):
                for other, p in entry[f"paired_{what}"].items():
                    lines.append(
                        f"  {base} - {other:<{width}}{what:<6}{p['mean_difference']:>+8.3f} ± "
                        f"{p['se']:.3f}   wins/losses {p['wins']}/{p['losses']}"
                    )
    for robot in ROBOTS:
        if robot in report:
            lines.extend(_format_robot(robot, report))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count, index, seconds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--part", nargs="+", default=["checks", "amber"], choices=["checks", *ROBOTS]
    )
    parser.add_argument("--check-seeds", type=count, default=40)
    parser.add_argument("--amber-seeds", type=count, default=10)
    parser.add_argument("--cassie-seeds", type=count, default=6)
    parser.add_argument("--first-seed", type=index, default=0)
    parser.add_argument(
        "--tuners", nargs="+", default=list(TUNERS), choices=VARIANTS, help="hybrid and others"
    )
    parser.add_argument(
        "--base",
        default="hybrid",
        choices=[t for t in VARIANTS if t.startswith("hybrid")],
        help="the hybrid variant the paired differences subtract the others from",
    )
    parser.add_argument(
        "--iterations", type=count, default=ITERATIONS, help="of the checks and of AMBER"
    )
    parser.add_argument("--cassie-iterations", type=count, default=ROBOTS["cassie"]["iterations"])
    parser.add_argument(
        "--duration", type=seconds, default=AMBER_OPTIONS["duration"], help="episode length [s]"
    )
    parser.add_argument(
        "--judge-episodes",
        type=index,
        default=5,
        help="episodes each robot best guess is judged on (0: its reference episode only)",
    )
    parser.add_argument("--workers", type=count, default=2, choices=(1, 2))
    parser.add_argument("--out", default="results/hybrid")
    args = parser.parse_args(argv)
    if args.judge_episodes < 0:
        parser.error("--judge-episodes must be >= 0")
    if min(args.check_seeds, args.amber_seeds, args.cassie_seeds) < 2:
        parser.error("--check-seeds, --amber-seeds and --cassie-seeds must be >= 2 (paired SEs)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if min(args.iterations, args.cassie_iterations) < 1 or not args.duration > 0:
        parser.error("--iterations and --cassie-iterations must be >= 1, --duration > 0")
    if args.base not in args.tuners or len(set(args.tuners)) < 2:
        parser.error(f"--tuners must name --base ({args.base}) and at least one other")
    report: dict = {
        "tuners": list(args.tuners),
        "base": args.base,
        "operator_options": OPERATOR,
        "iterations": args.iterations,
    }
    if "checks" in args.part:
        seeds = range(args.first_seed, args.first_seed + args.check_seeds)
        report["check_seeds"] = list(seeds)
        report["checks"] = run_checks(
            seeds, args.iterations, args.workers, out, args.tuners, args.base
        )
    for robot in ROBOTS:
        if robot not in args.part:
            continue
        count = getattr(args, f"{robot}_seeds")
        iterations = args.cassie_iterations if robot == "cassie" else args.iterations
        seeds = range(args.first_seed, args.first_seed + count)
        report[f"{robot}_seeds"] = list(seeds)
        report[f"{robot}_options"] = {**ROBOTS[robot]["options"], "duration": args.duration}
        report[robot] = run_robot(
            robot,
            seeds,
            iterations,
            args.duration,
            args.workers,
            out,
            args.tuners,
            args.judge_episodes,
            args.base,
        )
    report["wall_seconds"] = time.perf_counter() - t0
    (out / "hybrid_tuning.json").write_text(json.dumps(report, indent=1))
    print(format_report(report))
    print(f"\nwrote {out / 'hybrid_tuning.json'}; {report['wall_seconds']:.0f} s")
    return report


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
