import json

import pytest

from gains_gym.cli import EXIT_ERROR, EXIT_OK, EXIT_USAGE, main

#: The paper's learned AMBER gains (valid on the check-6 space too).
PAPER_BEST = {
    "q_knee_pos": 750,
    "q_hip_pos": 100,
    "q_knee_vel": 300,
    "q_hip_vel": 100,
    "epsilon": 0.125,
    "w_vdot": 2,
}


def test_tune_writes_store_summary_and_final_gains(tmp_path, capsys):
    out = tmp_path / "run"
    args = [
        "tune",
        "--robot",
        "check-6",
        "--tuner",
        "random",
        "--iterations",
        "6",
        "--out",
        str(out),
    ]
    assert main(args) == EXIT_OK
    summary = json.loads((out / "summary.json").read_text())
    assert summary["iterations"] == 6 and len(summary["best_utility_curve"]) == 6
    gains = json.loads((out / "final_gains.json").read_text())
    assert set(gains) == {"q_knee_pos", "q_hip_pos", "q_knee_vel", "q_hip_vel", "epsilon", "w_vdot"}
    assert "true utility of best" in capsys.readouterr().out
    # Running again into the same folder is refused; resume completes nothing new.
    assert main(args) == EXIT_ERROR
    assert main(["resume", str(out), "--quiet"]) == EXIT_OK


def test_unknown_names_and_bad_options_are_usage_errors(tmp_path, capsys):
    assert (
        main(["tune", "--robot", "check-6", "--tuner", "prefrence", "--out", str(tmp_path / "a")])
        == EXIT_USAGE
    )
    assert "Did you mean 'preference'" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()  # nothing is created for a failed start
    assert (
        main(
            [
                "tune",
                "--robot",
                "check-6",
                "--tuner",
                "random",
                "--tuner-option",
                "oops",
                "--out",
                str(tmp_path / "b"),
            ]
        )
        == EXIT_USAGE
    )


def test_resume_of_a_missing_store_fails_clearly(tmp_path, capsys):
    assert main(["resume", str(tmp_path / "nothing")]) == EXIT_ERROR
    assert "No experiment store" in capsys.readouterr().err


def test_list(capsys):
    assert main(["list"]) == EXIT_OK
    out = capsys.readouterr().out
    assert "ordinal" in out and "check-12" in out and "synthetic" in out


def test_progress_prints_a_line_every_tenth_when_not_a_terminal():
    import io

    from gains_gym.cli import Progress

    stream = io.StringIO()
    progress = Progress(50, stream=stream)
    for done in range(1, 51):
        progress.update(done, "best utility -0.5")
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10 and "\r" not in stream.getvalue()
    assert lines[0].startswith("5/50 iterations (10%)") and lines[-1].startswith("50/50")
    resumed = io.StringIO()
    progress = Progress(50, start=40, stream=resumed)
    for done in range(41, 51):
        progress.update(done)
    lines = resumed.getvalue().splitlines()  # 10% .. 80% were passed before the resume
    assert [line.split()[0] for line in lines] == ["45/50", "50/50"]


def test_progress_redraws_in_place_on_a_terminal():
    import io

    from gains_gym.cli import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    stream = Tty()
    progress = Progress(4, stream=stream)
    for done in range(1, 5):
        progress.update(done)
    text = stream.getvalue()
    assert text.count("\r") == 4 and text.endswith("\n") and text.count("\n") == 1


def test_help_explains_every_option(capsys):
    import pytest

    from gains_gym.cli import build_parser

    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    assert set(commands) == {"tune", "resume", "play", "serve", "bench", "list"}
    for name, sub in commands.items():
        for action in sub._actions:
            assert action.help, f"{name} {action.option_strings or action.dest} has no help"
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    assert "Exit codes" in capsys.readouterr().out


def test_play_prints_metrics_and_says_there_is_no_video_without_a_robot(tmp_path, capsys):
    gains = json.dumps(PAPER_BEST)
    assert main(["play", "--robot", "check-6", "--gains", gains, "--out", str(tmp_path)]) == EXIT_OK
    captured = capsys.readouterr()
    assert "distance" in captured.out and "score" in captured.out
    assert "no video" in captured.err
    assert not list(tmp_path.iterdir())
    # From an experiment folder: its final gains.
    out = tmp_path / "run"
    assert (
        main(
            [
                "tune",
                "--robot",
                "check-6",
                "--tuner",
                "random",
                "--iterations",
                "3",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == EXIT_OK
    )
    assert main(["play", "--robot", "check-6", "--gains", str(out)]) == EXIT_OK
    final = json.loads((out / "final_gains.json").read_text())
    assert f"{final['w_vdot']:.6g}" in capsys.readouterr().out


def test_play_refuses_bad_gains_clearly(capsys):
    bad = json.dumps({**PAPER_BEST, "q_knee_pos": 99999})
    assert main(["play", "--robot", "check-6", "--gains", bad]) == EXIT_ERROR
    assert "out of bounds" in capsys.readouterr().err
    assert main(["play", "--robot", "check-6", "--gains", "not-a-file"]) == EXIT_USAGE
    assert main(["play", "--robot", "check-6", "--gains", '{"q_knee_pos": 1']) == EXIT_USAGE
    assert main(["play", "--robot", "check-6", "--duration", "2"]) == EXIT_USAGE
    assert "Unknown option 'duration' for problem 'check-6'" in capsys.readouterr().err


def test_play_refuses_a_video_path_it_cannot_write_before_the_episode(
    tmp_path, capsys, monkeypatch
):
    from gains_gym.problems import EnvProblem

    def no_episode(*args, **kwargs):
        raise AssertionError("the episode ran before the video path was checked")

    monkeypatch.setattr(EnvProblem, "evaluate", no_episode)
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    for out, words in (
        ("/proc/x.mp4", "proc is no place for a video"),
        (str(blocker / "v.mp4"), "is a file, not a folder"),
    ):
        code = main(["play", "--robot", "amber", "--duration", "5", "--out", out])
        assert code == EXIT_USAGE and words in capsys.readouterr().err


def test_bench_lists_runs_and_reports_failures(tmp_path, capsys):
    from gains_gym.cli import EXIT_BENCH_FAILED

    folder = tmp_path / "benchmarks"
    folder.mkdir()
    (folder / "fast_thing.py").write_text(
        '"""Prints its arguments."""\nimport sys\nprint("ARGS", sys.argv[1:])\n'
    )
    (folder / "broken.py").write_text('"""Always fails."""\nraise SystemExit(1)\n')
    assert main(["bench", "--dir", str(folder)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "fast_thing" in out and "Prints its arguments." in out and "broken" in out
    assert main(["bench", "--dir", str(folder), "fast_thing", "--", "--quick", "3"]) == EXIT_OK
    assert main(["bench", "--dir", str(folder), "fast_thing", "broken"]) == EXIT_BENCH_FAILED
    assert "broken" in capsys.readouterr().out
    assert main(["bench", "--dir", str(folder), "fast_thnig"]) == EXIT_USAGE
    assert "Did you mean 'fast_thing'" in capsys.readouterr().err


def test_a_benchmark_imports_its_sibling_modules(tmp_path, capsys):
    """A benchmark run by file finds ``benchmarks.<sibling>`` (the folder's parent on the
    path), whatever the working directory."""
    folder = tmp_path / "benchmarks"
    folder.mkdir()
    (folder / "__init__.py").write_text("")
    (folder / "_shared.py").write_text("VALUE = 41\n")
    (folder / "uses_shared.py").write_text(
        '"""Imports a sibling."""\nfrom benchmarks._shared import VALUE\n'
        "raise SystemExit(0 if VALUE == 41 else 1)\n"
    )
    assert main(["bench", "--dir", str(folder), "uses_shared"]) == EXIT_OK


def test_the_project_benchmarks_are_listed(capsys):
    assert main(["bench", "--list"]) == EXIT_OK
    assert main(["list"]) == EXIT_OK
    assert "benchmarks:" in capsys.readouterr().out


def test_serve_refuses_foreign_files_and_busy_ports(tmp_path, capsys):
    import socket

    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"not sqlite at all" * 50)
    assert main(["serve", str(junk), "--port", "0"]) == EXIT_ERROR
    assert "not a gains-gym experiment store" in capsys.readouterr().err
    out = tmp_path / "run"
    assert (
        main(
            [
                "tune",
                "--robot",
                "check-6",
                "--tuner",
                "random",
                "--iterations",
                "2",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == EXIT_OK
    )
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["serve", str(out), "--port", str(port)]) == EXIT_USAGE
    assert "choose another --port" in capsys.readouterr().err


def _video_frames(path):
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    return meta, sum(1 for _ in reader)


def test_play_amber_writes_a_video_of_a_short_walk(tmp_path, capsys):
    out = tmp_path / "walk.mp4"
    args = ["play", "--robot", "amber", "--duration", "1", "--gains", json.dumps(PAPER_BEST)]
    assert main([*args, "--out", str(out), "--plots"]) == EXIT_OK
    printed = capsys.readouterr().out
    assert "speed" in printed and "fell" in printed and f"video: {out}" in printed
    meta, frames = _video_frames(out)
    assert meta["codec"] == "h264" and meta["fps"] == 30 and 25 <= frames <= 31
    assert out.stat().st_size < 2_000_000
    assert (tmp_path / "walk_phase_portraits.png").is_file()
    assert (tmp_path / "walk_torques.png").is_file()


def test_tune_amber_writes_store_plots_final_gains_and_video(tmp_path, capsys):
    out = tmp_path / "amber"
    args = ["tune", "--robot", "amber", "--iterations", "3", "--duration", "0.5", "--quiet"]
    assert main([*args, "--video", "final", "--out", str(out)]) == EXIT_OK
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["tuner"] == "ordinal" and summary["config"]["operator"] == "synthetic"
    assert summary["iterations"] == 3
    gains = json.loads((out / "final_gains.json").read_text())
    assert set(gains) == set(PAPER_BEST)
    for name in (
        "learning_curve",
        "best_guess",
        "posterior_pairs",
        "final_phase_portraits",
        "final_torques",
    ):
        assert (out / "plots" / f"{name}.png").is_file(), name
    assert _video_frames(out / "videos" / "final.mp4")[0]["codec"] == "h264"
    from gains_gym.store import ExperimentStore

    with ExperimentStore.open(out / "experiment.sqlite") as store:
        assert len(store) == 3
        names = {name for _, name, _ in store.artifacts(2)}
        assert {"learning_curve", "final_video", "final_torques"} <= names
    # `play` of an experiment folder: its robot, its episode length, its final gains.
    assert main(["play", "--gains", str(out)]) == EXIT_OK
    meta, frames = _video_frames(out / "videos" / "play.mp4")
    assert meta["codec"] == "h264" and 13 <= frames <= 16  # 0.5 s at 30 frames per second
    assert f"{gains['epsilon']:.6g}" in capsys.readouterr().out


def test_resume_is_refused_while_another_process_runs_the_experiment(tmp_path, capsys):
    import sqlite3
    import subprocess
    import sys

    from gains_gym.store import _process_start

    out = tmp_path / "run"
    args = ["tune", "--robot", "check-6", "--tuner", "random", "--iterations", "4", "--quiet"]
    assert main([*args, "--out", str(out)]) == EXIT_OK
    db = sqlite3.connect(out / "experiment.sqlite")
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        runner = {"pid": other.pid, "host": __import__("socket").gethostname(),
                  "started": _process_start(other.pid), "since": 0}  # fmt: skip
        db.execute("INSERT OR REPLACE INTO meta VALUES ('runner', ?)", (json.dumps(runner),))
        db.commit()
        assert main(["resume", str(out), "--quiet"]) == EXIT_ERROR
        assert f"being run by process {other.pid}" in capsys.readouterr().err
    finally:
        other.kill()
        other.wait()
    assert main(["resume", str(out), "--quiet"]) == EXIT_OK  # its runner is gone
    db.close()


def test_a_damaged_store_is_refused_clearly(tmp_path, capsys):
    import sqlite3

    out = tmp_path / "run"
    args = ["tune", "--robot", "check-6", "--tuner", "random", "--iterations", "3", "--quiet"]
    assert main([*args, "--out", str(out)]) == EXIT_OK
    db = sqlite3.connect(out / "experiment.sqlite")
    db.execute("DELETE FROM iterations WHERE iteration = 1")
    db.commit()
    assert main(["resume", str(out)]) == EXIT_ERROR
    assert "iteration 1 is missing" in capsys.readouterr().err
    db.execute("DROP TABLE iterations")
    db.commit()
    db.close()
    for command in ("resume", "serve"):
        assert main([command, str(out), "--port", "0"]) == EXIT_ERROR
        assert "damaged" in capsys.readouterr().err
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "experiment.sqlite").write_bytes(b"SQLite format 3\x00" + b"\x00" * 200)
    assert main(["resume", str(tmp_path / "foreign")]) == EXIT_ERROR
    assert "not a gains-gym experiment store" in capsys.readouterr().err


@pytest.mark.parametrize(
    "extra, code, words",
    [
        (["--tuner", "random", "--tuner-option", "acquisition=eubo"], 2, "Unknown option"),
        (["--tuner", "sb3", "--tuner-option", "bogus=1"], 2, "Unknown option 'bogus'"),
        (["--operator-option", "bogus=1"], 2, "Unknown option 'bogus'"),
        (["--tuner-option", 'lines="x"'], 2, "lines must be an integer >= 0, got 'x'"),
        (["--out", "/etc/passwd"], 2, "is a file, not a folder"),
        (["--out", "/proc/nope"], 2, "no place for an experiment"),
    ],
)  # fmt: skip
def test_bad_options_exit_as_the_readme_says(tmp_path, capsys, extra, code, words):
    args = ["tune", "--robot", "check-6", "--iterations", "2", "--quiet", "--no-plots"]
    if "--out" not in extra:
        extra = [*extra, "--out", str(tmp_path / "run")]
    assert main([*args, *extra]) == code
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err and err.count("\n") == 1, err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("value", ['"x"', "null", "[1]", "true"])
def test_play_with_a_non_numeric_gain_is_a_usage_error(capsys, value):
    names = ["q_knee_pos", "q_hip_pos", "q_knee_vel", "q_hip_vel", "epsilon", "w_vdot"]
    gains = "{" + ", ".join(f'"{n}": {value if n == "epsilon" else 1}' for n in names) + "}"
    assert main(["play", "--robot", "check-6", "--gains", gains]) == 2
    err = capsys.readouterr().err
    assert "epsilon must be a number" in err and err.count("\n") == 1, err


def test_a_persona_sets_the_operator_and_options_given_as_well_override_it(tmp_path, capsys):
    from gains_gym.store import ExperimentStore

    out = tmp_path / "naive"
    common = ["--tuner", "random", "--iterations", "3", "--quiet", "--no-plots"]
    args = ["tune", "--robot", "check-6", "--persona", "naive", *common, "--out", str(out)]
    assert main([*args, "--operator-option", "flip_probability=0.3"]) == EXIT_OK
    with ExperimentStore.open(out / "experiment.sqlite") as store:
        options = store.config["experiment"]["operator_options"]
    assert options["flip_probability"] == 0.3  # given on the command line: it wins
    assert options["tie_margin"] == pytest.approx(0.018)  # the persona's, on a 0.6 label band
    bad = ["tune", "--robot", "check-6", "--persona", "expret", *common]
    assert main([*bad, "--out", str(tmp_path / "a")]) in (EXIT_USAGE, EXIT_ERROR)
    assert "expert" in capsys.readouterr().err
    web = ["tune", "--robot", "check-6", "--persona", "naive", "--operator", "web", *common]
    assert main([*web, "--out", str(tmp_path / "b")]) in (EXIT_USAGE, EXIT_ERROR)
    assert "synthetic operator" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
