"""``gains_gym/CassieGains-v0``: one episode of Cassie walking under 12 ID-CLF-QP+ gains.

One step = one episode: the gains (the paper's a1..a12, bounds of ``cassie_space()``)
set the tuned Q entries; Cassie walks in MuJoCo for ``duration`` seconds following a
velocity-command schedule (like an operator's joystick); the observation is a vector of
named metrics (:attr:`CassieGainsEnv.metric_names`), the reward a weighted sum of named
terms (:data:`DEFAULT_REWARD`), and ``info`` carries every metric, the reward terms and
(optionally) the wall-clock split and the trajectory.

Metrics (units):
    ``tuned_rms`` / ``untuned_rms``: RMS of the position errors of the six tuned outputs
    and of the three fixed ones [rad or m]; ``torque_chatter``: root mean square over ticks
    of the second difference of the torque vector (its norm) [N m]; ``torque_tv``: torque total
    variation per second [N m / s]; ``base_drift``: final distance of the pelvis from where
    the commanded velocity would have taken it [m]; ``yaw_drift``: final heading error
    [rad]; ``velocity_error``: RMS of step-average velocity minus command [m/s];
    ``impact_velocity``: mean swing-foot speed at strike [m/s]; ``landing_speed``: mean
    downward speed of the swing toe at strike [m/s]; ``strike_phase``: mean step phase at
    strike [-] (1: when the gait lands; below 1: early); ``fell``: 0/1;
    ``qp_failures``: failed QP ticks; ``walked_time`` [s]; ``walked_fraction``: walked
    time over the episode's duration; ``speed``: average forward speed [m/s]; ``steps``;
    ``recenters``: how often a person would have had to recenter the robot (it wandered
    :data:`RECENTER_RADIUS` from where the joystick would have taken it, or turned
    :data:`RECENTER_HEADING` away from its heading; :func:`recenter_count`);
    ``pushes``, ``pushes_survived``, ``push_survival``, ``fell_after_push``
    (:func:`robots.pushes.push_outcomes`); ``estimator_tilt_error`` [rad] and
    ``estimator_velocity_error`` [m/s]: RMS of the estimator's pelvis tilt and velocity
    errors (0 without an estimator); ``slips``, ``slip_distance`` [m], ``scuffs``,
    ``speed_kept``: how the walk coped with the ground
    (:func:`gains_gym.ground_metrics.ground_metrics`).

:func:`cassie_outcome` names an episode ``walk``, ``chatter``, ``wander`` or ``fall``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from gains_core import values
from gains_core.spaces import cassie_space
from gains_gym.envs.base import GainsEnv, dataclass_option, episode_seed
from gains_gym.metrics import ScoreTerms, walking_metrics
from robots.arenas import as_arena
from robots.trajectory import Trajectory

__all__ = [
    "CassieGainsEnv",
    "cassie_outcome",
    "recenter_count",
    "OUTCOMES",
    "CHATTER_THRESHOLD",
    "SATURATION_LIMIT",
    "RECENTER_RADIUS",
    "RECENTER_HEADING",
    "DEFAULT_REWARD",
    "DEFAULT_COMMAND",
    "DEFAULT_UTILITY_WEIGHTS",
    "DEFAULT_LABEL_THRESHOLDS",
    "cassie_metrics",
    "BAD_GAINS",
    "PAPER_GAINS_IN_BOX",
]

#: The stream of an episode's seed that draws its pushes.
PUSH_STREAM = 0x9053

#: The default velocity command of an episode: stand-in-place walking, 0.3 m/s forward
#: from 2 s, back to walking in place from 6 s (rows of ``(t_start, vx, vy)``).
DEFAULT_COMMAND = ((0.0, 0.0, 0.0), (2.0, 0.3, 0.0), (6.0, 0.0, 0.0))

#: The hidden utility of the default synthetic operator (for ``MetricUtility``): a person
#: who dislikes torque chatter (and motors banging against their limits), violent impacts,
#: a sluggish response to the joystick, drift of the floating base and having to recenter
#: the robot, and falls (the paper's criteria), and watches how well the tuned outputs are
#: tracked. ``walked_fraction`` (1 for a whole episode) carries the offset. The weights are
#: the earlier ones plus ``saturation_fraction`` and ``recenters``, which the hardware model
#: made matter (a motor at its bound 20 % of the time costs 2, one recentering 1); the
#: landscape over the box is in ``benchmarks/cassie_landscape.py``'s output.
DEFAULT_UTILITY_WEIGHTS: dict[str, float] = {
    "walked_fraction": 11.0,
    "tuned_rms": -100.0,
    "torque_chatter": -1.0,
    "saturation_fraction": -10.0,
    "impact_velocity": -3.0,
    "velocity_error": -10.0,
    "base_drift": -2.0,
    "recenters": -1.0,
    "fell": -5.0,
}

#: The synthetic operator's ordinal thresholds for this utility, calibrated on the
#: landscape under the default hardware (``python benchmarks/cassie_landscape.py``, seed 0:
#: 116 actions of the box, 10 s on :data:`DEFAULT_COMMAND`): "very bad" below -10 (about
#: the worst third: falls, heavy chatter and saturation), "very good" above -3 (the top
#: cluster, about 5 % of the box: walking without chatter; the paper's gains -2.1, the
#: next action below the cluster -3.9, the median -8.2).
DEFAULT_LABEL_THRESHOLDS = (-10.0, -3.0)

#: The default reward: the same named terms plus the untracked outputs and QP failures
#: (higher is better).
DEFAULT_REWARD = ScoreTerms(
    {
        **DEFAULT_UTILITY_WEIGHTS,
        "untuned_rms": -20.0,
        "qp_failures": -0.001,
    }
)

#: A deliberately bad corner of the paper's box: every Q entry at its lower bound.
BAD_GAINS = cassie_space().low
#: The paper's learned gains clipped into the paper's box: its learned a2 = 1700 lies
#: below its own bound [2000, 12000], so the environment (which enforces the box) takes
#: a2 = 2000; ``robots.cassie.simulate`` accepts the exact published vector.
PAPER_GAINS_IN_BOX = np.clip(
    np.array([2400, 1700, 4200, 5600, 1700, 1200, 27, 40, 120, 56, 17, 7], dtype=float),
    cassie_space().low,
    cassie_space().high,
)


#: What a person would call an episode (the paper's Cassie experiment: "significant torque
#: chatter and wandering, with the user having to regularly intervene to recenter").
OUTCOMES = ("walk", "chatter", "wander", "fall")
#: Torque chatter (RMS of the torque vector's tick-to-tick second difference) above which a
#: gait chatters [N m]: 1.5 times the paper's learned gains' on the default command under the
#: default hardware (5.8 N m); the box's stiff corner reaches 12.5.
CHATTER_THRESHOLD = 8.7
#: A motor at its torque bound more than this fraction of the time chatters (bang-bang).
SATURATION_LIMIT = 0.05
#: A person recenters the robot when it is this far from where the joystick would have
#: taken it since the last recentering [m] (*a modelling guess*: a step and a half) ...
RECENTER_RADIUS = 0.5
#: ... or has turned this far from the heading it had then [rad] (20 deg, a guess).
RECENTER_HEADING = float(np.deg2rad(20.0))


def _yaw(q: np.ndarray) -> np.ndarray:
    """Heading [rad] of MuJoCo quaternions ``q[:, 3:7]`` ``(N,)``."""
    w, x, y, z = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def recenter_count(
    t: np.ndarray,
    xy: np.ndarray,
    yaw: np.ndarray,
    command: np.ndarray,
    *,
    radius: float = RECENTER_RADIUS,
    heading: float = RECENTER_HEADING,
    every: int = 10,
) -> int:
    """How often a person would recenter a wandering robot.

    From each recentering (the first at the start), the place the robot should be moves
    with the joystick's command (``command (N, 2)`` [m/s] in the heading the robot had
    then); when the true pelvis ``xy (N, 2)`` is ``radius`` [m] from it, or the true
    heading ``yaw (N,)`` is ``heading`` [rad] from the heading then, the person recenters:
    the count goes up and the reference restarts where the robot is. Checked every
    ``every`` ticks.
    """
    n = len(t)
    if n < 2:
        return 0
    count = 0
    ref = xy[0].astype(float).copy()
    ref_yaw = float(yaw[0])
    last = 0
    for k in range(every, n, every):
        dt = float(t[k] - t[last])
        c, s = np.cos(ref_yaw), np.sin(ref_yaw)
        vx, vy = command[last]
        ref += dt * np.array([c * vx - s * vy, s * vx + c * vy])
        last = k
        turned = abs(float(np.arctan2(np.sin(yaw[k] - ref_yaw), np.cos(yaw[k] - ref_yaw))))
        if np.hypot(*(xy[k] - ref)) > radius or turned > heading:
            count += 1
            ref = xy[k].astype(float).copy()
            ref_yaw = float(yaw[k])
    return count


def cassie_outcome(
    metrics: Mapping[str, float],
    *,
    chatter_threshold: float = CHATTER_THRESHOLD,
    saturation_limit: float = SATURATION_LIMIT,
) -> str:
    """One of :data:`OUTCOMES`: ``fall`` (fell or diverged), ``chatter`` (torque chatter
    above ``chatter_threshold`` [N m] or a motor at its bound more than
    ``saturation_limit`` of the time), ``wander`` (a person had to recenter it), ``walk``."""
    if metrics["fell"] or metrics["diverged"]:
        return "fall"
    if (
        metrics["torque_chatter"] > chatter_threshold
        or metrics["saturation_fraction"] > saturation_limit
    ):
        return "chatter"
    if metrics["recenters"] >= 1:
        return "wander"
    return "walk"


def cassie_metrics(traj: Trajectory) -> dict[str, float]:
    """The named metrics of one Cassie episode (see the module docstring)."""
    from robots.pushes import push_outcomes

    out = walking_metrics(traj)
    n = len(traj.t)
    tuned = np.asarray(traj.extra.get("tuned_y", np.zeros((0, 6))))
    untuned = np.asarray(traj.extra.get("untuned_y", np.zeros((0, 3))))
    duration = float(traj.extra.get("duration", max(traj.duration, 1e-9)))
    out["walked_fraction"] = float(min(out["walked_time"] / duration, 1.0))
    out["tuned_rms"] = float(np.sqrt(np.mean(tuned**2))) if tuned.size else 0.0
    out["untuned_rms"] = float(np.sqrt(np.mean(untuned**2))) if untuned.size else 0.0
    cmd = np.asarray(traj.extra.get("command", np.zeros((n, 2))))
    commanded = np.zeros(2)  # where the joystick would have taken the pelvis [m]
    if n > 1:
        dt = float(np.median(np.diff(traj.t)))
        commanded = np.cumsum(cmd, axis=0)[-1] * dt
        target = traj.base[0, :2] + commanded
        out["base_drift"] = float(np.linalg.norm(traj.base[-1, :2] - target))
        w, x, y, z = traj.q[-1, 3:7]
        out["yaw_drift"] = float(abs(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))))
    else:
        out["base_drift"] = out["yaw_drift"] = 0.0
    step_v = np.asarray(traj.extra.get("step_velocity", np.zeros((0, 2))))
    if len(step_v) and len(traj.impacts):
        idx = np.clip(np.searchsorted(traj.t, traj.impacts[: len(step_v)]) - 1, 0, n - 1)
        err = step_v - cmd[idx]
        out["velocity_error"] = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    else:
        out["velocity_error"] = float(np.linalg.norm(cmd[0])) if n else 0.0
    if traj.fell or traj.diverged:
        out["velocity_error"] = max(out["velocity_error"], 1.0)
    out["recenters"] = (
        float(recenter_count(traj.t, traj.base[:, :2], _yaw(traj.q), cmd)) if n > 1 else 0.0
    )
    vz = np.asarray(traj.extra.get("impact_vertical_velocity", np.zeros(0)))
    out["landing_speed"] = float(np.mean(-vz)) if vz.size else 0.0
    phase = np.asarray(traj.extra.get("impact_phase", np.zeros(0)))
    out["strike_phase"] = float(np.mean(phase)) if phase.size else 0.0
    end = float(traj.t[-1]) if n else 0.0
    out.update(push_outcomes(traj.extra.get("pushes", []), end_time=end, fell=bool(traj.fell)))
    out.update(_estimator_errors(traj))
    out.update(_ground(traj, commanded))
    for k, v in out.items():
        if not np.isfinite(v):
            out[k] = 1e6
    return out


def _ground(traj: Trajectory, commanded: np.ndarray) -> dict[str, float]:
    """Slips, scuffs and the speed kept along the ``commanded`` displacement (2,) [m]
    (ground_metrics)."""
    from gains_gym.ground_metrics import ground_metrics

    n = len(traj.t)
    feet = np.asarray(traj.extra.get("stance_foot_xy", np.zeros((n, 2))))
    if n < 2 or len(feet) != n:
        return ground_metrics(traj, horizontal=np.zeros((n, 2)), distance=0.0,
                              expected_distance=0.0)  # fmt: skip
    expected = commanded
    length = float(np.linalg.norm(expected))
    made = traj.base[-1, :2] - traj.base[0, :2]
    along = float(made @ expected / length) if length > 0 else 0.0
    return ground_metrics(traj, horizontal=feet, distance=along, expected_distance=length)


def _estimator_errors(traj: Trajectory) -> dict[str, float]:
    """RMS tilt [rad] and pelvis velocity [m/s] errors of what the controller read."""
    if not traj.extra.get("estimator") or len(traj.t) < 2:
        return {"estimator_tilt_error": 0.0, "estimator_velocity_error": 0.0}
    from robots.cassie.dynamics import mujoco_to_pinocchio

    cq = np.asarray(traj.extra["controller_q"])
    cv = np.asarray(traj.extra["controller_v"])
    # the controller read the state before each step; traj.q holds the state after it
    tilt, vel = [], []
    for k in range(1, len(traj.t), 20):
        q, v = mujoco_to_pinocchio(traj.q[k - 1], traj.v[k - 1])
        za = _up(q[3:7])
        zb = _up(cq[k, 3:7])
        tilt.append(float(np.arccos(np.clip(za @ zb, -1.0, 1.0))))
        vel.append(float(np.linalg.norm(v[:3] - cv[k, :3])))
    return {
        "estimator_tilt_error": float(np.sqrt(np.mean(np.square(tilt)))),
        "estimator_velocity_error": float(np.sqrt(np.mean(np.square(vel)))),
    }


def _up(quat_xyzw: np.ndarray) -> np.ndarray:
    """The world's up axis seen in the pelvis frame, of a Pinocchio quaternion (x, y, z, w)."""
    x, y, z, w = quat_xyzw / np.linalg.norm(quat_xyzw)
    return np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])


class CassieGainsEnv(GainsEnv):
    """Cassie under the ID-CLF-QP+ with 12 tuned Q entries; one step = one episode.

    Args:
        duration: episode length [s].
        command: velocity command: ``(vx, vy)`` [m/s], or a
            :class:`robots.cassie.simulate.VelocitySchedule`, or a sequence of
            ``(t_start, vx, vy)`` segments (default :data:`DEFAULT_COMMAND`).
        score: the reward (default :data:`DEFAULT_REWARD`).
        library: path of a gait library file (default: the package's).
        hardware: sensing, actuation and plant deviations: a preset name (``"lab"``, the
            default: Cassie's published hardware figures; ``"ideal"``: the controller reads
            the exact state and its model is the plant; ``"harsh"``), a
            :class:`robots.cassie.hardware.HardwareModel`, or a mapping of its fields
            (changes to ``lab``).
        pushes: pushes on the pelvis: ``None`` (none), a :class:`robots.pushes.PushPlan`
            or a mapping of its fields (e.g. ``{"impulse": 30, "directions": [90]}``), drawn
            from the episode's seed.
        terrain: the ground (:mod:`robots.arenas`): ``"flat"`` (default), ``"slope"``,
            ``"rough"``, ``"step"``, ``"curb"``, a mapping ``{"kind": ..., **fields}``
            (e.g. ``{"kind": "rough", "amplitude": 0.02, "seed": 3}``) or an
            :class:`robots.arenas.Arena`; the controller assumes flat ground, as on the
            real robot.
        qp_interior_shortcut: take the condensed QP's unconstrained minimizer when it is
            feasible (then it is the QP's exact solution) and call PIQP only otherwise;
            ticks about 1.5 times faster while the torques stay inside their bounds, the
            same walk up to the solver's tolerance; off by default.
        render_mode: ``None``, ``"rgb_array"`` or ``"rgb_array_list"``.
        return_trajectory: put the trajectory in ``info["trajectory"]``.
        timings_in_info: keep the wall-clock split in ``info["timings"]`` (off by default so
            that an episode's ``info`` is deterministic, as Gymnasium's checker requires;
            ``env.last_trajectory.timings`` always has it).
    """

    metric_names = (
        "tuned_rms",
        "untuned_rms",
        "torque_chatter",
        "torque_tv",
        "base_drift",
        "yaw_drift",
        "velocity_error",
        "impact_velocity",
        "fell",
        "qp_failures",
        "walked_time",
        "walked_fraction",
        "speed",
        "steps",
        "saturation_fraction",
        "recenters",
        "pushes",
        "push_survival",
        "fell_after_push",
        "estimator_tilt_error",
        "estimator_velocity_error",
        "slips",
        "slip_distance",
        "scuffs",
        "speed_kept",
    )
    default_utility_weights = DEFAULT_UTILITY_WEIGHTS
    default_label_thresholds = DEFAULT_LABEL_THRESHOLDS

    def __init__(
        self,
        *,
        duration: float = 10.0,
        command: Any = DEFAULT_COMMAND,
        score: ScoreTerms | None = None,
        library: str | Path | None = None,
        hardware: Any = "lab",
        pushes: Any = None,
        terrain: Any = "flat",
        qp_interior_shortcut: bool = False,
        render_mode: str | None = None,
        return_trajectory: bool = False,
        timings_in_info: bool = False,
    ):
        from robots.cassie.gait_library import LIBRARY_PATH, GaitLibrary
        from robots.cassie.hardware import PRESETS, HardwareModel
        from robots.cassie.simulate import VelocitySchedule
        from robots.pushes import as_push_plan

        super().__init__(
            cassie_space(),
            score or DEFAULT_REWARD,
            render_mode=render_mode,
            return_trajectory=return_trajectory,
            timings_in_info=timings_in_info,
        )
        self.duration = values.positive("duration [s]", duration)
        self.command = VelocitySchedule.of(command)
        self.library = GaitLibrary.load(library or LIBRARY_PATH)
        self.command.check_within(self.library)
        self.hardware = dataclass_option(hardware, HardwareModel, "hardware", PRESETS)
        self.pushes = as_push_plan(pushes, body="pelvis", directions=(0.0, 90.0, 180.0, 270.0))
        self.arena = as_arena(terrain)
        self.qp_interior_shortcut = values.flag("qp_interior_shortcut", qp_interior_shortcut)
        self._model = None
        self._dynamics = None

    def _simulate(self, gains: np.ndarray) -> Trajectory:
        from robots.cassie.controller import ControllerConfig
        from robots.cassie.dynamics import CassieDynamics
        from robots.cassie.simulate import plant_model, simulate
        from robots.pushes import PushSchedule

        if self._model is None:
            self._model = plant_model(self.arena)
            self._dynamics = CassieDynamics()
        seed = episode_seed(self.np_random)
        pushes = None
        if self.pushes is not None:
            pushes = PushSchedule.random(self.pushes, np.random.default_rng([seed, PUSH_STREAM]))
        return simulate(
            gains,
            duration=self.duration,
            command=self.command,
            library=self.library,
            model=self._model,
            dynamics=self._dynamics,
            hardware=self.hardware,
            seed=seed,
            pushes=pushes,
            arena=self.arena,
            config=ControllerConfig(qp_interior_shortcut=self.qp_interior_shortcut),
        )

    def _metrics(self, traj: Trajectory) -> dict[str, float]:
        return cassie_metrics(traj)

    def _render_frames(self, traj: Trajectory) -> list[np.ndarray]:
        import mujoco

        from robots.cassie.simulate import plant_model

        m = self._model or plant_model(self.arena)
        d = mujoco.MjData(m)
        frames = []
        every = max(1, int(round(1.0 / (self.metadata["render_fps"] * m.opt.timestep))))
        with mujoco.Renderer(m, 480, 640) as renderer:
            for k in range(0, len(traj.t), every):
                d.qpos[:] = traj.q[k]
                mujoco.mj_forward(m, d)
                renderer.update_scene(d, camera="track")
                frames.append(renderer.render().copy())
        return frames
