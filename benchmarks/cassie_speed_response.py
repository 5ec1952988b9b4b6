"""How Cassie's walked speed follows the joystick-like command schedule.

The paper's learned gains (or the box's corners, ``--gains``) walk the environment's
default schedule (:data:`gains_gym.envs.cassie.DEFAULT_COMMAND`: in place, 0.3 m/s forward
from 2 s, in place again from 6 s) for ``--seeds`` seeded 10 s episodes under ``--hardware``.
Per step, the pelvis's true forward speed averaged over the step (the distance between
its positions at two strikes over their interval); per episode, the overshoot (the largest
step speed during the forward segment over its command, minus 1), the largest backward
step speed after the return to 0 (the undershoot) and, after each change, the steps until
the step speed stays within 0.05 m/s of the new command for the rest of the segment.
Prints the table and the step speeds of the first seed; writes JSON (``--json``). Run::

    python benchmarks/cassie_speed_response.py [--seeds 4] [--hardware lab] [--json out.json]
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

TOLERANCE = 0.05  # [m/s] a step speed this close to the command has settled


def _settle(times, speeds, t0: float, t1: float, target: float) -> int | None:
    """Steps ending in ``(t0, t1]`` until every later one there is within TOLERANCE of
    ``target`` (None: not by ``t1``)."""
    after = [(t, s) for t, s in zip(times, speeds, strict=True) if t0 < t <= t1]
    for i in range(len(after)):
        if all(abs(s - target) <= TOLERANCE for _, s in after[i:]):
            return i + 1
    return None


def episode(gains: str, hardware: str, seed: int) -> dict:
    """One 10 s episode on the default schedule: step speeds and the response figures."""
    import numpy as np

    from gains_core.spaces import cassie_space
    from gains_gym.envs.cassie import (
        DEFAULT_COMMAND,
        PAPER_GAINS_IN_BOX,
        cassie_metrics,
        cassie_outcome,
    )
    from robots.cassie.hardware import PRESETS
    from robots.cassie.simulate import simulate

    space = cassie_space()
    g = {"learned": PAPER_GAINS_IN_BOX, "low": space.low, "high": space.high}[gains]
    _, (t_fwd, v_fwd, _), (t_back, v_back, _) = DEFAULT_COMMAND
    tr = simulate(g, duration=10.0, command=DEFAULT_COMMAND, hardware=PRESETS[hardware], seed=seed)
    t, x = np.asarray(tr.t), np.asarray(tr.base)[:, 0]
    strikes = np.asarray(tr.impacts)
    xs = np.interp(strikes, t, x)
    speeds = (np.diff(xs) / np.diff(strikes)).tolist()
    ends = strikes[1:].tolist()  # each step speed belongs to the strike that ends it
    forward = [s for e, s in zip(ends, speeds, strict=True) if t_fwd < e <= t_back]
    back = [s for e, s in zip(ends, speeds, strict=True) if e > t_back]
    return {
        "gains": gains,
        "hardware": hardware,
        "seed": seed,
        "outcome": cassie_outcome(cassie_metrics(tr)),
        "step_end": ends,
        "step_speed": speeds,
        "overshoot": max(forward) / v_fwd - 1.0 if forward else float("nan"),
        "undershoot": -min(back) if back else float("nan"),
        "settle_forward": _settle(ends, speeds, t_fwd, t_back, v_fwd),
        "settle_back": _settle(ends, speeds, t_back, float("inf"), v_back),
    }


def _episode_job(job: tuple) -> dict:
    """:func:`episode` of one job's arguments (picklable for the workers)."""
    return episode(*job)


def main(argv: list[str] | None = None) -> list[dict]:
    from benchmarks._cli import count, index

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--gains", nargs="+", default=["learned"], choices=("learned", "low", "high")
    )
    parser.add_argument("--hardware", default="lab")
    parser.add_argument("--seeds", type=count, default=4)
    parser.add_argument("--first-seed", type=index, default=100)
    parser.add_argument("--workers", type=count, default=1)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.workers < 1:
        parser.error("need seeds >= 1 and workers >= 1")
    jobs = [
        (g, args.hardware, s)
        for g in args.gains
        for s in range(args.first_seed, args.first_seed + args.seeds)
    ]
    from benchmarks._parallel import parallel_map

    rows = parallel_map(_episode_job, jobs, workers=args.workers)
    print(
        f"speed response on the default schedule (0 -> 0.3 m/s at 2 s -> 0 at 6 s), {args.hardware}"
    )
    print(f"  {'gains':<8} {'seed':>4} {'outcome':<8} {'overshoot':>9} {'undershoot':>10} "
          f"{'settle fwd':>10} {'settle back':>11}")  # fmt: skip
    for r in rows:
        print(
            f"  {r['gains']:<8} {r['seed']:>4} {r['outcome']:<8} {100 * r['overshoot']:>7.0f} % "
            f"{r['undershoot']:>6.2f} m/s {r['settle_forward']!s:>10} {r['settle_back']!s:>11}"
        )
    first = rows[0]
    print(f"  step speeds [m/s] of {first['gains']}, seed {first['seed']}: "
          + " ".join(f"{s:.2f}" for s in first["step_speed"]))  # fmt: skip
    print(f"  (settle: steps until the step speed stays within {TOLERANCE} m/s of the command)")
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
