import json

from gains_gym.cli import EXIT_ERROR, EXIT_OK, EXIT_USAGE, main


def test_tune_writes_store_summary_and_final_gains(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["tune", "--robot", "check-6", "--tuner", "random", "--iterations", "6", "--out", str(out)]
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
    assert main(["tune", "--robot", "check-6", "--tuner", "prefrence", "--out", str(tmp_path / "a")]) == EXIT_USAGE
    assert "Did you mean 'preference'" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()  # nothing is created for a failed start
    assert main(["tune", "--robot", "check-6", "--tuner", "random", "--tuner-option", "oops", "--out", str(tmp_path / "b")]) == EXIT_USAGE


def test_resume_of_a_missing_store_fails_clearly(tmp_path, capsys):
    assert main(["resume", str(tmp_path / "nothing")]) == EXIT_ERROR
    assert "No experiment store" in capsys.readouterr().err


def test_list(capsys):
    assert main(["list"]) == EXIT_OK
    out = capsys.readouterr().out
    assert "ordinal" in out and "check-12" in out and "synthetic" in out
