"""The calls a control tick makes out of Python, and what numba's dispatch of them costs.

A tick is Python glue around compiled code: the project's numba kernels, Pinocchio, MuJoCo
and PIQP. Each call costs its crossing of the boundary besides its work (numba checks the
type of every argument and unboxes every array; Pinocchio's bindings convert arrays and
wrap results). For one ``--duration`` s episode per robot (the paper's gains, the default
``lab`` hardware, seed 0), this counts per tick:

* every call of a compiled kernel of the ``robots`` package, with its number of arguments
  and the median cost of numba's dispatch alone: a compiled function with as many
  arguments that does nothing, called with the kernel's own last arguments, warm, on one
  core (a lower bound: inside the tick the arguments' memory is colder);
* the calls of Pinocchio's and MuJoCo's module functions (``pin.rnea``, ``mujoco.mj_step``,
  ...; methods and attribute reads of their objects are not counted).

Beside them the episode's median tick. Run::

    python -m benchmarks.tick_calls [--robots amber cassie] [--duration 1] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _kernels() -> dict[tuple[str, str], object]:
    """``(module, attribute) -> dispatcher`` of every numba kernel a loaded ``robots``
    module holds (its own, and those it imported by name)."""
    import numba

    found = {}
    for name, module in list(sys.modules.items()):
        if not name.startswith("robots") or module is None:
            continue
        for attr, obj in vars(module).items():
            if isinstance(obj, numba.core.registry.CPUDispatcher):
                found[(name, attr)] = obj
    return found


def _noop(n_args: int):
    """A compiled function of ``n_args`` arguments that does nothing."""
    import numba

    names = ", ".join(f"a{i}" for i in range(n_args))
    scope: dict = {}
    exec(f"def noop({names}):\n    return 0\n", scope)  # noqa: S102 - a fixed template
    return numba.njit(scope["noop"])


def _median_us(fn, calls: int = 3000, repeat: int = 5) -> float:
    import numpy as np

    best = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best.append((time.perf_counter() - t0) / calls)
    return 1e6 * float(np.median(best))


def census(robot: str, duration: float) -> dict:
    """Per-tick calls of one episode of ``robot`` (``"amber"`` or ``"cassie"``)."""
    import mujoco
    import pinocchio as pin

    if robot == "amber":
        from gains_gym.envs.amber import PAPER_GAINS
        from robots.amber.simulate import SimulationConfig, simulate

        def run():
            return simulate(PAPER_GAINS, SimulationConfig(duration))
    else:
        from robots.cassie.controller import PAPER_GAINS
        from robots.cassie.gait_library import GaitLibrary
        from robots.cassie.simulate import simulate

        lib = GaitLibrary.load()

        def run():
            return simulate(PAPER_GAINS, duration=duration, library=lib)

    run()  # compiled and warm before counting
    kernels = _kernels()
    last: dict[str, tuple] = {}
    counts: Counter = Counter()
    patched: list[tuple[object, str, object]] = []

    def patch(owner, attr: str, key: str, inner, keep_args: bool) -> None:
        def spy(*args, **kwargs):
            counts[key] += 1
            if keep_args:
                last[key] = args
            return inner(*args, **kwargs)

        patched.append((owner, attr, inner))
        setattr(owner, attr, spy)

    for (mod, attr), fn in kernels.items():
        key = f"{fn.py_func.__module__}.{fn.py_func.__name__}"
        patch(sys.modules[mod], attr, key, fn, keep_args=True)
    for lib_module, prefix in ((pin, "pin"), (mujoco, "mujoco")):
        for attr in dir(lib_module):
            obj = getattr(lib_module, attr)
            if attr.startswith("_") or not callable(obj) or isinstance(obj, type):
                continue
            if type(obj).__name__ not in ("function", "builtin_function_or_method"):
                continue
            patch(lib_module, attr, f"{prefix}.{attr}", obj, keep_args=False)
    try:
        tr = run()
    finally:
        for owner, attr, inner in reversed(patched):
            setattr(owner, attr, inner)
    ticks = len(tr.t)
    tick_us = _tick_median_us(run())
    rows = []
    dispatch_total = 0.0
    for key, n in sorted(counts.items(), key=lambda kv: -kv[1]):
        row = {"call": key, "per_tick": n / ticks}
        if key in last:
            args = last[key]
            noop = _noop(len(args))
            noop(*args)
            row["arguments"] = len(args)
            row["dispatch_us"] = _median_us(lambda a=args, f=noop: f(*a))
            dispatch_total += row["dispatch_us"] * row["per_tick"]
        rows.append(row)
    return {
        "ticks": ticks,
        "tick_us": tick_us,
        "calls": rows,
        "kernel_calls_per_tick": sum(r["per_tick"] for r in rows if "arguments" in r),
        "library_calls_per_tick": sum(r["per_tick"] for r in rows if "arguments" not in r),
        "dispatch_us_per_tick": dispatch_total,
        "dispatch_share_of_tick": dispatch_total / tick_us if tick_us > 0 else float("nan"),
    }


def _tick_median_us(tr) -> float:
    import numpy as np

    from benchmarks.tick_cost import _tick_times

    return 1e6 * float(np.median(_tick_times(tr)))


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import seconds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["amber", "cassie"])
    parser.add_argument("--duration", type=seconds, default=1.0, help="episode length [s]")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    report = {}
    for robot in args.robots:
        res = report[robot] = census(robot, args.duration)
        print(f"{robot}: median tick {res['tick_us']:.1f} us over {res['ticks']} ticks")
        print(f"  {'call':<52}{'per tick':>9}{'args':>6}{'dispatch us':>13}")
        for r in res["calls"]:
            if r["per_tick"] < 0.01:  # the episode's setup (kept in the JSON)
                continue
            extra = f"{r['arguments']:>6}{r['dispatch_us']:>13.2f}" if "arguments" in r else ""
            print(f"  {r['call']:<52}{r['per_tick']:>9.2f}{extra}")
        print(
            f"  per tick: {res['kernel_calls_per_tick']:.1f} kernel calls, "
            f"{res['library_calls_per_tick']:.1f} Pinocchio/MuJoCo calls; numba's dispatch "
            f"{res['dispatch_us_per_tick']:.2f} us ({100 * res['dispatch_share_of_tick']:.1f} % "
            "of the median tick)"
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=1)
    return report


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
