"""Cassie's hardware model: each effect does what it says, switched off it is gone, and the
robot walks with it (issue 11)."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration, UnknownName
from gains_gym.envs.cassie import cassie_metrics
from robots.arenas import ground_geoms
from robots.cassie import constants as C
from robots.cassie.controller import PAPER_GAINS
from robots.cassie.dynamics import CassieDynamics
from robots.cassie.hardware import (
    IDEAL,
    LAB,
    LAB_ENCODER_BITS,
    NO_LOAD_SPEED_RPM,
    PRESETS,
    Actuators,
    Encoders,
    HardwareModel,
    apply_plant,
    controller_dynamics,
    preset,
)
from robots.cassie.model import actuator_name, joint_name, load_mujoco, standing_qpos
from robots.cassie.simulate import _ground_contacts, simulate

DT = C.TIMESTEP
ORDER = [j for _ in C.LEGS for j in C.LEG_JOINTS]


def test_home_keyframe_stands_on_the_floor():
    m = load_mujoco()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    assert np.allclose(d.qpos, standing_qpos(m), atol=1e-8)
    assert d.qpos[2] == pytest.approx(C.STANDING_HEIGHT)
    lo, hi = m.jnt_range[1:, 0], m.jnt_range[1:, 1]
    angles = d.qpos[7:]
    assert np.all(angles >= lo - 1e-9) and np.all(angles <= hi + 1e-9)
    touching = {m.geom(g).name for pair in d.contact.geom[: d.ncon] for g in pair}
    assert touching == {"floor", "left_foot_sole", "right_foot_sole"}
    assert np.all(np.abs(d.contact.dist[: d.ncon]) < 1e-4)  # on, not in, the floor


def test_a_fallen_cassie_lies_on_the_floor_and_the_fall_is_detected():
    m = load_mujoco()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    d.qpos[2] = 0.3
    d.qpos[3:7] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]  # on its side
    for _ in range(2000):  # 1 s without torques
        mujoco.mj_step(m, d)
    assert d.qpos[2] > 0.05  # it does not sink through the floor
    soles = frozenset((m.geom("left_foot_sole").id, m.geom("right_foot_sole").id))
    touched, _ = _ground_contacts(d, ground_geoms(m), soles, m.geom("right_foot_sole").id)
    assert touched >= 0  # a body other than a sole lies on the floor


def test_presets_are_named_and_validated():
    assert set(PRESETS) == {"ideal", "lab", "harsh"}
    assert preset("lab") is LAB
    with pytest.raises(UnknownName, match="ideal"):
        preset("perfect")
    with pytest.raises(InvalidConfiguration):
        HardwareModel(delay_ticks=-1)
    with pytest.raises(UnknownName):
        HardwareModel(encoder_bits={"heel_spring": 12})
    with pytest.raises(InvalidConfiguration):
        HardwareModel(model_spring_stiffness=(1500.0, -1.0))


def test_encoders_quantize_through_the_gears_and_compute_the_heel_spring():
    enc = Encoders(LAB, DT, ORDER)
    with pytest.raises(InvalidConfiguration, match="measure"):
        enc.kernel_arguments()  # the filters start at the first measure
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, 16)
    q[[6, 14]] = q[[3, 11]] + q[[4, 12]] + q[[5, 13]] - C.TARSUS_OFFSET + 0.01  # heel
    qm, _ = enc.measure(q, np.zeros(16))
    for i, j in enumerate(ORDER):
        if j == "heel_spring":
            k, s, t = i - 3, i - 2, i - 1
            assert qm[i] == pytest.approx(qm[k] + qm[s] + qm[t] - C.TARSUS_OFFSET)
            continue
        step = 2 * np.pi / 2 ** LAB_ENCODER_BITS[j]
        if j in C.MOTOR_JOINTS:
            step /= C.GEAR[j]
        assert abs(qm[i] - q[i]) <= step / 2 + 1e-12
        assert qm[i] / step == pytest.approx(np.rint(qm[i] / step), abs=1e-6)


def test_encoder_velocities_lag_as_documented():
    """A 5 Hz sine: the motors' two-tick difference lags by one tick (0.5 ms), the
    Butterworth-filtered shin and tarsus by about 4 ms."""
    enc = Encoders(replace(LAB, encoder_bits=None), DT, ORDER)
    t = np.arange(4000) * DT
    w = 2 * np.pi * 5.0
    vs = []
    for tk in t:
        q = np.full(16, np.sin(w * tk))
        _, v = enc.measure(q, np.full(16, w * np.cos(w * tk)))
        vs.append(v.copy())
    vs = np.array(vs)[2000:]
    ref = w * np.cos(w * t[2000:])

    def lag(x):  # [s], by the phase against the true rate
        return float(
            np.angle(
                np.sum(ref * np.exp(-1j * w * t[2000:])) / np.sum(x * np.exp(-1j * w * t[2000:]))
            )
            / w
        )

    knee, shin = ORDER.index("knee"), ORDER.index("shin")
    assert lag(vs[:, knee]) == pytest.approx(DT, abs=0.05e-3)
    assert 3.5e-3 < lag(vs[:, shin]) < 5e-3


def test_actuators_delay_and_the_torque_speed_limit():
    m = load_mujoco()
    d = mujoco.MjData(m)
    act = [m.actuator(actuator_name(leg, j)).id for leg in C.LEGS for j in C.MOTOR_JOINTS]
    dofs = [m.joint(joint_name(leg, j)).dofadr[0] for leg in C.LEGS for j in C.MOTOR_JOINTS]
    a = Actuators(m, LAB, act, dofs)
    u = np.full(10, 10.0)
    applied = [a.apply(d, u * (k + 1)).copy() for k in range(8)]
    assert np.allclose(applied[5], 0.0) and np.allclose(applied[6], 10.0)  # 6 ticks late
    # at the knee's no-load speed no torque is left; at rest the rated torque
    knee = [j for _ in C.LEGS for j in C.MOTOR_JOINTS].index("knee")
    d.qvel[dofs[knee]] = NO_LOAD_SPEED_RPM["knee"] * 2 * np.pi / 60 / C.GEAR["knee"]
    b = Actuators(m, replace(LAB, delay_ticks=0), act, dofs)
    out = b.apply(d, np.full(10, 1e4))
    assert out[knee] == pytest.approx(0.0, abs=1e-9)
    assert out[knee + 5] == pytest.approx(C.JOINT_TORQUE_LIMIT["knee"])
    d.qvel[dofs[knee]] *= 0.25  # below half the no-load speed: the full rating
    assert b.apply(d, np.full(10, 1e4))[knee] == pytest.approx(C.JOINT_TORQUE_LIMIT["knee"])


def test_plant_and_model_errors():
    m = load_mujoco()
    mass = m.body_mass.copy()
    apply_plant(m, LAB)
    pelvis = m.body("pelvis").id
    assert m.body_mass[pelvis] == pytest.approx(1.05 * mass[pelvis])
    knee_dof = m.joint(joint_name("left", "knee")).dofadr[0]
    assert m.dof_frictionloss[knee_dof] == LAB.joint_friction
    dyn = CassieDynamics()
    believed = controller_dynamics(dyn, LAB)
    shin = dyn.v_index("left", "shin")
    assert believed.stiffness[shin] == 1500.0 and dyn.stiffness[shin] == 2300.0
    assert controller_dynamics(dyn, IDEAL) is dyn


def test_ideal_hardware_gives_back_the_exact_state_controller():
    """Numbers of the exact-state controller before the hardware model existed (commit
    4bfe0f8, a 1.5 s walk at 0.3 m/s): the same to round-off, with that controller's gait
    library (the hard-landing one the package had until the soft landings, kept as test
    data) and that controller's settings (no swing springs held, no swing-leg compensation,
    the paper's gait interpolation at the walked velocity, ``ki_x = 0.1``)."""
    from pathlib import Path

    from robots.cassie.controller import ControllerConfig
    from robots.cassie.gait_library import GaitLibrary

    library = GaitLibrary.load(Path(__file__).parent / "data" / "cassie_hard_landing_library.npz")
    then = ControllerConfig(
        hold_swing_springs=False, swing_compensation=0.0, command_blend=0.0, ki_x=0.1
    )
    m = cassie_metrics(
        simulate(PAPER_GAINS, duration=1.5, command=(0.3, 0.0), hardware=IDEAL,
                 library=library, config=then)
    )  # fmt: skip
    assert m["tuned_rms"] == pytest.approx(0.00651485538685993, rel=1e-3)
    assert m["untuned_rms"] == pytest.approx(0.008706332499736916, rel=1e-3)
    assert m["torque_chatter"] == pytest.approx(4.321849550072218, rel=1e-3)
    assert m["steps"] == 3


@pytest.mark.parametrize(
    "field", ["encoder_bits", "velocity_cutoff", "imu", "estimator", "delay_ticks",
              "torque_speed_limit", "model_spring_stiffness", "joint_friction",
              "pelvis_mass_error"]
)  # fmt: skip
def test_each_effect_switched_off_alone_walks_on(field):
    """``lab`` with one field at its ``ideal`` value: the tick runs (exact velocities with
    the estimator on once failed on the first steady tick) and the robot keeps walking."""
    hardware = replace(LAB, **{field: getattr(IDEAL, field)})
    traj = simulate(PAPER_GAINS, duration=0.6, command=(0.3, 0.0), hardware=hardware, seed=2)
    assert not traj.fell and not traj.diverged and len(traj.impacts) >= 1


def test_walks_with_the_hardware_model_and_the_estimator_stays_close():
    traj = simulate(PAPER_GAINS, duration=3.0, command=(0.3, 0.0), hardware=LAB, seed=1)
    m = cassie_metrics(traj)
    assert not traj.fell and m["steps"] >= 6
    # what the controller read is the estimate, not the truth, and it is close to it
    assert traj.extra["estimator"]
    assert 0.0 < m["estimator_tilt_error"] < np.deg2rad(1.0)
    assert 0.0 < m["estimator_velocity_error"] < 0.1
    again = simulate(PAPER_GAINS, duration=0.5, command=(0.3, 0.0), hardware=LAB, seed=1)
    assert np.array_equal(again.q, traj.q[: len(again.q)])  # seeded
