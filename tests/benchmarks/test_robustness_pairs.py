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
