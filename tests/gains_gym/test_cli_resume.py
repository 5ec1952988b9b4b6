"""`gains-gym tune` killed with SIGKILL at a random iteration, then `gains-gym resume`,
gives the same final result as an uninterrupted run with the same seed."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np

from gains_gym.cli import EXIT_OK, main
from gains_gym.store import ExperimentStore

ITERATIONS = 200


def _recorded(path) -> int:
    """Iterations recorded so far (read-only, so the watched run is not slowed down)."""
    try:
        db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=0.05)
    except sqlite3.Error:
        return 0
    try:
        return int(db.execute("SELECT COUNT(*) FROM iterations").fetchone()[0])
    except sqlite3.Error:  # not created yet
        return 0
    finally:
        db.close()


def _tune_args(out) -> list[str]:
    return [
        "tune", "--robot", "check-6", "--tuner", "random", "--iterations", str(ITERATIONS),
        "--seed", "7", "--operator-option", "flip_probability=0.2", "--quiet", "--no-plots",
        "--out", str(out),
    ]  # fmt: skip


def _comparable(path):
    with ExperimentStore.open(path) as store:
        return [
            (r["iteration"], r["gains"], r["feedback"], r["best"], r["best_utility"])
            for r in store.records()
        ]


def test_sigkill_during_tune_then_resume_matches_an_uninterrupted_run(tmp_path):
    kill_after = int(np.random.default_rng(20240611).integers(5, 30))
    # On a loaded machine the watcher can be descheduled while the whole run is written;
    # such an attempt killed nothing mid-run and is repeated in a fresh folder.
    for attempt in range(5):
        killed = tmp_path / f"killed{attempt}"
        command = [sys.executable, "-m", "gains_gym.cli", *_tune_args(killed)]
        proc = subprocess.Popen(command, env=os.environ)
        store = killed / "experiment.sqlite"
        deadline = time.monotonic() + 120
        while _recorded(store) < kill_after and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.002)
        proc.send_signal(signal.SIGKILL)
        returncode = proc.wait(timeout=30)
        done = _recorded(store)
        if returncode == -signal.SIGKILL and done < ITERATIONS:
            break
    assert returncode == -signal.SIGKILL, "tune finished before it could be killed"
    assert kill_after <= done < ITERATIONS

    assert main(["resume", str(killed), "--quiet"]) == EXIT_OK
    uninterrupted = tmp_path / "uninterrupted"
    assert main(_tune_args(uninterrupted)) == EXIT_OK

    a = json.loads((killed / "summary.json").read_text())
    b = json.loads((uninterrupted / "summary.json").read_text())
    assert a["iterations"] == b["iterations"] == ITERATIONS
    assert a["final_best"] == b["final_best"]
    assert a["best_utility_curve"] == b["best_utility_curve"]
    final = [(d / "final_gains.json").read_text() for d in (killed, uninterrupted)]
    assert final[0] == final[1]
    assert _comparable(store) == _comparable(uninterrupted / "experiment.sqlite")
