"""From an answer's POST to the next episode being watchable in the page (issue 15).

    python -m benchmarks.page_latency [--robots amber cassie] [--duration 3] [--repeats 5]

Runs a web-operator experiment as ``gains-gym tune --operator web`` does (the page's server
in the same process, the recorder the command builds), answers it over HTTP like the page
(``POST TOKEN/api/answer``), and times each answer until the next query is waiting in
``TOKEN/api/state`` with its poses artifact fetchable (what the page's viewer draws). The
old path, the MP4 made before the question (``EpisodeRecorder(poses=False,
background=False)``), is timed the same way until the next query's video is fetchable.

Everything runs on one core (``sched_setaffinity``; the background video worker inherits
it) with software rendering (``MUJOCO_GL=egl`` on a machine without a GPU driver gives
Mesa's llvmpipe). The split: simulation (``evaluate``), poses (writing the poses, and
handing the video to the worker), and answer handling (the rest: the operator noticing the
answer, the tuner's tell/ask, the posterior for the page, the store, the page's poll).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

TARGET_SLACK = 3.0  # seconds beyond the episode's duration


def _one_core() -> int:
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[-1]})
    return cpus[-1]


def _get(url: str) -> tuple[int, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=30) as reply:
            return reply.status, reply.read()
    except urllib.error.HTTPError as exc:
        return exc.code, b""


def _post(url: str, body: dict) -> int:
    request = urllib.request.Request(
        url,
        data=json.dumps(body).encode(),
        method="POST",
        headers={"Content-Type": "application/json"},
    )
    with urllib.request.urlopen(request, timeout=30) as reply:
        return reply.status


def _watchable(base: str, iteration: int, key: str, deadline: float) -> dict:
    """The waiting query for ``iteration`` once its ``key`` artifact can be fetched."""
    origin = base.split("/", 3)
    root = f"{origin[0]}//{origin[2]}"
    while time.monotonic() < deadline:
        status, body = _get(base + "api/state")
        q = json.loads(body).get("query") if status == 200 else None
        if q and q.get("state") == "waiting" and q.get("iteration") == iteration and q.get(key):
            url = q[key] if q[key].startswith("http") else root + q[key]
            if _get(url)[0] == 200:
                return q
        time.sleep(0.02)
    raise TimeoutError(f"episode {iteration + 1}: no {key} in time")


def run(robot: str, duration: float, repeats: int, mode: str, folder: Path) -> dict:
    from gains_gym.experiment import Experiment, ExperimentConfig
    from gains_gym.video import EpisodeRecorder
    from gains_gym.web.server import OperatorServer

    config = ExperimentConfig(
        problem=robot,
        tuner="ordinal",
        operator="web",
        iterations=repeats + 1,
        seed=0,
        problem_options={"duration": duration},
        operator_options={"timeout": 600},
    )
    path = folder / f"{robot}-{mode}" / "experiment.sqlite"
    experiment = Experiment.create(config, path)
    if mode == "new":  # what `gains-gym tune --operator web` builds
        recorder = EpisodeRecorder(experiment.problem, path.parent / "videos")
        key = "poses"
    else:
        recorder = EpisodeRecorder(
            experiment.problem, path.parent / "videos", poses=False, background=False
        )
        key = "video"
    experiment.recorder = recorder
    server = OperatorServer(path, port=0).start()
    base = server.url
    errors: list[BaseException] = []

    def go():
        try:
            experiment.run()
        except BaseException as exc:  # reported below
            errors.append(exc)

    thread = threading.Thread(target=go, daemon=True)
    thread.start()
    latencies = []
    try:
        q = _watchable(base, 0, key, time.monotonic() + 600)
        for i in range(repeats + 1):
            answer = {"query_id": q["query_id"], "iteration": i, "level": 2}
            if q.get("asks_preference"):
                answer["preference"] = "more"
            t0 = time.perf_counter()
            assert _post(base + "api/answer", answer) == 200
            if i == repeats:
                break
            q = _watchable(base, i + 1, key, time.monotonic() + 600)
            latencies.append(time.perf_counter() - t0)
        thread.join(timeout=600)
    finally:
        server.close()
    if errors:
        raise errors[0]
    records = experiment.history.records
    sims = [records[i].timings.get("evaluate", float("nan")) for i in range(1, repeats + 1)]
    recs = [records[i].timings.get("record", float("nan")) for i in range(1, repeats + 1)]
    experiment.close()
    if mode == "new":
        recorder.wait(timeout=600)  # the videos are made all the same
    handling = [lat - s - r for lat, s, r in zip(latencies, sims, recs, strict=True)]
    return {
        "latency": statistics.median(latencies),
        "all": latencies,
        "simulation": statistics.median(sims),
        "record": statistics.median(recs),
        "handling": statistics.median(handling),
        "videos": len(list((path.parent / "videos").glob("iteration_*.mp4"))),
    }


def main(argv: list[str] | None = None) -> int:
    from benchmarks._cli import count, index, seconds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["amber", "cassie"])
    parser.add_argument("--duration", type=seconds, default=3.0)
    parser.add_argument("--repeats", type=count, default=5)
    parser.add_argument(
        "--old-repeats", type=index, default=1, help="answers timed on the old path (0: none)"
    )
    parser.add_argument("--out", help="folder for the experiments (default: a temporary one)")
    args = parser.parse_args(argv)
    cpu = _one_core()
    load = os.getloadavg()
    print(
        f"one core (cpu {cpu}), MUJOCO_GL={os.environ['MUJOCO_GL']}, load average "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores"
    )
    target = args.duration + TARGET_SLACK
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.out or tmp)
        for robot in args.robots:
            new = run(robot, args.duration, args.repeats, "new", folder)
            verdict = "ok" if new["latency"] <= target else "OVER"
            ok &= new["latency"] <= target
            print(
                f"{robot} {args.duration:g} s: answer -> next episode watchable (poses) "
                f"median {new['latency']:.2f} s of {args.repeats} "
                f"[{', '.join(f'{x:.2f}' for x in new['all'])}], target <= {target:g} s: "
                f"{verdict}; split: simulation {new['simulation']:.2f} s, poses "
                f"{new['record']:.3f} s, answer handling {new['handling']:.2f} s; "
                f"MP4s made in the background: {new['videos']}"
            )
            if args.old_repeats > 0:
                old = run(robot, args.duration, args.old_repeats, "old", folder)
                print(
                    f"{robot} {args.duration:g} s: old path, answer -> next MP4 watchable "
                    f"median {old['latency']:.2f} s of {args.old_repeats}; split: "
                    f"simulation {old['simulation']:.2f} s, rendering and encoding "
                    f"{old['record']:.2f} s, answer handling {old['handling']:.2f} s"
                )
            sys.stdout.flush()
    load = os.getloadavg()
    print(f"load average after: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return 0 if ok else 1


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
