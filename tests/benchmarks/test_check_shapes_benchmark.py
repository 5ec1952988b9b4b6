"""`python -m benchmarks.check_shapes --quick`: a tiny real run on every shape; the report's
regrets, paired differences and plot are consistent, a rerun resumes from the store, and
tuners that cannot be loaded are skipped with a note (no quality is asserted)."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest

from benchmarks import check_shapes
from gains_gym.check_shapes import CHECK_SHAPES

TUNERS = ["ordinal", "preference", "random"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("shapes")
    report = check_shapes.main(["--quick", "--tuners", *TUNERS, "--out", str(out)])
    return out, report


def test_every_shape_and_tuner_has_its_seeds_curves(run):
    out, report = run
    saved = json.loads((out / "check_shapes.json").read_text())
    assert saved["curves"] == report["curves"]
    assert (out / "check_shapes.png").stat().st_size > 0
    assert report["iterations"] == check_shapes.QUICK_ITERATIONS
    assert report["seeds"] == list(range(check_shapes.QUICK_SEEDS))
    assert report["operator_options"] == {"flip_probability": 0.1}
    assert list(report["curves"]) == list(CHECK_SHAPES)
    for shape, by_tuner in report["curves"].items():
        assert sorted(by_tuner) == sorted(TUNERS)
        for entry in by_tuner.values():
            regret = np.array(entry["per_seed"])
            assert regret.shape == (check_shapes.QUICK_SEEDS, check_shapes.QUICK_ITERATIONS)
            assert np.all(regret >= -1e-12) and np.all(np.isfinite(regret))
            assert entry["final_mean"] == pytest.approx(regret[:, -1].mean())
            assert entry["median_ms_per_iteration"] > 0
            normaliser = entry["regret_normaliser"]
            assert (
                all(n > 1 for n in normaliser) if shape == "distance" else normaliser == [1.0] * 3
            )


def test_paired_differences_follow_the_stated_sign(run):
    _, report = run
    rows = report["paired"]
    pairs = {(r["tuner"], r["versus"]) for r in rows}
    assert pairs == {("ordinal", "preference"), ("ordinal", "random"), ("preference", "random")}
    for r in rows:
        by_tuner = report["curves"][r["shape"]]
        a = np.array(by_tuner[r["tuner"]]["per_seed"])[:, -1]
        b = np.array(by_tuner[r["versus"]]["per_seed"])[:, -1]
        assert r["mean_difference"] == pytest.approx(np.mean(a - b))
        assert (r["wins"], r["losses"]) == (int(np.sum(a < b)), int(np.sum(a > b)))
    assert report["time_ratio"] is None  # no botorch here
    for r in report["paired_over_run"]:  # the same pairs, on each run's mean regret
        by_tuner = report["curves"][r["shape"]]
        a = np.array(by_tuner[r["tuner"]]["per_seed"]).mean(axis=1)
        b = np.array(by_tuner[r["versus"]]["per_seed"]).mean(axis=1)
        assert r["mean_difference"] == pytest.approx(np.mean(a - b))
        assert (r["wins"], r["losses"]) == (int(np.sum(a < b)), int(np.sum(a > b)))
    assert len(report["paired_over_run"]) == len(rows)
    text = check_shapes.format_report(report)
    assert "negative: A better" in text and "ordinal (default)" in text


def test_best_guess_jumps_count_rises_after_the_tenth_iteration(run):
    _, report = run
    for by_tuner in report["curves"].values():
        for entry in by_tuner.values():
            mean, se = entry["jumps_per_run"]
            assert mean >= 0 and se >= 0
    flat = np.zeros(20)
    early = flat.copy()
    early[5] = 0.9  # a rise into iteration 6: too early to count
    late = flat.copy()
    late[12] = 0.3  # iteration 13: up by 0.3, then back down (only rises count)
    small = flat.copy()
    small[15:] = 0.2  # a rise below the threshold
    mean, _ = check_shapes._jumps_per_run([early, late, small, flat])
    assert mean == pytest.approx(1 / 4)
    tenth, eleventh = flat.copy(), flat.copy()
    tenth[9:] = 0.5  # a rise into iteration 10: not counted
    eleventh[10:] = 0.5  # into iteration 11: the first counted
    assert check_shapes._jumps_per_run([tenth, eleventh])[0] == pytest.approx(1 / 2)
    assert "jumps/run" in check_shapes.format_report(report)


def test_asked_actions_below_very_good_are_shares(run):
    _, report = run
    for by_tuner in report["curves"].values():
        for entry in by_tuner.values():
            early, late = entry["asked_not_very_good"]  # 20 iterations: both parts exist
            assert 0.0 <= early <= 1.0 and 0.0 <= late <= 1.0
    # narrow: "very good" only on the peak, so nearly every asked action is below it
    assert report["curves"]["narrow"]["random"]["asked_not_very_good"][0] > 0.9
    assert "not very good" in check_shapes.format_report(report)
    # nothing to count: no thresholds (no runs), or no iteration after the 10th
    assert check_shapes._asked_not_very_good([]) == [None, None]
    assert check_shapes._asked_not_very_good([[0.5, np.zeros(0, bool)]]) == [0.5, None]


def test_a_rerun_resumes_from_the_store(run):
    out, report = run
    with sqlite3.connect(out / "sweep_check-12.sqlite") as db:
        cells = db.execute("SELECT COUNT(*) FROM cells").fetchone()[0]
    assert cells == len(CHECK_SHAPES) * len(TUNERS) * check_shapes.QUICK_SEEDS
    again = check_shapes.main(
        ["--quick", "--tuners", *TUNERS, "--shapes", "narrow", "--out", str(out)]
    )
    assert again["curves"]["narrow"] == report["curves"]["narrow"]
    assert again["wall_seconds"] < 5.0  # nothing ran


def test_unloadable_and_duplicate_tuners_are_skipped_with_a_note(monkeypatch):
    monkeypatch.setitem(check_shapes.TUNERS, "ghost", ("no-such-tuner", {}))
    kept, notes = check_shapes.available_tuners(["random", "ghost"])
    assert kept == ["random"] and "skipped tuner 'ghost'" in notes[0]
    configs = {"ordinal": {"acquisition": "x"}, "paper": {"acquisition": "x"}}
    kept, notes = check_shapes.drop_duplicates(["ordinal", "paper"], configs)
    assert kept == ["ordinal"] and "'paper'" in notes[0]
    configs["paper"] = {"acquisition": "y"}
    assert check_shapes.drop_duplicates(["ordinal", "paper"], configs)[0] == ["ordinal", "paper"]
