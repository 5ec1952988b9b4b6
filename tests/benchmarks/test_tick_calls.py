"""`python -m benchmarks.tick_calls`: the census counts what a tick calls, once per tick
where the tick makes one call, and leaves the libraries unpatched (no timing is asserted)."""

from __future__ import annotations

import json

import mujoco
import pinocchio as pin
import pytest

from benchmarks import tick_calls

ONE_PER_TICK = {
    "amber": ["robots.amber.controller._tick_terms", "pin.computeAllTerms", "mujoco.mj_step"],
    "cassie": [
        "robots.cassie.simulate._sense",
        "robots.cassie.controller_kernels.tick_qp",
        "pin.computeMinverse",
        "mujoco.mj_step",
    ],
}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("calls") / "calls.json"
    step, rnea = mujoco.mj_step, pin.rnea
    tick_calls.main(["--duration", "0.05", "--json", str(out)])
    assert mujoco.mj_step is step and pin.rnea is rnea  # restored
    return json.loads(out.read_text())


@pytest.mark.parametrize("robot", ["amber", "cassie"])
def test_each_tick_calls_its_kernels_and_libraries_once(report, robot):
    res = report[robot]
    calls = {r["call"]: r for r in res["calls"]}
    for name in ONE_PER_TICK[robot]:  # (Cassie's first two ticks start the estimator)
        assert 1.0 - 2 / res["ticks"] <= calls[name]["per_tick"] <= 1.0, name
    kernels = [r for r in res["calls"] if "arguments" in r]
    assert kernels and all(r["arguments"] >= 1 and r["dispatch_us"] > 0 for r in kernels)
    assert res["dispatch_us_per_tick"] == pytest.approx(
        sum(r["dispatch_us"] * r["per_tick"] for r in kernels)
    )
    assert 0 < res["dispatch_share_of_tick"] < 1 and res["ticks"] == 100
