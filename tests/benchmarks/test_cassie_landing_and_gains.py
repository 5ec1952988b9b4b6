"""The Cassie landing and feedback-gain benchmarks: tiny runs report what they ran."""

from __future__ import annotations

import pytest


def test_feedback_gains_order_the_corners_and_place_the_learned_gains(tmp_path):
    from benchmarks.cassie_feedback_gains import main

    report = main(["--json", str(tmp_path / "gains.json")])
    a = report["actions"]
    for k in ("kp", "kd"):
        for i in range(6):
            lo, mid, hi = a["all-low"][k][i], a["learned"][k][i], a["all-high"][k][i]
            assert lo * (1 - 1e-9) <= mid <= hi  # the learned a2 is the low corner's
    assert a["all-low"]["kp_over_low"] == pytest.approx([1.0] * 6)
    assert (tmp_path / "gains.json").exists()


def test_a_tiny_landing_run_reports_strikes(tmp_path):
    from benchmarks.cassie_landing import main

    rows = main(
        ["--duration", "1.5", "--gains", "learned", "--hardware", "lab", "--commands", "0,0",
         "--json", str(tmp_path / "landing.json")]
    )  # fmt: skip
    (r,) = rows
    assert r["outcome"] in ("walk", "chatter", "wander", "fall")
    assert r["landing_speed"] > 0.0  # the toe comes down at a strike
    assert 0.5 < r["strike_phase"] < 1.5
