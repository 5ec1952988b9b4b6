import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration, StoreError, UnknownName
from gains_gym.sweep import SweepSpec, SweepStore, format_report, run_sweep, sweep_report

SPEC = SweepSpec(
    problems=["check-6"],
    tuners=["random", {"name": "random", "label": "random-b"}],
    operators=[
        {"name": "synthetic", "label": "noise-free"},
        {"name": "synthetic", "label": "90%", "options": {"flip_probability": 0.1}},
    ],
    seeds=[0, 1, 2],
    iterations=12,
)


def test_cells_cover_the_product_with_unique_keys():
    cells = SPEC.cells()
    assert len(cells) == 1 * 2 * 2 * 3
    assert len({c.key for c in cells}) == len(cells)
    assert SweepSpec.from_dict(SPEC.to_dict()).cells() == cells


def test_local_processes_give_the_serial_numbers(tmp_path):
    serial = run_sweep(SPEC)
    parallel = run_sweep(SPEC, tmp_path / "sweep.sqlite", workers=2)
    assert {k: r.best_utilities for k, r in serial.items()} == {
        k: r.best_utilities for k, r in parallel.items()
    }


def test_interrupted_sweep_resumes_without_rerunning(tmp_path):
    path = tmp_path / "sweep.sqlite"
    seen = []

    def stop_after_two(cell, result):
        seen.append(cell.key)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(SPEC, path, callback=stop_after_two)
    store = SweepStore(path)
    assert set(store.finished()) == set(seen)
    store.close()
    rerun = []
    results = run_sweep(SPEC, path, callback=lambda c, r: rerun.append(c.key))
    assert len(results) == len(SPEC.cells())
    assert not set(rerun) & set(seen) and len(rerun) == len(SPEC.cells()) - 2


def test_report_tables_and_paired_differences():
    results = run_sweep(SPEC)
    report = sweep_report(SPEC, results, at=[6, 12])
    rows = [r for r in report["table"] if r["operator"] == "90%" and r["tuner"] == "random"]
    assert [r["iteration"] for r in rows] == [6, 12]
    curves = np.array(report["curves"]["check-6"]["90%"]["random"])
    assert curves.shape == (3, 12)
    assert rows[1]["mean"] == pytest.approx(curves[:, 11].mean())
    # Same tuner, same seeds: the paired difference against itself is exactly zero.
    paired = [r for r in report["paired"] if r["tuner"] == "random-b"]
    assert paired and all(r["mean_difference"] == 0 and r["wins"] == 0 for r in paired)
    assert "paired difference against random" in format_report(report)


def test_bad_sweeps():
    with pytest.raises(InvalidConfiguration):
        SweepSpec(problems=[], tuners=["random"], seeds=[0], iterations=3)
    with pytest.raises(InvalidConfiguration, match="unique"):
        SweepSpec(problems=["check-6"], tuners=["random", "random"], seeds=[0], iterations=3)
    with pytest.raises(UnknownName):
        run_sweep(SPEC, backend="slurm")
    base = {"problems": ["check-6"], "tuners": ["random"], "seeds": [0], "iterations": 3}
    for change, words in (
        ({"seeds": [-1]}, "seed must be an integer >= 0"),
        ({"seeds": ["a"]}, "seed must be an integer >= 0, got 'a'"),
        ({"seeds": [0, 0]}, "seeds must be unique"),
        ({"problems": ["check-6", "check-6"]}, "problems must be unique"),
        ({"iterations": 0}, "iterations must be an integer >= 1"),
        ({"iterations": "3"}, "iterations must be an integer >= 1, got '3'"),
    ):
        with pytest.raises(InvalidConfiguration, match=words):
            SweepSpec(**{**base, **change})


def test_foreign_sweep_store_refused(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"no" * 1000)
    with pytest.raises(StoreError):
        SweepStore(junk)


def test_ray_gives_the_same_numbers_as_local_processes():
    spec = SweepSpec(problems=["check-6"], tuners=["random"], seeds=[0, 1], iterations=8)
    local = run_sweep(spec, workers=2)
    on_ray = run_sweep(spec, workers=2, backend="ray")
    assert {k: r.best_utilities for k, r in local.items()} == {
        k: r.best_utilities for k, r in on_ray.items()
    }


def test_a_misspelled_option_in_any_cell_fails_before_any_cell_runs(tmp_path):
    spec = SweepSpec(
        problems=["check-6"],
        tuners=["random", {"name": "preference", "options": {"acquisiton": "eubo"}}],
        seeds=[0],
        iterations=2,
    )
    store = tmp_path / "sweep.sqlite"
    with pytest.raises(UnknownName, match="acquisition"):
        run_sweep(spec, store=store)
    assert not store.exists() or not SweepStore(store, spec).finished()
