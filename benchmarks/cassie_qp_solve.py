"""Median ID-CLF-QP+ solve time per control tick on Cassie (one core).

Walks Cassie in place for a few seconds under the paper's gains and reports, per tick,
the QP solve time (the condensed ID-CLF-QP+ by PIQP's dense solver, the call's wall
time), the time to build the QP (dynamics, outputs, assembly) and the MuJoCo step. Run::

    python benchmarks/cassie_qp_solve.py [--duration 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main() -> None:
    from benchmarks._cli import seconds

    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=seconds, default=2.0)
    parser.add_argument("--vx", type=float, default=0.0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    import mujoco
    import numpy as np

    from robots.cassie.controller import PAPER_GAINS, CassieController
    from robots.cassie.dynamics import CassieDynamics, mujoco_to_pinocchio
    from robots.cassie.gait_library import GaitLibrary
    from robots.cassie.model import load_mujoco
    from robots.cassie.simulate import rigid_to_mujoco

    lib = GaitLibrary.load()
    m = load_mujoco()
    d = mujoco.MjData(m)
    dyn = CassieDynamics()
    ctrl = CassieController(PAPER_GAINS, lib, dynamics=dyn)
    ctrl.reset(0, 0.0, (args.vx, 0.0))
    d.qpos[:], d.qvel[:] = rigid_to_mujoco(dyn, ctrl.gait.q0, ctrl.gait.v0)
    n = int(args.duration / m.opt.timestep)
    solve, build, step = [], [], []
    for k in range(n):
        t = k * m.opt.timestep
        t0 = time.perf_counter()
        q, v = mujoco_to_pinocchio(d.qpos, d.qvel)
        u, info = ctrl.compute(t, q, v, d.qvel[:2])
        t1 = time.perf_counter()
        d.ctrl[:] = u / np.array([a.gear[0] for a in (m.actuator(i) for i in range(m.nu))])
        mujoco.mj_step(m, d)
        t2 = time.perf_counter()
        solve.append(info["qp_time"])
        build.append(t1 - t0 - info["qp_time"])
        step.append(t2 - t1)
        if ctrl.phase(t) >= 1.0:  # keep stepping in place without strike detection
            ctrl.switch_stance(t, d.qpos[:2].copy(), 0.0)
    res = {
        "ticks": n,
        "qp_variables": int(info["qp"].P.shape[0]),
        "median_qp_solve_us": 1e6 * float(np.median(solve)),
        "p90_qp_solve_us": 1e6 * float(np.percentile(solve, 90)),
        "median_build_us": 1e6 * float(np.median(build)),
        "median_mujoco_step_us": 1e6 * float(np.median(step)),
        "qp_failures": ctrl.qp_failures,
        "goal_us": 300.0,
    }
    for k, v in res.items():
        print(f"{k:>24}: {v:.1f}" if isinstance(v, float) else f"{k:>24}: {v}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
