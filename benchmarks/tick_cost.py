"""The cost of one control tick against its physics and its QP, per robot, on one core.

For each robot (the paper's gains, seed 0, a ``--duration`` s episode through the robot's
``simulate`` with its defaults, then again with the ideal hardware), in one run pinned to
one core:

* ``bare_step_us``: the median of a bare ``mj_step`` of the episode's own plant (its model
  with the hardware preset's plant effects: AMBER's compliant gear trains, 11 degrees of
  freedom, and load-dependent friction; Cassie's joint friction and mass errors), replayed
  on the states it stepped from (:mod:`robots.plant_steps`, recorded with the QPs; state,
  control, step; nothing else). Until 2026-12-24 this replayed the episode's link states
  on the model file instead (the rigid model without the plant effects), which made the
  bare step of a ``lab`` episode too cheap: AMBER 6.5 against 7.9 us, Cassie without the
  friction rows;
* ``bare_solve_us``: the median of the bare solver call (PIQP's ``setup`` + ``solve`` on
  a kept solver, the data prepared beforehand) on the QPs that the episode's ticks built
  (recorded by :func:`robots.control.qp.recording` in a second, identical run);
* ``tick_us``: the median of the full tick as the episode ran it, from reading the state
  to the end of ``mj_step`` on both robots: sensing and hardware model (and Cassie's
  estimator), dynamics, outputs, QP build and solve, pushes, actuators, simulation. The
  episode's bookkeeping (the per-tick record, the strike and fall checks) is outside the
  tick on both robots since 2026-12-25; before, AMBER's tick counted all of it and
  Cassie's its IMU record and the strike check's toe velocity. AMBER's ``parts`` give
  that bookkeeping (``bookkeeping_outside_tick_us``) and ``ratio_with_bookkeeping`` the
  ratio with it;
* ``ratio = tick / (bare step + bare solve)`` and ``real_time_factor`` (simulated time /
  wall time of the episode); ``wall_per_tick_us`` is that wall time per tick (the tick
  and the episode's bookkeeping around it).

``parts`` splits the tick's median into what takes the time (medians per part, so they
need not add up exactly): AMBER's from the episode's own per-tick timers, Cassie's from
the episode's ticks replayed (state conversion; the controller with its parts timed:
Pinocchio's passes, the compiled call from them to the built QP, the solver call, the
recovery of the solution and the Python around them, over the ticks that take the
compiled call; ``mj_step``). The interior shortcut (the solver skipped when the
unconstrained minimizer is feasible: AMBER's within the torque bounds, Cassie's condensed
QP's within its bounds and friction inequalities) is reported apart. Each episode runs
``--repeat`` times, each run followed at once by its own bare measurements, and the run with the
median ratio is reported (with the smallest and largest ratio); the machine's other
load moves absolute times, much less the ratios.

``hardware_overhead`` is the default (``lab``) tick over the ``ideal`` one (no hardware
model: the exact state, no sensor, actuator or plant deviations), from ``--pairs``
episode pairs run back to back (the order alternating from pair to pair; the median
pair's ratio, with the smallest and largest, and the pairs' mean excess with its standard
error): separate runs minutes apart move that ratio by more than the hardware model
costs. Run::

    python -m benchmarks.tick_cost [--duration 3] [--repeat 3] [--pairs 9]
                                   [--robots amber cassie] [--json out.json]
"""

from __future__ import annotations

import argparse
import copy
import inspect
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _us(times) -> float:
    import numpy as np

    return 1e6 * float(np.median(np.asarray(times, dtype=float))) if len(times) else float("nan")


def _bare_solve_us(records) -> float:
    """Median of PIQP's setup + solve on each recorded QP (a kept dense solver with the
    tick's settings)."""
    import numpy as np
    import piqp

    solvers: dict = {}
    times = []
    for r in records:
        key = tuple(sorted(r.settings.items()))
        solver = solvers.get(key)
        if solver is None:
            solver = solvers[key] = piqp.DenseSolver()
            for name, value in r.settings.items():
                setattr(solver.settings, name, value)
        f = np.asfortranarray
        args = (
            f(r.P),
            r.c,
            None if r.A is None else f(r.A),
            r.b,
            None if r.G is None else f(r.G),
            None,
            r.h,
            r.lb,
            r.ub,
        )
        t0 = time.perf_counter()
        solver.setup(*args)
        solver.solve()
        times.append(time.perf_counter() - t0)
    return _us(times)


def _figures(tick, step, solve, duration, wall, ticks) -> dict:
    return {
        "bare_step_us": step,
        "bare_solve_us": solve,
        "tick_us": tick,
        "ratio": tick / (step + solve),
        "real_time_factor": duration / wall,
        # the episode's wall time per tick: the tick and what simulate does around it
        "wall_per_tick_us": 1e6 * wall / max(ticks, 1),
    }


# ---------------------------------------------------------------------- AMBER
def _paired(run, bare, repeat: int):
    """``repeat`` runs of the episode, each followed at once by its bare measurements (the
    machine's speed drifts over seconds; pairing in time keeps it out of the ratio).

    Args:
        run: ``() -> Trajectory``; bare: ``Trajectory -> (bare step, bare solve)`` [us].

    Returns:
        ``(trajectory, figures)`` of the run with the median ratio, its figures holding
        ``ratio_min``/``ratio_max`` over the runs.
    """
    runs = []
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        tr = run()
        wall = time.perf_counter() - t0
        step, solve = bare(tr)
        fig = _figures(_us(_tick_times(tr)), step, solve, tr.duration, wall, len(tr.t))
        runs.append((tr, fig))
    runs.sort(key=lambda r: r[1]["ratio"])
    tr, fig = runs[len(runs) // 2]
    fig["ratio_min"], fig["ratio_max"] = runs[0][1]["ratio"], runs[-1][1]["ratio"]
    return tr, fig


def _hardware_overhead(run_default, run_ideal, pairs: int) -> dict:
    """The tick with the default hardware model over the tick without it, measured in
    ``pairs`` back-to-back pairs of episodes, so that the machine's drift over seconds
    stays out of each pair's ratio of median ticks. The order inside a pair alternates
    (default first in the even pairs, ideal first in the odd ones), so that a drift within
    a pair, or the cost of coming second, cancels over the pairs instead of leaning every
    pair the same way.

    Returns:
        ``ratio`` (the median pair's), ``ratio_min``/``ratio_max``, ``percent_over``
        (``100 (ratio - 1)``), ``mean_percent_over`` and ``se_percent_over`` (the mean of
        the pairs' ``100 (ratio - 1)`` and its standard error), the median ticks of both
        [us] and ``pairs``.
    """
    import numpy as np

    rows = []
    for i in range(max(1, pairs)):
        if i % 2 == 0:
            a = _us(_tick_times(run_default()))
            b = _us(_tick_times(run_ideal()))
        else:
            b = _us(_tick_times(run_ideal()))
            a = _us(_tick_times(run_default()))
        rows.append((a / b, a, b))
    ratios = np.array([r[0] for r in rows])
    mid = sorted(rows)[len(rows) // 2]
    over = 100.0 * (ratios - 1.0)
    se = float(np.std(over, ddof=1) / np.sqrt(len(over))) if len(over) > 1 else float("nan")
    return {
        "ratio": mid[0],
        "percent_over": 100.0 * (mid[0] - 1.0),
        "mean_percent_over": float(np.mean(over)),
        "se_percent_over": se,
        "ratio_min": float(ratios.min()),
        "ratio_max": float(ratios.max()),
        "default_tick_us": float(np.median([r[1] for r in rows])),
        "ideal_tick_us": float(np.median([r[2] for r in rows])),
        "pairs": len(rows),
    }


def _tick_times(tr):
    ex = tr.extra
    if "tick_time" in ex:  # Cassie: reading the state to the end of mj_step
        return ex["tick_time"]
    # AMBER: the same span (simulation_time: sensing, pushes, actuators, the plant's step)
    return ex["qp_time"] + ex["dynamics_time"] + ex["simulation_time"]


def amber(duration: float, repeat: int, pairs: int = 9) -> dict:
    """AMBER's figures with the default hardware model, the ideal one, the shortcut."""
    import dataclasses

    import numpy as np

    from gains_gym.envs.amber import PAPER_GAINS
    from robots import plant_steps
    from robots.amber import hardware
    from robots.amber.gait import load_gait
    from robots.amber.simulate import SimulationConfig, simulate
    from robots.control.qp import recording

    gait = load_gait()
    simulate(PAPER_GAINS, SimulationConfig(duration=0.2), gait=gait)  # warm-up

    def case(config: SimulationConfig) -> dict:
        with recording() as qps, plant_steps.recording() as steps:
            simulate(PAPER_GAINS, config, gait=gait)

        def bare(tr):
            return plant_steps.bare_step_us(steps), _bare_solve_us(qps)

        tr, out = _paired(lambda: simulate(PAPER_GAINS, config, gait=gait), bare, repeat)
        ex, step = tr.extra, out["bare_step_us"]
        with_bookkeeping = _us(_tick_times(tr) + ex["bookkeeping_time"])
        out["ratio_with_bookkeeping"] = with_bookkeeping / (step + out["bare_solve_us"])
        # the timed run's own ticks: the solver call is part of each tick's QP time
        out["parts"] = {
            "dynamics_and_outputs_us": _us(ex["dynamics_time"]),
            "clf_and_qp_build_us": _us(ex["qp_time"] - ex["solve_time"]),
            "solver_call_in_tick_us": _us(ex["solve_time"]),
            "mj_step_us": step,
            "sensing_actuation_pushes_us": _us(ex["simulation_time"]) - step,
            "bookkeeping_outside_tick_us": _us(ex["bookkeeping_time"]),
        }
        out["ticks"], out["qp_failures"] = len(tr.t), int(np.sum(~tr.qp_ok))
        out["solver_calls"] = len(qps)
        return out

    base = SimulationConfig(duration=duration)
    res = case(base)
    ideal = dataclasses.replace(base, hardware=hardware.IDEAL)
    res["ideal"] = case(ideal)
    res["hardware_overhead"] = _hardware_overhead(
        lambda: simulate(PAPER_GAINS, base, gait=gait),
        lambda: simulate(PAPER_GAINS, ideal, gait=gait),
        pairs,
    )
    short = case(dataclasses.replace(base, qp_interior_shortcut=True))
    res["interior_shortcut"] = {
        k: short[k] for k in ("tick_us", "real_time_factor", "solver_calls", "ticks")
    }
    return res


# ---------------------------------------------------------------------- Cassie
def _cassie_ideal_kwargs():
    """``simulate`` keyword arguments of the ideal hardware, or None when ``simulate`` has
    no hardware model (then its default is ideal)."""
    from robots.cassie.simulate import simulate

    if "hardware" not in inspect.signature(simulate).parameters:
        return None
    from robots.cassie import hardware

    return {"hardware": hardware.IDEAL}


def _cassie_parts(lib, tr, model, act, gear) -> dict:
    """Medians of the tick's parts: the episode's ticks replayed (state conversion, the
    controller with its parts timed, ``mj_step`` from the recorded state). The
    controller's parts: Pinocchio's passes, the compiled call from them to the built QP
    (``tick_qp``: the bias, the sole's rows, the outputs, the desired outputs, the QP
    build), the solver call, the solution's recovery, and the Python around them."""
    import mujoco
    import numpy as np

    import robots.cassie.controller as controller_module
    from robots.cassie.controller import PAPER_GAINS, CassieController
    from robots.cassie.dynamics import mujoco_to_pinocchio

    ctrl = CassieController(PAPER_GAINS, lib)
    t: dict[str, list[float]] = {}

    def timed(obj, name: str, key: str) -> None:
        inner = getattr(obj, name)

        def call(*args, **kwargs):
            t0 = time.perf_counter()
            out = inner(*args, **kwargs)
            t.setdefault(key, []).append(time.perf_counter() - t0)
            return out

        setattr(obj, name, call)  # (a wrapper of ~0.2 us)

    kernel = controller_module.tick_qp
    timed(ctrl.dyn, "run_passes", "pinocchio")  # on the instances only
    timed(ctrl.qp, "solve", "solve")
    timed(ctrl.qp.solver, "solve", "solver")
    timed(controller_module, "tick_qp", "compiled")  # the module's name: restored below
    d = mujoco.MjData(model)
    compiled: list[bool] = []  # per tick: whether it took the compiled path
    try:
        for k in range(1, len(tr.t)):
            if int(tr.stance[k]) != ctrl.stance:
                ctrl.switch_stance(tr.t[k], tr.q[k - 1, :2], 0.0)
            d.qpos[:] = tr.q[k - 1]
            d.qvel[:] = tr.v[k - 1]
            t0 = time.perf_counter()
            q, v = mujoco_to_pinocchio(d.qpos, d.qvel)
            t1 = time.perf_counter()
            n_compiled = len(t.get("compiled", ()))
            u, _ = ctrl.compute(tr.t[k], q, v, d.qvel[:2])
            t2 = time.perf_counter()
            compiled.append(len(t.get("compiled", ())) > n_compiled)
            d.ctrl[act] = u / gear
            mujoco.mj_step(model, d)
            t3 = time.perf_counter()
            for key, dt in (("convert", t1 - t0), ("compute", t2 - t1), ("step", t3 - t2)):
                t.setdefault(key, []).append(dt)
    finally:
        controller_module.tick_qp = kernel
    # the first tick of each step takes the Python path (the post-impact correction is
    # latched there): the parts are medians over the compiled ticks, the glue per tick
    # (a median of differences stays positive under load, a difference of medians need
    # not)
    on = np.asarray(compiled)
    part = {k: np.asarray(t[k])[on] for k in ("compute", "pinocchio", "solve", "solver")}
    part["compiled"] = np.asarray(t["compiled"])
    med = {k: _us(x) for k, x in t.items()}
    return {
        "state_conversion_us": med["convert"],
        "pinocchio_passes_us": _us(part["pinocchio"]),
        "compiled_tick_us": _us(part["compiled"]),
        "python_glue_us": _us(
            part["compute"] - part["pinocchio"] - part["compiled"] - part["solve"]
        ),
        "solver_call_us": _us(part["solver"]),
        "solution_recovery_us": _us(part["solve"] - part["solver"]),
        "controller_compute_us": med["compute"],
        "mj_step_in_tick_us": med["step"],
        "replayed_tick_us": _us(np.add(t["convert"], t["compute"]) + np.asarray(t["step"])),
        "python_path_ticks": int(np.sum(~on)),
    }


def cassie(duration: float, repeat: int, pairs: int = 9) -> dict:
    """Cassie's figures with ``simulate``'s default and with the ideal hardware."""
    import numpy as np

    from robots import plant_steps
    from robots.cassie import constants as C
    from robots.cassie.controller import PAPER_GAINS, ControllerConfig
    from robots.cassie.gait_library import GaitLibrary
    from robots.cassie.model import actuator_name
    from robots.cassie.simulate import simulate
    from robots.control.qp import recording

    lib = GaitLibrary.load()
    simulate(PAPER_GAINS, duration=0.2, library=lib)  # warm-up

    def case(kwargs: dict, parts: bool) -> dict:
        def run():
            return simulate(PAPER_GAINS, duration=duration, library=lib, **kwargs)

        with recording() as qps, plant_steps.recording() as steps:
            run()
        m = copy.deepcopy(steps[0].model)  # the episode's plant, for the replayed parts
        gear = np.array([C.GEAR[j] for _ in C.LEGS for j in C.MOTOR_JOINTS])
        act = [m.actuator(actuator_name(leg, j)).id for leg in C.LEGS for j in C.MOTOR_JOINTS]

        def bare(tr):
            return plant_steps.bare_step_us(steps), _bare_solve_us(qps)

        tr, out = _paired(run, bare, repeat)
        if parts:
            out["parts"] = _cassie_parts(lib, tr, m, act, gear)
            out["parts"]["bare_mj_step_us"] = out["bare_step_us"]
        out["ticks"], out["qp_failures"] = len(tr.t), int(np.sum(~tr.qp_ok))
        out["solver_calls"] = len(qps)
        out["qp_variables"] = int(qps[0].P.shape[0]) if qps else 0
        return out

    res = case({}, parts=True)
    ideal = _cassie_ideal_kwargs()
    if ideal is None:
        res["ideal"] = {"same_as_default": True}
    else:
        res["ideal"] = case(ideal, parts=False)
        res["hardware_overhead"] = _hardware_overhead(
            lambda: simulate(PAPER_GAINS, duration=duration, library=lib),
            lambda: simulate(PAPER_GAINS, duration=duration, library=lib, **ideal),
            pairs,
        )
    short = case({"config": ControllerConfig(qp_interior_shortcut=True)}, parts=False)
    res["interior_shortcut"] = {
        k: short[k] for k in ("tick_us", "real_time_factor", "solver_calls", "ticks")
    }
    return res


def _print(name: str, res: dict, indent: str = "") -> None:
    print(f"{indent}{name}:")
    for k, v in res.items():
        if isinstance(v, dict):
            _print(k, v, indent + "  ")
        elif isinstance(v, float):
            print(f"{indent}  {k:>30}: {v:9.2f}")
        else:
            print(f"{indent}  {k:>30}: {v}")


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count, seconds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=seconds, default=3.0, help="episode length [s]")
    parser.add_argument(
        "--robots", nargs="+", default=["amber", "cassie"], choices=["amber", "cassie"]
    )
    parser.add_argument(
        "--repeat", type=count, default=3, help="runs per episode (least disturbed)"
    )
    parser.add_argument(
        "--pairs", type=count, default=9,
        help="back-to-back (default, ideal) episode pairs for the hardware model's overhead",
    )  # fmt: skip
    parser.add_argument("--json", default=None, help="write the figures to this file")
    args = parser.parse_args(argv)
    pinned = hasattr(os, "sched_setaffinity")
    if pinned:
        cores = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {sorted(cores)[0]})
    runs = {"amber": amber, "cassie": cassie}
    res: dict = {}
    try:
        for robot in args.robots:
            res[robot] = runs[robot](args.duration, args.repeat, args.pairs)
            _print(robot, res[robot])
    finally:
        if pinned:
            os.sched_setaffinity(0, cores)  # as before (main() may run inside another program)
    res["load_average_1min"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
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
