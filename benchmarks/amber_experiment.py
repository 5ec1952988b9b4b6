"""The paper's AMBER experiment: a tuner vs random search, sampled actions' outcomes per iteration.

Each seed runs the paper's AMBER experiment twice in simulation, once with ``--tuner``
(default ``ordinal``, the default of ``gains-gym tune``) and once with ``--baseline``
(default ``random``), on the same problem, operator and episode seeds (paired): the
``amber`` problem (``gains_gym/AmberGains-v0``, ``--duration`` s episodes on the hardware
``--preset``), the synthetic operator with the problem's metric utility, preferences and
ordinal labels flipped with probability ``--flip-probability``. Every sampled action is
classed walk / chatter / trip / fall (``amber_outcome``). The final best guesses (and the
paper's learned gains) are then walked from ``--starts`` seeded, perturbed starts; three
gain vectors (the learned best of the median seed, the paper's gains, the first action
labelled very bad in the first seed) are walked once more for the gait tiles, the joint
phase portraits and their cadence against the gait's.

Writes into ``--out``: ``amber_experiment.json`` (configuration, every iteration of every
run, aggregates, paired differences, starts, claims, timings), ``outcome_fractions.png``,
``best_utility.png``, ``gait_tiles.png``, ``phase_portraits.png``, ``cadence.png`` and
``report.md`` (the paper's claims beside the measured figures); finished runs are kept in
``cells/`` (an interrupted run resumes; ``--fresh`` discards them). Prints the claims.
Run::

    python -m benchmarks.amber_experiment [--seeds 10] [--first-seed 0] [--iterations 50]
        [--tuner ordinal] [--baseline random] [--preset lab] [--duration 10]
        [--flip-probability 0.1] [--workers 2] [--starts 10] [--out results/amber_experiment]

Exit codes: 0 done; 2 bad usage (unknown tuner or preset, a non-positive count, an
invalid option value); 3 another gains-gym error.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
if not __package__:  # run as a file (gains-gym bench): make `benchmarks.` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

__all__ = ["main", "build_parser"]

SEEDING = (
    "the experiment's episodes are seeded by (seed, iteration) as in `gains-gym tune`; "
    "`AmberGainsEnv` passes the episode's seed to the simulation, which draws the "
    "operator's launch from it (`HardwareModel.start_angle_noise` / `start_rate_noise`: "
    "0.01 rad and 0.1 rad/s under `lab`, none under `ideal`) and the sensor noise "
    "(`HardwareModel.angle_noise`, 0 by default). The seeded starts use episode seeds "
    "0..starts-1 and may add an explicit initial-state perturbation."
)


# ---------------------------------------------------------------------- the command line
def _count(minimum: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    return parse


def _number(low: float, high: float = math.inf, *, open_low: bool = False):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (math.isfinite(value) and (value > low if open_low else value >= low)):
            raise argparse.ArgumentTypeError(f"must be {'>' if open_low else '>='} {low}")
        if value > high:
            raise argparse.ArgumentTypeError(f"must be <= {high}")
        return value

    return parse


def build_parser() -> argparse.ArgumentParser:
    """The options (see the module docstring)."""
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.amber_experiment", description=__doc__.splitlines()[0]
    )
    p.add_argument("--seeds", type=_count(1), default=10, help="number of seeds (default 10)")
    p.add_argument("--first-seed", type=_count(0), default=0, help="first seed (default 0)")
    p.add_argument("--iterations", type=_count(1), default=50, help="per run (default 50)")
    p.add_argument("--tuner", default="ordinal", help="tuner (default ordinal)")
    p.add_argument("--baseline", default="random", help="paired baseline (default random)")
    p.add_argument("--preset", default="lab", help="AMBER hardware preset (default lab)")
    p.add_argument("--duration", type=_number(0, open_low=True), default=10.0, help="episode [s]")
    p.add_argument(
        "--flip-probability", type=_number(0, 1), default=0.1, help="operator (default 0.1)"
    )
    p.add_argument("--workers", type=_count(1), default=2, help="processes (default 2)")
    p.add_argument(
        "--starts", type=_count(1), default=10, help="seeded starts per final best guess"
    )
    p.add_argument(
        "--start-position-noise",
        type=_number(0),
        default=0.0,
        help="extra std of the starts' joint-angle perturbation [rad], on top of the hardware "
        "preset's launch (default 0)",
    )
    p.add_argument(
        "--start-velocity-noise",
        type=_number(0),
        default=0.0,
        help="extra std of the starts' joint-rate perturbation [rad/s], on top of the "
        "hardware preset's launch (default 0)",
    )
    p.add_argument(
        "--margin",
        type=_number(0),
        default=0.1,
        help="relative margin on tracking and chatter against the paper's gains (default 0.1)",
    )
    p.add_argument("--tiles", type=_count(2), default=8, help="gait-tile frames per gain vector")
    p.add_argument("--out", default="results/amber_experiment", help="output folder")
    p.add_argument("--fresh", action="store_true", help="discard runs kept in OUT/cells/")
    return p


def _tuner_variants() -> dict[str, tuple[str, dict]]:
    """Accepted ``--tuner`` / ``--baseline`` values: registered tuners and the labelled
    variants of :mod:`benchmarks.learning_curves` (e.g. ``ordinal/eubo``)."""
    from benchmarks.learning_curves import TUNERS as VARIANTS
    from tuners import TUNERS

    out = {name: (name, {}) for name in TUNERS.names()}
    return {**out, **{k: (v[0], dict(v[1])) for k, v in VARIANTS.items()}}


def _check(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    """Refuse unknown tuners and presets (argparse error, exit code 2)."""
    from robots.amber.hardware import PRESETS

    variants = _tuner_variants()
    for option in ("tuner", "baseline"):
        if getattr(args, option) not in variants:
            parser.error(
                f"unknown --{option} {getattr(args, option)!r}; choose from "
                f"{', '.join(sorted(variants))}"
            )
    if args.tuner == args.baseline:
        parser.error("--tuner and --baseline must differ")
    if args.preset not in PRESETS:
        parser.error(f"unknown --preset {args.preset!r}; choose from {', '.join(PRESETS)}")


# ---------------------------------------------------------------------- the runs
def _spec(args: argparse.Namespace):
    from gains_gym.sweep import SweepSpec, Variant

    variants = _tuner_variants()
    return SweepSpec(
        problems=["amber"],
        tuners=Variant.from_table(variants, (args.tuner, args.baseline)),
        operators=[Variant("synthetic", "synthetic", {"flip_probability": args.flip_probability})],
        seeds=list(range(args.first_seed, args.first_seed + args.seeds)),
        iterations=args.iterations,
        problem_options={"duration": args.duration, "hardware": args.preset},
    )


def _fingerprint(preset: str, robot: str = "amber") -> dict[str, Any]:
    """What a kept run depends on beyond its configuration: the robot's preset's values and
    its gait file (AMBER's gait, Cassie's gait library)."""
    if robot == "cassie":
        from robots.cassie.gait_library import LIBRARY_PATH as GAIT_PATH
        from robots.cassie.hardware import PRESETS
    else:
        from robots.amber.gait import GAIT_PATH
        from robots.amber.hardware import PRESETS

    return {
        "hardware": asdict(PRESETS[preset]),
        "gait_sha1": hashlib.sha1(GAIT_PATH.read_bytes()).hexdigest(),
    }


def _cell_file(folder: Path, cell, fingerprint: Mapping[str, Any]) -> Path:
    text = json.dumps({"key": cell.key, **fingerprint}, sort_keys=True)
    return folder / f"{hashlib.sha1(text.encode()).hexdigest()[:16]}.json"


def _run_cells(spec, args: argparse.Namespace, out: Path) -> dict[str, list[dict]]:
    """Every tuner x seed run (kept ones read back): ``{tuner label: [runs by seed]}``
    (the spec's one problem, ``amber`` or ``cassie``)."""
    from benchmarks._amber_runs import PRELOAD, run_tuning_cell
    from benchmarks._parallel import parallel_map

    folder = out / "cells"
    folder.mkdir(parents=True, exist_ok=True)
    (robot,) = spec.problems
    fingerprint = _fingerprint(args.preset, robot)
    cells = spec.cells()
    files = [_cell_file(folder, c, fingerprint) for c in cells]
    runs: dict[int, dict] = {}
    for k, file in enumerate(files):
        if file.exists() and not args.fresh:
            runs[k] = json.loads(file.read_text())
    todo = [k for k in range(len(cells)) if k not in runs]
    print(f"{len(cells)} runs ({len(cells) - len(todo)} kept), {args.workers} worker(s)")

    def done(j: int, run: dict) -> None:
        k = todo[j]
        run["label"] = cells[k].tuner
        files[k].write_text(json.dumps(run))
        runs[k] = run
        walks = sum(e["outcome"] == "walk" for e in run["iterations"])
        print(
            f"  {cells[k].tuner:<14} seed {cells[k].seed}: best utility "
            f"{run['iterations'][-1]['best_utility']:+.3f}, {walks}/{len(run['iterations'])} "
            f"sampled actions walk ({run['wall_seconds']:.0f} s)",
            flush=True,
        )

    configs = [cells[k].config.to_dict() for k in todo]
    parallel_map(run_tuning_cell, configs, workers=args.workers, preload=PRELOAD, done=done)
    by_label: dict[str, list[dict]] = {t.label: [] for t in spec.tuners}
    for k, cell in enumerate(cells):
        runs[k]["label"] = cell.tuner
        by_label[cell.tuner].append(runs[k])
    for label in by_label:
        by_label[label].sort(key=lambda r: r["seed"])
    return by_label


def _run_starts(
    vectors: Mapping[tuple[str, int | None], Sequence[float]], args
) -> tuple[dict, int]:
    """Every gain vector from every seeded start (each distinct vector once):
    ``({(label, seed): [starts]}, episodes run)``."""
    from benchmarks._amber_runs import PRELOAD, run_start
    from benchmarks._parallel import parallel_map

    distinct = sorted({tuple(float(g) for g in v) for v in vectors.values()})
    jobs = [
        {
            "gains": list(g),
            "start": k,
            "duration": args.duration,
            "preset": args.preset,
            "position_noise": args.start_position_noise,
            "velocity_noise": args.start_velocity_noise,
        }
        for g in distinct
        for k in range(args.starts)
    ]
    print(f"{len(jobs)} seeded-start episodes ({len(distinct)} distinct gain vectors)")
    results = parallel_map(run_start, jobs, workers=args.workers, preload=PRELOAD)
    by_gains: dict[tuple, list] = {}
    for r in results:
        by_gains.setdefault(tuple(r["gains"]), []).append(r)
    return {key: by_gains[tuple(float(g) for g in v)] for key, v in vectors.items()}, len(jobs)


# ---------------------------------------------------------------------- aggregates
def _aggregate(runs: Sequence[dict], iterations: int) -> dict[str, Any]:
    from benchmarks._amber_summary import (
        best_utility_curves,
        mean_se,
        outcome_fractions,
        very_good_counts,
        window_fractions,
    )
    from gains_gym.plots import mean_and_standard_error

    counts = [very_good_counts(r) for r in runs]
    good = sum(c["very_good"] for c in counts)
    walked = sum(c["very_good_outcomes"]["walk"] for c in counts)
    mean, se = mean_and_standard_error(best_utility_curves(runs))
    half = max(1, iterations // 2)
    return {
        "outcome_fractions": outcome_fractions(runs),
        "first_window": window_fractions(runs, 1, min(10, iterations)),
        "first_half": window_fractions(runs, 1, half),
        "second_half": window_fractions(runs, half + 1, iterations),
        "best_utility": {"mean": mean.tolist(), "se": se.tolist()},
        "very_good": {
            "per_seed": counts,
            "labels": mean_se([c["very_good"] for c in counts]),
            "actions": mean_se([c["very_good_actions"] for c in counts]),
            "walk_fraction": walked / good if good else float("nan"),
        },
    }


def _paired(runs: Mapping[str, list[dict]], args) -> dict[str, Any]:
    from benchmarks._amber_summary import paired_difference

    out = {"tuner": args.tuner, "baseline": args.baseline}
    seeds = [r["seed"] for r in runs[args.tuner]]
    for name, it in (("middle", max(1, args.iterations // 2)), ("final", args.iterations)):
        a = [r["iterations"][it - 1]["best_utility"] for r in runs[args.tuner]]
        b = [r["iterations"][it - 1]["best_utility"] for r in runs[args.baseline]]
        out[name] = {"iteration": it, **paired_difference(a, b, seeds)}
    return out


def _finals(runs: Mapping[str, list[dict]], starts: Mapping) -> tuple[dict, dict]:
    """Per tuner and seed: the final best guess and its starts; and per tuner the mean
    over seeds of the starts' tracking and chatter."""
    from benchmarks._amber_summary import mean_se, starts_summary

    finals, summary = {}, {}
    for label, by_seed in runs.items():
        finals[label] = []
        for run in by_seed:
            s = starts[(label, run["seed"])]
            finals[label].append(
                {
                    "seed": run["seed"],
                    "gains": run["iterations"][-1]["best"],
                    "best_utility": run["iterations"][-1]["best_utility"],
                    "starts": s,
                    "summary": starts_summary(s),
                }
            )
        summary[label] = {
            k: mean_se([f["summary"]["metrics"][k] for f in finals[label]])
            for k in ("tracking_rms", "torque_chatter")
        }
        summary[label]["walks_per_seed"] = [f["summary"]["walks"] for f in finals[label]]
    return finals, summary


def _correlations(groups: Sequence[Sequence[dict]]) -> dict[str, Any]:
    """Correlation over walking start episodes of the step time with the phase rate, the
    phase at strike and the swing leg's RMS tracking error."""
    rows = [s["cadence"] for g in groups for s in g if s["outcome"] == "walk"]
    keys = ("step_time", "tau_rate", "tau_strike", "swing_rms")
    data = np.array([[c[k] for k in keys] for c in rows], dtype=float).reshape(-1, len(keys))
    data = data[np.all(np.isfinite(data), axis=1)]
    out: dict[str, Any] = {"episodes": int(len(data))}
    for j, k in enumerate(keys[1:], start=1):
        ok = len(data) >= 3 and np.std(data[:, 0]) > 0 and np.std(data[:, j]) > 0
        out[f"step_time_vs_{k}"] = float(np.corrcoef(data[:, 0], data[:, j])[0, 1]) if ok else None
    return out


# ---------------------------------------------------------------------- the three vectors
def _vector(gains, chosen: str, *, seed: int, iteration: int | None, args) -> dict[str, Any]:
    """One of the figures' gain vectors walked as the experiment walked it, and on the
    ideal preset (its cadence without the hardware's deviations)."""
    from benchmarks._amber_cadence import cadence
    from benchmarks._amber_runs import episode
    from gains_gym.envs.amber import amber_outcome

    ep = episode(gains, seed=seed, iteration=iteration, duration=args.duration, preset=args.preset)
    out = {
        "gains": [float(g) for g in gains],
        "chosen": chosen,
        "seed": seed,
        "iteration": None if iteration is None else iteration + 1,
        "metrics": ep["metrics"],
        "utility": ep["utility"],
        "outcome": amber_outcome(ep["metrics"]),
        "cadence": cadence(ep["trajectory"], ep["gait"]),
        "_trajectory": ep["trajectory"],
        "_gait": ep["gait"],
    }
    if args.preset != "ideal":
        ideal = episode(
            gains, seed=seed, iteration=iteration, duration=args.duration, preset="ideal"
        )
        out["ideal"] = {
            "outcome": amber_outcome(ideal["metrics"]),
            "metrics": ideal["metrics"],
            "cadence": cadence(ideal["trajectory"], ideal["gait"]),
        }
    return out


def _figure_vectors(runs: Mapping[str, list[dict]], args) -> dict[str, dict]:
    from benchmarks import _amber_report as R
    from benchmarks._amber_summary import median_seed, very_bad_action
    from gains_gym.envs.amber import PAPER_GAINS

    mine = runs[args.tuner]
    med = median_seed(mine)
    bad, how = very_bad_action(mine[0])
    vectors = {
        R.LEARNED: _vector(
            med["iterations"][-1]["best"],
            f"the final best guess of `{args.tuner}` in the median seed ({med['seed']}; median "
            f"of the final best guesses' true utility), walked on its reference episode",
            seed=med["seed"],
            iteration=None,
            args=args,
        ),
        R.PAPER_GAINS: _vector(
            PAPER_GAINS,
            "the paper's learned gains (its Table of learned parameters)",
            seed=args.first_seed,
            iteration=None,
            args=args,
        ),
        R.VERY_BAD: _vector(
            bad["gains"],
            f"{how}, walked again as sampled",
            seed=mine[0]["seed"],
            iteration=bad["iteration"] - 1,
            args=args,
        ),
    }
    gait = vectors[R.PAPER_GAINS]["_gait"]
    from benchmarks._amber_cadence import gait_cadence

    for v in vectors.values():
        v["cadence_explanation"] = R.cadence_explanation(v, gait_cadence(gait))
    return vectors


def _figures(result: dict, runs, vectors, out: Path, args) -> dict[str, str]:
    """Every PNG; the gait tiles are left out (with the reason in ``result``) when MuJoCo
    cannot render offscreen."""
    from benchmarks import _amber_figures as F
    from benchmarks import _amber_report as R
    from benchmarks._amber_summary import best_utility_curves

    files = {
        "outcome_fractions": F.plot_outcome_fractions(
            {t: result["aggregate"][t]["outcome_fractions"] for t in runs},
            out / "outcome_fractions.png",
            seeds=args.seeds,
        ),
        "best_utility": F.plot_best_utility(
            {t: best_utility_curves(r) for t, r in runs.items()},
            out / "best_utility.png",
            paper_utility=vectors[R.PAPER_GAINS]["utility"],
        ),
    }
    rows = [{"title": _title(n, v), "trajectory": v["_trajectory"]} for n, v in vectors.items()]
    gait = vectors[R.PAPER_GAINS]["_gait"]
    files["phase_portraits"] = F.plot_joint_phase_portraits(rows, gait, out / "phase_portraits.png")
    points = [
        {"label": label, "cadence": s["cadence"]}
        for label, finals in result["finals"].items()
        for f in finals
        for s in f["starts"]
        if s["outcome"] == "walk"
    ] + [
        {"label": "paper's gains", "cadence": s["cadence"]}
        for s in result["paper_gains"]["starts"]
        if s["outcome"] == "walk"
    ]
    files["cadence"] = F.plot_cadence(points, result["gait"], out / "cadence.png")
    try:
        import mujoco

        for row in rows:
            traj = row["trajectory"]
            row["times"] = F.tile_times(traj, args.tiles, steps=2)
            row["frames"] = F.render_tiles(traj, row["times"])
        files["gait_tiles"] = F.plot_gait_tiles(rows, out / "gait_tiles.png")
    except (mujoco.FatalError, RuntimeError, OSError) as exc:
        result["tiles_error"] = (
            f"{type(exc).__name__}: {exc} (MUJOCO_GL={os.environ.get('MUJOCO_GL')})"
        )
    return {k: Path(v).name for k, v in files.items()}


def _title(name: str, v: Mapping[str, Any]) -> str:
    m = v["metrics"]
    gains = ", ".join(f"{g:.4g}" for g in v["gains"])
    return (
        f"{name} [{gains}]: {v['outcome']}, {m['steps']:.0f} steps in {m['walked_time']:.1f} s, "
        f"{m['speed']:.2f} m/s, tracking {m['tracking_rms']:.3f} rad, "
        f"chatter {m['torque_chatter']:.1f} N m"
    )


# ---------------------------------------------------------------------- output
def _clean(value: Any) -> Any:
    """JSON-ready: NaN and infinities as null, tuples as lists, private keys dropped."""
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items() if not str(k).startswith("_")}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def _timing(runs, args, phases: Mapping[str, float], start_episodes: int) -> dict[str, Any]:
    cells = [r for by_seed in runs.values() for r in by_seed]
    per_iteration = sum(r["wall_seconds"] for r in cells) / (len(cells) * args.iterations)
    evaluate = [e["seconds"].get("evaluate", math.nan) for r in cells for e in r["iterations"]]
    start_cost = phases["starts"] * min(args.workers, start_episodes) / start_episodes
    scale = 10.0 / args.duration
    full = (per_iteration * 50 * 20 + start_cost * 21 * 10) * scale / args.workers
    return {
        "wall_seconds": sum(phases.values()),
        "tuning_seconds": phases["tuning"],
        "starts_seconds": phases["starts"],
        "figures_seconds": phases["figures"],
        "seconds_per_iteration": per_iteration,
        "median_episode_seconds": float(np.nanmedian(evaluate)),
        "seconds_per_start_episode": start_cost,
        "start_episodes": start_episodes,
        "estimate_full_run_seconds": full,
        "estimate_assumes": (
            "10 seeds x 2 tuners x 50 iterations and 21 vectors x 10 starts of 10-s episodes, "
            f"{args.workers} worker(s); per-iteration and per-start costs measured here, "
            f"scaled linearly from {args.duration:g}-s episodes"
        ),
    }


def _print_claims(result: Mapping[str, Any]) -> None:
    print("\nclaims (paper -> measured)")
    mark = {True: "holds", False: "DOES NOT HOLD", None: "(descriptive)"}
    for c in result["claims"]:
        print(f"  {c['claim']}\n      {c['measured']}  [{mark[c['holds']]}]")
    g = result["gait"]
    print(f"\ngait: step time {g['step_time']:.3f} s, speed {g['speed']:.3f} m/s")
    for name, v in result["figure_vectors"].items():
        print(f"  {name}: {v['cadence_explanation']}")
    t = result["timing"]
    print(
        f"\n{t['wall_seconds']:.0f} s wall; {t['seconds_per_iteration']:.2f} s per iteration; "
        f"full run estimate {t['estimate_full_run_seconds'] / 60:.0f} min ({t['estimate_assumes']})"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the experiment; the exit code (0 done, 2 bad usage, 3 another gains-gym error)."""
    from gains_core.errors import GainsGymError, InvalidConfiguration, UnknownName

    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    _check(args, parser)
    try:
        return _experiment(args, argv)
    except (InvalidConfiguration, UnknownName) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except GainsGymError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 3


def _experiment(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from benchmarks import _amber_report as R
    from benchmarks._amber_cadence import gait_cadence
    from benchmarks._amber_runs import LEVEL_NAMES
    from gains_gym.envs.amber import PAPER_GAINS
    from robots.amber.gait import load_gait
    from robots.amber.hardware import PRESETS

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    phases: dict[str, float] = {}
    t0 = time.perf_counter()
    runs = _run_cells(_spec(args), args, out)
    phases["tuning"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    vectors = {
        (label, r["seed"]): r["iterations"][-1]["best"] for label in runs for r in runs[label]
    }
    vectors[("paper", None)] = PAPER_GAINS.tolist()
    starts, start_episodes = _run_starts(vectors, args)
    phases["starts"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    finals, finals_summary = _finals(runs, starts)
    from benchmarks._amber_summary import starts_summary

    result: dict[str, Any] = {
        "benchmark": "amber_experiment",
        "command": "python -m benchmarks.amber_experiment " + " ".join(argv),
        "config": {k: v for k, v in vars(args).items() if k not in ("out", "fresh")},
        "hardware": asdict(PRESETS[args.preset]),
        "seeding": SEEDING,
        "labels": LEVEL_NAMES,
        "gait": gait_cadence(load_gait()),
        "runs": runs,
        "aggregate": {label: _aggregate(r, args.iterations) for label, r in runs.items()},
        "paired": _paired(runs, args),
        "finals": finals,
        "finals_summary": finals_summary,
        "paper_gains": {
            "gains": PAPER_GAINS.tolist(),
            "starts": starts[("paper", None)],
            "summary": starts_summary(starts[("paper", None)]),
        },
        "cadence_correlations": _correlations([s for s in starts.values()]),
    }
    figure_vectors = _figure_vectors(runs, args)
    result["figure_vectors"] = figure_vectors
    result["figures"] = _figures(result, runs, figure_vectors, out, args)
    phases["figures"] = time.perf_counter() - t0
    result["timing"] = _timing(runs, args, phases, start_episodes)
    result["claims"] = R.claims(result)
    clean = _clean(result)
    (out / "amber_experiment.json").write_text(json.dumps(clean, indent=1))
    (out / "report.md").write_text(R.report(clean))
    _print_claims(clean)
    print(f"\nwrote {out / 'amber_experiment.json'}, {out / 'report.md'} and the figures")
    return 0


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
