"""Which part of a robot's sim-to-real gap does what to one gain vector: the ``lab``
preset with one effect switched off at a time, and ``ideal`` with one switched on.

For ``--robot`` (``amber`` or ``cassie``), the gains ``--gains`` (default the paper's
learned gains; Cassie's clipped into the box) and each variant of :func:`variants` (``lab``;
``lab`` with one effect of :data:`EFFECTS` given the ``ideal`` preset's values; ``ideal``;
``ideal`` with one effect of ``lab``), ``--starts`` seeded episodes of ``--duration`` s (the
robot's problem of seed 0, episode indices ``--first-episode ...``: the same launch and
sensor-noise draws for every variant) are classed by the robot's outcome
(:func:`gains_gym.envs.amber.amber_outcome`, :func:`gains_gym.envs.cassie.cassie_outcome`).
Printed per variant: how many walk, the time at a torque limit (mean and its paired
difference from the variant's base preset, with its standard error), the share of those
saturated ticks within :data:`gains_gym.metrics.STRIKE_TRANSIENT` s after a foot strike
(from ``saturation_fraction`` and ``sustained_saturation``), the step time over the
first three steps and the last five, the walked speed, the torque chatter and the tracking
RMS (Cassie: of its tuned outputs). Effects interact (on AMBER's learned gains the gear
trains and the friction each speed the walk up and together run it away unless the boom
holds it back), so both directions are shown. Run::

    python -m benchmarks.gap_ablation [--robot amber] [--gains learned | a1 ..] [--starts 10]
                                      [--duration 10] [--workers 2] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file: the repository root on the path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

#: Each robot's effects, as groups of its ``HardwareModel`` fields
#: (:mod:`robots.amber.hardware`, :mod:`robots.cassie.hardware`).
EFFECTS: dict[str, dict[str, tuple[str, ...]]] = {
    "amber": {
        "latency": ("delay_ticks",),
        "sensing": ("encoder_bits", "position_resolution", "velocity_cutoff", "angle_noise"),
        "friction": ("joint_damping", "joint_friction", "friction_load_fraction"),
        "load friction": ("friction_load_fraction",),
        "torso mass": ("torso_mass_error",),
        "boom": ("boom_mass", "boom_drag"),
        "launch": ("start_angle_noise", "start_rate_noise"),
        "gear compliance": ("transmission_stiffness", "transmission_damping"),
    },
    "cassie": {
        "latency": ("delay_ticks",),
        "encoders and filters": ("encoder_bits", "velocity_cutoff"),
        "imu": ("imu",),
        "estimator": ("estimator",),
        "torque-speed limits": ("torque_speed_limit",),
        "believed springs": ("model_spring_stiffness",),
        "friction": ("joint_friction",),
        "pelvis mass": ("pelvis_mass_error",),
    },
}
#: Cassie's IMU is read by its estimator alone: switching one on without the other does
#: nothing, so ``imu`` and ``estimator`` also come together.
EFFECTS["cassie"]["imu and estimator"] = ("imu", "estimator")
PRELOAD = ("numpy", "mujoco", "pinocchio", "gains_gym.problems", "benchmarks._amber_runs")


def variants(robot: str) -> dict[str, tuple[str, tuple[str, ...]]]:
    """``{name: (base preset, fields given the other preset's values)}`` of ``robot``:
    ``"lab"``, ``"lab - <effect>"``, ``"ideal"``, ``"ideal + <effect>"``."""
    effects = EFFECTS[robot]
    return {
        "lab": ("lab", ()),
        **{f"lab - {e}": ("lab", f) for e, f in effects.items()},
        "ideal": ("ideal", ()),
        **{f"ideal + {e}": ("ideal", f) for e, f in effects.items()},
    }


def hardware(robot: str, variant: str):
    """The ``HardwareModel`` of ``robot``'s ``variant`` (:func:`variants`)."""
    from dataclasses import replace
    from importlib import import_module

    presets = import_module(f"robots.{robot}.hardware").PRESETS
    base, names = variants(robot)[variant]
    start, other = presets[base], presets["ideal" if base == "lab" else "lab"]
    return replace(start, **{n: getattr(other, n) for n in names})


def run_variant(job: dict) -> list[dict]:
    """The episodes of one variant: ``job["gains"]`` on ``job["robot"]``'s problem of seed 0
    under ``hardware(robot, job["variant"])``, episode indices ``job["episodes"]``,
    ``job["duration"]`` s each; per episode its outcome and the figures the table prints."""
    import numpy as np

    from benchmarks._amber_runs import outcome_function
    from gains_gym.problems import make_problem

    robot, gains = job["robot"], np.asarray(job["gains"], float)
    classify = outcome_function(robot)
    problem = make_problem(
        robot, seed=0, duration=float(job["duration"]), hardware=hardware(robot, job["variant"])
    )
    rows = []
    try:
        for k in job["episodes"]:
            metrics = problem.evaluate(gains, iteration=k).metrics
            steps = np.diff(np.asarray(problem.env.unwrapped.last_trajectory.impacts, float))
            total, sustained = metrics["saturation_fraction"], metrics["sustained_saturation"]
            rows.append({
                "variant": job["variant"], "episode": int(k), "outcome": classify(metrics),
                "saturation_fraction": float(total),
                # the share of the saturated ticks that lie in a strike's transient
                "post_impact_share": float((total - sustained) / total) if total > 0 else 0.0,
                "first_step_time": float(steps[:3].mean()) if len(steps) else float("nan"),
                "last_step_time": float(steps[-5:].mean()) if len(steps) else float("nan"),
                "speed": float(metrics["speed"]),
                "torque_chatter": float(metrics["torque_chatter"]),
                "tracking_rms": float(metrics.get("tuned_rms", metrics["tracking_rms"])),
            })  # fmt: skip
    finally:
        problem.close()
    return rows


def summarize(records: list[dict], robot: str, names) -> dict:
    """Per variant: walk count, means, and the paired saturation difference from its base
    preset (``saturation_minus_base``, when the base preset was run)."""
    import numpy as np

    by = {v: sorted((r for r in records if r["variant"] == v), key=lambda r: r["episode"])
          for v in names}  # fmt: skip
    sat = {v: np.array([r["saturation_fraction"] for r in rs]) for v, rs in by.items()}
    table = variants(robot)
    out = {}
    for v, rs in by.items():
        entry = {
            "walks": sum(r["outcome"] == "walk" for r in rs),
            "starts": len(rs),
            "outcomes": [r["outcome"] for r in rs],
            **{k: float(np.mean([r[k] for r in rs])) for k in (
                "saturation_fraction", "post_impact_share", "first_step_time",
                "last_step_time", "speed", "torque_chatter", "tracking_rms")},
        }  # fmt: skip
        base = table[v][0]
        if v != base and base in sat and len(sat[base]) == len(sat[v]):
            d = sat[v] - sat[base]
            se = float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("nan")
            entry["saturation_minus_base"] = [float(d.mean()), se]
        out[v] = entry
    return out


def format_table(summary: dict, robot: str, gains, starts: int, duration: float) -> str:
    from gains_gym.metrics import STRIKE_TRANSIENT

    rms = "tuned RMS" if robot == "cassie" else "RMS"
    lines = [
        f"{robot}, gains {list(map(float, gains))}, {starts} seeded starts of {duration:g} s "
        f"(saturation: time at a torque limit; post-impact: share of it within "
        f"{STRIKE_TRANSIENT:g} s of a strike)",
        f"  {'variant':<32}{'walks':>7}{'saturation':>12}{'- base':>18}{'post-impact':>13}"
        f"{'step first 3':>14}{'last 5':>8}{'speed':>8}{'chatter':>9}{rms:>10}",
    ]
    for v, e in summary.items():
        diff = e.get("saturation_minus_base")
        d = f"{diff[0]:+.3f} ± {diff[1]:.3f}" if diff else ""
        lines.append(
            f"  {v:<32}{e['walks']:>4}/{e['starts']:<2}{e['saturation_fraction']:>12.3f}"
            f"{d:>18}{e['post_impact_share']:>13.2f}{e['first_step_time']:>12.3f} s"
            f"{e['last_step_time']:>8.3f}{e['speed']:>8.3f}{e['torque_chatter']:>9.2f}"
            f"{e['tracking_rms']:>10.4f}"
        )
    return "\n".join(lines)


def _gains(robot: str, given: list[str], parser: argparse.ArgumentParser) -> list[float]:
    """``--gains``: ``learned`` or one number per gain, inside the robot's box."""
    from gains_core.errors import InvalidGains
    from gains_core.spaces import amber_space, cassie_space

    space = amber_space() if robot == "amber" else cassie_space()
    if given == ["learned"]:
        if robot == "amber":
            from gains_gym.envs.amber import PAPER_GAINS
        else:
            from gains_gym.envs.cassie import PAPER_GAINS_IN_BOX as PAPER_GAINS
        return [float(g) for g in PAPER_GAINS]
    try:
        gains = [float(g) for g in given]
    except ValueError:
        parser.error(f"--gains takes 'learned' or {space.dim} numbers")
    if len(gains) != space.dim:
        parser.error(f"--gains takes {space.dim} numbers for {robot}, got {len(gains)}")
    try:
        space.validate(gains)
    except InvalidGains as err:
        parser.error(str(err))
    return gains


def main(argv=None) -> dict:
    from benchmarks._cli import count, index, seconds
    from benchmarks._parallel import parallel_map

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="amber", choices=sorted(EFFECTS))
    parser.add_argument("--gains", nargs="+", default=["learned"])
    parser.add_argument("--starts", type=count, default=10)
    parser.add_argument("--first-episode", type=index, default=20_000)
    parser.add_argument("--duration", type=seconds, default=10.0)
    parser.add_argument("--variants", nargs="+", default=None, help="default: all of the robot's")
    parser.add_argument("--workers", type=count, default=2)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if args.starts < 1 or args.duration <= 0 or args.workers < 1:
        parser.error("need starts >= 1, duration > 0, workers >= 1")
    table = variants(args.robot)
    names = args.variants or list(table)
    unknown = [v for v in names if v not in table]
    if unknown:
        parser.error(f"unknown variants {unknown}; {args.robot}'s: {', '.join(table)}")
    gains = _gains(args.robot, args.gains, parser)
    episodes = [args.first_episode + k for k in range(args.starts)]
    jobs = [{"robot": args.robot, "variant": v, "gains": gains, "duration": args.duration,
             "episodes": episodes} for v in names]  # fmt: skip
    start = time.perf_counter()
    rows = parallel_map(run_variant, jobs, workers=args.workers, preload=PRELOAD)
    records = [r for rs in rows for r in rs]
    summary = summarize(records, args.robot, names)
    print(format_table(summary, args.robot, gains, args.starts, args.duration))
    print(f"{len(records)} episodes, {time.perf_counter() - start:.0f} s wall")
    report = {"robot": args.robot, "gains": gains, "episodes": episodes,
              "duration": args.duration, "variants": summary, "records": records}  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    return report


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
