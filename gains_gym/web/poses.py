"""An episode's poses for the page: the bodies as line segments, ~30 frames a second.

The page draws these on a canvas (``viewer.js``) as soon as the simulation ends, instead
of waiting for the episode's MP4 (rendered and encoded in the background, see
:class:`gains_gym.video.EpisodeRecorder`). They are computed from the recorded trajectory
(``traj.q``) by MuJoCo's forward kinematics (``mj_kinematics``) on the same model the
video is rendered from, so the drawing shows the simulated robot, not a guess.

The JSON (``format`` ``"gains-gym-poses"``, ``version`` 1)::

    robot       "amber" | "cassie" | the environment's class name
    planar      true when the robot moves in the x-z plane only (AMBER): a side view
    fps, duration, t[k]
    segments    [{name, leg: "left" | "right" | null, kind: "link" | "limb", width [m]}]
                "link": from a body's joint point (its frame origin) to a child's joint
                point; "limb": a capsule, cylinder or box of the body (its two end points; a
                box along its longest side)
    feet        [{name, leg, radius [m]}]: the foot points (the sites named foot, toe or
                heel; ``radius``: the sphere around the point, so its lowest point is
                ``z - radius``)
    ground      [[x, z], ...]: the ground's profile along x at y = 0 over the episode
    frames[k]   {"s": [x0, y0, z0, x1, y1, z1, ...] (6 per segment),
                 "f": [x, y, z, ...] (3 per foot), "base": [x, y, z],
                 "floor": the ground's height under the base}
    bounds      {"x": [lo, hi], "y": [lo, hi], "z": [lo, hi]} of everything drawn

Coordinates are MuJoCo world coordinates [m], rounded to 0.1 mm.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["POSES_FORMAT", "plant_of", "episode_poses", "write_poses", "has_poses"]

POSES_FORMAT = "gains-gym-poses"
POSES_VERSION = 1
FPS = 30.0

_CAPSULE, _CYLINDER, _SPHERE, _BOX = 3, 5, 2, 6


def _limb(m: Any, g: int) -> tuple[int, float, float]:
    """``(axis, half length, width)`` of a capsule, cylinder or box geom drawn as a segment
    (a box along its longest side)."""
    size = np.asarray(m.geom_size[g], dtype=float)
    if int(m.geom_type[g]) == _BOX:
        axis = int(np.argmax(size))
        return axis, float(size[axis]), 2.0 * float(np.sort(size)[1])
    return 2, float(size[1]), 2.0 * float(size[0])


_GROUND_PREFIX = "floor"


def _leg(name: str) -> str | None:
    low = name.lower()
    if "left" in low:
        return "left"
    if "right" in low:
        return "right"
    return None


def plant_of(env: Any) -> tuple[Any, str, bool] | None:
    """``(MjModel, robot name, planar)`` the environment's videos are rendered from, or
    ``None`` for an environment this module does not know (its episodes have no poses)."""
    base = getattr(env, "unwrapped", env)
    cached = getattr(base, "_gains_poses_plant", None)
    if cached is not None:
        return cached
    name = type(base).__name__
    if name == "AmberGainsEnv":
        from robots.amber.model import load_plant

        plant = (load_plant(arena=base.config.arena)[0], "amber", True)
    elif name == "CassieGainsEnv":
        from robots.cassie.simulate import plant_model

        plant = (base._model or plant_model(base.arena), "cassie", False)
    else:
        return None
    try:
        base._gains_poses_plant = plant
    except AttributeError:  # pragma: no cover (an env with __slots__)
        pass
    return plant


def has_poses(env: Any) -> bool:
    """Whether :func:`episode_poses` can draw ``env``'s episodes."""
    return env is not None and plant_of(env) is not None


def _ground_height(m: Any, d: Any, x: float, y: float, top: float, robot: set[int]) -> float:
    """The height of the highest ground geom under ``(x, y)`` (rays skip robot geoms)."""
    import mujoco

    geomid = np.zeros(1, dtype=np.int32)
    z = top
    for _ in range(16):
        dist = mujoco.mj_ray(
            m, d, np.array([x, y, z]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geomid
        )
        if dist < 0:
            return 0.0
        hit = z - dist
        if int(geomid[0]) not in robot:
            return float(hit)
        z = hit - 1e-4
    return 0.0


def _positions(m: Any, traj: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(t (N,), q (N, nq))`` of ``traj``, checked against ``m``; a diverged episode's
    non-finite rows repeat the last finite pose."""
    t = np.asarray(traj.t, dtype=float)
    q = np.asarray(traj.q, dtype=float)
    if q.ndim != 2 or q.shape[1] != m.nq or len(t) != len(q):
        raise ValueError(f"trajectory q {q.shape} does not fit the model (nq = {m.nq}).")
    if len(t) == 0:
        raise ValueError("an empty trajectory has no poses.")
    q = q.copy()
    for k in range(len(q)):
        if not np.all(np.isfinite(q[k])):
            q[k] = q[k - 1] if k > 0 else np.nan_to_num(q[k])
    return t, q


def _frame_picks(t: np.ndarray, fps: float) -> tuple[list[int], float]:
    """The samples nearest to 0, 1/fps, 2/fps, ... (the video's frames), and the frame rate
    they give [Hz]."""
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0 / fps
    every = max(1, int(round(1.0 / (fps * dt)))) if dt > 0 else 1
    return list(range(0, len(t), every)), (round(1.0 / (every * dt), 6) if dt > 0 else fps)


class _Skeleton:
    """What is drawn of a model: ``links`` (parent, child) body pairs, ``limbs`` (geoms drawn
    as segments), ``feet_sites``, and their JSON descriptions ``segments`` and ``feet``."""

    def __init__(self, m: Any):
        import mujoco

        def name(kind: Any, i: int) -> str:
            return mujoco.mj_id2name(m, kind, i) or ""

        body, geom, site = (
            mujoco.mjtObj.mjOBJ_BODY,
            mujoco.mjtObj.mjOBJ_GEOM,
            mujoco.mjtObj.mjOBJ_SITE,
        )
        names = [name(body, b) or f"body{b}" for b in range(m.nbody)]
        # Segments: every parent-child link (joint point to joint point), then each body's
        # capsules and cylinders (visual ones where a body has visual and collision ones).
        self.links = [
            (int(m.body_parentid[b]), b) for b in range(1, m.nbody) if int(m.body_parentid[b]) != 0
        ]
        self.limbs: list[int] = []
        for b in range(1, m.nbody):
            geoms = [
                g
                for g in range(m.body_geomadr[b], m.body_geomadr[b] + m.body_geomnum[b])
                if int(m.geom_type[g]) in (_CAPSULE, _CYLINDER, _BOX)
            ]
            visual = [g for g in geoms if "collision" not in name(geom, g)]
            self.limbs += visual or geoms
        self.segments = [
            {"name": f"{names[p]}-{names[c]}", "leg": _leg(names[p]), "kind": "link", "width": 0.01}
            for p, c in self.links
        ] + [
            {
                "name": name(geom, g) or names[m.geom_bodyid[g]],
                "leg": _leg(names[int(m.geom_bodyid[g])]),
                "kind": "limb",
                "width": round(_limb(m, g)[2], 4),
            }
            for g in self.limbs
        ]
        self.feet_sites = [
            s for s in range(m.nsite) if any(w in name(site, s) for w in ("foot", "toe", "heel"))
        ]
        self.feet = [
            {"name": mujoco.mj_id2name(m, site, s), "leg": _leg(name(site, s)),
             "radius": round(_site_radius(m, s), 4)}
            for s in self.feet_sites
        ]  # fmt: skip


def _site_radius(m: Any, site: int) -> float:
    """The radius of a sphere geom of the site's body centred on the site, else 0 [m]."""
    b = int(m.site_bodyid[site])
    for g in range(m.body_geomadr[b], m.body_geomadr[b] + m.body_geomnum[b]):
        if int(m.geom_type[g]) == _SPHERE and np.allclose(
            m.geom_pos[g], m.site_pos[site], atol=1e-6
        ):
            return float(m.geom_size[g][0])
    return 0.0


def _frames(
    m: Any, d: Any, q: np.ndarray, picks: list[int], skeleton: _Skeleton, robot_geoms: set[int]
) -> tuple[list[dict], np.ndarray, np.ndarray]:
    """The frames of the samples ``picks`` of ``q`` (see the module docstring) and the
    lower and upper corners ``(3,)`` of everything they draw [m]."""
    import mujoco

    frames = []
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    root = 1 if m.nbody > 1 else 0
    for k in picks:
        d.qpos[:] = q[k]
        mujoco.mj_kinematics(m, d)
        pts = []
        for p, c in skeleton.links:
            pts += [d.xpos[p], d.xpos[c]]
        for g in skeleton.limbs:
            axis_index, half, _ = _limb(m, g)
            axis = d.geom_xmat[g].reshape(3, 3)[:, axis_index] * half
            pts += [d.geom_xpos[g] - axis, d.geom_xpos[g] + axis]
        seg = np.array(pts).reshape(-1, 3) if pts else np.zeros((0, 3))
        foot = np.array([d.site_xpos[s] for s in skeleton.feet_sites]).reshape(-1, 3)
        both = np.vstack([seg, foot])
        if len(both):
            lo, hi = np.minimum(lo, both.min(0)), np.maximum(hi, both.max(0))
        top = float(both[:, 2].max()) + 1.0 if len(both) else 2.0
        base = d.xpos[root]
        floor = _ground_height(m, d, float(base[0]), float(base[1]), top, robot_geoms)
        frames.append(
            {
                "s": np.round(seg.ravel(), 4).tolist(),
                "f": np.round(foot.ravel(), 4).tolist(),
                "base": np.round(base, 4).tolist(),
                "floor": round(floor, 4),
            }
        )
    return frames, lo, hi


def _ground_profile(
    m: Any, d: Any, q0: np.ndarray, lo: np.ndarray, hi: np.ndarray, robot_geoms: set[int]
) -> list[list[float]]:
    """The ground's profile ``[[x, z], ...]`` along the walk (x at y = 0), 5 cm apart, 1 m
    beyond each end of ``lo[0] .. hi[0]``, with the robot at ``q0`` [m]."""
    import mujoco

    d.qpos[:] = q0
    mujoco.mj_kinematics(m, d)
    x0, x1 = float(lo[0]) - 1.0, float(hi[0]) + 1.0
    top = float(hi[2]) + 1.0
    return [
        [round(float(x), 4), round(_ground_height(m, d, float(x), 0.0, top, robot_geoms), 4)]
        for x in np.arange(x0, x1 + 0.05, 0.05)
    ]


def episode_poses(env: Any, traj: Any, *, fps: float = FPS) -> dict[str, Any] | None:
    """The poses of ``traj`` (an episode of ``env``) as a JSON-ready dict (see the module's
    docstring), or ``None`` when ``env`` has no known model."""
    import mujoco

    plant = plant_of(env)
    if plant is None:
        return None
    m, robot, planar = plant
    d = mujoco.MjData(m)
    t, q = _positions(m, traj)
    picks, frame_rate = _frame_picks(t, fps)
    skeleton = _Skeleton(m)
    robot_geoms = {g for g in range(m.ngeom) if int(m.geom_bodyid[g]) != 0}
    frames, lo, hi = _frames(m, d, q, picks, skeleton, robot_geoms)
    ground = _ground_profile(m, d, q[picks[0]], lo, hi, robot_geoms)
    gz = [g[1] for g in ground]
    lo[2], hi[2] = min(lo[2], min(gz)), max(hi[2], max(gz))
    duration = float(t[picks[-1]] - t[0]) if len(picks) > 1 else 0.0
    return {
        "format": POSES_FORMAT,
        "version": POSES_VERSION,
        "robot": robot,
        "planar": bool(planar),
        "fps": frame_rate,
        "duration": round(duration, 6),
        "t": [round(float(t[k] - t[0]), 5) for k in picks],
        "segments": skeleton.segments,
        "feet": skeleton.feet,
        "ground": ground,
        "frames": frames,
        "bounds": {
            a: [round(float(lo[i]), 4), round(float(hi[i]), 4)] for i, a in enumerate("xyz")
        },
    }


def write_poses(env: Any, traj: Any, path: str | Path, **kwargs: Any) -> Path | None:
    """Write :func:`episode_poses` as JSON at ``path`` (atomically: a half-written file
    never carries the final name); ``None`` (nothing written) without a known model."""
    poses = episode_poses(env, traj, **kwargs)
    if poses is None:
        return None
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".part" + path.suffix)
    text = json.dumps(poses, allow_nan=False, separators=(",", ":"), default=_finite)
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
    return path


def _finite(value: Any) -> Any:  # pragma: no cover (numpy scalars that slipped through)
    v = float(value)
    return v if math.isfinite(v) else None
