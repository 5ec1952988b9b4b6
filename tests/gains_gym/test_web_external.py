"""The operator's page without a video (a person watches the real robot): the gains in
physical units with what changed, a timer since the gains were sent, the robot's metrics,
notes stored with the answer, and "Unsafe, stop"; driven in headless Chromium."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from test_web_support import (
    ServingProcess,
    get_json,
    post,
    wait_for_query,
)

from gains_core.errors import InvalidConfiguration, RobotError
from gains_core.feedback import PREFER_SECOND
from gains_core.spaces import Gain, GainSpace
from gains_gym.experiment import Experiment
from gains_gym.operators.base import Response
from gains_gym.operators.web import WebOperator, feedback_from_answer, response_from_answer
from gains_gym.problems import Evaluation, Problem
from gains_gym.store import ExperimentStore
from gains_gym.web.answers import MAX_NOTES
from gains_gym.web.server import OperatorServer
from tuners import make_tuner

SPACE = GainSpace(
    (
        Gain("kp_knee", 50.0, 250.0, 5, unit="N·m/rad"),
        Gain("kd_knee", 1.0, 9.0, 5, unit="N·m·s/rad"),
        Gain("step_time", 0.3, 0.7, 5, unit="s"),
    ),
    name="toy-robot",
)
SENT_AGO = 30.0  # the toy robot says its gains went out this long before the query


class ToyRobot(Problem):
    """A robot without video: each episode returns two metrics and when the gains went out."""

    name = "toy-robot"
    space = SPACE
    utility = None

    def __init__(self, fail_on=()):
        self.sent_at: float | None = None
        self.received: list[list[float]] = []
        self.fail_on = set(fail_on)

    def evaluate(self, gains, *, iteration=None):
        if iteration in self.fail_on:
            raise RobotError("motor driver fault on the left knee")
        gains = np.asarray(gains, dtype=float)
        self.received.append(gains.tolist())
        self.sent_at = time.time() - SENT_AGO
        speed = float(1.0 - abs(gains[0] - 150.0) / 200.0)
        return Evaluation(metrics={"speed": speed, "falls": float(iteration or 0) % 2}, score=speed)


def _started(tmp_path, iterations=3, seed=0, fail_on=()):
    """A toy-robot web experiment running in a thread, its page on a free port."""
    path = tmp_path / "exp.sqlite"
    operator = WebOperator(poll_interval=0.05, timeout=60)
    responses: list[Response] = []
    respond = operator.respond

    def recording(*args, **kwargs):
        responses.append(respond(*args, **kwargs))
        return responses[-1]

    operator.respond = recording
    problem = ToyRobot(fail_on)
    experiment = Experiment(make_tuner("random", SPACE, seed=seed), operator, problem)
    config = {"problem": "toy-robot", "tuner": "random", "operator": "web"}
    config.update(iterations=iterations, seed=seed)
    experiment.store = ExperimentStore.create(path, {"experiment": config})
    experiment.store.set_meta("space", SPACE.to_config())
    server = OperatorServer(path, port=0).start()
    errors: list[BaseException] = []

    def run():
        try:
            experiment.run(iterations)
        except BaseException as exc:  # reported by the test
            errors.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return experiment, server, thread, errors, responses


@pytest.fixture
def toy(tmp_path):
    experiment, server, thread, errors, responses = _started(tmp_path)
    yield server.url, experiment, thread, errors, responses
    thread.join(timeout=30)
    server.close()
    experiment.close()


def _answers(experiment):
    with ExperimentStore.open(experiment.store.path) as store:
        return store.answers(), store.records()


@pytest.fixture
def page(browser):
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    problems: list[str] = []
    page.on("pageerror", lambda exc: problems.append(str(exc)))
    yield page
    page.close()
    assert not problems


def _in_view(page, selector):
    box = page.locator(selector).bounding_box()
    return box is not None and box["y"] >= 0 and box["y"] + box["height"] <= 800


def _timer_seconds(page) -> int:
    parts = [int(p) for p in page.locator("#timer-value").inner_text().split(":")]
    return sum(p * 60**k for k, p in enumerate(reversed(parts)))


def _wait_form(page, i):
    page.locator(f'form#questions[data-iteration="{i}"]').wait_for(state="visible", timeout=20_000)


# ---------------------------------------------------------------------- the page
def test_the_page_without_video_shows_gains_changes_metrics_timer_and_keeps_notes(toy, page):
    base, experiment, thread, errors, responses = toy
    page.goto(base)
    _wait_form(page, 0)
    assert page.locator("#robot").is_visible() and page.locator("#episodes").is_hidden()
    rows = page.locator("#robot-gains tbody tr")
    assert rows.count() == 3
    units = [rows.nth(k).locator("td.unit").inner_text() for k in range(3)]
    assert units == ["N·m/rad", "N·m·s/rad", "s"]
    assert page.locator("#robot-gains tr.changed").count() == 0  # nothing to compare with
    assert "first episode" in page.locator("#changed-summary").inner_text().lower()
    metrics = page.locator("#robot-metrics")
    assert metrics.is_visible() and "speed" in metrics.inner_text()
    assert "falls" in metrics.inner_text()
    # The timer counts from the robot's sent_at (30 s before the query), and it runs.
    first = _timer_seconds(page)
    assert SENT_AGO - 1 <= first <= SENT_AGO + 15
    shown = page.locator("#timer-value").inner_text()
    page.wait_for_function(
        "t => document.querySelector('#timer-value').textContent !== t", arg=shown, timeout=3_000
    )
    assert _timer_seconds(page) > first
    # Both buttons fit a 1280x800 screen without scrolling.
    assert page.locator("#unsafe").is_visible() and page.locator("#notes").is_visible()
    assert _in_view(page, "#submit") and _in_view(page, "#unsafe")
    assert page.evaluate("window.scrollY") == 0
    page.locator("#notes").fill("knee chatters at heel strike")
    assert page.locator("#notes-count").inner_text() == f"28 / {MAX_NOTES}"
    page.locator("#level-3").check()
    with page.expect_response(lambda r: r.url.endswith("/api/answer")) as sent:
        page.locator("#submit").click()
    assert sent.value.status == 200

    # Episode 2: the changed gains are marked, old -> new with the difference.
    _wait_form(page, 1)
    q = get_json(base + "api/state")["query"]
    old, new = np.asarray(q["previous"]), np.asarray(q["gains"])
    moved = [k for k in range(3) if abs(new[k] - old[k]) > 1e-12]
    assert moved  # a random tuner moves at least one gain (seeded)
    marked = [
        k for k in range(3) if "changed" in (rows.nth(k).get_attribute("class") or "").split()
    ]
    assert marked == moved
    for k in moved:
        cells = rows.nth(k).locator("td")
        assert float(cells.nth(0).inner_text()) == pytest.approx(old[k], rel=1e-3)
        assert float(cells.nth(1).inner_text()) == pytest.approx(new[k], rel=1e-3)
        diff = cells.nth(2).inner_text().replace("\u2212", "-").split()[-1]
        assert float(diff) == pytest.approx(new[k] - old[k], rel=1e-3)
    assert f"{len(moved)} of 3 gains changed" in page.locator("#changed-summary").inner_text()
    # The previous episode's metrics are beside this one's.
    assert metrics.locator("tbody tr").first.locator("td").nth(1).inner_text() != "–"
    # Answered with the keyboard only: radios with Space, notes typed, Tab to the button.
    page.locator("#pref-less").focus()
    page.keyboard.press("Space")
    page.locator("#level-2").focus()
    page.keyboard.press("Space")
    page.locator("#notes").focus()
    page.keyboard.type("slower")
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.id") == "submit"
    with page.expect_response(lambda r: r.url.endswith("/api/answer")) as sent:
        page.keyboard.press("Enter")
    assert sent.value.status == 200

    _wait_form(page, 2)
    assert page.locator("#notes").input_value() == ""  # a fresh form for each episode
    page.locator("#pref-none").check()
    page.locator("#level-1").check()
    page.locator("#submit").click()
    thread.join(timeout=30)
    assert not errors
    answers, records = _answers(experiment)
    assert [(a["preference"], a["level"], a["notes"], a["unsafe"]) for a in answers] == [
        (None, 3, "knee chatters at heel strike", False),
        ("less", 2, "slower", False),
        ("none", 1, "", False),
    ]
    assert [r["feedback"]["ordinal"]["level"] for r in records] == [3, 2, 1]
    if "notes" in Response.__dataclass_fields__:  # the operator hands the notes on
        assert [r.notes for r in responses] == [a["notes"] for a in answers]


def test_unsafe_stop_needs_a_second_click_and_commits_the_lowest_level(toy, page):
    base, experiment, thread, errors, responses = toy
    page.goto(base)
    _wait_form(page, 0)
    page.locator("#level-2").check()
    page.locator("#submit").click()
    _wait_form(page, 1)
    unsafe = page.locator("#unsafe")
    page.locator("#notes").fill("it kicked the stand")
    unsafe.click()  # armed only: nothing is sent yet
    assert "again" in unsafe.inner_text().lower()
    time.sleep(0.3)
    assert len(_answers(experiment)[0]) == 1
    # The confirmation lapses after 3 s: a click then arms it again.
    page.wait_for_function(
        "() => document.querySelector('#unsafe').textContent === 'Unsafe, stop'", timeout=5_000
    )
    unsafe.click()
    assert len(_answers(experiment)[0]) == 1
    start = time.monotonic()
    with page.expect_response(lambda r: r.url.endswith("/api/answer")) as sent:
        unsafe.click()  # the second click within 3 s: stop (no preference, no level chosen)
    assert sent.value.status == 200
    answers, _ = _answers(experiment)
    assert answers[1]["unsafe"] is True and answers[1]["notes"] == "it kicked the stand"
    assert answers[1]["level"] is None and answers[1]["preference"] is None
    # The experiment acts on it within a second: the operator has returned (next query
    # posted or the episode answered).
    deadline = start + 1.0
    while len(responses) < 2 and time.monotonic() < deadline + 0.5:
        time.sleep(0.02)
    assert len(responses) == 2 and time.monotonic() - start < 1.5
    page.locator("#busy-text", has_text="unsafe").wait_for(timeout=5_000)
    _wait_form(page, 2)
    page.locator("#pref-more").check()
    page.locator("#level-3").check()
    page.locator("#submit").click()
    thread.join(timeout=30)
    assert not errors
    answers, records = _answers(experiment)
    assert [a["unsafe"] for a in answers] == [False, True, False]
    # Told to the tuner as "very bad", with the previous episode preferred.
    assert records[1]["feedback"]["ordinal"]["level"] == 1
    assert records[1]["feedback"]["preference"]["outcome"] == PREFER_SECOND
    assert records[1]["feedback"]["preference"]["second"] == records[0]["gains"]
    assert responses[1].feedback.ordinal.level == 1
    if "unsafe" in Response.__dataclass_fields__:
        assert responses[1].unsafe is True and responses[1].notes == "it kicked the stand"
        assert responses[0].unsafe is False and responses[2].unsafe is False


def test_the_page_says_when_the_robot_failed_an_episode(tmp_path, page):
    experiment, server, thread, errors, responses = _started(tmp_path, fail_on={1})
    try:
        page.goto(server.url)
        _wait_form(page, 0)
        assert page.locator("#robot-alert").is_hidden()
        page.locator("#level-2").check()
        page.locator("#submit").click()
        _wait_form(page, 2)  # episode 2 failed: it was never asked
        alert = page.locator("#robot-alert")
        assert alert.is_visible()
        assert "Episode 2 was not run" in alert.inner_text()
        assert "motor driver fault" in alert.inner_text()
        page.locator("#pref-none").check()
        page.locator("#level-3").check()
        page.locator("#submit").click()
        thread.join(timeout=30)
        assert not errors
    finally:
        thread.join(timeout=30)
        server.close()
        experiment.close()
    answers, records = _answers(experiment)
    assert [a["iteration"] for a in answers] == [0, 2]
    assert records[1]["failure"]["kind"] == "failed"


# ---------------------------------------------------------------------- the server
def test_bad_answers_are_refused_with_clear_json_and_change_nothing(toy):
    base, experiment, thread, errors, responses = toy
    q = wait_for_query(base, 0)["query"]
    url = base + "api/answer"
    ok = {"query_id": q["query_id"], "iteration": 0, "level": 2}
    bad = {
        "notes must be at most": {**ok, "notes": "x" * (MAX_NOTES + 1)},
        "notes must be a string": {**ok, "notes": 5},
        "unsafe must be true or false": {**ok, "unsafe": "yes"},
        "unsafe must be true or false ": {**ok, "unsafe": 1},
        "takes no level": {"query_id": q["query_id"], "iteration": 0, "unsafe": True, "level": 1},
        "takes no preference": {**ok, "level": None, "unsafe": True, "preference": "less"},
        "has no 'level'": {"query_id": q["query_id"], "iteration": 0, "unsafe": False},
        "Unknown answer fields: comment": {**ok, "comment": "hi"},
    }
    for expected, body in bad.items():
        status, reply = post(url, body)
        assert status == 400, (body, reply)
        assert set(reply) == {"error"} and expected.strip() in reply["error"], reply
    assert _answers(experiment)[0] == []  # nothing was committed
    assert get_json(base + "api/state")["query"]["state"] == "waiting"
    # The longest notes fit, however they are encoded (here every character escaped).
    longest = "\U0001f9b5" * MAX_NOTES
    body = json.dumps({**ok, "notes": longest, "unsafe": False}).encode()
    assert len(body) > 16_384
    status, reply = post(url, body)
    assert status == 200, reply
    assert _answers(experiment)[0][0]["notes"] == longest
    q = wait_for_query(base, 1)["query"]
    unsafe = {"query_id": q["query_id"], "iteration": 1, "unsafe": True}  # notes optional
    assert post(url, unsafe)[0] == 200
    assert post(url, unsafe)[0] == 409  # repeated
    q = wait_for_query(base, 2)["query"]
    last = {"query_id": q["query_id"], "iteration": 2, "level": 3, "preference": "more"}
    assert post(url, last)[0] == 200
    thread.join(timeout=30)
    assert not errors
    answers, _ = _answers(experiment)
    assert [(a["unsafe"], a["level"], a["notes"]) for a in answers] == [
        (False, 2, longest),
        (True, None, ""),
        (False, 3, ""),
    ]


# ---------------------------------------------------------------------- the operator
def test_an_unsafe_answer_is_the_lowest_level_with_the_previous_preferred():
    gains, previous = np.array([1.0, 2.0]), np.array([1.5, 2.0])
    answer = {"gains": [1.0, 2.0], "unsafe": True, "notes": "smoke", "n_levels": 5}
    feedback = feedback_from_answer(answer, gains, previous)
    assert feedback.ordinal.level == 1 and feedback.ordinal.n_levels == 5
    assert feedback.preference.outcome == PREFER_SECOND
    assert feedback.preference.second == (1.5, 2.0)
    first = feedback_from_answer(answer, gains, None)  # the first episode: no preference
    assert first.preference is None and first.ordinal.level == 1
    response = response_from_answer(answer, gains, previous)
    assert response.feedback == feedback
    if "unsafe" in Response.__dataclass_fields__:
        assert response.unsafe is True and response.notes == "smoke"
        plain = {"gains": [1.0, 2.0], "level": 3, "preference": "more", "n_levels": 3}
        calm = response_from_answer(plain, gains, previous)  # answers from before notes
        assert calm.unsafe is False and calm.notes == ""
    with pytest.raises(InvalidConfiguration, match="at most 1 second"):
        WebOperator(poll_interval=2.0)


# ---------------------------------------------------------------------- the fake robot
def _external(tmp_path, iterations, seed=3, max_change=True):
    """`gains-gym tune --robot external` against tests/gains_gym/fake_robot.py, answered on
    the page; the robot logs every JSON object it receives."""
    from robot_helpers import SPACE, command, space_file

    text = SPACE if max_change else SPACE.replace("max_change = 15.0\n", "")
    assert max_change or "max_change" not in text
    args = [
        *("tune", "--robot", "external", "--space", str(space_file(tmp_path, text))),
        *("--problem-option", "send=command", "--problem-option", f"command={command()}"),
        *("--operator", "web", "--tuner", "ordinal", "--iterations", str(iterations)),
        *("--seed", str(seed), "--port", "0", "--linger", "0", "--out", str(tmp_path / "run")),
    ]
    return ServingProcess(args)


def _click_answer(page, i, preference, level, notes=""):
    _wait_form(page, i)
    assert page.locator("#robot").is_visible()
    if preference is not None:
        page.locator(f"#pref-{preference}").click()
    page.locator(f"#level-{level}").click()
    if notes:
        page.locator("#notes").fill(notes)
    with page.expect_response(lambda r: r.url.endswith("/api/answer")) as sent:
        page.locator("#submit").click()
    assert sent.value.status == 200, sent.value.text()


TWENTY = [
    (None if i == 0 else ("more", "less", "none")[i % 3], 1 + (i * 2) % 3, f"run {i}" * (i % 2))
    for i in range(20)
]


def _episodes(log) -> dict[int, list[float]]:
    """The episode gains the fake robot received, by iteration (the last one sent)."""
    from robot_helpers import log_lines

    return {
        m["iteration"]: [m["gains"]["kp"], m["gains"]["kd"]]
        for m in log_lines(log)
        if m["purpose"] == "episode"
    }


def _answer_on_the_page(page, served, answers, first: int = 0) -> None:
    page.goto(served.url)
    for i, (preference, level, notes) in enumerate(answers[first:], start=first):
        if i == 0:
            _wait_form(page, 0)
            units = page.locator("#robot-gains td.unit").all_inner_texts()
            assert units == ["1/s^2", "1/s"]
            assert "rms" in page.locator("#robot-metrics").inner_text()
            assert _in_view(page, "#submit") and _in_view(page, "#unsafe")
        _click_answer(page, i, preference, level, notes)


def test_twenty_episodes_of_the_fake_robot_answered_by_clicking_then_killed_and_resumed(
    tmp_path, page, monkeypatch
):
    """20 episodes answered by clicking; the store holds exactly those answers. Then the
    same experiment again, SIGKILLed after 8 answers and resumed: the robot receives the
    same gains, and the store holds the same 20 answers."""
    log = tmp_path / "robot.log"
    monkeypatch.setenv("FAKE_ROBOT_LOG", str(log))
    served = _external(tmp_path, 20)
    try:
        _answer_on_the_page(page, served, TWENTY)
        page.locator("#notice", has_text="finished").wait_for(timeout=20_000)
    except BaseException:
        served.kill()
        raise
    assert served.wait(timeout=60) == 0, "".join(served.lines)
    with ExperimentStore.open(tmp_path / "run" / "experiment.sqlite") as store:
        answers, records = store.answers(), store.records()
    assert [(a["preference"], a["level"], a["notes"]) for a in answers] == TWENTY
    assert not any(a["unsafe"] for a in answers)
    assert [r["feedback"]["ordinal"]["level"] for r in records] == [t[1] for t in TWENTY]
    assert [r.get("notes", "") for r in records] == [t[2] for t in TWENTY]
    sent = _episodes(log)
    assert [sent[i] for i in range(20)] == [r["gains"] for r in records]
    # the same experiment, killed after 8 answers and resumed
    killed = tmp_path / "killed"
    killed.mkdir()
    log2 = killed / "robot.log"
    monkeypatch.setenv("FAKE_ROBOT_LOG", str(log2))
    served = _external(killed, 20)
    try:
        _answer_on_the_page(page, served, TWENTY[:8])
        wait_for_query(served.url, 8)  # the 9th episode ran and waits for its answer
    finally:
        served.kill()  # SIGKILL
    served = ServingProcess(["resume", str(killed / "run"), "--port", "0", "--linger", "0"])
    try:
        _answer_on_the_page(page, served, TWENTY, first=8)
        page.locator("#notice", has_text="finished").wait_for(timeout=20_000)
    except BaseException:
        served.kill()
        raise
    assert served.wait(timeout=60) == 0, "".join(served.lines)
    with ExperimentStore.open(killed / "run" / "experiment.sqlite") as store:
        resumed = store.answers()
    assert [(a["preference"], a["level"], a["notes"]) for a in resumed] == TWENTY
    assert _episodes(log2) == sent  # the robot received the same next gains


@pytest.mark.parametrize("max_change", [False, True], ids=["no-max-change", "max-change"])
def test_unsafe_stop_on_the_page_sends_the_safe_gains_within_a_second(
    tmp_path, page, monkeypatch, max_change
):
    from robot_helpers import log_lines

    log = tmp_path / "robot.log"
    monkeypatch.setenv("FAKE_ROBOT_LOG", str(log))
    served = _external(tmp_path, 6, max_change=max_change)
    try:
        page.goto(served.url)
        _click_answer(page, 0, None, 2)
        _wait_form(page, 1)
        banned = get_json(served.url + "api/state")["query"]["gains"]
        sent_before = len(log_lines(log))
        page.locator("#notes").fill("hit the stop")
        page.locator("#unsafe").click()
        start = time.monotonic()
        page.locator("#unsafe").click()  # the confirming click
        while time.monotonic() - start < 5:
            received = log_lines(log)[sent_before:]
            if any(m["purpose"] == "safe" for m in received):
                break
            time.sleep(0.01)
        took = time.monotonic() - start
        print(f"safe gains received {took:.3f} s after the confirming click")
        assert [m["purpose"] for m in received][:1] == ["safe"], "".join(served.lines)
        assert received[0]["gains"] == {"kp": 20.0, "kd": 5.0}  # the space file's start
        assert took < 1.0, f"the safe gains reached the robot after {took:.2f} s"
        for i in range(2, 6):
            _click_answer(page, i, "more", 3)
            q = get_json(served.url + "api/state")["query"]
            if q.get("gains") is not None:
                assert q["gains"] != banned
        page.locator("#notice", has_text="finished").wait_for(timeout=20_000)
    except BaseException:
        served.kill()
        raise
    assert served.wait(timeout=60) == 0, "".join(served.lines)
    with ExperimentStore.open(tmp_path / "run" / "experiment.sqlite") as store:
        answers, records = store.answers(), store.records()
    assert [a["unsafe"] for a in answers] == [False, True, False, False, False, False]
    assert records[1]["unsafe"] is True and records[1]["notes"] == "hit the stop"
    assert records[1]["feedback"]["ordinal"]["level"] == 1
    assert records[1]["feedback"]["preference"]["outcome"] == PREFER_SECOND
    # Never asked again: no later episode runs the banned gains.
    assert all(r["gains"] != banned for r in records[2:])
    episodes = [m for m in log_lines(log) if m["purpose"] == "episode"]
    assert [[m["gains"]["kp"], m["gains"]["kd"]] for m in episodes[2:]].count(banned) == 0


def test_the_page_shows_the_posterior_after_the_latest_answer_also_the_last(tmp_path):
    path = tmp_path / "exp.sqlite"
    operator = WebOperator(poll_interval=0.05, timeout=60)
    experiment = Experiment(make_tuner("preference", SPACE, seed=0), operator, ToyRobot(()))
    config = {"problem": "toy-robot", "tuner": "preference", "operator": "web"}
    experiment.store = ExperimentStore.create(path, {"experiment": {**config, "iterations": 3}})
    experiment.store.set_meta("space", SPACE.to_config())
    server = OperatorServer(path, port=0).start()
    thread = threading.Thread(target=experiment.run, args=(3,), daemon=True)
    thread.start()
    try:
        for i in range(3):
            q = wait_for_query(server.url, i)["query"]
            body = {"query_id": q["query_id"], "iteration": i, "level": 2}
            if i:
                body["preference"] = "more"
            assert post(server.url + "api/answer", body)[0] == 200
        thread.join(timeout=30)
        state = get_json(server.url + "api/state")
        assert state["query"] is None or state["query"]["state"] != "waiting"
        assert state["posterior"]["answers"] == 3  # learned from the last answer too
    finally:
        server.close()
        experiment.close()
