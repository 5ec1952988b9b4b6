"""The symbolic (CasADi) rigid model and the outputs against Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robots.cassie import constants as C
from robots.cassie.dynamics import CassieDynamics
from robots.cassie.outputs import leg_vector, output_functions
from robots.cassie.rigid_model import RigidCassie


@pytest.fixture(scope="module")
def rigid():
    r = RigidCassie()
    return r, r.functions()


def _state(rng):
    q = np.zeros(16)
    q[:3] = [0.1, -0.05, 1.0]
    q[3:6] = 0.3 * rng.standard_normal(3)
    q[6:] = np.tile([0.05, 0.02, 0.5, -1.2, -1.6], 2) + 0.1 * rng.standard_normal(10)
    return q, rng.standard_normal(16), rng.standard_normal(16)


def test_rnea_matches_pinocchio(rigid):
    r, f = rigid
    dyn = r.dyn
    rng = np.random.default_rng(7)
    for _ in range(3):
        q, v, a = _state(rng)
        tau = np.array(f["id"](q, v, a)).ravel()

        def pin_state(t, q=q, v=v, a=a):
            return r.to_pinocchio(q + v * t + 0.5 * a * t * t, v + a * t)

        qp, vp = pin_state(0.0)
        h = 1e-5
        ap = (pin_state(h)[1] - pin_state(-h)[1]) / (2 * h)  # d v_pin / dt along the motion
        Jmap = np.column_stack([r.to_pinocchio(q, e)[1] for e in np.eye(16)])
        tau_pin = Jmap.T @ pin.rnea(dyn.model, dyn.data, qp, vp, ap)
        assert np.allclose(tau, tau_pin, atol=1e-6 * max(1.0, np.abs(tau).max()))
        # mass matrix: Jmap' M Jmap
        M16 = np.array(f["mass"](q))
        Mp = pin.crba(dyn.model, dyn.data, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        assert np.allclose(M16, Jmap.T @ Mp @ Jmap, atol=1e-9)


def test_feet_and_leg_vector_match_pinocchio(rigid):
    r, f = rigid
    dyn = r.dyn
    m, d = dyn.model, dyn.data
    q, v, _ = _state(np.random.default_rng(2))
    qp, _ = r.to_pinocchio(q, v)
    pin.framesForwardKinematics(m, d, qp)
    feet = np.array(f["feet"](q)).reshape(4, 3)
    names = ["left_toe", "left_heel", "right_toe", "right_heel"]
    for p, n in zip(feet, names, strict=True):
        assert np.allclose(p, d.oMf[m.getFrameId(n)].translation, atol=1e-12)
    R = d.oMf[dyn.frame_id("pelvis")].rotation
    for i, leg in enumerate(C.LEGS):
        hip = d.oMf[dyn.frame_id(f"{leg}_hip_pitch")].translation
        foot = d.oMf[dyn.frame_id(f"{leg}_foot")].translation
        vec = np.array(leg_vector(q[6 + 5 * i : 11 + 5 * i], 1.0 if i == 0 else -1.0)).ravel()
        assert np.allclose(vec, R.T @ (foot - hip), atol=1e-12)


def test_output_jacobians_by_finite_differences():
    fns = output_functions()
    rng = np.random.default_rng(0)
    z = np.concatenate([[0.05, -0.02], [0.05, 0.0, 0.5, -1.2, -1.6], [0.0, 0.1, 0.3, -1.5, -1.4]])
    zd = rng.standard_normal(12)
    zdd = rng.standard_normal(12)
    y, J, jd = (np.array(a) for a in fns["all"](z, zd))
    h = 1e-6

    def ydot(t):
        return np.array(fns["J"](z + zd * t + 0.5 * zdd * t * t)) @ (zd + zdd * t)

    ydd = (ydot(h) - ydot(-h)) / (2 * h)
    assert np.allclose(ydd, J @ zdd + jd.ravel(), atol=1e-5)
    assert y.ravel()[2] == pytest.approx(np.linalg.norm(np.array(leg_vector(z[2:7]))))


def test_mujoco_state_to_pinocchio():
    from robots.cassie.dynamics import mujoco_to_pinocchio, quaternion_matrix

    rng = np.random.default_rng(3)
    for _ in range(5):
        qpos, qvel = rng.normal(size=23), rng.normal(size=22)
        q, v = mujoco_to_pinocchio(qpos, qvel)
        quat = qpos[3:7] / np.linalg.norm(qpos[3:7])  # (w, x, y, z)
        np.testing.assert_allclose(q[3:7], np.r_[quat[1:], quat[0]], atol=1e-15)
        np.testing.assert_array_equal(q[[0, 1, 2, *range(7, 23)]], qpos[[0, 1, 2, *range(7, 23)]])
        np.testing.assert_allclose(v[:3], quaternion_matrix(*quat).T @ qvel[:3], atol=1e-14)
        np.testing.assert_array_equal(v[3:], qvel[3:])


def test_compute_leaves_the_placements_velocities_and_jacobians_of_a_kinematics_pass():
    """CassieDynamics.compute skips forwardKinematics: computeMinverse's and
    nonLinearEffects' passes leave the same joint placements and velocities in data, and
    the gravity-free accelerations are the classical ones less the gravity (the
    controller's sole rows read them)."""
    import pinocchio as pin

    dyn = CassieDynamics()
    m = dyn.model
    rng = np.random.default_rng(4)
    q = pin.neutral(m)
    q[:3] = (0.1, -0.2, 0.9)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[7:] = rng.normal(scale=0.3, size=m.nq - 7)
    v = rng.normal(size=m.nv)
    dyn.compute(q, v)
    ref = m.createData()
    pin.forwardKinematics(m, ref, q, v, np.zeros(m.nv))
    pin.computeJointJacobians(m, ref)
    np.testing.assert_array_equal(dyn.data.J, ref.J)
    for j in range(1, m.njoints):
        np.testing.assert_array_equal(dyn.data.oMi[j].homogeneous, ref.oMi[j].homogeneous)
        np.testing.assert_array_equal(dyn.data.v[j].vector, ref.v[j].vector)
        a = dyn.data.a_gf[j].vector.copy()
        a[:3] += dyn.data.oMi[j].rotation.T @ m.gravity.linear
        np.testing.assert_allclose(a, ref.a[j].vector, rtol=0, atol=1e-12)
