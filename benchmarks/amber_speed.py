"""Speed of AMBER's CLF-QP+ and of a 10 s episode at 2 kHz, on one core.

Prints (and writes as JSON with ``--json``):

* the solver call alone on a fixed state of the orbit, ``--repeats`` calls: median and 90th
  percentile, as the tick makes it (PIQP's dense solver kept,
  :class:`robots.control.qp.PiqpDense`) and through ``qpsolvers``
  (:func:`robots.control.qp.solve`, the same solution bit for bit) beside it;
* for each mode -- ``every_tick_solver`` (every tick goes through the QP solver, the default) and
  ``interior_shortcut`` (the unconstrained minimizer when it is inside the torque box, the
  solver otherwise; same solution) -- a ``--duration`` s episode with the paper's learned
  gains: the CLF-QP+ per tick (build + solve, median and p90), the real-time factor
  (simulated time / wall time) and the split of the wall time: dynamics (Pinocchio,
  constrained dynamics, outputs and Lie derivatives), qp (CLF and QP build + solve),
  simulation (sensors, MuJoCo step, contacts, recording).

Each episode runs ``--repeat`` times; the fastest run is reported (the least disturbed
by other processes on a shared machine), with the median run beside it, and the
real-time factor a tick of median cost would give (``real_time_factor_from_medians``).
Run::

    python benchmarks/amber_speed.py [--duration 10] [--solver piqp] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _episodes(gains, config, gait, dyn, repeat: int) -> dict:
    import numpy as np

    from robots.amber.simulate import simulate

    runs = []
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        tr = simulate(gains, config, gait=gait, dynamics=dyn)
        runs.append((time.perf_counter() - t0, tr))
    walls = sorted(w for w, _ in runs)
    wall, traj = min(runs, key=lambda r: r[0])
    ticks = len(traj.t)
    qp_tick = np.asarray(traj.extra["qp_time"]) * 1e6
    medians = {
        k: float(np.median(traj.extra[f"{k}_time"]) * 1e6) for k in ("dynamics", "qp", "simulation")
    }
    return {
        "simulated_s": traj.duration,
        "ticks": ticks,
        "steps": len(traj.impacts),
        "fell": bool(traj.fell),
        "wall_s": wall,
        "real_time_factor": traj.duration / wall,
        "real_time_factor_median_run": traj.duration / walls[len(walls) // 2],
        "clf_qp_per_tick_median_us": float(np.median(qp_tick)),
        "clf_qp_per_tick_p90_us": float(np.percentile(qp_tick, 90)),
        **{f"{k}_s": float(v) for k, v in traj.timings.items()},
        **{
            f"{k}_us_per_tick": 1e6 * float(v) / max(ticks, 1)
            for k, v in traj.timings.items()
            if k != "total"
        },
        **{f"{k}_median_us_per_tick": v for k, v in medians.items()},
        "real_time_factor_from_medians": 1e6
        * traj.duration
        / max(ticks - 1, 1)
        / sum(medians.values()),
    }


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count, seconds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=seconds, default=10.0)
    parser.add_argument("--solver", default="piqp")
    parser.add_argument("--repeats", type=count, default=5000, help="solver calls timed")
    parser.add_argument("--repeat", type=count, default=3, help="episodes timed per mode")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    import numpy as np

    from gains_gym.envs.amber import PAPER_GAINS
    from robots.amber.controller import AmberController
    from robots.amber.dynamics import AmberDynamics
    from robots.amber.gait import load_gait
    from robots.amber.simulate import SimulationConfig, simulate
    from robots.control.qp import PiqpDense, solve

    gait = load_gait()
    dyn = AmberDynamics()
    simulate(PAPER_GAINS, SimulationConfig(duration=0.2, solver=args.solver), dynamics=dyn)

    # The solver call alone, on one state near the orbit.
    ctrl = AmberController(gait, PAPER_GAINS, dynamics=dyn, solver=args.solver)
    q, v = gait.initial_state()
    out = ctrl.outputs.evaluate(q, v, 0)
    problem = ctrl.qp.build(np.r_[out.y, out.dy] + 0.01, out.lf2y, out.lglfy)
    times = np.array([solve(problem, args.solver).solve_time for _ in range(args.repeats)])
    dense = PiqpDense()
    kept = np.array(
        [
            dense.solve(problem.P, problem.q, lb=problem.lb, ub=problem.ub).solve_time
            for _ in range(args.repeats)
        ]
    )
    res = {
        "solver": args.solver,
        "qp_solver_call_median_us": float(np.median(kept) * 1e6),
        "qp_solver_call_p90_us": float(np.percentile(kept, 90) * 1e6),
        "qpsolvers_call_median_us": float(np.median(times) * 1e6),
        "qpsolvers_call_p90_us": float(np.percentile(times, 90) * 1e6),
    }
    for mode, shortcut in (("every_tick_solver", False), ("interior_shortcut", True)):
        config = SimulationConfig(
            duration=args.duration, solver=args.solver, qp_interior_shortcut=shortcut
        )
        res[mode] = _episodes(PAPER_GAINS, config, gait, dyn, args.repeat)
    res["load_average_1min"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else None

    for k, val in res.items():
        if isinstance(val, dict):
            print(f"{k}:")
            for kk, vv in val.items():
                print(f"  {kk:>34}: {vv:.3f}" if isinstance(vv, float) else f"  {kk:>34}: {vv}")
        else:
            print(f"{k:>36}: {val:.3f}" if isinstance(val, float) else f"{k:>36}: {val}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)
    return res


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
