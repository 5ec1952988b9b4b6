"""Safety: gains beyond the hard limits never reach the robot, whatever a tuner plug-in
asks; the largest change holds between every two vectors sent; "unsafe, stop" sends the
safe gains at once and bans the action."""

import time

import numpy as np
import pytest
from robot_helpers import command, log_lines, space_file

from gains_core.errors import ExperimentStopped, UnsafeGains
from gains_core.feedback import PREFER_SECOND, Feedback, OrdinalLabel, Preference
from gains_core.space_file import GainLimits
from gains_gym.experiment import Experiment, ExperimentConfig
from gains_gym.operators import Response, SyntheticOperator
from gains_gym.safety import SafetyGuard
from tuners import TUNERS
from tuners.random_search import RandomTuner


class ReachingTuner(RandomTuner):
    """Asks kp = 100 (hard_upper is 60) on the iterations in ``bad``."""

    name = "reaching-test"
    bad = {2, 5}

    def ask(self):
        self._asks = getattr(self, "_asks", 0) + 1
        if self.bad == "all" or self._asks - 1 in self.bad:
            return np.array([100.0, 5.0])
        return super().ask()


class AlwaysReaching(ReachingTuner):
    name = "always-reaching-test"
    bad = "all"


@pytest.fixture(autouse=True)
def _plugins(monkeypatch):
    """The plug-in tuners, registered for these tests only (not for the conformance suite)."""
    TUNERS.names()  # entry points first, so the fixture's entries are the only change
    monkeypatch.setitem(TUNERS._targets, "reaching-test", ReachingTuner)
    monkeypatch.setitem(TUNERS._targets, "always-reaching-test", AlwaysReaching)


def _experiment(tmp_path, tuner, iterations=8, **options):
    config = ExperimentConfig(
        problem="external",
        tuner=tuner,
        iterations=iterations,
        seed=2,
        problem_options={"space": str(space_file(tmp_path)), "command": command(), **options},
    )
    return Experiment.create(config, tmp_path / "e.sqlite")


def _max_steps(sent):
    kp = np.array([m["gains"]["kp"] for m in sent])
    return np.abs(np.diff(kp)).max()


def test_a_plugin_beyond_the_hard_limits_is_refused_and_the_experiment_goes_on(
    tmp_path, monkeypatch
):
    log = tmp_path / "robot.log"
    monkeypatch.setenv("FAKE_ROBOT_LOG", str(log))
    experiment = _experiment(tmp_path, "reaching-test")
    history = experiment.run()
    experiment.close()
    sent = log_lines(log)
    assert all(5.0 <= m["gains"]["kp"] <= 60.0 for m in sent)  # never received
    refused = [r for r in history.records if r.failure]
    assert [r.iteration for r in refused] == [2, 5]
    assert all(r.failure["kind"] == "refused" for r in refused)
    assert "outside the hard limits" in refused[0].failure["message"]
    assert len(history) == 8
    assert _max_steps(sent) <= 15.0 + 1e-9  # the largest change, on every vector sent
    assert {m["iteration"] for m in sent if m["purpose"] == "episode"} == {0, 1, 3, 4, 6, 7}


def test_three_refusals_in_a_row_stop(tmp_path, monkeypatch):
    log = tmp_path / "robot.log"
    monkeypatch.setenv("FAKE_ROBOT_LOG", str(log))
    experiment = _experiment(tmp_path, "always-reaching-test")
    with pytest.raises(ExperimentStopped, match="3 refused"):
        experiment.run()
    assert len(experiment.store.records()) == 3
    experiment.close()
    assert [m["purpose"] for m in log_lines(log)] == ["safe"]  # only the safe start


def test_without_ramps_a_large_change_is_refused(tmp_path, monkeypatch):
    log = tmp_path / "robot.log"
    monkeypatch.setenv("FAKE_ROBOT_LOG", str(log))
    experiment = _experiment(tmp_path, "random", iterations=10, ramp=False)
    experiment.max_failures = 100
    history = experiment.run()
    experiment.close()
    sent = log_lines(log)
    assert _max_steps(sent) <= 15.0 + 1e-9
    assert any(r.failure and "max_change" in r.failure["message"] for r in history.records)


def test_guard():
    guard = SafetyGuard([GainLimits("k", 2.0, 0.0, 10.0, 3.0)])
    with pytest.raises(UnsafeGains, match="hard limits"):
        guard.check([11.0])
    with pytest.raises(UnsafeGains):
        guard.check([float("nan")])
    guard.sent(np.array([2.0]))
    with pytest.raises(UnsafeGains, match="max_change"):
        guard.check([6.0])
    assert [float(x[0]) for x in guard.ramp([9.0])] == pytest.approx([2 + 7 / 3, 2 + 14 / 3])


class ScriptedOperator:
    """Synthetic answers, except "unsafe, stop" on the iterations in ``unsafe_at``."""

    def __init__(self, utility, unsafe_at):
        self.synthetic = SyntheticOperator(utility, seed=0)
        self.utility = utility
        self.unsafe_at = unsafe_at
        self.answered_unsafe_at = None

    def respond(self, gains, previous=None, metrics=None, *, iteration=None, **kw):
        if iteration in self.unsafe_at:
            self.answered_unsafe_at = time.monotonic()
            pref = None
            if previous is not None:
                pref = Preference(tuple(gains), tuple(previous), PREFER_SECOND)
            feedback = Feedback(
                tuple(gains), preference=pref, ordinal=OrdinalLabel(tuple(gains), 1, 3)
            )
            return Response(feedback=feedback, unsafe=True, notes="knee shakes")
        return self.synthetic.respond(gains, previous, metrics, iteration=iteration, **kw)


def test_unsafe_stop_sends_the_safe_gains_and_bans_the_action(tmp_path, monkeypatch):
    from gains_gym.external import ExternalProblem
    from gains_gym.store import ExperimentStore

    log = tmp_path / "robot.log"
    monkeypatch.setenv("FAKE_ROBOT_LOG", str(log))
    problem = ExternalProblem(str(space_file(tmp_path)), command=command())
    operator = ScriptedOperator(problem.utility, unsafe_at={3})
    store = ExperimentStore.create(tmp_path / "u.sqlite", {})

    class Repeating(RandomTuner):  # asks the same action again and again
        def ask(self):
            return np.array([50.0, 5.0])

    experiment = Experiment(Repeating(problem.space, seed=0), operator, problem, store=store)
    for _ in range(4):
        experiment.step()
    t_sent = time.monotonic()
    sent = log_lines(log)
    assert sent[-1]["purpose"] == "safe" and sent[-1]["gains"] == {"kp": 20.0, "kd": 5.0}
    assert t_sent - operator.answered_unsafe_at < 1.0
    record = experiment.history.records[3]
    assert (
        record.unsafe and record.notes == "knee shakes" and record.feedback["ordinal"]["level"] == 1
    )
    for _ in range(3):
        experiment.step()
    later = experiment.history.records[4:]
    assert all(r.gains != [50.0, 5.0] for r in later)
    assert all(r.replaced == [50.0, 5.0] for r in later)
    assert later[0].gains == [40.0, 5.0]  # nearest; the tie with kd = 3, 7 by grid index
    episodes = [m for m in log_lines(log) if m["purpose"] == "episode" and m["iteration"] > 3]
    assert all(m["gains"] != {"kp": 50.0, "kd": 5.0} for m in episodes)
    store.close()
    # the ban survives a resume (derived from the records)
    store = ExperimentStore.open(tmp_path / "u.sqlite")
    again = Experiment(Repeating(problem.space, seed=0), operator, problem, store=store)
    assert again.banned == [(50.0, 5.0)]
    assert again.step().gains != [50.0, 5.0]
    store.close()


def test_unsafe_stop_with_the_config_tuner_is_stored(tmp_path, monkeypatch):
    monkeypatch.setenv("FAKE_ROBOT_LOG", str(tmp_path / "robot.log"))
    experiment = _experiment(tmp_path, "random", iterations=3)
    experiment.operator = ScriptedOperator(experiment.problem.utility, unsafe_at={1})
    experiment.run()
    records = experiment.store.records()
    assert records[1]["unsafe"] is True and records[1]["notes"] == "knee shakes"
    assert "unsafe" not in records[0]
    experiment.close()
