"""The Cassie ID-CLF-QP+: its QP at a real state, hard constraints at the solution."""

from __future__ import annotations

import numpy as np
import pytest

from gains_gym.errors import InvalidGains
from robots.cassie import constants as C
from robots.cassie.controller import N_LAMBDA, PAPER_GAINS, CassieController, q_diagonal
from robots.cassie.dynamics import CassieDynamics, mujoco_to_pinocchio
from robots.cassie.gait_library import GaitLibrary
from robots.cassie.simulate import rigid_to_mujoco


@pytest.fixture(scope="module")
def setup():
    lib = GaitLibrary.load()
    dyn = CassieDynamics()
    ctrl = CassieController(PAPER_GAINS, lib, dynamics=dyn)
    ctrl.reset(0, 0.0, (0.0, 0.0))
    qpos, qvel = rigid_to_mujoco(dyn, ctrl.gait.q0, ctrl.gait.v0)
    q, v = mujoco_to_pinocchio(qpos, qvel)
    return ctrl, q, v, qvel


def test_gains_map_to_the_paper_q_and_bad_gains_are_rejected():
    Q = q_diagonal(PAPER_GAINS)
    assert Q.shape == (18,)
    assert np.allclose(Q[:6], PAPER_GAINS[:6]) and np.allclose(Q[9:15], PAPER_GAINS[6:])
    with pytest.raises(InvalidGains):
        q_diagonal(np.r_[PAPER_GAINS[:11], np.nan])
    with pytest.raises(InvalidGains):
        q_diagonal(PAPER_GAINS[:5])


def test_qp_sizes_dynamics_and_contact_hold_at_the_solution(setup):
    ctrl, q, v, qvel = setup
    u, info = ctrl.compute(0.05, q, v, qvel[:2])
    assert info["ok"]
    qp, x = info["qp"], info["x"]
    assert (qp.n, qp.m, qp.h) == (22, 10, N_LAMBDA)
    # dynamics equality M qdd + H = B u + J' lambda
    M, H = ctrl.dyn.mass_and_bias(q, v)
    J, _ = ctrl.holonomic(q, v)
    qdd, uu, lam = x[:22], x[22:32], x[32:]
    assert np.allclose(M @ qdd + H, ctrl.dyn.B @ uu + J.T @ lam, atol=1e-6)
    # torque bounds and the passive stance toe
    assert np.all(np.abs(uu) <= ctrl.u_max + 1e-6)
    assert abs(uu[4]) < 1e-6
    # friction pyramid on the line foot
    fx, fy, fz, m_lat, m_z = lam[:5]
    mu, ell = C.CONTROL_FRICTION, C.FOOT_HALF_LENGTH
    tol = 1e-6
    assert fz >= -tol
    assert abs(fx) <= mu / np.sqrt(2) * fz + tol and abs(fy) <= mu / np.sqrt(2) * fz + tol
    assert abs(m_lat) <= ell * fz + tol and abs(m_z) <= mu * ell * fz + tol
    # the planned Vdot is the QP's linear term
    assert np.isfinite(info["Vdot"]) and info["V"] >= 0


def test_outputs_start_on_the_gait(setup):
    ctrl, q, v, qvel = setup
    y, dy, J, _, _ = ctrl.outputs(q, v)
    yd, dyd, _ = ctrl.gait.desired(0.0)
    assert np.allclose(y, yd, atol=1e-6) and np.allclose(dy, dyd, atol=1e-6)
    assert np.allclose(J @ v, dy)


def test_a_failed_qp_keeps_the_last_torque(setup):
    ctrl, q, v, qvel = setup
    u0, _ = ctrl.compute(0.05, q, v, qvel[:2])
    failures = ctrl.qp_failures
    bad_v = v.copy()
    bad_v[7] = np.nan
    u1, info = ctrl.compute(0.05, q, bad_v, qvel[:2])
    assert not info["ok"]
    assert ctrl.qp_failures == failures + 1
    assert np.array_equal(u1, u0)
