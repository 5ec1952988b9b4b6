"""The stored AMBER gait: periodicity, virtual constraints, limits, and its zero dynamics."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robots.amber.constants import DEFAULT_PARAMETERS as P
from robots.amber.coordinates import actuated_indices, mujoco_to_pinned, pinned_to_mujoco
from robots.amber.dynamics import AmberDynamics
from robots.amber.gait import Gait, load_gait
from robots.amber.gait_optimizer import GaitOptions, optimize_gait
from robots.amber.model import QPOS_X
from robots.amber.symbolic import PlanarAmber
from robots.control.bezier import bezier


@pytest.fixture(scope="module")
def gait():
    return load_gait()


@pytest.fixture(scope="module")
def sym():
    return PlanarAmber(P)


def test_gait_file_is_a_small_hzd_gait(gait):
    assert gait.alpha.shape[0] == 4 and 4 <= gait.degree <= 5
    assert 0.4 <= gait.step_time <= 0.6
    assert 0.4 <= gait.speed <= 1.0
    assert gait.info["status"] == "Solve_Succeeded"
    assert gait.info["poincare_multiplier"] < 1.0


def test_impact_and_relabeling_return_the_start_state(gait, sym):
    q_end, qd_end = gait.samples["q"][-1], gait.samples["qd"][-1]
    q_plus, qd_plus, impulse = sym.impact_relabeled(q_end, qd_end)
    np.testing.assert_allclose(q_plus, gait.samples["q"][0], atol=1e-6)
    np.testing.assert_allclose(qd_plus, gait.samples["qd"][0], atol=1e-5)
    assert impulse[1] > 0 and abs(impulse[0]) <= 0.6 * impulse[1]


def test_periodicity_through_pinocchio(gait):
    """The same check with the floating model the controller uses (Pinocchio)."""
    dyn = AmberDynamics()
    qpos, qvel = pinned_to_mujoco(gait.samples["q"][-1], gait.samples["qd"][-1], stance=0)
    D = dyn.mass_matrix(qpos)
    E = dyn.compute(qpos, qvel, stance=1).J.copy()  # the striking (right) foot
    x = np.linalg.solve(np.block([[D, -E.T], [E, np.zeros((2, 2))]]), np.r_[D @ qvel, 0, 0])
    q_new, qd_new = mujoco_to_pinned(qpos, x[:7], stance=1)
    np.testing.assert_allclose(q_new, gait.samples["q"][0], atol=1e-6)
    np.testing.assert_allclose(qd_new, gait.samples["qd"][0], atol=1e-5)
    # The trailing foot lifts off after the strike.
    assert (dyn.compute(qpos, x[:7], stance=0).J @ x[:7])[1] > 0


def test_virtual_constraints_hold_along_the_gait(gait):
    dyn = AmberDynamics()
    dp = gait.p_max - gait.p_min
    for q, qd, s in zip(gait.samples["q"], gait.samples["qd"], gait.samples["s"], strict=True):
        qpos, qvel = pinned_to_mujoco(q, qd, stance=0, foot_x=0.3)
        t = dyn.compute(qpos, qvel, stance=0)
        tau = (qpos[QPOS_X] - t.foot[0] - gait.p_min) / dp
        assert tau == pytest.approx(s, abs=1e-9)
        tau_dot = (qvel[QPOS_X] - t.J[0] @ qvel) / dp
        y, dy = bezier(gait.alpha, tau, order=1)
        idx = actuated_indices(0)
        np.testing.assert_allclose(qpos[idx], y, atol=1e-9)
        np.testing.assert_allclose(qvel[idx], dy * tau_dot, atol=1e-6)
        assert abs(t.foot[1] - P.foot_radius) < 1e-12  # the stance foot is on the floor


def test_gait_respects_its_constraints(gait):
    o = GaitOptions(
        **{k: tuple(v) if isinstance(v, list) else v for k, v in gait.info["options"].items()}
    )
    smp = gait.samples
    assert np.abs(smp["u"]).max() <= o.torque_fraction * P.torque_limit + 1e-6
    assert smp["force"][:, 1].min() >= o.min_normal_force - 1e-6
    assert np.all(np.abs(smp["force"][:, 0]) <= o.friction * smp["force"][:, 1] + 1e-6)
    assert np.all(smp["swing_height"][1:-1] > 0)
    assert smp["swing_height"][len(smp["s"]) // 2] >= o.clearance - 1e-6
    knees = smp["q"][:, [1, 4]]
    assert knees.min() >= P.knee_range[0] and knees.max() <= P.knee_range[1]
    assert np.abs(smp["q"][:, [2, 3]]).max() <= P.hip_limit
    assert np.all(np.diff(smp["t"]) > 0)
    assert smp["t"][-1] == pytest.approx(gait.step_time)


def _hip_x(q):
    return -P.shank_length * np.sin(q[0]) - P.thigh_length * np.sin(q[0] + q[1])


def test_zero_dynamics_reach_the_stored_end_state(gait, sym):
    """Integrate the pinned model under exact output zeroing (computed torque on the
    virtual constraints): one step from the stored start ends at the stored end."""
    dp = gait.p_max - gait.p_min
    ls, lt = P.shank_length, P.thigh_length
    B = np.vstack([np.zeros(4), np.eye(4)])

    def rhs(_t, x):
        q, qd = x[:5], x[5:]
        th1, th2 = q[0], q[0] + q[1]
        w1, w2 = qd[0], qd[0] + qd[1]
        jp = np.array([-ls * np.cos(th1) - lt * np.cos(th2), -lt * np.cos(th2), 0, 0, 0])
        jdp = ls * np.sin(th1) * w1**2 + lt * np.sin(th2) * w2**2  # Jdot_p qd
        s = (_hip_x(q) - gait.p_min) / dp
        sd = jp @ qd / dp
        yd, dyd, ddyd = bezier(gait.alpha, s, order=2)
        y = q[1:] - yd
        dy = qd[1:] - dyd * sd
        D = np.asarray(sym.D(q))
        H = np.asarray(sym.H(q, qd)).ravel()
        Jy = np.hstack([np.zeros((4, 1)), np.eye(4)]) - np.outer(dyd, jp) / dp
        Dinv = np.linalg.inv(D)
        nu = -400.0 * y - 40.0 * dy
        A = Jy @ Dinv @ B
        b = -Jy @ Dinv @ H - dyd * jdp / dp - ddyd * sd**2
        u = np.linalg.solve(A, nu - b)
        return np.r_[qd, Dinv @ (B @ u - H)]

    def end(_t, x):
        return (_hip_x(x[:5]) - gait.p_min) / dp - 1.0

    end.terminal = True
    x0 = np.r_[gait.samples["q"][0], gait.samples["qd"][0]]
    sol = solve_ivp(rhs, (0, 2 * gait.step_time), x0, events=end, rtol=1e-8, atol=1e-9)
    assert sol.status == 1, "the step did not reach the end of the phase"
    t_end = sol.t_events[0][0]
    x_end = sol.y_events[0][0]
    assert t_end == pytest.approx(gait.step_time, rel=2e-3)
    np.testing.assert_allclose(x_end[:5], gait.samples["q"][-1], atol=1e-4)
    np.testing.assert_allclose(x_end[5:], gait.samples["qd"][-1], atol=2e-3)


def test_gait_round_trips_through_json(gait, tmp_path):
    path = gait.save(tmp_path / "g.json")
    g2 = load_gait(path)
    np.testing.assert_allclose(g2.alpha, gait.alpha)
    assert g2.step_time == gait.step_time
    for k in gait.samples:
        np.testing.assert_allclose(g2.samples[k], gait.samples[k], atol=1e-9)
    with pytest.raises(ValueError):
        Gait(alpha=np.zeros((3, 5)), p_min=-0.1, p_max=0.1, step_time=0.5, step_length=0.2)


@pytest.mark.slow
def test_optimizer_regenerates_the_stored_gait(gait):
    g = optimize_gait()
    np.testing.assert_allclose(g.alpha, gait.alpha, atol=1e-4)
    assert g.step_time == pytest.approx(gait.step_time, rel=1e-4)
