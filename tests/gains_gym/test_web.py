"""The operator's page end to end: the server's answers API, a full experiment answered in
headless Chromium (Playwright), and resume of a human experiment with nothing lost."""

import threading
from urllib.parse import urlsplit

import numpy as np
import pytest
from test_web_support import (
    ServingProcess,
    get_json,
    post,
    store_path,
    wait_for_query,
)

from gains_core.feedback import NO_PREFERENCE, PREFER_FIRST, PREFER_SECOND
from gains_gym.experiment import Experiment, ExperimentConfig
from gains_gym.operators.web import WebOperator
from gains_gym.store import ExperimentStore
from gains_gym.web.server import OperatorServer

OUTCOME = {"more": PREFER_FIRST, "less": PREFER_SECOND, "none": NO_PREFERENCE}


def _web_config(iterations: int, seed: int = 1) -> ExperimentConfig:
    return ExperimentConfig(
        problem="check-6",
        tuner="random",
        operator="web",
        iterations=iterations,
        seed=seed,
        operator_options={"poll_interval": 0.02, "timeout": 60},
    )


@pytest.fixture
def running_web_experiment(tmp_path):
    """A 3-iteration web experiment run in a thread, and its page served on a free port."""
    path = tmp_path / "exp.sqlite"
    experiment = Experiment.create(_web_config(3), path)
    assert isinstance(experiment.operator, WebOperator)
    server = OperatorServer(path, port=0).start()
    errors: list[BaseException] = []

    def run():
        try:
            experiment.run()
        except BaseException as exc:  # reported by the test
            errors.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    yield server.url, path, thread, errors
    thread.join(timeout=30)
    server.close()
    experiment.close()


def _store_contents(path):
    with ExperimentStore.open(path) as store:
        return store.answers(), store.records()


def test_answers_are_validated_and_committed_once(running_web_experiment):
    base, path, thread, errors = running_web_experiment
    state = wait_for_query(base, 0)
    q0 = state["query"]
    assert q0["asks_preference"] is False and q0["level_names"] == [
        "very bad",
        "neutral",
        "very good",
    ]
    assert q0["video"] is None and q0["metrics"]["distance"] >= 0  # check-6: metrics, no video
    url = base + "api/answer"
    bad = [
        b"{not json",
        b"\xff\xfe",
        "[1, 2]",
        {"query_id": q0["query_id"], "iteration": 0},  # no level
        {"query_id": q0["query_id"], "iteration": 0, "level": 4},
        {"query_id": q0["query_id"], "iteration": 0, "level": 0},
        {"query_id": q0["query_id"], "iteration": 0, "level": True},
        {"query_id": q0["query_id"], "iteration": 0, "level": 2, "preference": "more"},
        {"query_id": q0["query_id"], "iteration": 0, "level": 2, "extra": 1},
    ]
    for body in bad:
        status, reply = post(url, body)
        assert status == 400, (body, reply)
        assert reply["error"]
    stale = {"query_id": "0-000000000000", "iteration": 0, "level": 2}
    assert post(url, stale)[0] == 409
    assert post(url, {**stale, "query_id": q0["query_id"], "iteration": 1})[0] == 409
    assert _store_contents(path)[0] == []  # nothing was committed by bad answers

    first = {"query_id": q0["query_id"], "iteration": 0, "level": 3}
    status, reply = post(url, first)
    assert status == 200 and reply == {"accepted": True, "iteration": 0, "query_id": q0["query_id"]}
    # Committed before the page was told: the store already has it.
    answers, _ = _store_contents(path)
    assert [(a["iteration"], a["level"], a["preference"]) for a in answers] == [(0, 3, None)]
    status, reply = post(url, first)  # repeated
    assert status == 409 and "stale" in reply["error"].lower()

    q1 = wait_for_query(base, 1)["query"]
    assert q1["asks_preference"] is True and q1["previous"] == q0["gains"]
    url_bad = {"query_id": q1["query_id"], "iteration": 1, "level": 2}  # preference missing
    assert post(url, url_bad)[0] == 400
    assert post(url, {**url_bad, "preference": "better"})[0] == 400
    assert post(url, {**url_bad, "preference": "less"})[0] == 200
    assert post(url, {**url_bad, "preference": "more"})[0] == 409  # repeated with a change
    assert post(url, first)[0] == 409  # an old answer again

    q2 = wait_for_query(base, 2)["query"]
    assert (
        post(url, {"query_id": q2["query_id"], "iteration": 2, "level": 1, "preference": "none"})[0]
        == 200
    )
    thread.join(timeout=30)
    assert not errors
    answers, records = _store_contents(path)
    assert [(a["level"], a["preference"]) for a in answers] == [(3, None), (2, "less"), (1, "none")]
    assert [r["feedback"]["ordinal"]["level"] for r in records] == [3, 2, 1]
    assert records[0]["feedback"].get("preference") is None
    assert [r["feedback"]["preference"]["outcome"] for r in records[1:]] == [-1, 0]
    assert records[1]["feedback"]["preference"]["second"] == records[0]["gains"]
    assert all(np.isnan(r["utility"]) for r in records)  # a person's utility is unknown
    final = get_json(base + "api/state")
    assert final["finished"] is True and final["completed"] == 3


def test_unknown_routes_and_artifacts_are_refused(running_web_experiment):
    base, path, thread, errors = running_web_experiment
    import urllib.error
    import urllib.request

    for route in ("nothing", "artifacts/0/video", "artifacts/0/..%2F..%2Fetc%2Fpasswd", "../etc"):
        with pytest.raises(urllib.error.HTTPError) as info:
            urllib.request.urlopen(base + route, timeout=5)
        assert info.value.code == 404
    assert post(base + "api/other", {})[0] == 404
    assert post(base + "api/answer", b"x" * 100_000)[0] == 413
    # finish the experiment so the fixture's thread ends
    for i in range(3):
        q = wait_for_query(base, i)["query"]
        post(
            base + "api/answer",
            {
                "query_id": q["query_id"],
                "iteration": i,
                "level": 2,
                "preference": None if i == 0 else "none",
            },
        )


def test_web_operator_needs_a_store():
    from gains_core.errors import InvalidConfiguration
    from gains_gym.problems import make_problem
    from tuners import make_tuner

    problem = make_problem("check-6")
    experiment = Experiment(make_tuner("random", problem.space, seed=0), WebOperator(), problem)
    with pytest.raises(InvalidConfiguration, match="stored experiment"):
        experiment.step()


# ---------------------------------------------------------------------- in a real browser
ANSWERS = [(None, 3), ("more", 1), ("less", 2), ("none", 3), ("more", 2)]


def test_a_person_answers_a_five_episode_experiment_through_the_page(tmp_path, browser):
    out = tmp_path / "run"
    args = "tune --robot check-6 --tuner ordinal --operator web --iterations 5 --seed 2"
    served = ServingProcess([*args.split(), "--port", "0", "--linger", "3", "--out", str(out)])
    page = browser.new_page()
    problems: list[str] = []
    page.on("pageerror", lambda exc: problems.append(str(exc)))
    try:
        page.goto(served.url)
        previous_query = None
        for i, (preference, level) in enumerate(ANSWERS):
            form = page.locator(f'form#questions[data-iteration="{i}"]')
            form.wait_for(state="visible", timeout=30_000)
            query = get_json(served.url + "api/state")["query"]
            assert query["iteration"] == i and query["state"] == "waiting"
            # No video (check-6 renders nothing): the page without video shows the gains,
            # what changed, and the metrics of this and the previous episode.
            assert page.locator("#robot").is_visible() and page.locator("#episodes").is_hidden()
            metrics = page.locator("#robot-metrics")
            assert "distance" in metrics.inner_text()
            assert page.locator("#robot-gains tbody tr").count() == 6
            if i == 0:
                assert page.locator("#q-preference").is_hidden()
                assert "first episode" in page.locator("#changed-summary").inner_text().lower()
            else:
                assert page.locator("#q-preference").is_visible()
                last = metrics.locator("tbody tr").first.locator("td").nth(1).inner_text()
                assert last != "–"  # the previous episode's distance
            assert page.locator("#submit").is_disabled()
            if preference is not None:
                page.locator(f"#pref-{preference}").check()
            page.locator(f"#level-{level}").check()
            assert page.locator("#submit").is_enabled()

            # Bad answers from elsewhere change nothing (checked against the store below).
            api = page.request
            answer_url = served.url + "api/answer"
            assert (
                api.post(
                    answer_url, data="{oops", headers={"Content-Type": "application/json"}
                ).status
                == 400
            )
            assert (
                api.post(
                    answer_url,
                    data={
                        "query_id": query["query_id"],
                        "iteration": i,
                        "level": 9,
                        "preference": preference,
                    },
                ).status
                == 400
            )
            if previous_query is not None:
                stale = api.post(
                    answer_url,
                    data={
                        "query_id": previous_query,
                        "iteration": i - 1,
                        "level": 2,
                        "preference": "none",
                    },
                )
                assert stale.status == 409 and "error" in stale.json()

            with page.expect_response(lambda r: r.url.endswith("/api/answer")) as sent:
                page.locator("#submit").click()
            assert sent.value.status == 200 and sent.value.json()["accepted"] is True
            repeated = api.post(
                answer_url,
                data={
                    "query_id": query["query_id"],
                    "iteration": i,
                    "level": level,
                    "preference": preference,
                },
            )
            assert repeated.status == 409
            previous_query = query["query_id"]
        page.locator("#notice", has_text="finished").wait_for(timeout=30_000)
        assert "5 / 5" in page.locator("#iter-text").inner_text()
        # The ordinal tuner's posterior mean along each of the 6 gains.
        assert page.locator("#posterior figure").count() == 6
        assert page.locator("#history-chart svg polyline").count() == 6  # one line per gain
    except BaseException:
        served.kill()
        raise
    finally:
        page.close()
    rc = served.wait(timeout=60)
    assert rc == 0, "".join(served.lines)
    assert not problems
    answers, records = _store_contents(store_path(out))
    assert len(answers) == 5 and len(records) == 5
    assert [(a["preference"], a["level"]) for a in answers] == ANSWERS
    for record, (preference, level) in zip(records, ANSWERS, strict=True):
        assert record["feedback"]["ordinal"]["level"] == level
        pref = record["feedback"].get("preference")
        assert (pref is None) == (preference is None)
        if pref is not None:
            assert pref["outcome"] == OUTCOME[preference]
    assert "best value" in served.stdout  # the summary table


def test_a_human_experiment_resumes_with_every_answer_kept(tmp_path):
    """Kill the tuning process right after an answer is committed; `gains-gym serve`
    resumes it, uses the committed answer without asking again, and goes on."""
    out = tmp_path / "run"
    args = "tune --robot check-6 --tuner random --operator web --iterations 4 --seed 5"
    args = [*args.split(), "--port", "0", "--linger", "0", "--out", str(out)]
    served = ServingProcess(args)
    try:
        given = []
        for i in range(2):
            q = wait_for_query(served.url, i)["query"]
            answer = {
                "query_id": q["query_id"],
                "iteration": i,
                "level": 1 + i,
                "preference": None if i == 0 else "more",
            }
            assert post(served.url + "api/answer", answer)[0] == 200
            given.append(q["gains"])
    finally:
        served.kill()  # SIGKILL: no cleanup at all
    with ExperimentStore.open(store_path(out)) as store:
        assert len(store.answers()) == 2
        kept_records = len(store)  # 1 or 2: the last answer may not be recorded yet
        assert kept_records in (1, 2)
    resumed = ServingProcess(["serve", str(out), "--port", "0", "--linger", "0"])
    try:
        q = wait_for_query(resumed.url, 2)["query"]  # not asked again for iteration 1
        state = get_json(resumed.url + "api/state")
        assert state["completed"] == 2 and [h["gains"] for h in state["history"]] == given
        for i in (2, 3):
            q = wait_for_query(resumed.url, i)["query"]
            answer = {"query_id": q["query_id"], "iteration": i, "level": 3, "preference": "less"}
            assert post(resumed.url + "api/answer", answer)[0] == 200
        assert resumed.wait(timeout=60) == 0, "".join(resumed.lines)
    finally:
        resumed.kill()
    answers, records = _store_contents(store_path(out))
    assert [a["level"] for a in answers] == [1, 2, 3, 3]
    assert [r["feedback"]["ordinal"]["level"] for r in records] == [1, 2, 3, 3]
    assert [r["gains"] for r in records[:2]] == given


def test_the_page_plays_amber_episode_videos_side_by_side(tmp_path, browser):
    out = tmp_path / "amber"
    args = "tune --robot amber --operator web --iterations 2 --duration 0.5 --no-plots"
    served = ServingProcess([*args.split(), "--port", "0", "--linger", "0", "--out", str(out)])
    page = browser.new_page()
    playing = """selector => {
        const v = document.querySelector(selector);
        return v !== null && v.readyState >= 2 && v.videoWidth > 0 && v.error === null;
    }"""
    try:
        page.goto(served.url)
        for i, preference in enumerate((None, "more")):
            page.locator(f'form#questions[data-iteration="{i}"]').wait_for(timeout=60_000)
            # The recorded poses are drawn first (viewer.js); each MP4, made in the
            # background, is offered when ready and plays when the person asks for it.
            page.locator("#current canvas.viewer-canvas").wait_for(timeout=20_000)
            boxes = ("#current", "#previous") if i == 1 else ("#current",)
            for box in boxes:
                page.locator(f"{box} .viewer-video-toggle").click(timeout=180_000)  # MP4 encoding
            page.wait_for_function(playing, arg="#current video", timeout=20_000)
            if i == 1:
                page.wait_for_function(playing, arg="#previous video", timeout=20_000)
                src = page.locator("#previous video").get_attribute("src")
                assert src == f"{urlsplit(served.url).path}artifacts/0/video"  # the token
            src = page.locator("#current video").get_attribute("src")
            assert src == f"{urlsplit(served.url).path}artifacts/{i}/video"
            if preference:
                page.locator(f"#pref-{preference}").check()
            page.locator("#level-2").check()
            with page.expect_response(lambda r: r.url.endswith("/api/answer")) as sent:
                page.locator("#submit").click()
            assert sent.value.status == 200
    except BaseException:
        served.kill()
        raise
    finally:
        page.close()
    assert served.wait(timeout=120) == 0, "".join(served.lines)
    with ExperimentStore.open(store_path(out)) as store:
        names = [(i, n) for i, n, _ in store.artifacts()]
        assert names == [(0, "poses"), (0, "video"), (1, "final_video"), (1, "poses"), (1, "video")]
        assert len(store.answers()) == 2


def test_serve_shows_a_finished_experiment_and_stops_on_ctrl_c(tmp_path):
    import signal

    from gains_gym.cli import EXIT_OK, main

    out = tmp_path / "run"
    args = ["tune", "--robot", "check-6", "--tuner", "ordinal", "--iterations", "4", "--quiet"]
    assert main([*args, "--out", str(out)]) == EXIT_OK
    served = ServingProcess(["serve", str(out), "--port", "0"])
    try:
        state = get_json(served.url + "api/state")
        assert state["finished"] and not state["running"] and state["query"] is None
        assert [h["iteration"] for h in state["history"]] == [0, 1, 2, 3]
        assert all(h["best_utility"] is not None for h in state["history"])  # synthetic
        q = {"query_id": "0-x", "iteration": 0, "level": 2}
        assert post(served.url + "api/answer", q)[0] == 409  # nothing is asked
        served.proc.send_signal(signal.SIGINT)
        assert served.wait(timeout=60) == 0  # generous: CI machines can be loaded
    finally:
        served.kill()


def test_a_second_server_answers_an_experiment_run_by_another_process(tmp_path):
    """The store is the only channel: `gains-gym serve` in another process serves the page
    of a running web experiment, and answers given there reach the tuning process."""
    out = tmp_path / "run"
    args = "tune --robot check-6 --tuner random --operator web --iterations 2 --seed 3"
    tuning = ServingProcess([*args.split(), "--port", "0", "--linger", "0", "--out", str(out)])
    viewer = None
    try:
        viewer = ServingProcess(["serve", str(out), "--port", "0"])
        assert viewer.url != tuning.url
        assert any("run by process" in line for line in viewer.lines)  # not resumed there
        for i in range(2):
            q = wait_for_query(viewer.url, i)["query"]
            answer = {"query_id": q["query_id"], "iteration": i, "level": 3,
                      "preference": None if i == 0 else "less"}  # fmt: skip
            assert post(viewer.url + "api/answer", answer)[0] == 200
        assert tuning.wait(timeout=60) == 0, "".join(tuning.lines)
        assert get_json(viewer.url + "api/state")["finished"] is True
    finally:
        tuning.kill()
        if viewer is not None:
            viewer.kill()
    answers, records = _store_contents(store_path(out))
    assert [r["feedback"]["ordinal"]["level"] for r in records] == [3, 3]
    assert records[1]["feedback"]["preference"]["outcome"] == PREFER_SECOND


def test_the_page_compares_with_the_best_guess_when_the_tuner_does(tmp_path, browser):
    """compare_with=best: the page names the episode compared with ("best so far", its
    number), and each recorded preference is against the best guess after the answer before."""
    out = tmp_path / "run"
    args = (
        "tune --robot check-6 --tuner ordinal --tuner-option compare_with=best --operator web "
        "--iterations 4 --seed 3"
    )
    served = ServingProcess([*args.split(), "--port", "0", "--linger", "3", "--out", str(out)])
    page = browser.new_page()
    try:
        page.goto(served.url)
        for i, (preference, level) in enumerate(ANSWERS[:4]):
            page.locator(f'form#questions[data-iteration="{i}"]').wait_for(
                state="visible", timeout=30_000
            )
            query = get_json(served.url + "api/state")["query"]
            assert query["compared_with"] == "best"
            if i:
                ref = query["reference_iteration"]
                assert 0 <= ref < i
                legend = page.locator("#q-preference legend").inner_text()
                assert "than the best so far?" in legend
                summary = page.locator("#changed-summary").inner_text()
                assert f"best so far, episode {ref + 1}" in summary
                head = page.locator("#robot-metrics thead").inner_text()
                assert "best so far" in head
                page.locator(f"#pref-{preference}").check()
            page.locator(f"#level-{level}").check()
            page.locator("#submit").click()
        page.locator("#notice", has_text="finished").wait_for(timeout=30_000)
    except BaseException:
        served.kill()
        raise
    finally:
        page.close()
    assert served.wait(timeout=60) == 0, "".join(served.lines)
    _, records = _store_contents(store_path(out))
    for before, record in zip(records, records[1:], strict=False):
        pref = record["feedback"].get("preference")
        if pref is not None:  # a label alone when the incumbent itself was asked again
            assert np.allclose(pref["second"], before["best"])
