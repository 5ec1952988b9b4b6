"""`python -m benchmarks.tick_cost`: a tiny real run; its figures are consistent and every
tick went through the QP solver (no timing is asserted)."""

from __future__ import annotations

import json

import pytest

from benchmarks import tick_cost

KEYS = ("bare_step_us", "bare_solve_us", "tick_us", "ratio", "real_time_factor")


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    out = tmp_path_factory.mktemp("tick") / "tick.json"
    tick_cost.main(["--duration", "0.1", "--repeat", "1", "--json", str(out)])
    return json.loads(out.read_text())


@pytest.mark.parametrize("robot", ["amber", "cassie"])
def test_figures_per_robot_and_every_tick_through_the_solver(figures, robot):
    res = figures[robot]
    for case in (res, res["ideal"]) if "tick_us" in res["ideal"] else (res,):
        assert all(case[k] > 0 for k in KEYS)
        assert case["ratio"] == pytest.approx(
            case["tick_us"] / (case["bare_step_us"] + case["bare_solve_us"])
        )
        assert case["ratio_min"] <= case["ratio"] <= case["ratio_max"]
        assert case["ticks"] == 200 and case["qp_failures"] == 0
    assert all(v > 0 for v in res["parts"].values())
    shortcut = res["interior_shortcut"]
    assert shortcut["solver_calls"] < shortcut["ticks"]  # reported apart
    if robot == "amber":
        assert res["solver_calls"] == res["ticks"] == res["ideal"]["solver_calls"]
    else:
        assert res["solver_calls"] == res["ticks"] and res["qp_variables"] == 14
