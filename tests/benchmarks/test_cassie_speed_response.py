"""The Cassie speed-response benchmark: settling is counted within the segment, and one
episode of the learned gains follows the schedule."""

from __future__ import annotations

import math

from benchmarks.cassie_speed_response import _settle, main


def test_settle_counts_steps_until_the_speed_stays_near_the_command():
    ends = [1.0, 2.5, 3.0, 3.5, 4.0, 6.5, 7.0]
    speeds = [0.0, 0.1, 0.2, 0.31, 0.29, 0.1, 0.0]
    assert _settle(ends, speeds, 2.0, 6.0, 0.3) == 3  # 0.1, 0.2 then within 0.05 for good
    assert _settle(ends, speeds, 6.0, math.inf, 0.0) == 2
    assert _settle(ends, [0.0, 0.1, 0.2, 0.31, 0.1, 0.1, 0.0], 2.0, 6.0, 0.3) is None


def test_the_learned_gains_follow_the_default_schedule(tmp_path):
    (row,) = main(["--seeds", "1", "--json", str(tmp_path / "speed.json")])
    assert row["outcome"] == "walk"
    assert -0.2 < row["overshoot"] < 0.5  # reaches the 0.3 m/s command, no large overshoot
    assert row["undershoot"] < 0.15  # comes back to standing without walking backwards
    assert (tmp_path / "speed.json").exists()
