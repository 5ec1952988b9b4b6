"""How Cassie's swing foot lands with a gait library: strike speed and phase, chatter.

For a gait library (``--library``, default the package's), the paper's learned gains and
the corners of its box walk ``--duration`` s at constant commands (``--commands``, m/s),
with the hardware model (``lab``) and without it (``ideal``), seed ``--seed``. Per episode:
the outcome (:func:`gains_gym.envs.cassie.cassie_outcome`), the swing toe's downward speed
at strike (``landing_speed``, mean over the strikes after the first two), the step phase
of the strikes (``strike_phase``: 1 is when the gait lands, below 1 early), how much of the
landing speed is the pelvis coming down (``pelvis_descent``, its downward speed at strike;
the rest is the swing leg's own motion), torque chatter, the fraction of time a motor is at
its bound and the tuned-output RMS. ``--spring-compensation K``, ``--swing-compensation K``
and ``--hold-swing-springs`` / ``--no-hold-swing-springs`` change the controller's
stance-spring compensations and its swing-spring rows (``ControllerConfig``; unset: the
package controller's defaults, the swing leg shortened by the stance springs' measured
shortening and the swing springs held).

The package library lands softly (0.3 m/s over the last 15 % of the step). The earlier,
hard-landing design (0.8 m/s at touchdown) comes from the gait optimizer's options, e.g. a
sub-grid around the commands (a few minutes on one core)::

    python -m robots.cassie.gait_library generate --vx-min -0.2 --vx-max 0.6 \\
        --vx-step 0.2 --vy-max 0.2 --vy-step 0.2 --landing-speed 0.8 \\
        --landing-fraction 0 --clearance-profile sine --out hard.npz \\
        --checkpoint hard_checkpoints

Run (``--workers``: episodes in parallel processes)::

    python benchmarks/cassie_landing.py [--library hard.npz] [--duration 5] [--json out.json]
                                        [--swing-compensation 0] [--no-hold-swing-springs]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
if not __package__:  # run as a file: make `benchmarks.` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

COMMANDS = ("0,0", "0.5,0", "0,0.2")


def episode(
    library: str | None,
    gains: str,
    hardware: str,
    command,
    duration,
    seed,
    spring_compensation: float | None = None,
    swing_compensation: float | None = None,
    hold_swing_springs: bool | None = None,
) -> dict:
    """One episode's landing figures (``gains``: ``learned``, ``low`` or ``high``; a
    controller option None: the ``ControllerConfig`` default)."""
    import numpy as np

    from gains_core.spaces import cassie_space
    from gains_gym.envs.cassie import PAPER_GAINS_IN_BOX, cassie_metrics, cassie_outcome
    from robots.cassie.controller import ControllerConfig
    from robots.cassie.gait_library import GaitLibrary
    from robots.cassie.hardware import preset
    from robots.cassie.simulate import simulate

    space = cassie_space()
    g = {"learned": PAPER_GAINS_IN_BOX, "low": space.low, "high": space.high}[gains]
    lib = GaitLibrary.load(library) if library else GaitLibrary.load()
    hw = preset(hardware)
    given = {
        "spring_compensation": spring_compensation,
        "swing_compensation": swing_compensation,
        "hold_swing_springs": hold_swing_springs,
    }
    config = ControllerConfig(**{k: x for k, x in given.items() if x is not None})
    tr = simulate(
        g, duration=duration, command=command, hardware=hw, seed=seed, library=lib, config=config
    )
    m = cassie_metrics(tr)
    vz = np.asarray(tr.extra["impact_vertical_velocity"])[2:]
    phase = np.asarray(tr.extra["impact_phase"])[2:]
    pelvis = np.asarray(tr.extra["impact_pelvis_vertical_velocity"])[2:]
    return {
        "gains": gains,
        "hardware": hardware,
        "command": list(command),
        "outcome": cassie_outcome(m),
        "landing_speed": float(np.mean(-vz)) if vz.size else float("nan"),
        "strike_phase": float(np.mean(phase)) if phase.size else float("nan"),
        "pelvis_descent": float(np.mean(-pelvis)) if pelvis.size else float("nan"),
        "torque_chatter": m["torque_chatter"],
        "saturation_fraction": m["saturation_fraction"],
        "tuned_rms_mrad": 1e3 * m["tuned_rms"],
    }


def _episode_job(job: tuple) -> dict:
    """:func:`episode` of one job's arguments (picklable for the workers)."""
    return episode(*job)


def main(argv: list[str] | None = None) -> list[dict]:
    from benchmarks._cli import count, index, seconds
    from robots.cassie.hardware import PRESETS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--library", default=None, help="a gait library .npz (default: the package's)"
    )
    parser.add_argument("--commands", nargs="+", default=list(COMMANDS), help="vx,vy [m/s]")
    parser.add_argument("--gains", nargs="+", default=["learned", "low", "high"])
    parser.add_argument("--hardware", nargs="+", default=["lab", "ideal"], choices=sorted(PRESETS))
    parser.add_argument("--duration", type=seconds, default=5.0)
    parser.add_argument("--seed", type=index, default=1)
    parser.add_argument("--workers", type=count, default=1)
    parser.add_argument("--spring-compensation", type=float, default=None)
    parser.add_argument("--swing-compensation", type=float, default=None)
    parser.add_argument("--hold-swing-springs", action=argparse.BooleanOptionalAction)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    commands = [tuple(float(x) for x in c.split(",")) for c in args.commands]
    jobs = [
        (
            args.library,
            g,
            h,
            c,
            args.duration,
            args.seed,
            args.spring_compensation,
            args.swing_compensation,
            args.hold_swing_springs,
        )
        for h in args.hardware
        for c in commands
        for g in args.gains
    ]
    from benchmarks._parallel import parallel_map

    rows = parallel_map(_episode_job, jobs, workers=args.workers)
    options = {
        "spring compensation": args.spring_compensation,
        "swing compensation": args.swing_compensation,
        "swing springs held": args.hold_swing_springs,
    }
    comp = "".join(f", {k} {x}" for k, x in options.items() if x is not None)
    print(f"landings with {args.library or 'the package gait library'}, {args.duration:g} s{comp}")
    print(
        f"  {'hardware':<8} {'command':<10} {'gains':<8} {'outcome':<8} {'landing':>8} "
        f"{'pelvis':>10} {'phase':>6} {'chatter':>8} {'at bound':>9} {'RMS':>6}"
    )
    for r in rows:
        cmd = ",".join(f"{x:g}" for x in r["command"])
        print(
            f"  {r['hardware']:<8} {cmd:<10} {r['gains']:<8} {r['outcome']:<8} "
            f"{r['landing_speed']:>6.2f} m/s {r['pelvis_descent']:>6.2f} m/s "
            f"{r['strike_phase']:>5.2f} "
            f"{r['torque_chatter']:>6.2f} Nm {100 * r['saturation_fraction']:>7.1f} % "
            f"{r['tuned_rms_mrad']:>5.1f}"
        )
    print(
        "  (landing: the swing toe's mean downward speed at strike; pelvis: the pelvis's part"
        " of it; RMS: tuned outputs, mrad)"
    )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return rows


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
