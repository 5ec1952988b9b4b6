"""The operator's page with video, as a roboticist reads it at 1280x800 in headless Chromium:
a truthful first screen, this and the previous episode's metrics side by side, the questions
and the answer button without scrolling, a legend for the labels and axes on every chart."""

from __future__ import annotations

import shutil
import threading

import numpy as np

from gains_gym.experiment import Experiment
from gains_gym.operators.web import WebOperator
from gains_gym.problems import Evaluation, Problem, make_problem
from gains_gym.store import ExperimentStore
from gains_gym.video import write_video
from gains_gym.web.server import OperatorServer
from tuners import make_tuner

CHECK = make_problem("check-6")
ITERATIONS = 3
ANSWERS = [(None, 3), ("less", 1), ("more", 2)]


class WalkingCheck(Problem):
    """check-6 with the metrics of a walking robot (falls, tracking, chatter, speed,
    saturation); the first episode waits for ``gate`` so the first screen can be read."""

    name = "check-6"
    space = CHECK.space
    utility = None

    def __init__(self):
        self.gate = threading.Event()

    def evaluate(self, gains, *, iteration=None):
        self.gate.wait(30)
        score = float(CHECK.evaluate(gains).score)
        k = float(iteration or 0)
        metrics = {
            "fell": float(k == 1),
            "walked_time": 3.0 - 1.2 * (k == 1),
            "tracking_rms": 0.02 + 0.01 * k,
            "torque_chatter": 5.0 + k,
            "speed": 0.5 - 0.1 * k,
            "saturation_fraction": 0.05 * k,
            "impact_velocity": 0.6,
        }
        return Evaluation(metrics=metrics, score=score)


def _recorder(folder):
    """Every episode's "video": one small clip (the page only needs something to play)."""
    clip = folder / "clip.mp4"
    frames = [np.full((120, 160, 3), 40 * k, dtype=np.uint8) for k in range(6)]
    write_video(frames, clip, fps=10)

    def record(i, gains, evaluation):
        target = folder / f"episode_{i}.mp4"
        shutil.copyfile(clip, target)
        return {"video": target}

    return record


def _in_view(page, selector):
    box = page.locator(selector).bounding_box()
    return box is not None and box["y"] >= 0 and box["y"] + box["height"] <= 800


def test_a_person_judges_two_episodes_side_by_side_without_scrolling(tmp_path, browser):
    path = tmp_path / "exp.sqlite"
    problem = WalkingCheck()
    operator = WebOperator(poll_interval=0.02, timeout=60)
    experiment = Experiment(
        make_tuner("ordinal", problem.space, seed=0),
        operator,
        problem,
        recorder=_recorder(tmp_path),
    )
    config = {"problem": "check-6", "tuner": "ordinal", "operator": "web"}
    config.update(iterations=ITERATIONS, seed=0)
    experiment.store = ExperimentStore.create(path, {"experiment": config})
    experiment.store.set_meta("space", problem.space.to_config())
    experiment.store.claim_runner()
    server = OperatorServer(path, port=0).start()
    errors: list[BaseException] = []

    def run():
        try:
            experiment.run(ITERATIONS)
        except BaseException as exc:  # reported below
            errors.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    problems: list[str] = []
    page.on("pageerror", lambda exc: problems.append(str(exc)))
    try:
        page.goto(server.url)
        # The first screen: what happens, no answer claimed, no made-up progress.
        busy = page.locator("#busy-text", has_text="Simulating episode 1 of 3")
        busy.wait_for(timeout=10_000)
        assert "saved" not in page.locator("#busy-text").inner_text().lower()
        assert page.locator("#busy-progress").is_hidden()
        assert page.locator("#history-chart").inner_text().strip() == "No episode answered yet."
        problem.gate.set()
        for i, (preference, level) in enumerate(ANSWERS):
            page.locator(f'form#questions[data-iteration="{i}"]').wait_for(timeout=20_000)
            assert (
                page.locator("#current video")
                .get_attribute("src")
                .endswith(f"/artifacts/{i}/video")
            )
            table = page.locator("#episode-metrics")
            head = table.locator("thead").inner_text()
            assert f"this episode ({i + 1})" in head
            rows = {
                r.locator("th").inner_text(): [c.inner_text() for c in r.locator("td").all()]
                for r in table.locator("tbody tr").all()
            }
            for name in ("fell", "tracking error (RMS) [rad]", "torque chatter [N m]"):
                assert name in rows
            assert "speed [m/s]" in rows and "torque at its limit [%]" in rows
            # The other metrics are one click away, not in the key table.
            assert "impact_velocity" not in rows
            assert "impact_velocity" in page.locator("#more-metrics").text_content()
            if i == 0:
                assert rows["fell"] == ["no", "–", "–"]
            else:  # both episodes side by side, and the change
                assert f"previous ({i})" in head
                assert rows["fell"][:2] == (["yes", "no"] if i == 1 else ["no", "yes"])
                assert rows["speed [m/s]"][1] == f"{0.5 - 0.1 * (i - 1):.4g}"
                assert rows["torque at its limit [%]"][0] == f"{5 * i:.4g}"
                assert (
                    page.locator("#previous video")
                    .get_attribute("src")
                    .endswith(f"/artifacts/{i - 1}/video")
                )
            # The questions, the metrics table and the answer button fit the screen.
            assert page.evaluate("window.scrollY") == 0
            for selector in ("#episode-metrics", "#submit", "#q-level", "#current video"):
                assert _in_view(page, selector), selector
            if i:
                assert _in_view(page, "#q-preference")
            if preference is not None:
                page.locator(f"#pref-{preference}").check()
            page.locator(f"#level-{level}").check()
            with page.expect_response(lambda r: r.url.endswith("/api/answer")) as sent:
                page.locator("#submit").click()
            assert sent.value.status == 200
            if i + 1 < ITERATIONS:
                # The page handles the reply after the POST returns: wait (5 s at most) until it
                # says the answer is saved or already asks the next question.
                page.wait_for_function(
                    """(next) => {
                        const busy = document.querySelector("#busy-text");
                        const form = document.querySelector(
                            `form#questions[data-iteration="${next}"]`);
                        return (busy && busy.innerText.startsWith("Answer saved."))
                            || (form && form.offsetParent !== null && !form.hidden);
                    }""",
                    arg=i + 1,
                    timeout=5_000,
                )
        page.locator("#notice", has_text="finished").wait_for(timeout=20_000)
        # The history chart: a line per gain, the labels in their own colours with a legend.
        chart = page.locator("#history-chart svg")
        assert chart.locator("polyline").count() == 6
        legend = chart.locator("g.level-legend")
        legend_text = legend.text_content()
        assert all(
            name in legend_text for name in ("your label", "very good", "neutral", "very bad")
        )
        dots = chart.locator("circle.label-dot")
        assert dots.count() == ITERATIONS
        colours = [dots.nth(k).get_attribute("fill") for k in range(ITERATIONS)]
        assert len(set(colours)) == 3  # three levels answered, three colours
        gain_colours = {p.get_attribute("stroke") for p in chart.locator("polyline").all()}
        assert len(gain_colours) == 6 and not gain_colours & set(colours)
        ticks = [t.text_content() for t in chart.locator("text.tick").all()]
        assert {"1", "2", "3"} <= set(ticks)  # integer episode ticks
        # Each posterior strip has a y axis with numbers.
        strips = page.locator("#posterior figure")
        assert strips.count() == 6
        assert strips.first.locator("g.y-axis text").count() == 3
    finally:
        page.close()
        problem.gate.set()
        thread.join(timeout=30)
        server.close()
        experiment.close()
    assert not errors and not problems, (errors, problems)
    with ExperimentStore.open(path) as store:
        answers = store.answers()
    assert [(a["preference"], a["level"]) for a in answers] == ANSWERS
