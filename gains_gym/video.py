"""Episode videos: frames rendered offscreen by the environment, written as a short H.264
MP4 (small, browser-playable) with the gain vector and key metrics drawn over it.

Rendering uses the environment's ``render_mode="rgb_array_list"`` (MuJoCo's offscreen
renderer) with ``MUJOCO_GL=egl``, or ``osmesa`` where EGL is missing (see
:func:`configure_rendering`). Encoding uses imageio with the ffmpeg binary that
``imageio-ffmpeg`` ships. Text is drawn with Pillow in matplotlib's DejaVu Sans font.

Problems without a robot (``check-12``, ``check-6``) have no frames, hence no video; the
functions say so by returning ``None``.
"""

from __future__ import annotations

import os
import threading
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gains_core.errors import InvalidConfiguration, MissingDependency

__all__ = [
    "KEY_METRICS",
    "configure_rendering",
    "episode_frames",
    "overlay_lines",
    "write_video",
    "episode_video",
    "EpisodeRecorder",
]

#: Metrics shown on a video, in this order, when the episode has them.
KEY_METRICS = ("speed", "steps", "tracking_rms", "torque_tv", "cost_of_transport", "fell")

_FONT_CACHE: dict[int, Any] = {}


def configure_rendering() -> str | None:
    """Choose MuJoCo's offscreen OpenGL backend and return it: ``MUJOCO_GL`` when set,
    else EGL when ``libEGL`` is installed, else OSMesa when ``libOSMesa`` is, else ``None``.

    MuJoCo reads ``MUJOCO_GL`` when it is first imported, so this must run before that
    (``gains-gym`` and this module call it on start); a program that imports MuJoCo itself
    should set ``MUJOCO_GL=egl`` in its environment.
    """
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    import ctypes.util

    for backend, library in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(library):
            os.environ["MUJOCO_GL"] = backend
            return backend
    return None


configure_rendering()


def episode_frames(env: Any) -> list[np.ndarray]:
    """RGB frames ``(H, W, 3)`` uint8 of the environment's last episode.

    ``env`` is a gains environment (or a wrapper of one) that has run an episode. Frames
    are made from its last trajectory, so an environment built without a render mode is
    switched to ``"rgb_array_list"`` for this call (``render_mode`` is a plain attribute
    of Gymnasium environments) and switched back.

    Returns:
        The frames; an empty list when the environment renders none.
    """
    import mujoco

    base = env.unwrapped
    previous = base.render_mode
    base.render_mode = "rgb_array_list"
    try:
        frames = base.render()
    except mujoco.FatalError as exc:
        raise MissingDependency(
            f"MuJoCo cannot render offscreen ({exc}). Set MUJOCO_GL=egl (or osmesa) in the "
            f"environment before Python starts; EGL needs libegl1 and libgl1-mesa-dri "
            f"(Debian), OSMesa needs libosmesa6. MUJOCO_GL is now "
            f"{os.environ.get('MUJOCO_GL', 'unset')!r}."
        ) from exc
    finally:
        base.render_mode = previous
    return [np.asarray(f, dtype=np.uint8) for f in (frames or [])]


def _format(value: float) -> str:
    return f"{value:.4g}" if np.isfinite(value) else str(value)


def overlay_lines(
    gains: Mapping[str, float],
    metrics: Mapping[str, float] | None = None,
    *,
    title: str | None = None,
    keys: Sequence[str] = KEY_METRICS,
) -> list[str]:
    """The text drawn on a video: a title, ``name = value`` per gain (two a line beyond
    six gains), key metrics."""
    lines = [title] if title else []
    entries = [f"{name} = {_format(float(v))}" for name, v in gains.items()]
    if len(entries) > 6:  # two gains a line (wrapped back where the frame is narrow)
        entries = [" | ".join(entries[k : k + 2]) for k in range(0, len(entries), 2)]
    lines += entries
    if metrics:
        shown = [k for k in keys if k in metrics]
        if shown:
            lines.append(" | ".join(f"{k} {_format(float(metrics[k]))}" for k in shown))
    return lines


def _wrap(lines: Sequence[str], fits: Any) -> list[str]:
    """Break lines that do not ``fits(text)`` at " | " separators, then at spaces."""
    out: list[str] = []
    for line in lines:
        for sep in (" | ", " "):
            if fits(line) or sep not in line:
                continue
            parts, current = line.split(sep), ""
            for part in parts:
                candidate = part if not current else current + sep + part
                if current and not fits(candidate):
                    out.append(current)
                    current = part
                else:
                    current = candidate
            line = current
        out.append(line)
    return out


def _font(size: int):
    if size not in _FONT_CACHE:
        from matplotlib import font_manager
        from PIL import ImageFont

        path = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans"))
        _FONT_CACHE[size] = ImageFont.truetype(path, size)
    return _FONT_CACHE[size]


def _draw_text(frame: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """``frame`` with ``lines`` in white on a dark translucent box, top left."""
    if not lines:
        return frame
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    size = max(9, int(round(h / 40)))
    font = _font(size)
    image = Image.fromarray(frame).convert("RGBA")
    layer = Image.new("RGBA", image.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    pad, step = 4, int(size * 1.3)
    lines = _wrap(lines, lambda text: draw.textlength(text, font=font) <= w - 2 * pad)
    width = max(draw.textlength(line, font=font) for line in lines)
    draw.rectangle((0, 0, width + 2 * pad, len(lines) * step + 2 * pad), fill=(0, 0, 0, 150))
    for k, line in enumerate(lines):
        draw.text((pad, pad + k * step), line, font=font, fill=(255, 255, 255, 255))
    return np.asarray(Image.alpha_composite(image, layer).convert("RGB"))


def _even(frame: np.ndarray) -> np.ndarray:
    """Pad to even height and width (H.264 with 4:2:0 chroma needs them)."""
    h, w = frame.shape[:2]
    return np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def _shrink(frame: np.ndarray, max_width: int) -> np.ndarray:
    h, w = frame.shape[:2]
    if w <= max_width:
        return frame
    from PIL import Image

    new = (max_width, max(2, int(round(h * max_width / w))))
    return np.asarray(Image.fromarray(frame).resize(new, Image.Resampling.BILINEAR))


def write_video(
    frames: Sequence[np.ndarray],
    path: str | Path,
    *,
    fps: float = 30.0,
    lines: Sequence[str] = (),
    max_width: int = 640,
    crf: int = 28,
) -> Path:
    """Encode ``frames`` (``(H, W, 3)`` uint8, same size) as an H.264 MP4 at ``path``.

    Args:
        fps: frames per second of the video (the episode plays in real time when this is
            the rate the frames were sampled at).
        lines: text drawn on every frame (see :func:`overlay_lines`).
        max_width: frames wider than this are scaled down [pixels].
        crf: x264 quality (lower is better and larger; 28 keeps a 10 s clip well under
            1 MB at 640 pixels).

    Raises:
        InvalidConfiguration: no frames, frames of different sizes or not RGB.
        MissingDependency: imageio or its ffmpeg binary is missing.
    """
    if len(frames) == 0:
        raise InvalidConfiguration("write_video needs at least one frame.")
    if not (np.isfinite(fps) and fps > 0):
        raise InvalidConfiguration(f"fps must be > 0, got {fps}.")
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (the ffmpeg binary)
    except ImportError as exc:
        raise MissingDependency(
            "Writing videos needs imageio and imageio-ffmpeg: pip install imageio imageio-ffmpeg"
        ) from exc
    first = np.asarray(frames[0])
    if first.ndim != 3 or first.shape[2] != 3:
        raise InvalidConfiguration(f"Frames must be (H, W, 3) RGB, got shape {first.shape}.")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".part" + path.suffix)
    writer = imageio.get_writer(
        tmp,
        format="FFMPEG",
        fps=float(fps),
        codec="libx264",
        pixelformat="yuv420p",
        quality=None,
        macro_block_size=2,
        ffmpeg_log_level="error",
        output_params=["-crf", str(int(crf)), "-preset", "veryfast", "-movflags", "+faststart"],
    )
    try:
        for frame in frames:
            f = np.asarray(frame, dtype=np.uint8)
            if f.shape != first.shape:
                raise InvalidConfiguration(
                    f"All frames must have the shape of the first, {first.shape}; got {f.shape}."
                )
            writer.append_data(_even(_draw_text(_shrink(f, max_width), lines)))
    except BaseException:
        writer.close()
        tmp.unlink(missing_ok=True)
        raise
    writer.close()
    tmp.replace(path)  # a half-written file never carries the final name
    return path


def episode_video(
    env: Any,
    path: str | Path,
    *,
    gains: Mapping[str, float],
    metrics: Mapping[str, float] | None = None,
    title: str | None = None,
    fps: float | None = None,
) -> Path | None:
    """The video of ``env``'s last episode at ``path``, gains and metrics overlaid.

    Args:
        fps: default: the environment's ``metadata["render_fps"]`` (real time).

    Returns:
        ``path``, or ``None`` when the environment renders no frames.
    """
    frames = episode_frames(env)
    if not frames:
        return None
    rate = float(fps or env.unwrapped.metadata.get("render_fps", 30))
    lines = overlay_lines(gains, metrics, title=title)
    return write_video(frames, path, fps=rate, lines=lines)


#: The background worker (one low-priority process) that renders and encodes the videos
#: the recorder does not wait for; started on first use.
_WORKER: Any = None
_WORKER_LOCK = threading.Lock()
#: In the worker: environments already unpickled, by the recorder's key.
_WORKER_ENVS: dict[str, Any] = {}


def _low_priority() -> None:
    """The lowest CPU priority, so that a video never slows the next simulation (on one
    core the experiment gets ~98 % of it while both run)."""
    try:
        os.nice(19)
    except OSError:  # pragma: no cover (not allowed here: run at the normal priority)
        pass


class _Worker:
    """A ``python -m gains_gym.video --worker`` process that runs jobs one after another:
    pickled ``(id, args)`` on its stdin, ``(id, ok, result or message)`` on its stdout.

    A process of its own (not ``multiprocessing``, whose "spawn" imports the caller's
    main module again): it needs nothing from the caller but ``sys.path``. Jobs already
    sent are finished even when the caller exits (the worker reads its stdin to the end).
    """

    def __init__(self) -> None:
        import subprocess
        import sys

        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "gains_gym.video", "--worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
        )
        self._futures: dict[int, Any] = {}
        self._next = 0
        self._lock = threading.Lock()
        self._queue: Any = None
        self._reader = threading.Thread(target=self._read, name="gains-gym-video", daemon=True)
        self._reader.start()

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    def submit(self, *args: Any) -> Any:
        """Queue a job; returns its future at once (a writer thread feeds the worker, whose
        pipe takes only what it has room for while it renders the previous video)."""
        import queue
        from concurrent.futures import Future

        future: Future = Future()
        with self._lock:
            job = self._next
            self._next += 1
            self._futures[job] = future
            if self._queue is None:
                self._queue = queue.SimpleQueue()
                threading.Thread(target=self._write, name="gains-gym-video-in", daemon=True).start()
        self._queue.put((job, args))
        return future

    def _write(self) -> None:
        import pickle

        while True:
            job, args = self._queue.get()
            try:
                pickle.dump((job, args), self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                self.proc.stdin.flush()
            except (BrokenPipeError, OSError, ValueError) as exc:
                with self._lock:
                    future = self._futures.pop(job, None)
                if future is not None:
                    future.set_exception(RuntimeError(f"the video worker is gone ({exc})"))

    def _read(self) -> None:
        import pickle

        while True:
            try:
                job, ok, value = pickle.load(self.proc.stdout)
            except Exception:  # EOF: the worker ended
                break
            with self._lock:
                future = self._futures.pop(job, None)
            if future is None:
                continue
            if ok:
                future.set_result(value)
            else:
                future.set_exception(RuntimeError(value))
        with self._lock:
            left, self._futures = list(self._futures.values()), {}
        for future in left:
            future.set_exception(RuntimeError("the video worker ended before the video"))


def _background_worker() -> _Worker:
    global _WORKER
    with _WORKER_LOCK:
        if _WORKER is None or not _WORKER.alive:
            _WORKER = _Worker()
        return _WORKER


def _worker_main() -> None:
    """The worker's loop (``python -m gains_gym.video --worker``)."""
    import pickle
    import sys

    _low_priority()
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # whatever a library prints goes to stderr, not into the replies
    source = sys.stdin.buffer
    while True:
        try:
            job, args = pickle.load(source)
        except (EOFError, pickle.UnpicklingError):
            break
        try:
            reply = (job, True, _render_in_worker(*args))
        except BaseException as exc:  # noqa: BLE001 (told to the caller)
            reply = (job, False, f"{type(exc).__name__}: {exc}")
        try:
            pickle.dump(reply, out)
            out.flush()
        except (BrokenPipeError, OSError):
            pass  # the caller exited; the video is written all the same


def _render_in_worker(
    key: str, blob: bytes, t: np.ndarray, q: np.ndarray, path: str, lines: list[str], fps: float
) -> str:
    """In the worker: the frames of the trajectory ``(t, q)`` by the environment's own
    renderer, encoded at ``path``."""
    import pickle
    from types import SimpleNamespace

    env = _WORKER_ENVS.get(key)
    if env is None:
        env = _WORKER_ENVS[key] = pickle.loads(blob)
    frames = env._render_frames(SimpleNamespace(t=t, q=q))
    if not frames:
        raise InvalidConfiguration("The environment rendered no frames.")
    return str(write_video(frames, path, fps=fps, lines=lines))


class EpisodeRecorder:
    """An experiment recorder (``Experiment(recorder=...)``) that writes each episode's
    poses (for the page's viewer) and video.

    For AMBER and Cassie (the environments :mod:`gains_gym.web.poses` knows) it writes the
    episode's poses first (``iteration_0007.poses.json``, some milliseconds), returns them
    as the ``"poses"`` artifact so that the page can show the episode at once, and makes
    the MP4 in a background process at the lowest CPU priority: the next question never
    waits for a video encoder. The video's final name appears only once the file is
    complete (it is written under another name, then renamed), so the page and the server
    see either the whole video or none. With ``store`` the video is registered when it is
    ready; without, its path is registered at once and the file appears later (the page
    and the server treat a registered video whose file is missing as not there yet).

    Other environments (and ``background=False``) get the video rendered in the call, as
    before.

    Args:
        problem: the experiment's problem; only problems with an environment (``.env``)
            have videos, others get none.
        folder: where the ``iteration_0007.mp4`` files (four-digit iteration numbers) go.
        rerun: run the episode again before rendering (needed when episodes were
            evaluated in a batch, so the environment's last episode is another one; the
            episode is seeded by its iteration, so it is the same episode).
        poses: write the poses artifact where the environment has one.
        background: make the video in the background (default: when poses are written).
        store: the experiment's store, to register background videos when they are ready.
    """

    def __init__(
        self,
        problem: Any,
        folder: str | Path,
        *,
        rerun: bool = False,
        poses: bool = True,
        background: bool | None = None,
        store: Any = None,
    ):
        self.problem = problem
        self.folder = Path(folder)
        self.rerun = bool(rerun)
        self.poses = bool(poses)
        self.background = background
        self.store = store
        self._pending: list[Any] = []
        self._blob: bytes | None = None
        self._key = f"{os.getpid()}-{id(self)}-{time.time_ns()}"
        #: Seconds per part of the last call (``poses``, ``video`` when made in the call).
        self.timings: dict[str, float] = {}
        #: Background videos that failed: ``(iteration, message)``.
        self.failures: list[tuple[int, str]] = []

    @property
    def has_video(self) -> bool:
        return getattr(self.problem, "env", None) is not None

    @property
    def has_poses(self) -> bool:
        from gains_gym.web.poses import has_poses

        return self.poses and self.has_video and has_poses(self.problem.env)

    def __call__(self, iteration: int, gains: np.ndarray, evaluation: Any) -> dict[str, Path]:
        if not self.has_video:
            return {}
        if self.rerun:
            self.problem.evaluate(gains, iteration=iteration)
        space = self.problem.space
        env = self.problem.env
        files: dict[str, Path] = {}
        self.timings = {}
        traj = getattr(env.unwrapped, "last_trajectory", None)
        if self.has_poses and traj is not None:
            from gains_gym.web.poses import write_poses

            t0 = time.perf_counter()
            path = write_poses(env, traj, self.folder / f"iteration_{iteration:04d}.poses.json")
            self.timings["poses"] = time.perf_counter() - t0
            if path is not None:
                files["poses"] = path
        video = self.folder / f"iteration_{iteration:04d}.mp4"
        lines = overlay_lines(
            space.as_dict(gains), evaluation.metrics, title=f"episode {iteration + 1}"
        )
        background = ("poses" in files) if self.background is None else bool(self.background)
        if background and traj is not None:
            self._submit(iteration, env, traj, video, lines)
            if self.store is None:
                files["video"] = video  # registered now; the file appears when complete
            return files
        t0 = time.perf_counter()
        frames = episode_frames(env)
        if frames:
            rate = float(env.unwrapped.metadata.get("render_fps", 30))
            files["video"] = write_video(frames, video, fps=rate, lines=lines)
        self.timings["video"] = time.perf_counter() - t0
        return files

    def _env_blob(self, env: Any) -> bytes:
        if self._blob is None:
            import copy
            import pickle

            light = copy.copy(env.unwrapped)  # its settings, without the last episode
            light.last_trajectory = None
            light._frames = []
            light.__dict__.pop("_gains_poses_plant", None)
            self._blob = pickle.dumps(light)
        return self._blob

    def _submit(self, iteration: int, env: Any, traj: Any, path: Path, lines: list[str]) -> None:
        rate = float(env.unwrapped.metadata.get("render_fps", 30))
        path.parent.mkdir(parents=True, exist_ok=True)
        future = _background_worker().submit(
            self._key,
            self._env_blob(env),
            np.array(traj.t, dtype=float),
            np.array(traj.q, dtype=float),
            str(path),
            list(lines),
            rate,
        )

        finished = threading.Event()  # set once the video is registered (or failed)

        def done(f: Any) -> None:
            try:
                self._done(iteration, f)
            finally:
                finished.set()

        self._pending = [e for e in self._pending if not e.is_set()] + [finished]
        future.add_done_callback(done)

    def _done(self, iteration: int, f: Any) -> None:
        if f.cancelled():
            return
        error = f.exception()
        if error is not None:
            self.failures.append((iteration, f"{type(error).__name__}: {error}"))
            warnings.warn(
                f"The video of episode {iteration + 1} failed ({error}); the page shows "
                f"its poses only.",
                RuntimeWarning,
                stacklevel=1,
            )
            return
        if self.store is not None:
            try:
                self.store.add_artifact(iteration, "video", f.result())
            except Exception as exc:  # the store closed: the file stays in the folder
                self.failures.append((iteration, f"not registered: {exc}"))

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the background videos (made and registered); whether all are done."""
        deadline = None if timeout is None else time.monotonic() + timeout
        for finished in list(self._pending):
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            if not finished.wait(left):
                return False
        return True

    def close(self) -> None:
        """Wait for the background videos (they are finished, not abandoned)."""
        self.wait()


if __name__ == "__main__":  # pragma: no cover (the background worker)
    import sys

    if sys.argv[1:] == ["--worker"]:
        _worker_main()
