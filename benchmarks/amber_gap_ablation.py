"""Which part of AMBER's sim-to-real gap does what to one gain vector: the ``lab`` preset
with one effect switched off at a time.

For the gains ``--gains`` (default the paper's learned gains) and each variant of
:data:`VARIANTS` (``lab``; ``lab`` with one effect of :data:`EFFECTS` set to the ``ideal``
preset's values; ``ideal``; ``ideal`` with one effect of ``lab``), ``--starts`` seeded
episodes of ``--duration`` s (:func:`robots.amber.simulate.simulate` with seeds ``--first-
seed``, ``--first-seed + 1``, ...: the same launch and sensor noise draws for every variant)
are classed by :func:`gains_gym.envs.amber.amber_outcome`. Printed per variant: how many
walk, the time at a torque limit (mean and its paired difference from the variant's base
preset, ``lab`` or ``ideal``, with its
standard error), the share of those saturated ticks that fall within ``POST_IMPACT`` s after
a foot strike, the step time over the first three steps and the last five, the walked speed,
the torque chatter and the tracking RMS. Effects interact (on the learned gains, the gear
trains and the friction each speed the walk up, and together run it away unless the boom
holds it back), so both directions are shown. Run::

    python -m benchmarks.amber_gap_ablation [--gains learned | a1 .. a6] [--starts 10]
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

#: The effects of the gap, as groups of :class:`robots.amber.hardware.HardwareModel` fields.
EFFECTS: dict[str, tuple[str, ...]] = {
    "latency": ("delay_ticks",),
    "sensing": ("encoder_bits", "position_resolution", "velocity_cutoff", "angle_noise"),
    "friction": ("joint_damping", "joint_friction", "friction_load_fraction"),
    "load friction": ("friction_load_fraction",),
    "torso mass": ("torso_mass_error",),
    "boom": ("boom_mass", "boom_drag"),
    "launch": ("start_angle_noise", "start_rate_noise"),
    "gear compliance": ("transmission_stiffness", "transmission_damping"),
}
#: The variants: ``{name: (base preset, fields given the other preset's values)}``: ``lab``
#: with one effect off (``"lab - <effect>"``), ``ideal`` with one effect on
#: (``"ideal + <effect>"``), and the two presets.
VARIANTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "lab": ("lab", ()),
    **{f"lab - {e}": ("lab", f) for e, f in EFFECTS.items()},
    "ideal": ("ideal", ()),
    **{f"ideal + {e}": ("ideal", f) for e, f in EFFECTS.items()},
}
#: Saturated ticks within this time after a foot strike count as post-impact [s].
POST_IMPACT = 0.1
PRELOAD = ("numpy", "mujoco", "pinocchio", "robots.amber.simulate")


def hardware(variant: str):
    """The :class:`robots.amber.hardware.HardwareModel` of a variant of :data:`VARIANTS`."""
    from dataclasses import fields, replace

    from robots.amber.hardware import IDEAL, LAB

    base, names = VARIANTS[variant]
    start, other = (LAB, IDEAL) if base == "lab" else (IDEAL, LAB)
    known = {f.name for f in fields(LAB)}
    return replace(start, **{n: getattr(other, n) for n in names if n in known})


def run_episode(job: dict) -> dict:
    """One episode of ``job["gains"]`` (6,) under ``job["variant"]``, seed ``job["seed"]``,
    ``job["duration"]`` s: its outcome and the figures the table prints."""
    import numpy as np

    from gains_gym.envs.amber import amber_metrics, amber_outcome
    from robots.amber.gait import load_gait
    from robots.amber.simulate import SimulationConfig, simulate

    gait = load_gait()
    config = SimulationConfig(duration=float(job["duration"]), hardware=hardware(job["variant"]))
    traj = simulate(np.asarray(job["gains"], float), config, gait=gait, seed=int(job["seed"]))
    metrics = amber_metrics(traj, duration=config.duration, gait_speed=gait.speed)
    saturated = np.any(np.abs(traj.u) >= traj.torque_limit - 1e-9, axis=1)
    strikes = np.asarray(traj.impacts, float)
    last = np.searchsorted(strikes, traj.t) - 1  # the strike before each tick (-1: none)
    since = traj.t - strikes[np.clip(last, 0, None)] if len(strikes) else np.inf + traj.t
    post = saturated & (last >= 0) & (since < POST_IMPACT)
    steps = np.diff(strikes)
    return {
        "variant": job["variant"],
        "seed": int(job["seed"]),
        "outcome": amber_outcome(metrics),
        "saturation_fraction": float(metrics["saturation_fraction"]),
        "post_impact_share": float(post.sum() / saturated.sum()) if saturated.any() else 0.0,
        "first_step_time": float(steps[:3].mean()) if len(steps) else float("nan"),
        "last_step_time": float(steps[-5:].mean()) if len(steps) else float("nan"),  # [s]
        "speed": float(metrics["speed"]),
        "torque_chatter": float(metrics["torque_chatter"]),
        "tracking_rms": float(metrics["tracking_rms"]),
    }


def summarize(records: list[dict], variants) -> dict:
    """Per variant: walk count, means, and the paired saturation difference from its base
    preset (``saturation_minus_base``, when the base preset was run)."""
    import numpy as np

    by = {v: sorted((r for r in records if r["variant"] == v), key=lambda r: r["seed"])
          for v in variants}  # fmt: skip
    bases = {
        b: np.array([r["saturation_fraction"] for r in by.get(b, [])]) for b in ("lab", "ideal")
    }
    out = {}
    for v, rs in by.items():
        sat = np.array([r["saturation_fraction"] for r in rs])
        entry = {
            "walks": sum(r["outcome"] == "walk" for r in rs),
            "starts": len(rs),
            "outcomes": [r["outcome"] for r in rs],
            **{k: float(np.mean([r[k] for r in rs])) for k in (
                "saturation_fraction", "post_impact_share", "first_step_time",
                "last_step_time", "speed", "torque_chatter", "tracking_rms")},
        }  # fmt: skip
        base = bases[VARIANTS[v][0]]
        if len(base) == len(sat) and v not in bases:
            d = sat - base
            se = float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("nan")
            entry["saturation_minus_base"] = [float(d.mean()), se]
        out[v] = entry
    return out


def format_table(summary: dict, gains, starts: int, duration: float) -> str:
    lines = [
        f"AMBER, gains {list(map(float, gains))}, {starts} seeded starts of {duration:g} s "
        f"(saturation: time at a torque limit; post-impact: share of it within "
        f"{POST_IMPACT:g} s of a strike)",
        f"  {'variant':<26}{'walks':>7}{'saturation':>12}{'- base':>18}{'post-impact':>13}"
        f"{'step first 3':>14}{'last 5':>8}{'speed':>8}{'chatter':>9}{'RMS':>8}",
    ]
    for v, e in summary.items():
        diff = e.get("saturation_minus_base")
        d = f"{diff[0]:+.3f} ± {diff[1]:.3f}" if diff else ""
        lines.append(
            f"  {v:<26}{e['walks']:>4}/{e['starts']:<2}{e['saturation_fraction']:>12.3f}"
            f"{d:>18}{e['post_impact_share']:>13.2f}{e['first_step_time']:>12.3f} s"
            f"{e['last_step_time']:>8.3f}{e['speed']:>8.3f}{e['torque_chatter']:>9.2f}"
            f"{e['tracking_rms']:>8.4f}"
        )
    return "\n".join(lines)


def main(argv=None) -> dict:
    from benchmarks._parallel import parallel_map

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gains", nargs="+", default=["learned"])
    parser.add_argument("--starts", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if args.starts < 1 or args.duration <= 0 or args.workers < 1:
        parser.error("need starts >= 1, duration > 0, workers >= 1")
    if args.gains == ["learned"]:
        from gains_gym.envs.amber import PAPER_GAINS

        gains = [float(g) for g in PAPER_GAINS]
    else:
        try:
            gains = [float(g) for g in args.gains]
        except ValueError:
            parser.error("--gains takes 'learned' or six numbers (a1 .. a6)")
        if len(gains) != 6:
            parser.error(f"--gains takes six numbers (a1 .. a6), got {len(gains)}")
    from gains_core.errors import InvalidGains
    from gains_core.spaces import amber_space

    try:
        amber_space().validate(gains)
    except InvalidGains as err:
        parser.error(str(err))
    jobs = [
        {"variant": v, "seed": args.first_seed + k, "gains": gains, "duration": args.duration}
        for v in args.variants
        for k in range(args.starts)
    ]
    start = time.perf_counter()
    records = parallel_map(run_episode, jobs, workers=args.workers, preload=PRELOAD)
    summary = summarize(records, args.variants)
    print(format_table(summary, gains, args.starts, args.duration))
    print(f"{len(jobs)} episodes, {time.perf_counter() - start:.0f} s wall")
    report = {"gains": gains, "starts": args.starts, "first_seed": args.first_seed,
              "duration": args.duration, "variants": summary, "records": records}  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    return report


if __name__ == "__main__":
    main()
