"""What a call in Cassie's tick costs warm and after other work has taken the cache.

A control tick makes some thirty calls into compiled code and libraries (the project's numba
kernels, Pinocchio, PIQP, MuJoCo), each short; between two calls of the same function the
rest of the tick runs. This benchmark times three of the tick's calls on a state of a
recorded walk, on one core: back to back (warm: their code and data in the core's caches),
and each after touching ``--touch`` kB of other memory (what the rest of the tick does to
the caches), as medians over ``--calls`` calls:

* ``outputs``: the compiled outputs, their Jacobian and ``Jdot v``
  (``robots/cassie/output_kernels.py``);
* ``dynamics``: ``CassieDynamics.compute`` (Pinocchio's ``M^-1``, bias, kinematics);
* ``solve``: the condensed QP's PIQP solve (``CondensedIdClfQp.solve``).

The ratio cold / warm is the factor by which the tick's parts exceed their bare times in
``python -m benchmarks.tick_cost``. Beside them, the cost of calling a compiled kernel at
all (``dispatch``): numba's dispatch of a kernel that does nothing, with one array argument
and with 36 (as many as the sensing kernel's), warm.

Run::

    python benchmarks/cache_penalty.py [--touch 256 1024 16384] [--calls 2000] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _median_us(fn, calls: int, touch=None) -> float:
    import numpy as np

    times = np.empty(calls)
    for i in range(calls):
        if touch is not None:
            touch[::8] += 1.0  # one write per 64-byte cache line
        t0 = time.perf_counter()
        fn()
        times[i] = time.perf_counter() - t0
    return 1e6 * float(np.median(times))


def _noop_1(a):  # compiled in _dispatch_us
    a[0] += 1.0


# fmt: off
def _noop_36(
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15, a16, a17, a18,
    a19, a20, a21, a22, a23, a24, a25, a26, a27, a28, a29, a30, a31, a32, a33, a34, a35,
):  # compiled in _dispatch_us
    a0[0] += 1.0
# fmt: on


def _dispatch_us(calls: int) -> dict[str, float]:
    """Median call times [us] of compiled kernels that do nothing: one and 36 arrays."""
    import numba
    import numpy as np

    one, many = numba.njit(_noop_1), numba.njit(_noop_36)
    arrays = [np.zeros(8) for _ in range(36)]
    out = {}
    for name, fn in (("1 array", lambda: one(arrays[0])), ("36 arrays", lambda: many(*arrays))):
        for _ in range(100):
            fn()  # compiles at the first call
        out[name] = _median_us(fn, calls)
    return out


def main(argv: list[str] | None = None) -> dict:
    from benchmarks._cli import count

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--touch", type=count, nargs="+", default=[256, 1024, 16384], help="kB")
    parser.add_argument("--calls", type=count, default=2000)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)

    import numpy as np

    from robots.cassie.controller import PAPER_GAINS, CassieController
    from robots.cassie.dynamics import mujoco_to_pinocchio
    from robots.cassie.gait_library import GaitLibrary
    from robots.cassie.hardware import IDEAL
    from robots.cassie.simulate import simulate

    lib = GaitLibrary.load()
    tr = simulate(PAPER_GAINS, duration=0.6, hardware=IDEAL, library=lib)
    k = len(tr.t) // 2
    ctrl = CassieController(PAPER_GAINS, lib)
    if int(tr.stance[k]) != ctrl.stance:
        ctrl.switch_stance(tr.t[k], tr.q[k, :2], 0.0)
    q, v = mujoco_to_pinocchio(tr.q[k], tr.v[k])
    ctrl.compute(tr.t[k], q, v, tr.v[k, :2])
    inp, M_inv = ctrl.qp_input(tr.t[k], q, v, tr.v[k, :2])
    qp = ctrl.qp.build(inp, M_inv, fixed=(ctrl._toe[ctrl.stance],))
    calls = {
        "outputs": lambda: ctrl._evaluate_outputs(q, v),
        "dynamics": lambda: ctrl.dyn.compute(q, v),
        "solve": lambda: ctrl.qp.solve(qp),
    }
    report: dict = {"touch_kB": args.touch, "calls": {}}
    print(f"Cassie tick calls, median of {args.calls} [us]: warm, then after touching N kB")
    print(f"  {'call':<10}{'warm':>8}" + "".join(f"{f'{t} kB':>16}" for t in args.touch))
    for name, fn in calls.items():
        for _ in range(100):
            fn()
        warm = _median_us(fn, args.calls)
        cold = []
        for kb in args.touch:
            buf = np.zeros(kb * 1024 // 8)
            cold.append(_median_us(fn, args.calls, buf))
        report["calls"][name] = {"warm_us": warm, "after_touch_us": cold}
        cells = "".join(f"{c:>9.2f} ({c / warm:.1f}x)" for c in cold)
        print(f"  {name:<10}{warm:>8.2f}{cells}")
    report["dispatch_us"] = _dispatch_us(args.calls)
    print(
        "  numba dispatch of a kernel doing nothing: "
        + ", ".join(f"{n} {t:.2f}" for n, t in report["dispatch_us"].items())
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
