"""The external problem against the fake robot: a 20-iteration experiment, SIGKILL and
resume, robot failures, dry run, the file and HTTP ways out."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, HTTPServer

import numpy as np
import pytest
from robot_helpers import command, log_lines, space_file

from gains_core.errors import InvalidConfiguration, RobotError, UnknownOption
from gains_gym.experiment import Experiment, ExperimentConfig
from gains_gym.external import ExternalProblem
from gains_gym.problems import make_problem


def _config(tmp_path, iterations=20, **options):
    return ExperimentConfig(
        problem="external",
        tuner="random",
        operator="synthetic",
        iterations=iterations,
        seed=1,
        problem_options={"space": str(space_file(tmp_path)), "command": command(), **options},
    )


def test_twenty_iterations_against_the_fake_robot(tmp_path, monkeypatch):
    log = tmp_path / "robot.log"
    monkeypatch.setenv("FAKE_ROBOT_LOG", str(log))
    experiment = Experiment.create(_config(tmp_path), tmp_path / "e.sqlite")
    history = experiment.run()
    experiment.close()
    sent = log_lines(log)
    assert sent[0]["purpose"] == "safe" and sent[0]["gains"] == {"kp": 20.0, "kd": 5.0}
    episodes = [m for m in sent if m["purpose"] == "episode"]
    assert [m["iteration"] for m in episodes] == list(range(20))
    for record, message in zip(history.records, episodes, strict=True):
        assert [message["gains"]["kp"], message["gains"]["kd"]] == record.gains
        assert set(record.metrics) == {"rms", "overshoot", "score"}
        assert record.score == record.metrics["score"]
        assert "ordinal" in record.feedback
    # the store keeps the space file's text: resume builds the same space
    from gains_gym.store import ExperimentStore

    with ExperimentStore.open(tmp_path / "e.sqlite") as store:
        options = store.config["experiment"]["problem_options"]
    assert options["space_text"] == space_file(tmp_path).read_text()


def _cli(*args, env):
    return [sys.executable, "-m", "gains_gym.cli", *args]


def test_sigkill_and_resume_send_the_same_gains(tmp_path):
    space = space_file(tmp_path)
    base = {**os.environ, "MUJOCO_GL": "egl"}
    args = [
        "tune", "--robot", "external", "--space", str(space), "--tuner", "random",
        "--iterations", "8", "--seed", "3", "--no-plots", "--quiet",
        "--problem-option", f"command={command()}",
    ]  # fmt: skip
    # uninterrupted
    full_log = tmp_path / "full.log"
    env = {**base, "FAKE_ROBOT_LOG": str(full_log)}
    done = subprocess.run(
        _cli(*args, "--out", str(tmp_path / "full"), env=env), env=env, capture_output=True
    )
    assert done.returncode == 0, done.stderr.decode()
    # killed after 3 episodes, then resumed
    log = tmp_path / "killed.log"
    env = {**base, "FAKE_ROBOT_LOG": str(log), "FAKE_ROBOT_SLEEP": "0.2"}
    proc = subprocess.Popen(_cli(*args, "--out", str(tmp_path / "k"), env=env), env=env)
    deadline = time.monotonic() + 60
    while sum(m["purpose"] == "episode" for m in log_lines(log)) < 3:
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = subprocess.run(
        _cli("resume", str(tmp_path / "k"), "--quiet", env=env), env=env, capture_output=True
    )
    assert done.returncode == 0, done.stderr.decode()

    def episodes(path):
        out = {}
        for m in log_lines(path):
            if m["purpose"] == "episode":
                out[m["iteration"]] = m["gains"]
        return out

    assert episodes(log) == episodes(full_log)
    assert len(episodes(log)) == 8


def test_robot_failure_is_recorded_and_three_in_a_row_stop(tmp_path, monkeypatch):
    from gains_core.errors import ExperimentStopped

    monkeypatch.setenv("FAKE_ROBOT_LOG", str(tmp_path / "robot.log"))
    experiment = Experiment.create(_config(tmp_path, iterations=5), tmp_path / "e.sqlite")
    experiment.step()
    monkeypatch.setenv("FAKE_ROBOT_FAIL", "1")
    # the safe gains went out already; each episode now fails
    record = experiment.step()
    assert record.failure["kind"] == "failed"
    assert "motor driver fault on the left knee" in record.failure["message"]
    experiment.step()
    with pytest.raises(ExperimentStopped, match="3 refused or failed iterations in a row"):
        experiment.step()
    records = experiment.store.records()
    assert len(records) == 4 and [("failure" in r) for r in records] == [False, True, True, True]
    experiment.close()
    monkeypatch.delenv("FAKE_ROBOT_FAIL")
    resumed = Experiment.resume(tmp_path / "e.sqlite")
    resumed.run()
    assert len(resumed.store.records()) == 5
    resumed.close()


def test_dry_run_prints_and_sends_nothing(tmp_path, monkeypatch, capsys):
    log = tmp_path / "robot.log"
    monkeypatch.setenv("FAKE_ROBOT_LOG", str(log))
    problem = make_problem(
        "external", space=str(space_file(tmp_path)), command=command(), dry_run=True
    )
    evaluation = problem.evaluate(np.array([30.0, 5.0]), iteration=0)
    out = capsys.readouterr().out
    assert "dry run, would send" in out and '"purpose": "safe"' in out
    assert '"gains": {"kp": 30.0, "kd": 5.0}, "iteration": 0, "purpose": "episode"' in out
    assert evaluation.metrics == {} and not log.exists()


def test_dry_run_from_the_cli(tmp_path):
    log = tmp_path / "robot.log"
    env = {**os.environ, "FAKE_ROBOT_LOG": str(log)}
    args = [sys.executable, "-m", "gains_gym.cli", "tune", "--robot", "external", "--space",
            str(space_file(tmp_path)), "--dry-run", "--tuner", "random", "--iterations", "2",
            "--problem-option", f"command={command()}"]  # fmt: skip
    # a synthetic operator judges metrics, which a dry run cannot have: refused at once
    done = subprocess.run(
        [*args, "--out", str(tmp_path / "synthetic")], env=env, capture_output=True, text=True
    )
    assert done.returncode == 2, done.stderr
    assert "A dry run sends nothing, so no metrics come back" in done.stderr
    assert done.stdout == "" and not (tmp_path / "synthetic").exists()
    # a person answers at the terminal: level 2, no note; then "more", level 2, no note
    done = subprocess.run(
        [*args, "--operator", "terminal", "--out", str(tmp_path / "dry"), "--quiet"],
        env=env, input="2\n\nm\n2\n\n", capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.count('"purpose": "safe"') == 1
    assert done.stdout.count('"purpose": "episode"') == 2  # (and ramps between them)
    assert not log.exists()


def test_a_space_of_one_gain_has_no_posterior_pairs_plot(tmp_path):
    from gains_core.spaces import Gain, GainSpace
    from gains_gym.plots import plot_posterior_pairs
    from tuners import make_tuner

    tuner = make_tuner("ordinal", GainSpace((Gain("kp", 0.0, 1.0, 5),), name="one"), seed=0)
    assert plot_posterior_pairs(tuner, tuner.best(), tmp_path / "pairs.png") is None
    assert not (tmp_path / "pairs.png").exists()


def test_file_way_waits_for_the_result(tmp_path):
    gains_file, result = tmp_path / "gains.json", tmp_path / "result.json"
    problem = ExternalProblem(
        str(space_file(tmp_path)), send="file", file=str(gains_file),
        result_file=str(result), timeout=5,
    )  # fmt: skip

    def robot():
        while True:
            if gains_file.exists():
                message = json.loads(gains_file.read_text())
                if message["purpose"] == "episode":
                    result.write_text(json.dumps({"metrics": {"score": 1.5}}))
                    return
            time.sleep(0.01)

    thread = threading.Thread(target=robot)
    thread.start()
    evaluation = problem.evaluate(np.array([30.0, 5.0]), iteration=4)
    thread.join()
    assert evaluation.metrics == {"score": 1.5} and evaluation.score == 1.5
    assert json.loads(gains_file.read_text())["iteration"] == 4


def test_http_way(tmp_path):
    received = []

    class Handler(BaseHTTPRequestHandler):
        def do_POST(self):
            body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
            received.append(body)
            answer = json.dumps({"score": 2.0, "note": "fine"}).encode()
            self.send_response(200)
            self.send_header("Content-Length", str(len(answer)))
            self.end_headers()
            self.wfile.write(answer)

        def log_message(self, *args):
            pass

    server = HTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_port}/gains"
        problem = ExternalProblem(str(space_file(tmp_path)), send="http", url=url, timeout=5)
        evaluation = problem.evaluate(np.array([30.0, 5.0]), iteration=0)
    finally:
        server.shutdown()
    assert [m["purpose"] for m in received] == ["safe", "episode"]
    assert evaluation.metrics == {"score": 2.0} and evaluation.info["robot"] == {"note": "fine"}
    bad = ExternalProblem(str(space_file(tmp_path)), send="http", url=url, timeout=1)
    with pytest.raises(RobotError, match="cannot be reached"):
        bad.evaluate(np.array([30.0, 5.0]), iteration=0)


@pytest.mark.parametrize(
    ("options", "error"),
    [
        ({"send": "carrier-pigeon", "command": "x"}, "send must be one of"),
        ({"send": "http"}, "needs the option url"),
        ({"command": "x", "url": "http://127.0.0.1:1/"}, "does not go with send=command"),
        ({"command": "x", "timeout": 0}, "timeout"),
        ({"command": "x", "dry_run": "yes"}, "dry_run"),
        ({"command": "x", "result_file": "r.json"}, "result_file"),
        ({"command": "x", "comand": "y"}, "Unknown option 'comand'"),
    ],
)
def test_options_are_checked(tmp_path, options, error):
    with pytest.raises((InvalidConfiguration, UnknownOption), match=error):
        make_problem("external", space=str(space_file(tmp_path)), **options)
