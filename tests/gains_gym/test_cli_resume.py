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
import pytest

from gains_gym.cli import EXIT_ERROR, EXIT_OK, main
from gains_gym.store import ExperimentStore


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


#: Runs killed and resumed: the random tuner, the ordinal tuner with a moving box and
#: incumbent comparisons (issue 17; killed after its box has begun to move), and the hybrid
#: tuner on a misleading score (killed after its score model was first learned), and the
#: ordinal tuner with adaptive granularity (killed once it may have refined), and k-way
#: questions in rounds of 3 (killed at a random point of a round).
RUNS = {
    "random": (["--robot", "check-6", "--tuner", "random"], 200, (5, 30)),
    "ordinal-moving-box-incumbent": (
        [
            "--robot", "box-6-outside", "--tuner", "ordinal",
            "--tuner-option", 'box={"low": [0, 0, 0, 0, 0, 0], "high": [1, 1, 1, 1, 1, 1]}',
            "--tuner-option", "move_box=true", "--tuner-option", "compare_with=best",
        ],
        60,
        (25, 45),
    ),
    "ordinal-adaptive-grid": (
        ["--robot", "fine-6", "--tuner", "ordinal", "--tuner-option", "coarse_step=4",
         "--tuner-option", "refine=true"],
        45,
        (20, 35),
    ),
    "hybrid-misleading-score": (
        ["--robot", "metric-6-misleading", "--tuner", "hybrid"], 40, (12, 30),
    ),
    "ordinal-3-way-rounds": (
        ["--robot", "check-6", "--tuner", "ordinal", "--tuner-option", "question_size=3",
         "--tuner-option", "question_rounds=true"],
        40,
        (10, 30),
    ),
}  # fmt: skip


def _tune_args(out, run="random") -> list[str]:
    problem, iterations, _ = RUNS[run]
    return [
        "tune", *problem, "--iterations", str(iterations),
        "--seed", "7", "--operator-option", "flip_probability=0.2", "--quiet", "--no-plots",
        "--out", str(out),
    ]  # fmt: skip


def _comparable(path):
    with ExperimentStore.open(path) as store:
        return [
            (r["iteration"], r["gains"], r["feedback"], r["best"], r["best_utility"], r.get("box"))
            for r in store.records()
        ]


@pytest.mark.parametrize("run", list(RUNS))
def test_sigkill_during_tune_then_resume_matches_an_uninterrupted_run(tmp_path, run):
    _, iterations, (first, last) = RUNS[run]
    kill_after = int(np.random.default_rng(20240611).integers(first, last))
    # On a loaded machine the watcher can be descheduled while the whole run is written;
    # such an attempt killed nothing mid-run and is repeated in a fresh folder.
    for attempt in range(5):
        killed = tmp_path / f"killed{attempt}"
        command = [sys.executable, "-m", "gains_gym.cli", *_tune_args(killed, run)]
        proc = subprocess.Popen(command, env=os.environ)
        store = killed / "experiment.sqlite"
        deadline = time.monotonic() + 120
        while _recorded(store) < kill_after and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.002)
        proc.send_signal(signal.SIGKILL)
        returncode = proc.wait(timeout=30)
        done = _recorded(store)
        if returncode == -signal.SIGKILL and done < iterations:
            break
    assert returncode == -signal.SIGKILL, "tune finished before it could be killed"
    assert kill_after <= done < iterations

    assert main(["resume", str(killed), "--quiet"]) == EXIT_OK
    uninterrupted = tmp_path / "uninterrupted"
    assert main(_tune_args(uninterrupted, run)) == EXIT_OK

    a = json.loads((killed / "summary.json").read_text())
    b = json.loads((uninterrupted / "summary.json").read_text())
    assert a["iterations"] == b["iterations"] == iterations
    assert a["final_best"] == b["final_best"]
    assert a["best_utility_curve"] == b["best_utility_curve"]
    final = [(d / "final_gains.json").read_text() for d in (killed, uninterrupted)]
    assert final[0] == final[1]
    records = _comparable(store)
    assert records == _comparable(uninterrupted / "experiment.sqlite")
    boxes = [r[-1] for r in records[:done]]
    if "moving-box" in run:  # the box moved before the kill, and the replay moved it the same
        assert boxes[0] == {"low": [0.0] * 6, "high": [1.0] * 6} != boxes[-1]
    if "adaptive-grid" in run:  # the grid refined before the kill
        assert any(b is not None and "step" in b for b in boxes)
    if "3-way" in run:  # one best-of-3 answer per round, the current episode first
        choices = [(r[0], r[2].get("choice")) for r in records]
        assert [i for i, c in choices if c] == list(range(2, iterations, 3))
        assert all(len(c["options"]) == 3 and c["options"][0] == r[1] for r, (_, c) in
                   zip(records, choices, strict=True) if c)  # fmt: skip


# ---------------------------------------------------------------------- the lock (issue 15)
def _short_run(out, iterations=4, *extra):
    args = ["tune", "--robot", "check-6", "--tuner", "random", "--iterations", str(iterations)]
    return main([*args, "--seed", "3", "--quiet", "--no-plots", "--out", str(out), *extra])


def _set_runner(out, runner) -> None:
    db = sqlite3.connect(out / "experiment.sqlite")
    db.execute("INSERT OR REPLACE INTO meta VALUES ('runner', ?)", (json.dumps(runner),))
    db.execute("DELETE FROM iterations WHERE iteration >= 2")  # unfinished
    db.commit()
    db.close()


def _host() -> str:
    import socket

    return socket.gethostname()


def test_a_sigkilled_unreaped_process_holds_no_lock(tmp_path, capsys):
    from gains_gym.store import _process_start

    out = tmp_path / "run"
    assert _short_run(out) == EXIT_OK
    zombie = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        started = _process_start(zombie.pid)
        zombie.send_signal(signal.SIGKILL)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:  # killed, not reaped: a zombie
            if open(f"/proc/{zombie.pid}/stat").read().rsplit(")", 1)[1].split()[0] == "Z":
                break
            time.sleep(0.01)
        os.kill(zombie.pid, 0)  # the pid still exists
        _set_runner(out, {"pid": zombie.pid, "host": _host(), "started": started, "since": 0})
        assert main(["resume", str(out), "--quiet"]) == EXIT_OK
        assert "being run" not in capsys.readouterr().err
        with ExperimentStore.open(out / "experiment.sqlite") as store:
            assert len(store) == 4 and store.runner() is None
    finally:
        zombie.wait()


def test_a_lock_of_another_host_holds_only_while_its_heartbeat_is_fresh(tmp_path, capsys):
    from gains_gym.store import STALE_AFTER

    out = tmp_path / "run"
    assert _short_run(out) == EXIT_OK
    fresh = {"pid": 12345, "host": "another-node", "since": 0, "heartbeat": time.time()}
    _set_runner(out, fresh)
    assert main(["resume", str(out), "--quiet"]) == EXIT_ERROR
    err = capsys.readouterr().err
    assert "being run by process 12345 on another-node" in err and "--force" in err
    with ExperimentStore.open(out / "experiment.sqlite") as store:
        assert len(store) == 2  # nothing replayed or written
    stale = {**fresh, "heartbeat": time.time() - STALE_AFTER - 1}
    _set_runner(out, stale)
    assert main(["resume", str(out), "--quiet"]) == EXIT_OK
    with ExperimentStore.open(out / "experiment.sqlite") as store:
        assert len(store) == 4 and store.get_meta("status")["completed"] == 4


def test_resume_force_takes_over_with_a_warning(tmp_path, capsys):
    out = tmp_path / "run"
    assert _short_run(out) == EXIT_OK
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        from gains_gym.store import _process_start

        runner = {"pid": other.pid, "host": _host(), "started": _process_start(other.pid)}
        _set_runner(out, {**runner, "since": 0})
        assert main(["resume", str(out), "--quiet"]) == EXIT_ERROR
        capsys.readouterr()
        assert main(["resume", str(out), "--quiet", "--force"]) == EXIT_OK
        err = capsys.readouterr().err
        assert "Warning: --force takes" in err and f"process {other.pid}" in err
        with ExperimentStore.open(out / "experiment.sqlite") as store:
            assert len(store) == 4 and store.runner() is None
    finally:
        other.kill()
        other.wait()


def test_the_heartbeat_is_refreshed_while_running(tmp_path, monkeypatch):
    import gains_gym.store as store_module

    monkeypatch.setattr(store_module, "HEARTBEAT_SECONDS", 0.05)
    path = tmp_path / "exp.sqlite"
    with ExperimentStore.create(path, {}) as store:
        store.claim_runner()
        first = json.loads(store._meta("runner"))
        time.sleep(0.3)
        later = json.loads(store._meta("runner"))
        assert later["heartbeat"] > first["heartbeat"] and later["pid"] == os.getpid()
        store.release_runner()
        assert store._meta("runner") is None


def test_a_refused_web_resume_prints_no_page_address(tmp_path, capsys):
    out = tmp_path / "web"
    args = ["--operator", "web", "--port", "0", "--operator-option", "timeout=0.2"]
    assert _short_run(out, 3, *args) == EXIT_ERROR
    err = capsys.readouterr().err
    assert "No answer to episode 1 within" in err  # counted as the page counts, from 1
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        from gains_gym.store import _process_start

        runner = {"pid": other.pid, "host": _host(), "started": _process_start(other.pid)}
        _set_runner(out, {**runner, "since": 0})
        assert main(["resume", str(out), "--port", "0"]) == EXIT_ERROR
        err = capsys.readouterr().err
        assert "being run by process" in err and "Operator page" not in err
    finally:
        other.kill()
        other.wait()


def test_a_failed_web_start_leaves_nothing_and_the_retry_works(tmp_path, capsys):
    import socket

    out = tmp_path / "web"
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        args = ["--operator", "web", "--port", str(port), "--operator-option", "timeout=0.2"]
        assert _short_run(out, 3, *args) == 2
        assert "Cannot serve the page" in capsys.readouterr().err
        assert not out.exists()
        out.mkdir()  # a folder of the person's own: kept, and nothing left in it
        assert _short_run(out, 3, *args) == 2
        assert list(out.iterdir()) == []
    args = ["--operator", "web", "--port", "0", "--operator-option", "timeout=0.2"]
    assert _short_run(out, 3, *args) == EXIT_ERROR  # it ran: no answer in 0.2 s
    err = capsys.readouterr().err
    assert "exists already" not in err and "Operator page: http://127.0.0.1:" in err


def test_resuming_a_finished_run_says_so_and_rewrites_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    assert _short_run(out) == EXIT_OK
    files = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.rglob("*") if p.is_file()}
    capsys.readouterr()
    assert main(["resume", str(out)]) == EXIT_OK
    err = capsys.readouterr().err
    assert "already finished" in err and "Resuming" not in err
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in files} == files


def test_a_store_damaged_in_the_middle_is_refused_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "run"
    assert _short_run(out, 6) == EXIT_OK
    db = sqlite3.connect(out / "experiment.sqlite")
    # Record 1 has no best guess yet (as a kill leaves a record): replay would complete it.
    last = json.loads(db.execute("SELECT record FROM iterations WHERE iteration = 1").fetchone()[0])
    last["best"] = None
    db.execute("UPDATE iterations SET record = ? WHERE iteration = 1", (json.dumps(last),))
    db.execute("DELETE FROM meta WHERE key = 'status'")
    (out / "summary.json").unlink()
    for damage in (
        '{"iteration": 3}',  # no gains
        "[1, 2, 3]",  # not a record
        None,  # other gains than the tuner asks
    ):
        if damage is None:
            rec = json.loads(
                db.execute("SELECT record FROM iterations WHERE iteration = 3").fetchone()[0]
            )
            rec["gains"] = [g + 0.123 for g in rec["gains"]]
            damage = json.dumps(rec)
        good = db.execute("SELECT record FROM iterations WHERE iteration = 3").fetchone()[0]
        db.execute("UPDATE iterations SET record = ? WHERE iteration = 3", (damage,))
        db.commit()
        before = (out / "experiment.sqlite").read_bytes()
        assert main(["resume", str(out), "--quiet"]) == EXIT_ERROR
        err = capsys.readouterr().err
        assert "Traceback" not in err and ("damaged" in err or "Replaying iteration 3" in err)
        assert (out / "experiment.sqlite").read_bytes() == before, damage
        db.execute("UPDATE iterations SET record = ? WHERE iteration = 3", (good,))
        db.commit()
    db.close()
    assert main(["resume", str(out), "--quiet"]) == EXIT_OK  # repaired: it completes


def test_interrupted_counts_what_the_store_holds(tmp_path, capsys, monkeypatch):
    from gains_gym.experiment import Experiment

    learn = Experiment._learn
    calls = []

    def interrupted(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 3:  # the third record is committed, the tuner not told yet
            raise KeyboardInterrupt
        return learn(self, *args, **kwargs)

    monkeypatch.setattr(Experiment, "_learn", interrupted)
    out = tmp_path / "run"
    assert _short_run(out, 6) == 130
    with ExperimentStore.open(out / "experiment.sqlite") as store:
        held = len(store)
    assert held == 3
    assert f"Interrupted after {held} iterations" in capsys.readouterr().err


def test_resume_with_more_iterations_continues_a_finished_experiment(tmp_path, capsys):
    """A finished run of 5 continued to 8 asks and records what a run of 8 does; fewer
    iterations than configured are refused and change nothing."""
    from gains_gym.cli import EXIT_USAGE

    args = ["tune", "--robot", "check-6", "--seed", "3", "--quiet", "--no-plots"]
    assert main([*args, "--iterations", "8", "--out", str(tmp_path / "straight")]) == EXIT_OK
    assert main([*args, "--iterations", "5", "--out", str(tmp_path / "longer")]) == EXIT_OK
    longer = tmp_path / "longer"
    assert main(["resume", str(longer), "--iterations", "4"]) == EXIT_USAGE
    assert "fewer than the experiment's 5" in capsys.readouterr().err
    with ExperimentStore.open(longer / "experiment.sqlite") as store:
        assert len(store) == 5 and store.config["experiment"]["iterations"] == 5
    assert main(["resume", str(longer), "--iterations", "8", "--quiet"]) == EXIT_OK
    with ExperimentStore.open(tmp_path / "straight" / "experiment.sqlite") as store:
        straight = store.records()
    with ExperimentStore.open(longer / "experiment.sqlite") as store:
        continued = store.records()
        assert store.config["experiment"]["iterations"] == 8
        (extension,) = store.get_meta("extensions")
        assert (extension["from"], extension["to"]) == (5, 8)
    assert [r["gains"] for r in continued] == [r["gains"] for r in straight]
    assert [r["feedback"] for r in continued] == [r["feedback"] for r in straight]
    assert json.loads((longer / "summary.json").read_text())["iterations"] == 8
