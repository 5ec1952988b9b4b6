"""Walk AMBER-3M in MuJoCo under the CLF-QP+ and record a :class:`Trajectory`.

One control tick per simulation step (2 kHz against MuJoCo's 0.5 ms step). Each tick:
the sensors read the true state (:mod:`robots.amber.hardware`), the controller computes a
torque from the measurement, the torque reaches the motors after ``delay_ticks`` ticks
(:class:`~robots.amber.hardware.Actuators`), pushes (:mod:`robots.pushes`) act on the
torso, MuJoCo steps. The stance leg switches when the swing foot touches the floor late in the
step (phase ``>= strike_phase``). The episode stops early on a fall (hip below
``fall_height``, torso pitch beyond ``max_pitch``, or a body other than a foot touching
the floor) or on divergence (non-finite state); both are recorded, never raised.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import mujoco
import numba
import numpy as np

from gains_core.errors import InvalidConfiguration
from robots.amber.constants import DEFAULT_PARAMETERS
from robots.amber.controller import AmberController
from robots.amber.coordinates import actuated_indices, pinned_to_mujoco
from robots.amber.dynamics import AmberDynamics
from robots.amber.gait import OUTPUT_NAMES, Gait, load_gait
from robots.amber.hardware import Actuators, HardwareModel, Sensors, apply_plant
from robots.amber.model import (
    FOOT_GEOMS,
    FOOT_SITES,
    QPOS_PITCH,
    QPOS_X,
    QPOS_Z,
    PlantLayout,
    load_plant,
    set_torque_limit,
)
from robots.arenas import FLAT, Arena, ground_geoms
from robots.control.qp import DEFAULT_SOLVER
from robots.plant_steps import record as record_step
from robots.pushes import PushSchedule
from robots.trajectory import Trajectory

__all__ = ["SimulationConfig", "InitialState", "simulate", "initial_state"]


@dataclass(frozen=True)
class InitialState:
    """Where an episode starts: a sample of the gait's periodic orbit, perturbed.

    Attributes:
        index: orbit sample (0: just after a foot strike).
        velocity_scale: factor on the orbit's velocities (1: on the orbit).
        position_noise: std of a seeded perturbation of the joint angles [rad].
        velocity_noise: std of a seeded perturbation of the joint rates [rad/s].
        qpos, qvel: an explicit MuJoCo state (7,) instead (with ``stance``).
        stance: the stance leg of an explicit state (0 left, 1 right).
    """

    index: int = 0
    velocity_scale: float = 1.0
    position_noise: float = 0.0
    velocity_noise: float = 0.0
    qpos: tuple[float, ...] | None = None
    qvel: tuple[float, ...] | None = None
    stance: int = 0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.velocity_scale) and self.velocity_scale >= 0):
            raise InvalidConfiguration("velocity_scale must be a non-negative number.")
        if not (self.position_noise >= 0 and self.velocity_noise >= 0):
            raise InvalidConfiguration("Initial-state noise must be non-negative.")
        if self.stance not in (0, 1):
            raise InvalidConfiguration("stance must be 0 (left) or 1 (right).")


@dataclass(frozen=True)
class SimulationConfig:
    """Episode settings.

    Attributes:
        duration: simulated time [s].
        torque_limit: actuator bound [N m] (the plant's ``ctrlrange`` and the QP's bounds).
        hardware: sensing/actuation/plant deviations.
        solver: ``qpsolvers`` solver of the CLF-QP+.
        qp_interior_shortcut: take the unconstrained QP minimizer when it is within the
            torque bounds (the QP's exact solution) and call the solver only otherwise.
        arena: the ground (:mod:`robots.arenas`; default flat); the controller is not told.
        fall_height: the hip below this height above the ground is a fall [m].
        max_pitch: torso pitch beyond this is a fall [rad].
        strike_phase: least phase at which a swing-foot contact counts as a strike.
        min_step_time: least time between two strikes [s] (a debounce: a foot dragging
            on the floor does not switch the stance leg at every tick).
    """

    duration: float = 10.0
    torque_limit: float = DEFAULT_PARAMETERS.torque_limit
    hardware: HardwareModel = field(default_factory=HardwareModel)
    solver: str = DEFAULT_SOLVER
    qp_interior_shortcut: bool = False
    arena: Arena = FLAT
    fall_height: float = 0.55
    max_pitch: float = 1.0
    strike_phase: float = 0.5
    min_step_time: float = 0.15

    def __post_init__(self) -> None:
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise InvalidConfiguration(f"duration must be positive [s], got {self.duration}.")
        if not self.torque_limit > 0:
            raise InvalidConfiguration("torque_limit must be positive [N m].")


def initial_state(
    gait: Gait,
    init: InitialState,
    rng: np.random.Generator,
    *,
    launch: tuple[float, float] = (0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray, int]:
    """MuJoCo ``(qpos, qvel, stance)`` of an :class:`InitialState`.

    Args:
        launch: ``(angle_noise [rad], rate_noise [rad/s])`` of the operator's release
            (:class:`~robots.amber.hardware.HardwareModel`), drawn from ``rng`` after the
            state's own noise; orbit starts only.
    """
    if init.qpos is not None:
        qpos = np.asarray(init.qpos, dtype=float)
        qvel = np.zeros(7) if init.qvel is None else np.asarray(init.qvel, dtype=float)
        if qpos.shape != (7,) or qvel.shape != (7,):
            raise InvalidConfiguration("An explicit initial qpos/qvel must have shape (7,).")
        return qpos, qvel, int(init.stance)
    n = len(gait.samples["s"])
    if not 0 <= init.index < n - 1:
        raise InvalidConfiguration(f"Initial orbit sample must be in [0, {n - 2}].")
    stance = 0
    q = gait.samples["q"][init.index].copy()
    qd = gait.samples["qd"][init.index] * init.velocity_scale
    for angle_noise, rate_noise in ((init.position_noise, init.velocity_noise), launch):
        if angle_noise:
            q[1:] += rng.normal(0.0, angle_noise, 4)
        if rate_noise:
            qd = qd + rng.normal(0.0, rate_noise, 5)
    qpos, qvel = pinned_to_mujoco(q, qd, stance)
    return qpos, qvel, stance


def _nominal_torque(gait: Gait):
    """``tau (n,) -> u_ff (n, 4)`` in output order: linear interpolation of the orbit samples."""
    s = gait.samples["s"]
    u = gait.samples["u"]

    def at(tau: np.ndarray) -> np.ndarray:
        t = np.clip(tau, 0.0, 1.0)
        return np.stack([np.interp(t, s, u[:, i]) for i in range(u.shape[1])], axis=-1)

    return at


class _Recorder:
    """Preallocated per-tick arrays of an episode, and the :class:`Trajectory` they make."""

    def __init__(self, n_ticks: int):
        self.q = np.zeros((n_ticks, 7))
        self.v = np.zeros((n_ticks, 7))
        self.u = np.zeros((n_ticks, 4))
        self.y = np.zeros((n_ticks, 4))
        self.dy = np.zeros((n_ticks, 4))
        # t, V, Vdot, tau, qp / dynamics time, the qp time's solver call, then the time of
        # sensing, actuation and the plant's step, and of the episode's bookkeeping (this
        # record, the strike and fall checks)
        self.scalars = np.zeros((n_ticks, 9))
        self.qp_ok = np.zeros(n_ticks, dtype=bool)
        self.stance = np.zeros(n_ticks, dtype=np.int64)
        self.n = 0

    def tick(self, k: int, t: float, qpos, qvel, step, stance: int) -> None:
        """The state tick ``k`` acted on, and what the controller made of it."""
        out = step.outputs
        self.q[k] = qpos
        self.v[k] = qvel
        self.y[k] = out.y
        self.dy[k] = out.dy
        self.scalars[k, :7] = (
            t, step.V, step.Vdot, out.tau, step.qp_time, step.dynamics_time, step.solve_time
        )  # fmt: skip
        self.qp_ok[k] = step.found
        self.stance[k] = stance

    def trajectory(self, gait: Gait, config: SimulationConfig, model, **flags) -> Trajectory:
        sl = slice(0, max(self.n, 1))
        if sl.stop < len(self.q):  # ended early: keep no unused rows alive in the trajectory
            for name in ("q", "v", "u", "y", "dy", "scalars", "qp_ok", "stance"):
                setattr(self, name, getattr(self, name)[sl].copy())
        act = (actuated_indices(0) - 3, actuated_indices(1) - 3)  # output -> actuator order
        base = np.zeros((sl.stop, 3))
        base[:, 0] = self.q[sl, QPOS_X]
        base[:, 2] = self.q[sl, QPOS_Z]
        tau = self.scalars[sl, 3]
        u_ff = np.zeros((sl.stop, 4))
        u_nominal = _nominal_torque(gait)
        for st in (0, 1):
            rows = self.stance[sl] == st
            u_ff[np.ix_(rows, act[st])] = u_nominal(tau[rows])
        extra = flags.pop("extra")
        return Trajectory(
            t=self.scalars[sl, 0].copy(),
            q=self.q[sl],
            v=self.v[sl],
            u=self.u[sl],
            u_ff=u_ff,
            y=self.y[sl],
            dy=self.dy[sl],
            V=self.scalars[sl, 1].copy(),
            Vdot=self.scalars[sl, 2].copy(),
            qp_ok=self.qp_ok[sl],
            stance=self.stance[sl],
            base=base,
            joint_velocity=self.v[sl, 3:7],
            output_names=OUTPUT_NAMES,
            torque_limit=np.full(4, config.torque_limit),
            total_mass=float(model.body_subtreemass[0]),
            extra={
                "tau": tau.copy(),
                "qp_time": self.scalars[sl, 4].copy(),
                "dynamics_time": self.scalars[sl, 5].copy(),
                "solve_time": self.scalars[sl, 6].copy(),
                "simulation_time": self.scalars[sl, 7].copy(),
                "bookkeeping_time": self.scalars[sl, 8].copy(),
                **extra,
            },
            **flags,
        )


class _GroundContacts:
    """Which geoms touch the ground after a step: the swing foot, or a body (a fall)."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.ground = ground_geoms(model)
        self.feet = [model.geom(g).id for g in FOOT_GEOMS]

    def read(self, data: mujoco.MjData, stance: int) -> tuple[bool, str]:
        """``(swing foot touches, name of a non-foot geom that touches or "")``."""
        swing_contact, other_name = False, ""
        if data.ncon:
            swing = self.feet[1 - stance]
            for g1, g2 in data.contact.geom.tolist():  # (ncon, 2)
                other = g2 if g1 in self.ground else g1
                if other == swing:
                    swing_contact = True
                elif other != self.feet[stance] and other not in self.ground:
                    other_name = self.model.geom(other).name
        return swing_contact, other_name


class _Plant:
    """The MuJoCo plant of one episode, started on the gait's orbit.

    ``qpos`` ``(7,)`` and ``qvel`` ``(7,)`` are the link coordinates the sensors and the
    fall checks read: views of MuJoCo's arrays for a rigid plant, gathered after every step
    for a compliant one (fetched once: each attribute access builds a new view).
    """

    #: MuJoCo's warnings of a non-finite position, velocity or acceleration.
    _BAD_STATE = np.array(
        [
            int(w)
            for w in (
                mujoco.mjtWarning.mjWARN_BADQPOS,
                mujoco.mjtWarning.mjWARN_BADQVEL,
                mujoco.mjtWarning.mjWARN_BADQACC,
            )
        ]
    )

    def __init__(
        self,
        config: SimulationConfig,
        gait: Gait,
        init: InitialState,
        launch_rng: np.random.Generator,
    ):
        hw = config.hardware
        m, d = load_plant(hw.transmission_stiffness, hw.transmission_damping, arena=config.arena)
        layout = PlantLayout(m)
        set_torque_limit(m, config.torque_limit)
        apply_plant(m, hw, layout)
        self.m, self.d, self.layout = m, d, layout
        qpos0, qvel0, self.stance = initial_state(  # stance foot on the floor at x = 0
            gait, init, launch_rng, launch=(hw.start_angle_noise, hw.start_rate_noise)
        )
        d.qpos[layout.link_q] = qpos0
        d.qvel[layout.link_v] = qvel0
        d.qpos[layout.motor_q] = qpos0[3:]  # a compliant gear train starts unwound
        d.qvel[layout.motor_v] = qvel0[3:]
        mujoco.mj_forward(m, d)
        if layout.rigid:
            self.qpos, self.qvel = d.qpos, d.qvel
        else:
            self.qpos, self.qvel = d.qpos[layout.link_q], d.qvel[layout.link_v]
        self._plant_q, self._plant_v = d.qpos, d.qvel

    def step(self) -> None:
        """One MuJoCo step; the link coordinates follow."""
        record_step(self.m, self.d)  # for bare-step timings; nothing unless recording
        mujoco.mj_step(self.m, self.d)
        if not self.layout.rigid:  # one compiled call (two ndarray.take: 1.5 us, this 0.7)
            _gather_links(
                self._plant_q, self._plant_v, self.layout.link_q, self.layout.link_v,
                self.qpos, self.qvel,
            )  # fmt: skip

    def diverged(self) -> bool:
        """Whether MuJoCo found a non-finite state at some step (and reset it: the hip then
        "falls" to the floor)."""
        return bool(self.d.warning.number[self._BAD_STATE].any())


@numba.njit(cache=True)
def _gather_links(plant_q, plant_v, link_q, link_v, qpos, qvel):  # pragma: no cover
    """``qpos[i] = plant_q[link_q[i]]`` and ``qvel[i] = plant_v[link_v[i]]`` (compiled)."""
    for i in range(link_q.shape[0]):
        qpos[i] = plant_q[link_q[i]]
    for i in range(link_v.shape[0]):
        qvel[i] = plant_v[link_v[i]]


class _WalkEvents:
    """What the walk did after each step: strikes, scuffs and falls, with their times.

    Attributes:
        impacts: strike times [s]; ``impact_speed`` the swing foot's speed before each [m/s].
        scuffs: times a swing foot touched the floor before ``strike_phase`` [s].
        stance_foot: ``(n_ticks, 2)`` the stance foot's ``(x, z)`` after each step [m].
        fell, reason: whether and why the episode ended in a fall.
    """

    def __init__(self, plant: _Plant, config: SimulationConfig, n_ticks: int):
        m = plant.m
        self.plant = plant
        self.config = config
        self.contacts = _GroundContacts(m)
        self.site_ids = [m.site(s).id for s in FOOT_SITES]
        self.highest = config.arena.highest_height()
        self.stance_foot = np.zeros((n_ticks, 2))
        self.impacts: list[float] = []
        self.impact_speed: list[float] = []
        self.scuffs: list[float] = []
        self.swing_touching = True  # an episode starts just after a strike, both feet down
        self.last_strike = -np.inf
        self.fell = False
        self.reason = ""
        self._jacp = np.zeros((3, m.nv))
        self._site_xz = plant.d.site_xpos[:, ::2]  # (nsite, 2) a view of MuJoCo's array

    def after_step(self, k: int, stance: int, tau: float, v_before: np.ndarray) -> bool:
        """Read tick ``k``'s step (``tau``: the phase it acted at, ``v_before`` ``(7,)``: the
        link velocities before it); ``True`` when the swing foot struck (the stance leg
        switches)."""
        plant, config = self.plant, self.config
        d, qpos = plant.d, plant.qpos
        swing_contact, touched = self.contacts.read(d, stance)
        if touched:
            self.fell, self.reason = True, f"{touched} touched the floor"
        self.stance_foot[k] = self._site_xz[self.site_ids[stance]]
        if qpos[QPOS_Z] < config.fall_height + self.highest and (
            qpos[QPOS_Z] - config.arena.ground_height(qpos[QPOS_X]) < config.fall_height
        ):
            self.fell, self.reason = True, "hip too low"
        if abs(qpos[QPOS_PITCH]) > config.max_pitch:
            self.fell, self.reason = True, "torso pitched over"
        if swing_contact and tau < config.strike_phase and not self.swing_touching:
            self.scuffs.append(float(d.time))  # an early touch of the swing foot: a scuff
        self.swing_touching = swing_contact
        if not (
            swing_contact
            and tau >= config.strike_phase
            and d.time - self.last_strike >= config.min_step_time
            and not self.fell
        ):
            return False
        jacp = self._jacp
        mujoco.mj_jacSite(plant.m, d, jacp, None, self.site_ids[1 - stance])
        pre = jacp[:, plant.layout.link_v] @ v_before  # the foot's velocity before the step
        self.impact_speed.append(float(np.linalg.norm(pre)))
        self.impacts.append(float(d.time))
        self.last_strike = d.time
        self.swing_touching = True  # the new swing foot leaves the floor from here
        return True


def simulate(
    gains: np.ndarray,
    config: SimulationConfig | None = None,
    *,
    gait: Gait | None = None,
    init: InitialState | None = None,
    seed: int = 0,
    dynamics: AmberDynamics | None = None,
    pushes: PushSchedule | None = None,
) -> Trajectory:
    """Run one episode with the CLF-QP+ gains ``gains`` (6,); never raises for a bad walk.

    Args:
        seed: seeds the sensor noise and the operator's launch (independent streams).
        pushes: pushes on the torso during the episode (``Push.body`` ``"torso"``).
    """
    config = config or SimulationConfig()
    gait = gait or load_gait()
    init = init or InitialState()
    sensor_rng, launch_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2)
    )
    hw = config.hardware
    plant = _Plant(config, gait, init, launch_rng)
    m, d, stance = plant.m, plant.d, plant.stance
    n_ticks = int(round(config.duration / m.opt.timestep))
    ctrl = AmberController(
        gait,
        gains,
        torque_limit=config.torque_limit,
        dynamics=dynamics,
        solver=config.solver,
        interior_shortcut=config.qp_interior_shortcut,
    )
    sensors = Sensors(hw, m.opt.timestep, sensor_rng)
    actuators = Actuators(m, hw, config.torque_limit, plant.layout)
    push = (pushes or PushSchedule()).applier(m) if pushes and pushes.pushes else None
    events = _WalkEvents(plant, config, n_ticks)
    rec = _Recorder(n_ticks)
    diverged = False
    reason = ""
    t_dyn = t_qp = t_sim = 0.0
    qpos, qvel = plant.qpos, plant.qvel
    t_start = time.perf_counter()
    for k in range(n_ticks):
        ts = time.perf_counter()
        q_meas, v_meas = sensors.measure(qpos, qvel)
        t_sense = time.perf_counter() - ts
        try:
            step = ctrl.step(q_meas, v_meas, stance)
        except np.linalg.LinAlgError:
            diverged, reason = True, "singular dynamics"
            break
        t_dyn += step.dynamics_time
        t_qp += step.qp_time
        tb = time.perf_counter()
        rec.tick(k, d.time, qpos, qvel, step, stance)  # the state this tick acted on
        ts = time.perf_counter()
        if push is not None:
            push(d, d.time)
        rec.u[k] = actuators.apply(d, step.u)
        plant.step()
        te = time.perf_counter()
        rec.n = k + 1
        if events.after_step(k, stance, step.outputs.tau, rec.v[k]):
            stance = 1 - stance
            ctrl.swap_stance()
        t_tick = t_sense + te - ts  # sensing, actuation and the plant's step
        row = rec.scalars[k]
        row[7] = t_tick
        row[8] = ts - tb + time.perf_counter() - te  # the record and the walk's events
        t_sim += t_tick
        if events.fell:
            break
    fell, reason = events.fell, events.reason or reason
    if plant.diverged():
        fell, diverged, reason = False, True, "non-finite state"
    wall = time.perf_counter() - t_start
    return rec.trajectory(
        gait,
        config,
        m,
        impacts=np.asarray(events.impacts),
        impact_velocity=np.asarray(events.impact_speed),
        fell=fell,
        diverged=diverged,
        timings={"dynamics": t_dyn, "qp": t_qp, "simulation": t_sim, "total": wall},
        extra={
            "end_reason": reason,
            "scuff_times": np.asarray(events.scuffs),
            "stance_foot_xz": events.stance_foot[: rec.n].copy(),
            "arena": config.arena.as_dict(),
            "pushes": pushes.as_dict() if pushes else [],
            "seed": seed,
        },
    )
