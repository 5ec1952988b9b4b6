"""Every benchmark command refuses a count below 1 or a non-positive duration as a usage
error, and turns a gains-gym error into one line instead of a traceback."""

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks._cli import count, index, run_command, seconds
from gains_core.errors import InvalidConfiguration, StoreError

ROOT = Path(__file__).resolve().parents[2]


def test_the_argument_types_take_their_values_and_refuse_the_rest():
    assert count("3") == 3 and index("0") == 0 and seconds("0.5") == 0.5
    for kind, bad in ((count, "0"), (count, "2.5"), (index, "-1"), (seconds, "0"),
                      (seconds, "inf"), (seconds, "nan"), (count, "x")):  # fmt: skip
        with pytest.raises(argparse.ArgumentTypeError, match="must be"):
            kind(bad)


@pytest.mark.parametrize(
    ("error", "code"),
    [(InvalidConfiguration("bad value"), 2), (StoreError("gone"), 3), (KeyboardInterrupt(), 130)],
)
def test_run_command_exits_with_one_line_per_error(error, code, capsys):
    def main():
        raise error

    with pytest.raises(SystemExit) as info:
        run_command(main)
    assert info.value.code == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_run_command_passes_an_int_status_on_and_makes_anything_else_0():
    for result, code in ((4, 4), ({"figures": 1}, 0), (None, 0), (True, 0)):
        with pytest.raises(SystemExit) as info:
            run_command(lambda r=result: r)
        assert info.value.code == code


@pytest.mark.parametrize("name", sorted(p.stem for p in (ROOT / "benchmarks").glob("[a-z]*.py")))
def test_every_benchmark_runs_through_run_command(name):
    source = (ROOT / "benchmarks" / f"{name}.py").read_text()
    assert source.rstrip().endswith("run_command(main)"), name


def test_a_zero_count_is_a_usage_error_run_as_a_file(tmp_path):
    """As ``python benchmarks/x.py`` (the README's form): ``--iterations 0`` used to run the
    default 50 iterations (``args.iterations or DEFAULT``)."""
    res = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "robot_tuning.py"), "--iterations", "0",
         "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 2
    assert "argument --iterations: must be an integer >= 1, got '0'" in res.stderr
    assert "Traceback" not in res.stderr
