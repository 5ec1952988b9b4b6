"""k-way questions on the operator's page: the web operator posts "which of these k episodes
is best?" (tuner option ``question_size``), the server checks the pick against the episodes
shown, the page shows every episode and its metrics, and a committed pick survives a crash
of the tuning process."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from test_web_support import ServingProcess, get_json, post, store_path, wait_for_query

from gains_core.errors import InvalidFeedback
from gains_gym.experiment import Experiment, ExperimentConfig
from gains_gym.operators.base import Shown
from gains_gym.operators.web import UNSAFE_CHOICE, WebOperator, feedback_from_answer
from gains_gym.store import ExperimentStore
from gains_gym.web.server import OperatorServer


def _config(iterations: int, question_size: int | None = 3, seed: int = 1) -> ExperimentConfig:
    return ExperimentConfig(
        problem="check-6",
        tuner="ordinal",
        operator="web",
        iterations=iterations,
        seed=seed,
        tuner_options={} if question_size is None else {"question_size": question_size},
        operator_options={"poll_interval": 0.02, "timeout": 60},
    )


class _Running:
    """A stored web experiment run in a thread, its page served on a free port."""

    def __init__(self, path, config: ExperimentConfig):
        self.path = path
        self.experiment = Experiment.create(config, path)
        assert isinstance(self.experiment.operator, WebOperator)
        self.server = OperatorServer(path, port=0).start()
        self.url = self.server.url
        self.errors: list[BaseException] = []
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            self.experiment.run()
        except BaseException as exc:  # reported by the test
            self.errors.append(exc)

    def answer(self, body: dict) -> tuple[int, dict]:
        return post(self.url + "api/answer", body)

    def close(self) -> None:
        self.thread.join(timeout=30)
        self.server.close()
        self.experiment.close()


@pytest.fixture
def running(tmp_path):
    made: list[_Running] = []

    def start(config: ExperimentConfig) -> _Running:
        made.append(_Running(tmp_path / f"exp{len(made)}.sqlite", config))
        return made[-1]

    yield start
    for r in made:
        r.close()


def _stored(path):
    with ExperimentStore.open(path) as store:
        return store.answers(), store.records()


# ---------------------------------------------------------------------- the server's checks
def test_a_choice_is_checked_against_the_episodes_shown_and_committed_once(running):
    run = running(_config(4))
    q0 = wait_for_query(run.url, 0)["query"]
    # The first episode: only the label (nothing shown with it); a choice is refused.
    assert q0["asks_choice"] is False and q0["shown"] is None and q0["asks_preference"] is False
    assert q0["question_size"] == 3 and q0["question_rounds"] is False
    ok0 = {"query_id": q0["query_id"], "iteration": 0, "level": 2}
    for choice in (0, None):
        status, reply = run.answer({**ok0, "choice": choice})
        assert status == 400 and "send preference, not choice" in reply["error"]
    assert _stored(run.path)[0] == []
    assert run.answer(ok0)[0] == 200

    # The second episode: shown with the first (k = 2 so far: the rule shows up to k - 1).
    q1 = wait_for_query(run.url, 1)["query"]
    assert q1["asks_choice"] is True and q1["asks_preference"] is False
    assert q1["previous"] is None
    [s0] = q1["shown"]
    assert s0["gains"] == q0["gains"] and s0["iteration"] == 0
    assert s0["metrics"] == q0["metrics"] and s0["metrics"]["distance"] >= 0
    ok1 = {"query_id": q1["query_id"], "iteration": 1, "level": 1}
    bad = {
        "no choice": ok1,
        "a preference": {**ok1, "preference": "more"},
        "a preference beside the choice": {**ok1, "choice": 0, "preference": "more"},
        "past the last": {**ok1, "choice": 2},
        "negative": {**ok1, "choice": -1},
        "a boolean": {**ok1, "choice": True},
        "a string": {**ok1, "choice": "1"},
        "a float": {**ok1, "choice": 1.0},
        "unsafe with a choice": {
            "query_id": q1["query_id"],
            "iteration": 1,
            "unsafe": True,
            "choice": 1,
        },  # fmt: skip
    }
    for why, body in bad.items():
        status, reply = run.answer(body)
        assert status == 400, (why, reply)
        assert reply["error"], why
    assert "0..1" in run.answer({**ok1, "choice": 2})[1]["error"]
    assert run.answer({**ok1, "choice": 1, "iteration": 0})[0] == 409  # another episode
    answers, records = _stored(run.path)
    assert len(answers) == 1 and len(records) == 1  # nothing of the bad answers is kept

    status, reply = run.answer({**ok1, "choice": 1})
    assert status == 200 and reply["accepted"] is True
    answers, _ = _stored(run.path)  # committed before the page was told
    assert answers[1]["choice"] == 1 and answers[1]["options"] == [q1["gains"], q0["gains"]]
    assert "preference" not in answers[1]
    assert run.answer({**ok1, "choice": 0})[0] == 409  # repeated, with a change

    # The third: 3-way, the latest episode first.
    q2 = wait_for_query(run.url, 2)["query"]
    assert [(s["iteration"], s["gains"]) for s in q2["shown"]] == [
        (1, q1["gains"]),
        (0, q0["gains"]),
    ]
    ok2 = {"query_id": q2["query_id"], "iteration": 2, "level": 3}
    status, reply = run.answer({**ok2, "choice": 3})
    assert status == 400 and "0..2" in reply["error"]
    assert len(_stored(run.path)[0]) == 2
    assert run.answer({**ok2, "choice": None, "notes": "all alike"})[0] == 200  # no preference

    # "Unsafe, stop" on a choice: the lowest level, the first episode shown picked.
    q3 = wait_for_query(run.url, 3)["query"]
    assert len(q3["shown"]) == 2
    assert run.answer({"query_id": q3["query_id"], "iteration": 3, "unsafe": True})[0] == 200
    run.thread.join(timeout=30)
    assert not run.errors
    answers, records = _stored(run.path)
    assert [(a["choice"], a["level"], a["unsafe"]) for a in answers[1:]] == [
        (1, 1, False),
        (None, 3, False),
        (None, None, True),
    ]
    choices = [r["feedback"].get("choice") for r in records]
    assert choices[0] is None and all(r["feedback"].get("preference") is None for r in records)
    queries = [q1, q2, q3]
    for record, q, chosen in zip(records[1:], queries, (1, None, UNSAFE_CHOICE), strict=True):
        c = record["feedback"]["choice"]
        assert c["options"] == [q["gains"], *(s["gains"] for s in q["shown"])]
        assert c["chosen"] == chosen
    assert [r["feedback"]["ordinal"]["level"] for r in records] == [2, 1, 3, 1]
    assert records[3]["unsafe"] is True and records[2]["notes"] == "all alike"
    # The tuner was told each choice, in order.
    told = run.experiment.tuner.feedback
    assert [None if f.choice is None else f.choice.chosen for f in told] == [None, 1, None, 1]
    assert told[2].choice.options[0] == tuple(q2["gains"])
    history = get_json(run.url + "api/state")["history"]
    assert [h["choice"] for h in history] == [
        None,
        {"chosen": 1, "size": 2},
        {"chosen": None, "size": 3},
        {"chosen": 1, "size": 3},
    ]


def test_a_pairwise_query_refuses_a_choice_and_stays_as_it_was(running):
    run = running(_config(2, question_size=None))
    q0 = wait_for_query(run.url, 0)["query"]
    assert "asks_choice" not in q0 and "shown" not in q0  # the paper's protocol: unchanged
    assert run.answer({"query_id": q0["query_id"], "iteration": 0, "level": 2})[0] == 200
    q1 = wait_for_query(run.url, 1)["query"]
    assert q1["asks_preference"] is True and q1["previous"] == q0["gains"]
    assert "asks_choice" not in q1 and "shown" not in q1
    ok = {"query_id": q1["query_id"], "iteration": 1, "level": 2, "preference": "more"}
    for body in (
        {**ok, "choice": 0},
        {**ok, "choice": None},
        {**ok, "preference": None, "choice": 1},
    ):
        status, reply = run.answer(body)
        assert status == 400 and "not choice" in reply["error"], body
    assert len(_stored(run.path)[0]) == 1
    assert run.answer(ok)[0] == 200
    run.thread.join(timeout=30)
    assert not run.errors
    _, records = _stored(run.path)
    assert records[1]["feedback"]["preference"]["outcome"] == 1
    assert "choice" not in records[1]["feedback"]


def test_a_stored_answer_must_fit_the_question_asked():
    """On resume a committed answer is used only for the question it answered."""
    a, b, c = np.zeros(2), np.ones(2), np.full(2, 2.0)
    choice = {"gains": [0.0, 0.0], "options": [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]],
              "choice": 2, "level": 3, "n_levels": 3, "notes": "", "unsafe": False}  # fmt: skip
    shown = [Shown(b, {"distance": 1.0}, 4), Shown(c, None, 3)]
    fb = feedback_from_answer(choice, a, None, shown)
    assert fb.preference is None and fb.ordinal.level == 3
    assert fb.choice.options == ((0.0, 0.0), (1.0, 1.0), (2.0, 2.0)) and fb.choice.chosen == 2
    unsafe = {**choice, "choice": None, "level": None, "unsafe": True}
    fb = feedback_from_answer(unsafe, a, None, shown)
    assert fb.choice.chosen == UNSAFE_CHOICE == 1 and fb.ordinal.level == 1
    with pytest.raises(InvalidFeedback, match="is shown with"):
        feedback_from_answer(choice, a, None, [shown[1], shown[0]])  # other order
    with pytest.raises(InvalidFeedback, match="is shown with"):
        feedback_from_answer(choice, a, None, shown[:1])  # other k
    with pytest.raises(InvalidFeedback, match="pairwise"):
        feedback_from_answer(choice, a, b)  # a choice where a pair is asked
    pairwise = {"gains": [0.0, 0.0], "preference": "more", "level": 2, "n_levels": 3}
    with pytest.raises(InvalidFeedback, match="another question_size"):
        feedback_from_answer(pairwise, a, None, shown)
    with pytest.raises(InvalidFeedback, match="chosen"):
        feedback_from_answer({**choice, "choice": 3}, a, None, shown)  # a damaged position


# ---------------------------------------------------------------------- resume
def test_a_committed_choice_is_used_on_resume(tmp_path):
    """The tuning process dies while the page asks a 3-way question; the person's pick,
    committed through another server meanwhile, is what the resumed experiment tells the
    tuner, without asking again."""
    out = tmp_path / "run"
    args = (
        "tune --robot check-6 --tuner ordinal --tuner-option question_size=3 --operator web "
        "--iterations 4 --seed 4"
    )
    tuning = ServingProcess([*args.split(), "--port", "0", "--linger", "0", "--out", str(out)])
    try:
        for i in range(2):
            q = wait_for_query(tuning.url, i)["query"]
            answer = {"query_id": q["query_id"], "iteration": i, "level": 2}
            if i:
                answer["choice"] = 0
            assert post(tuning.url + "api/answer", answer)[0] == 200
        q2 = wait_for_query(tuning.url, 2)["query"]
        assert q2["asks_choice"] and [s["iteration"] for s in q2["shown"]] == [1, 0]
    finally:
        tuning.kill()  # SIGKILL while it waits: it is never told the answer below
    with OperatorServer(store_path(out), port=0).start() as other:
        pick = {"query_id": q2["query_id"], "iteration": 2, "choice": 2, "level": 3}
        assert post(other.url + "api/answer", {**pick, "choice": 5})[0] == 400
        assert post(other.url + "api/answer", pick)[0] == 200
    answers, records = _stored(store_path(out))
    assert len(records) == 2 and answers[2]["choice"] == 2  # committed, not yet told
    options = [q2["gains"], *(s["gains"] for s in q2["shown"])]
    assert answers[2]["options"] == options

    resumed = ServingProcess(["serve", str(out), "--port", "0", "--linger", "0"])
    try:
        q3 = wait_for_query(resumed.url, 3)["query"]  # not asked again for iteration 2
        assert [s["iteration"] for s in q3["shown"]] == [2, 1]
        state = get_json(resumed.url + "api/state")
        assert state["completed"] == 3 and state["history"][2]["choice"] == {
            "chosen": 2,
            "size": 3,
        }
        answer = {"query_id": q3["query_id"], "iteration": 3, "choice": 1, "level": 1}
        assert post(resumed.url + "api/answer", answer)[0] == 200
        assert resumed.wait(timeout=60) == 0, "".join(resumed.lines)
    finally:
        resumed.kill()
    answers, records = _stored(store_path(out))
    assert [a.get("choice") for a in answers] == [None, 0, 2, 1]
    assert records[2]["feedback"]["choice"] == {"options": options, "chosen": 2}
    assert records[2]["feedback"]["ordinal"]["level"] == 3
    assert records[2]["best"] is not None  # the tuner learned from it
    assert records[3]["feedback"]["choice"]["options"][1:] == [
        records[2]["gains"],
        q2["shown"][0]["gains"],
    ]


# ---------------------------------------------------------------------- in a real browser
def test_the_page_shows_the_episodes_of_a_three_way_question(running, browser):
    run = running(_config(4, seed=2))
    page = browser.new_page()
    problems: list[str] = []
    page.on("pageerror", lambda exc: problems.append(str(exc)))
    picks = {1: "none", 2: 2, 3: 1}  # i: the position clicked ("none": no preference)
    queries = []
    try:
        page.goto(run.url)
        for i in range(4):
            page.locator(f'form#questions[data-iteration="{i}"]').wait_for(
                state="visible", timeout=30_000
            )
            q = get_json(run.url + "api/state")["query"]
            queries.append(q)
            assert page.locator("#robot").is_visible()  # check-6: no video
            assert page.locator("#q-preference").is_hidden()
            if i == 0:
                assert page.locator("#q-choice").is_hidden()
                assert page.locator("#first-note").is_visible()
                page.locator("#level-3").check()
            else:
                k = 1 + len(q["shown"])
                assert k == min(i + 1, 3)
                names = [f"episode {i + 1} (this one)"]
                names += [f"episode {s['iteration'] + 1}" for s in q["shown"]]
                assert names[1:] == [f"episode {j + 1}" for j in range(i - 1, i - k, -1)]
                legend = page.locator("#q-choice legend").inner_text()
                assert legend == f"Which of these {k} episodes is best?"
                labels = [t.strip() for t in page.locator("#choices label").all_inner_texts()]
                assert labels == [n[0].upper() + n[1:] for n in names] + ["No preference"]
                assert page.locator("#first-note").is_hidden()
                # Every episode in the tables, named, with its own metrics and gains.
                heads = page.locator("#robot-metrics thead th").all_inner_texts()
                assert heads == ["metric", *names]
                row = page.locator('#robot-metrics tbody tr[data-metric="distance"]')
                shown = [
                    float(row.locator(f'td[data-episode="{j}"]').inner_text()) for j in range(k)
                ]
                metrics = [q["metrics"], *(s["metrics"] for s in q["shown"])]
                assert np.allclose(shown, [m["distance"] for m in metrics], rtol=1e-3)
                assert len(set(shown)) == k  # distinct episodes, not one repeated
                gains = page.locator("#robot-gains thead th").all_inner_texts()
                assert gains == ["gain", *names, "unit"]
                first = page.locator("#robot-gains tbody tr").first
                values = [
                    float(first.locator(f'td[data-episode="{j}"]').inner_text()) for j in range(k)
                ]
                options = [q["gains"], *(s["gains"] for s in q["shown"])]
                assert np.allclose(values, [o[0] for o in options], rtol=1e-3)
                summary = page.locator("#changed-summary").inner_text()
                assert summary.startswith(f"Which is best: {', '.join(names[:-1])} or {names[-1]}?")
                page.locator("#level-2").check()
                assert page.locator("#submit").is_disabled()  # the choice is not answered yet
                page.locator(f"#choice-{picks[i]}").check()
            assert page.locator("#submit").is_enabled()
            with page.expect_response(lambda r: r.url.endswith("/api/answer")) as sent:
                page.locator("#submit").click()
            assert sent.value.status == 200 and sent.value.json()["accepted"] is True
        page.locator("#notice", has_text="finished").wait_for(timeout=30_000)
    finally:
        page.close()
    run.thread.join(timeout=30)
    assert not run.errors and not problems, (run.errors, problems)
    answers, records = _stored(run.path)
    assert [a.get("choice") for a in answers] == [None, None, 2, 1]
    assert [a["level"] for a in answers] == [3, 2, 2, 2]
    told = run.experiment.tuner.feedback
    for i in (1, 2, 3):
        q = queries[i]
        options = [q["gains"], *(s["gains"] for s in q["shown"])]
        chosen = None if picks[i] == "none" else picks[i]
        assert records[i]["feedback"]["choice"] == {"options": options, "chosen": chosen}
        assert told[i].choice.options == tuple(tuple(o) for o in options)  # current first
        assert told[i].choice.chosen == chosen
    assert len(records[2]["feedback"]["choice"]["options"]) == 3
    assert records[2]["feedback"]["choice"]["options"][2] == records[0]["gains"]  # episode 1
