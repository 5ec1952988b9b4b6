"""Cassie's MJCF against the published figures, and Pinocchio against MuJoCo."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robots.cassie import constants as C
from robots.cassie.dynamics import CassieDynamics
from robots.cassie.model import (
    MJCF_PATH,
    actuator_name,
    build_mjcf,
    joint_name,
    load_mujoco,
    standing_qpos,
)


@pytest.fixture(scope="module")
def mj():
    m = load_mujoco()
    return m, mujoco.MjData(m)


def test_data_file_is_generated_from_constants():
    assert MJCF_PATH.read_text() == build_mjcf()


def test_mass_dofs_and_timestep(mj):
    m, _ = mj
    assert m.nv == 22 and m.nu == 10 and m.neq == 2
    assert abs(float(np.sum(m.body_mass)) - 33.3) < 0.05
    assert abs(m.body_mass[m.body("pelvis").id] - 10.33) < 1e-9
    assert m.opt.timestep == pytest.approx(0.0005)


def test_standing_pose_height_and_level_feet(mj):
    m, d = mj
    d.qpos[:] = standing_qpos(m)
    mujoco.mj_forward(m, d)
    for leg in C.LEGS:
        for point in ("toe", "heel"):
            z = d.site(f"{leg}_{point}").xpos[2] - C.FOOT_RADIUS
            assert abs(z) < 1e-6  # the published pose stands the pelvis at 1.006 m
        toe, heel = d.site(f"{leg}_toe").xpos, d.site(f"{leg}_heel").xpos
        assert np.linalg.norm(toe - heel) == pytest.approx(2 * C.FOOT_HALF_LENGTH)
    # the closed chain holds in the standing pose
    assert np.allclose(d.ten_length, C.TARSUS_OFFSET)


def test_leg_geometry(mj):
    m, d = mj
    d.qpos[:] = standing_qpos(m)
    mujoco.mj_forward(m, d)
    x = {n: d.xanchor[m.joint(joint_name("left", n)).id] for n in C.LEG_JOINTS}
    pelvis = d.xpos[m.body("pelvis").id]
    assert np.allclose(x["hip_roll"] - pelvis, [0.021, 0.135, 0.0])
    assert np.linalg.norm(x["hip_pitch"] - x["hip_yaw"]) == pytest.approx(0.09)
    assert np.linalg.norm(x["knee"] - x["hip_pitch"]) == pytest.approx(0.12)
    assert np.linalg.norm(x["shin"] - x["knee"]) == pytest.approx(np.hypot(0.06068, 0.04741))
    assert np.linalg.norm(x["tarsus"] - x["shin"]) == pytest.approx(0.43476)
    assert np.linalg.norm(x["foot"] - x["tarsus"]) == pytest.approx(np.hypot(0.408, 0.04))
    # right leg mirrors the left one
    xr = d.xanchor[m.joint(joint_name("right", "foot")).id]
    assert np.allclose(xr * [1, -1, 1], x["foot"])


def test_motors_gears_limits_and_armature(mj):
    m, _ = mj
    for leg in C.LEGS:
        for j in C.MOTOR_JOINTS:
            a = m.actuator(actuator_name(leg, j))
            assert a.gear[0] == C.GEAR[j]
            assert a.gear[0] * a.ctrlrange[1] == pytest.approx(C.JOINT_TORQUE_LIMIT[j])
            assert m.dof_armature[m.joint(joint_name(leg, j)).dofadr[0]] == C.ARMATURE[j]
        shin = m.joint(joint_name(leg, "shin"))
        assert m.jnt_stiffness[shin.id] == C.SPRING_STIFFNESS["shin"]
    assert C.JOINT_TORQUE_LIMIT["knee"] == pytest.approx(195.2)


def _random_state(m, rng):
    q = standing_qpos(m)
    quat = rng.standard_normal(4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[7:] += 0.2 * rng.standard_normal(16)
    return q, rng.standard_normal(22)


def test_pinocchio_matches_mujoco(mj):
    m, d = mj
    dyn = CassieDynamics()
    rng = np.random.default_rng(3)
    for _ in range(3):
        qpos, qvel = _random_state(m, rng)
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        Mm = np.zeros((22, 22))
        mujoco.mj_fullM(m, d, Mm)
        q, v = dyn.from_mujoco(qpos, qvel)
        Mp, hp = dyn.mass_and_bias(q, v)
        # free-flyer map: v_pin = T v_mj, a_pin = T a_mj + c
        w, x, y, z = qpos[3:7]
        Rq = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )
        T = np.eye(22)
        T[:3, :3] = Rq.T
        c = np.zeros(22)
        c[:3] = -np.cross(v[3:6], v[:3])
        assert np.allclose(T.T @ Mp @ T, Mm, atol=1e-10)  # armature included
        h_mj = d.qfrc_bias - d.qfrc_passive
        assert np.allclose(T.T @ (hp + Mp @ c), h_mj, atol=1e-8)
