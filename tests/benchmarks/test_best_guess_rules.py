"""`python -m benchmarks.best_guess_rules`: a tiny real run; the ``mean`` rule is the tuner's
own best guess, every rule picks visited actions, and the report has every rule."""

from __future__ import annotations

import numpy as np

from benchmarks import best_guess_rules


def test_rules_on_the_same_runs(capsys):
    results = best_guess_rules.main(
        [
            "--space",
            "6",
            "--shapes",
            "distance",
            "--seeds",
            "2",
            "--workers",
            "1",
            "--iterations",
            "15",
        ]
    )
    out = capsys.readouterr().out
    assert len(results) == 2
    for run in results:
        assert sorted(run["regret"]) == sorted(best_guess_rules.rules())
        np.testing.assert_allclose(run["regret"]["mean"], run["best"])
        for regret in run["regret"].values():
            assert len(regret) == 15 and np.all(np.asarray(regret) >= -1e-12)
        assert len(run["wrong"]) == 15
    for rule in best_guess_rules.rules():
        assert rule in out
    assert "distance (2 seeds)" in out
