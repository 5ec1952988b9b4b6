"""`python -m benchmarks.comparison_protocols`: a tiny real run of both protocols."""

import json

from benchmarks import comparison_protocols


def test_a_tiny_comparison_run_reports_both_protocols(tmp_path):
    report = comparison_protocols.main(
        ["--space", "6", "--seeds", "2", "--iterations", "8", "--out", str(tmp_path)]
    )
    saved = json.loads((tmp_path / "comparison_protocols.json").read_text())
    assert saved["seeds"] == [0, 1]
    summary = report["spaces"]["6"]
    assert summary["checkpoints"] == [2, 4, 8]
    assert set(summary["tuners"]) == {"previous", "best"}
    assert summary["paired"]["final"]["wins"] + summary["paired"]["final"]["losses"] <= 2
    assert (tmp_path / "comparison_protocols_6.png").stat().st_size > 0
