"""The robustness benchmark's paired push comparison."""

from __future__ import annotations

import math

import pytest

from benchmarks.robustness import paired_survival


def test_paired_survival_counts_discordant_pushes_and_the_mean_difference():
    p = paired_survival([True, True, False, True], [True, False, False, False])
    assert (p["only_first"], p["only_second"], p["pushes"]) == (2, 0, 4)
    assert p["mean_difference"] == pytest.approx(0.5)
    assert p["se"] == pytest.approx(math.sqrt(1 / 3) / 2)  # d = 0, 1, 0, 1


def test_paired_survival_refuses_unpaired_outcomes():
    with pytest.raises(ValueError, match="equal lengths"):
        paired_survival([True], [True, False])


def test_a_tiny_amber_run_pairs_the_same_pushes(tmp_path):
    from benchmarks.robustness import main

    out = main(
        ["--robot", "amber", "--seeds", "1", "--duration", "1", "--push-seeds", "2",
         "--impulses", "0", "5", "--directions", "0", "--workers", "1",
         "--json", str(tmp_path / "r.json")]
    )  # fmt: skip
    p = out["paired"]["5"]
    assert set(out["paired"]) == {"5"} and p["pushes"] == 2  # no pairs for the baseline
    assert p["only_first"] + p["only_second"] <= 2
    learned, corner = (out["pushes"][n]["5"]["0"] for n in ("learned", "all-low corner"))
    assert p["mean_difference"] == pytest.approx(learned - corner)  # one direction
    assert (tmp_path / "r.json").exists()
