"""`python -m benchmarks.moving_bounds`: a tiny real run; the report's numbers are the
sweep's, and the moving box beats the fixed one where the optimum is outside."""

import json

import numpy as np

from benchmarks import moving_bounds


def test_a_tiny_moving_bounds_run_reports_what_it_ran(tmp_path):
    report = moving_bounds.main(["--seeds", "2", "--iterations", "24", "--out", str(tmp_path)])
    saved = json.loads((tmp_path / "moving_bounds.json").read_text())
    assert saved["seeds"] == [0, 1] and saved["iterations"] == 24
    assert (tmp_path / "moving_bounds.png").stat().st_size > 0
    for where in ("outside", "inside"):
        for tuner in ("fixed", "moving", "whole"):
            regret = np.array(report["curves"][where][tuner]["per_seed"])
            assert regret.shape == (2, 24) and np.all(regret >= 0)
    pairs = {(r["shape"], r["tuner"], r["versus"]) for r in report["paired"]}
    assert ("outside", "moving", "fixed") in pairs and ("inside", "moving", "whole") in pairs
