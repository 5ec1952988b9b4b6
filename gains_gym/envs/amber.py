"""``gains_gym/AmberGains-v0``: one episode of AMBER-3M walking under six CLF-QP+ gains.

One step = one episode: the gains (the paper's a1..a6, bounds of ``amber_space()``) set
``Q(a)``, ``epsilon`` and ``w_Vdot`` of the CLF-QP+; AMBER walks on ``terrain`` (flat by
default) in MuJoCo for ``duration`` seconds from ``initial_state`` (default: just after a
foot strike on the optimized gait's periodic orbit), through realistic sensing and actuation
(:class:`robots.amber.hardware.HardwareModel`). The observation is the vector of named
metrics :attr:`AmberGainsEnv.metric_names`; the reward is :data:`DEFAULT_REWARD`, a sum of
named terms; ``info`` holds every metric, the reward terms, the gains and (on request)
the trajectory.

Metrics (units), beyond :func:`gains_gym.metrics.walking_metrics` (which has
``torque_chatter``, the RMS of the torques' tick-to-tick second difference):
    ``speed_error``: ``|speed - gait speed|`` [m/s]; ``walked_fraction``: share of the
    episode walked before a fall [-]; ``scuffs``: times the swing foot touched the floor
    before the strike phase; ``tripped``: 1 if the robot fell within a step of a scuff;
    ``pushes``, ``push_survival``, ``fell_after_push``: what the pushes did
    (:func:`robots.pushes.push_outcomes`); ``slips``, ``slip_distance`` [m], ``speed_kept``:
    how the walk coped with the ground (:func:`gains_gym.ground_metrics.ground_metrics`).
    :func:`amber_outcome` names an episode walk / chatter / trip / fall.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from gains_core import values
from gains_core.errors import UnknownName
from gains_core.spaces import amber_space
from gains_gym.envs.base import GainsEnv, dataclass_option, episode_seed
from gains_gym.ground_metrics import ground_metrics
from gains_gym.metrics import ScoreTerms, walking_metrics
from robots.arenas import as_arena
from robots.trajectory import Trajectory

__all__ = [
    "AmberGainsEnv",
    "DEFAULT_REWARD",
    "DEFAULT_UTILITY_WEIGHTS",
    "PAPER_GAINS",
    "amber_metrics",
    "amber_outcome",
    "OUTCOMES",
    "CHATTER_THRESHOLD",
    "SATURATION_LIMIT",
]

#: The paper's learned best gains for AMBER (inside the paper's box).
PAPER_GAINS = np.array([750.0, 100.0, 300.0, 100.0, 0.125, 2.0])

#: Default reward: named terms over the metrics; higher is better, about 0.5 for a good
#: walk, below -4 for a fall.
DEFAULT_REWARD = ScoreTerms(
    {
        "tracking_rms": -20.0,  # 0.05 rad RMS error costs 1
        "torque_chatter": -0.05,  # 20 N m of second-difference RMS costs 1
        "saturation_fraction": -2.0,  # at a torque limit half of the time costs 1
        "speed_error": -1.0,  # [m/s]
        "fell": -5.0,
        "qp_failures": -0.001,  # per failed tick
    },
    offset=1.0,
)

#: Hidden utility of the default synthetic operator (for ``MetricUtility``): a person who
#: wants AMBER to walk without falling, to track its gait well and not to chatter, as in
#: the paper's AMBER experiment. A full walk earns 0.5 (``walked_fraction``), so the paper's
#: learned gains score about -0.3 ("very good" under the synthetic operator's default
#: thresholds -1.2, -0.6), the stiffest corner of the box about -1.4 and falls below -2.
DEFAULT_UTILITY_WEIGHTS: dict[str, float] = {
    "fell": -2.0,
    "walked_fraction": 0.5,
    "tracking_rms": -30.0,
    "torque_chatter": -0.1,
    "saturation_fraction": -1.0,
}


#: The stream of an episode's seed that draws its pushes.
PUSH_STREAM = 0x9053

#: What a person watching an episode would call it (the paper's AMBER experiment: "behavior
#: ranging from instantaneous torque chatter to induced tripping due to inferior output
#: tracking ... none of the initial sampled values led to unassisted walking").
OUTCOMES = ("walk", "chatter", "stall", "trip", "fall")
#: Torque chatter (RMS of the torque's tick-to-tick second difference, summed over joints)
#: above which a gait chatters [N m]: about twice the paper's learned gains' under the
#: default hardware.
CHATTER_THRESHOLD = 10.0
#: Fraction of the time at a torque limit above which a gait is not walking unassisted.
SATURATION_LIMIT = 0.1
#: A fall within this time after a scuff (the swing foot touching the floor before the
#: strike phase) is a trip [s]: about one step.
TRIP_WINDOW = 0.6
#: Fewer steps per second than this over a whole episode is a stall: the robot stopped
#: walking and stands or rocks in place (the gait makes 1.8 steps per second) [1/s].
MIN_STEP_RATE = 1.0


def amber_outcome(
    metrics: Mapping[str, float],
    *,
    chatter_threshold: float = CHATTER_THRESHOLD,
    saturation_limit: float = SATURATION_LIMIT,
) -> str:
    """Classify an episode into one of :data:`OUTCOMES` from its metrics.

    ``trip``: it fell within :data:`TRIP_WINDOW` of a scuff (poor swing-foot tracking);
    ``fall``: any other fall or a diverged simulation; ``stall``: it did not fall but made
    fewer than :data:`MIN_STEP_RATE` steps per second; ``chatter``: it walked the whole
    episode but its torque chatter exceeds ``chatter_threshold`` [N m] or a torque sat at
    its limit more than ``saturation_limit`` of the time; ``walk``: unassisted walking.
    """
    if metrics["fell"] or metrics["diverged"]:
        return "trip" if metrics.get("tripped", 0.0) else "fall"
    if metrics["steps"] < MIN_STEP_RATE * metrics["walked_time"]:
        return "stall"
    if (
        metrics["torque_chatter"] > chatter_threshold
        or metrics["saturation_fraction"] > saturation_limit
    ):
        return "chatter"
    return "walk"


def amber_metrics(traj: Trajectory, *, duration: float, gait_speed: float) -> dict[str, float]:
    """Named metrics of one AMBER episode (see the module docstring)."""
    from robots.pushes import push_outcomes

    out = walking_metrics(traj)
    end_time = float(traj.t[-1]) if len(traj.t) else 0.0
    out.update(push_outcomes(traj.extra.get("pushes", []), end_time=end_time, fell=traj.fell))
    scuffs = np.asarray(traj.extra.get("scuff_times", ()), dtype=float)
    out["tripped"] = float(bool(traj.fell) and bool(np.any(scuffs >= end_time - TRIP_WINDOW)))
    out["speed_error"] = abs(out["speed"] - gait_speed)
    n = len(traj.t)
    feet = np.asarray(traj.extra.get("stance_foot_xz", np.zeros((n, 2))))[:, :1]
    if len(feet) != n:
        feet = np.zeros((n, 1))
    distance = out["speed"] * out["walked_time"]
    out.update(ground_metrics(traj, horizontal=feet, distance=distance,
                              expected_distance=gait_speed * out["walked_time"]))  # fmt: skip
    out["walked_fraction"] = min(out["walked_time"] / duration, 1.0) if duration > 0 else 0.0
    if traj.fell or traj.diverged:
        out["walked_fraction"] = min(out["walked_fraction"], 0.999)
    for k, v in out.items():
        if not np.isfinite(v):
            out[k] = 1e6
    return out


class AmberGainsEnv(GainsEnv):
    """AMBER-3M under the CLF-QP+ with the paper's six gains; one step = one episode.

    Args:
        duration: episode length [s] (default 10).
        initial_state: a :class:`robots.amber.simulate.InitialState`, or a mapping of its
            fields (``{"velocity_scale": 0.95}``), or None for the default.
        hardware: a :class:`robots.amber.hardware.HardwareModel`, a mapping of its fields
            (changes to the ``lab`` preset), or a preset name: ``"ideal"`` (exact sensing,
            no delay, no plant mismatch), ``"lab"`` (the default: the paper's lab),
            ``"harsh"`` (``robots.amber.hardware.PRESETS``); ``"realistic"`` is the old
            name of ``"lab"``.
        torque_limit: actuator bound [N m].
        solver: ``qpsolvers`` solver of the CLF-QP+ (default PIQP).
        qp_interior_shortcut: take the unconstrained QP minimizer when it lies within the
            torque bounds (then it is the QP's exact solution) and call ``solver`` only
            otherwise; faster, off by default.
        gait: path of a gait JSON file (default: the package's optimized gait).
        pushes: sagittal pushes on the torso: ``None`` (none), a
            :class:`robots.pushes.PushPlan` or a mapping of its fields (e.g.
            ``{"impulse": 15, "count": 2, "window": [2, 8]}``), drawn from the episode's
            seed; the metrics then report ``push_survival`` and ``fell_after_push``.
        terrain: the ground (:mod:`robots.arenas`): ``"flat"`` (default), ``"slope"``,
            ``"rough"``, ``"step"``, ``"curb"``, a mapping ``{"kind": ..., **fields}``
            (e.g. ``{"kind": "step", "height": 0.02}``) or an
            :class:`robots.arenas.Arena`; the controller assumes flat ground, as on the
            real robot.
        score: the reward (default :data:`DEFAULT_REWARD`).
        render_mode: ``None``, ``"rgb_array"`` or ``"rgb_array_list"``.
        return_trajectory: put the trajectory in ``info["trajectory"]``.
        timings_in_info: keep the wall-clock split in ``info["timings"]`` (off by default
            so that ``info`` is deterministic, as Gymnasium's checker requires;
            ``env.last_trajectory.timings`` always has it).
    """

    metric_names = (
        "rms_stance_knee",
        "rms_stance_hip",
        "rms_swing_hip",
        "rms_swing_knee",
        "tracking_rms",
        "mean_V",
        "torque_tv",
        "torque_chatter",
        "peak_torque",
        "saturation_fraction",
        "steps",
        "speed",
        "speed_error",
        "cost_of_transport",
        "step_time_std",
        "impact_velocity",
        "walked_time",
        "walked_fraction",
        "scuffs",
        "slips",
        "slip_distance",
        "speed_kept",
        "tripped",
        "pushes",
        "push_survival",
        "fell_after_push",
        "fell",
        "diverged",
        "qp_failures",
    )
    default_utility_weights = DEFAULT_UTILITY_WEIGHTS

    def __init__(
        self,
        *,
        duration: float = 10.0,
        initial_state: Any = None,
        hardware: Any = "lab",
        torque_limit: float = 22.0,
        solver: str = "piqp",
        qp_interior_shortcut: bool = False,
        gait: str | Path | None = None,
        pushes: Any = None,
        terrain: Any = "flat",
        score: ScoreTerms | None = None,
        render_mode: str | None = None,
        return_trajectory: bool = False,
        timings_in_info: bool = False,
    ):
        import qpsolvers

        from robots.amber.dynamics import AmberDynamics
        from robots.amber.gait import load_gait
        from robots.amber.hardware import PRESETS, HardwareModel
        from robots.amber.simulate import InitialState, SimulationConfig
        from robots.pushes import as_push_plan

        super().__init__(
            amber_space(),
            score or DEFAULT_REWARD,
            render_mode=render_mode,
            return_trajectory=return_trajectory,
            timings_in_info=timings_in_info,
        )
        if solver not in qpsolvers.available_solvers:
            raise UnknownName("QP solver", solver, qpsolvers.available_solvers)
        hw = dataclass_option(
            hardware, HardwareModel, "hardware", {**PRESETS, "realistic": PRESETS["lab"]}
        )
        self.config = SimulationConfig(
            duration=values.positive("duration [s]", duration),
            torque_limit=values.positive("torque_limit [N m]", torque_limit),
            hardware=hw,
            solver=solver,
            qp_interior_shortcut=values.flag("qp_interior_shortcut", qp_interior_shortcut),
            arena=as_arena(terrain),
        )
        self.initial_state = dataclass_option(initial_state, InitialState, "initial_state")
        self.pushes = as_push_plan(pushes, body="torso", directions=(0.0, 180.0))
        self.gait = load_gait(gait) if gait is not None else load_gait()
        self._dynamics = AmberDynamics()

    @property
    def duration(self) -> float:
        return self.config.duration

    def _simulate(self, gains: np.ndarray) -> Trajectory:
        from robots.amber.simulate import simulate
        from robots.pushes import PushSchedule

        seed = episode_seed(self.np_random)
        pushes = None
        if self.pushes is not None:
            pushes = PushSchedule.random(self.pushes, np.random.default_rng([seed, PUSH_STREAM]))
        return simulate(
            gains,
            self.config,
            gait=self.gait,
            init=self.initial_state,
            seed=seed,
            dynamics=self._dynamics,
            pushes=pushes,
        )

    def _metrics(self, traj: Trajectory) -> dict[str, float]:
        return amber_metrics(traj, duration=self.duration, gait_speed=self.gait.speed)

    def _render_frames(self, traj: Trajectory) -> list[np.ndarray]:
        import mujoco

        from robots.amber.model import load_plant

        m, d = load_plant(arena=self.config.arena)  # the rigid robot on its ground
        frames = []
        every = max(1, int(round(1.0 / (self.metadata["render_fps"] * m.opt.timestep))))
        with mujoco.Renderer(m, 480, 640) as renderer:
            for k in range(0, len(traj.t), every):
                d.qpos[:] = traj.q[k]
                mujoco.mj_forward(m, d)
                renderer.update_scene(d, camera="side")
                frames.append(renderer.render().copy())
        return frames
