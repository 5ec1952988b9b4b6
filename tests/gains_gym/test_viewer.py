"""The next question within seconds: an episode's poses (gains_gym/web/poses.py) are
written and registered the moment its simulation ends, the MP4 follows in the background,
and the page draws the poses (viewer.js) before any MP4 exists."""

import json
import threading
import time
from concurrent.futures import Future

import numpy as np
import pytest

from gains_gym import video as video_module
from gains_gym.experiment import Experiment, ExperimentConfig
from gains_gym.problems import make_problem
from gains_gym.store import ExperimentStore
from gains_gym.video import EpisodeRecorder
from gains_gym.web.poses import POSES_FORMAT, episode_poses, write_poses

MIDDLE = 0.5


def _episode(robot: str, duration: float = 0.5):
    problem = make_problem(robot, seed=0, duration=duration)
    gains = problem.space.low + MIDDLE * (problem.space.high - problem.space.low)
    evaluation = problem.evaluate(gains)
    return problem, gains, evaluation


@pytest.fixture(scope="module", params=["amber", "cassie"])
def episode(request):
    problem, gains, evaluation = _episode(request.param)
    yield request.param, problem, gains, evaluation
    problem.close()


def _feet_heights(poses) -> np.ndarray:
    """(frames, feet): each foot point's lowest point above the ground under the robot."""
    f = np.array([frame["f"] for frame in poses["frames"]]).reshape(len(poses["frames"]), -1, 3)
    radius = np.array([foot["radius"] for foot in poses["feet"]])
    floor = np.array([frame["floor"] for frame in poses["frames"]])
    return f[:, :, 2] - radius - floor[:, None]


def test_the_poses_of_an_episode_have_their_shape_and_the_feet_on_the_floor(episode, tmp_path):
    robot, problem, _, _ = episode
    traj = problem.env.unwrapped.last_trajectory
    poses = episode_poses(problem.env, traj)
    assert poses["format"] == POSES_FORMAT and poses["robot"] == robot
    assert poses["planar"] is (robot == "amber")
    n = len(poses["frames"])
    assert abs(poses["fps"] - 30) < 1 and n == len(poses["t"]) == len(range(0, len(traj.t), 67))
    assert poses["t"][0] == 0 and np.all(np.diff(poses["t"]) > 0)
    assert abs(poses["duration"] - (traj.t[-1] - traj.t[0])) < 0.04
    segments = poses["segments"]
    legs = {s["leg"] for s in segments}
    assert legs == {"left", "right", None}  # both legs and a trunk, told apart
    assert {"link", "limb"} <= {s["kind"] for s in segments}
    assert {f["leg"] for f in poses["feet"]} == {"left", "right"}
    for frame in poses["frames"]:
        assert len(frame["s"]) == 6 * len(segments) and len(frame["f"]) == 3 * len(poses["feet"])
        assert len(frame["base"]) == 3 and frame["floor"] == 0.0  # flat ground
    assert poses["ground"] and all(z == 0.0 for _, z in poses["ground"])
    lo, hi = poses["bounds"]["z"]
    assert lo == 0.0 and 0.5 < hi < 1.6
    # At a stance the lowest foot stands on the floor (within 1 cm), never far below it.
    heights = _feet_heights(poses)
    lowest = heights.min(axis=1)
    assert np.all(np.abs(lowest) < 0.012), lowest
    assert heights.min() > -0.005
    # A stance foot is on the floor while the swing foot is in the air at some frame.
    assert (heights.max(axis=1) > 0.02).any()
    # JSON the page can parse: no NaN, written whole.
    path = write_poses(problem.env, traj, tmp_path / "p.poses.json")
    assert json.loads(path.read_text()) == json.loads(json.dumps(poses))
    assert not list(tmp_path.glob("*.part*"))


def test_the_recorder_registers_poses_at_once_and_the_video_later(tmp_path):
    problem, gains, evaluation = _episode("amber")
    store = ExperimentStore.create(tmp_path / "exp.sqlite", {"experiment": {"iterations": 1}})
    recorder = EpisodeRecorder(problem, tmp_path / "videos", store=store)
    assert recorder.has_poses
    start = time.perf_counter()
    files = recorder(0, gains, evaluation)
    took = time.perf_counter() - start
    assert list(files) == ["poses"] and files["poses"].is_file()
    for name, path in files.items():
        store.add_artifact(0, name, path)
    video = tmp_path / "videos" / "iteration_0000.mp4"
    assert not video.exists() and store.artifact_path(0, "video") is None
    assert took < 1.0, took  # the next question does not wait for the encoder
    assert recorder.wait(timeout=180) and not recorder.failures  # software EGL under load
    assert store.artifact_path(0, "video") == video and video.stat().st_size > 1000
    assert [n for _, n, _ in store.artifacts(0)] == ["poses", "video"]
    store.close()

    # Without a store (as `gains-gym tune` builds it) the video's path is registered now
    # and the file appears, whole, when it is ready.
    recorder = EpisodeRecorder(problem, tmp_path / "videos2")
    files = recorder(1, gains, evaluation)
    assert list(files) == ["poses", "video"] and not files["video"].exists()
    assert recorder.wait(timeout=180) and files["video"].stat().st_size > 1000
    # background=False: the old path, the video made in the call.
    files = EpisodeRecorder(problem, tmp_path / "videos3", background=False)(2, gains, evaluation)
    assert files["video"].is_file() and files["poses"].is_file()
    problem.close()


class _HeldWorker:
    """A video worker that holds its jobs until :meth:`release` (no MP4 before that)."""

    def __init__(self):
        self.jobs: list[tuple[Future, tuple]] = []

    alive = True

    def submit(self, *args):
        future: Future = Future()
        self.jobs.append((future, args))
        return future

    def release(self):
        for future, args in self.jobs:
            future.set_result(video_module._render_in_worker(*args))
        self.jobs = []


def test_the_page_draws_both_episodes_before_any_mp4(tmp_path, browser, monkeypatch):
    from gains_gym.web.server import OperatorServer

    held = _HeldWorker()
    monkeypatch.setattr(video_module, "_background_worker", lambda: held)
    config = ExperimentConfig(
        problem="amber",
        tuner="random",
        operator="web",
        iterations=2,
        seed=1,
        problem_options={"duration": 0.5},
        operator_options={"poll_interval": 0.02, "timeout": 60},
    )
    path = tmp_path / "exp.sqlite"
    experiment = Experiment.create(config, path)
    experiment.recorder = EpisodeRecorder(
        experiment.problem, tmp_path / "videos", store=experiment.store
    )
    errors: list[BaseException] = []

    def run():
        try:
            experiment.run()
        except BaseException as exc:  # reported below
            errors.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    server = OperatorServer(path, port=0).start()
    thread.start()
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    try:
        page.goto(server.url)
        page.locator('form#questions[data-iteration="0"]').wait_for(timeout=60_000)
        page.locator('canvas.viewer-canvas[data-episode="current"]').wait_for(timeout=10_000)
        page.locator("#level-2").check()
        page.locator("#submit").click()
        page.locator('form#questions[data-iteration="1"]').wait_for(timeout=60_000)
        # Both episodes drawn, side by side, and no MP4 anywhere yet.
        current = page.locator('#current canvas.viewer-canvas[data-episode="current"]')
        previous = page.locator('#previous canvas.viewer-canvas[data-episode="previous"]')
        current.wait_for(timeout=10_000)
        previous.wait_for(timeout=10_000)
        assert not list((tmp_path / "videos").glob("*.mp4"))
        assert page.locator("video").count() == 0
        a, b = current.bounding_box(), previous.bounding_box()
        assert a["width"] > 200 and b["width"] > 200 and abs(a["y"] - b["y"]) < 40
        assert b["x"] >= a["x"] + a["width"] - 1  # side by side
        assert "being made" in page.locator("#current .viewer-mp4").inner_text()

        frame = lambda: int(page.locator(".gains-viewer").get_attribute("data-frame"))  # noqa: E731
        # It plays: the frame index moves (both episodes on one clock).
        page.wait_for_function(
            "() => Number(document.querySelector('.gains-viewer').dataset.frame) > 2",
            timeout=10_000,
        )
        assert page.locator(".gains-viewer").get_attribute("data-playing") == "true"
        # Pause: the frame stays.
        page.locator("#viewer-play").click()
        assert page.locator(".gains-viewer").get_attribute("data-playing") == "false"
        held_frame = frame()
        page.wait_for_timeout(400)
        assert frame() == held_frame
        # Scrub: to the start, then to the end.
        page.locator("#viewer-scrub").fill("0")
        assert frame() == 0
        assert current.get_attribute("data-frame") == previous.get_attribute("data-frame") == "0"
        top = page.locator("#viewer-scrub").get_attribute("max")
        page.locator("#viewer-scrub").fill(top)
        assert frame() == 14  # 0.5 s at 30 frames a second: frames 0..14
        # Slow motion.
        page.locator('.viewer-speeds button[data-speed="0.25"]').click()
        assert page.locator(".gains-viewer").get_attribute("data-speed") == "0.25"
        # The drawing is not blank: legs in their colours (orange left, blue right).
        colours = page.evaluate(
            """() => {
            const c = document.querySelector('#current canvas.viewer-canvas');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let blue = 0, orange = 0;
            for (let i = 0; i < d.length; i += 4) {
                if (d[i] < 90 && d[i + 1] > 100 && d[i + 1] < 150 && d[i + 2] > 180) blue++;
                if (d[i] > 200 && d[i + 1] > 80 && d[i + 1] < 130 && d[i + 2] < 60) orange++;
            }
            return [blue, orange];
        }"""
        )
        assert colours[0] > 50 and colours[1] > 50, colours
        # The MP4s are made now: the page offers them without losing its place.
        held.release()
        page.locator("#current .viewer-mp4 a").wait_for(timeout=10_000)
        assert (
            page.locator("#current .viewer-mp4 a")
            .get_attribute("href")
            .endswith("/artifacts/1/video")
        )
        page.locator("#current .viewer-video-toggle").click()
        page.wait_for_function(
            "() => { const v = document.querySelector('#current video');"
            " return v && v.readyState >= 2 && v.videoWidth > 0; }",
            timeout=20_000,
        )
        page.locator("#level-2").check()
        page.locator("#pref-more").check()
        page.locator("#submit").click()
        thread.join(timeout=60)
    finally:
        page.close()
        server.close()
        held.release()
        experiment.close()
    assert not errors, errors
    with ExperimentStore.open(path) as store:
        assert len(store.answers()) == 2
        names = [(i, n) for i, n, _ in store.artifacts()]
        assert names == [(0, "poses"), (0, "video"), (1, "poses"), (1, "video")]
