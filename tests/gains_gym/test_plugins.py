"""A tuner from another package is found through the entry-point group and runs by name."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

PLUGIN = Path(__file__).resolve().parents[1] / "plugins" / "gains_gym_coordinate"


@pytest.fixture(scope="module")
def plugin_path(tmp_path_factory):
    target = tmp_path_factory.mktemp("site")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(PLUGIN),
        ],
        check=True,
        capture_output=True,
    )
    return target


def _env(plugin_path):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(plugin_path), env.get("PYTHONPATH", "")])
    return env


def _python(plugin_path, code):
    return subprocess.run(
        [sys.executable, "-c", code],
        env=_env(plugin_path),
        capture_output=True,
        text=True,
        check=True,
    ).stdout


def test_registry_and_cli_find_the_external_tuner(plugin_path, tmp_path):
    out = _python(plugin_path, "from tuners import list_tuners; print(list_tuners())")
    assert "coordinate" in out
    out = _python(plugin_path, "from gains_gym.cli import main; main(['list'])")
    assert "coordinate" in out
    run = tmp_path / "run"
    code = (
        "import sys; from gains_gym.cli import main; sys.exit(main(['tune', '--robot', 'check-6', "
        f"'--tuner', 'coordinate', '--iterations', '20', '--quiet', '--out', {str(run)!r}]))"
    )
    subprocess.run([sys.executable, "-c", code], env=_env(plugin_path), check=True)
    summary = json.loads((run / "summary.json").read_text())
    curve = summary["best_utility_curve"]
    assert len(curve) == 20 and curve[-1] >= curve[0]


def test_external_tuner_runs_in_a_sweep(plugin_path):
    code = (
        "from gains_gym.sweep import SweepSpec, run_sweep\n"
        "spec = SweepSpec(problems=['check-6'], tuners=['coordinate', 'random'],\n"
        "                 seeds=[0, 1], iterations=15)\n"
        "res = run_sweep(spec)\n"
        "print(sorted(k.split('/')[1] for k in res))\n"
    )
    out = _python(plugin_path, code)
    assert "coordinate" in out and "random" in out


def test_external_tuner_is_unknown_without_the_package():
    out = subprocess.run(
        [sys.executable, "-c", "from tuners import list_tuners; print(list_tuners())"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "coordinate" not in out


def test_external_tuner_options_are_checked_by_name(plugin_path, tmp_path):
    """The plug-in's constructor takes no option: a misspelled one is refused by name, by
    make_tuner (the conformance check) and on the command line (exit 2, nothing written)."""
    run = tmp_path / "run"
    code = (
        "import sys\n"
        "from gains_gym.tuner_conformance import check_rejects_unknown_options\n"
        "from gains_gym.cli import main\n"
        "check_rejects_unknown_options('coordinate')\n"
        "sys.exit(main(['tune', '--robot', 'check-6', '--tuner', 'coordinate', '--tuner-option',\n"
        f"          'stepp=2', '--quiet', '--out', {str(run)!r}]))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], env=_env(plugin_path), capture_output=True, text=True
    )
    assert done.returncode == 2, done.stderr
    assert "Unknown option 'stepp' for tuner 'coordinate'. Valid options: (none)." in done.stderr
    assert not run.exists()
