"""The cache-penalty benchmark: a tiny run times every call warm and after each touch."""

from __future__ import annotations


def test_a_tiny_run_times_every_call_warm_and_cold(tmp_path):
    from benchmarks.cache_penalty import main

    report = main(["--calls", "20", "--touch", "64", "512", "--json", str(tmp_path / "c.json")])
    assert set(report["calls"]) == {"outputs", "dynamics", "solve"}
    for r in report["calls"].values():
        assert r["warm_us"] > 0 and len(r["after_touch_us"]) == 2
        assert all(t > 0 for t in r["after_touch_us"])
    d = report["dispatch_us"]
    assert 0 < d["1 array"] < d["36 arrays"]  # each argument is unboxed at every call
    assert (tmp_path / "c.json").exists()
