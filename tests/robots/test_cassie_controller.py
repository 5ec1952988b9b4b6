"""The Cassie ID-CLF-QP+: its QP at a real state, hard constraints at the solution."""

from __future__ import annotations

import numpy as np
import pytest

from gains_core.errors import InvalidGains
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
    assert (qp.n, qp.m, qp.h) == (22, 10, N_LAMBDA + 2)  # the swing springs held: 2 more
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


def test_desired_outputs_are_the_gait_curves_plus_the_foot_placement(setup):
    ctrl, *_ = setup
    g = ctrl.gait
    ctrl.v_prev_step, ctrl.command, ctrl.integral = np.zeros(2), np.zeros(2), np.zeros(2)
    ctrl.turn = 0.0
    for tau in (0.0, 0.21, 0.5, 0.93, 1.0):
        v_nom = g.at_nodes(g.pelvis_velocity, tau)
        for got, ref in zip(ctrl.desired(tau, v_nom), g.desired(tau), strict=True):
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
        assert np.abs(ctrl.offset).max() < 1e-15
    # a forward velocity error moves the swing leg angle by the smoothstep of the offset
    tau = 0.4
    v_nom = g.at_nodes(g.pelvis_velocity, tau)
    y, dy, _ = ctrl.desired(tau, v_nom + [0.1, 0.0])
    off = -ctrl.cfg.kd_x * 0.1
    assert ctrl.offset[0] == pytest.approx(off)
    b = 3 * tau**2 - 2 * tau**3
    assert y[4] - g.desired(tau)[0][4] == pytest.approx(b * off, rel=1e-9)
    T = g.step_time
    assert dy[4] - g.desired(tau)[1][4] == pytest.approx((6 * tau - 6 * tau**2) / T * off)


def test_post_impact_correction_is_the_cubic_hermite_fade(setup):
    ctrl, *_ = setup
    rng = np.random.default_rng(0)
    e, ed = rng.normal(scale=0.1, size=9), rng.normal(size=9)
    ctrl._latch_correction(e, ed)
    sb = ctrl.cfg.correction_phase
    L = sb * ctrl.gait.step_time
    v_head = (0.0, 0.0)
    for tau in (0.0, 0.1, 0.3, 0.49, 0.6):
        with_fade, nodes = ctrl._desired(tau, v_head, None, True)
        without, _ = ctrl._desired(tau, v_head, nodes, False)
        diff = with_fade - without
        s = min(tau / sb, 1.0)
        h0, h1 = 1 - 3 * s**2 + 2 * s**3, s - 2 * s**2 + s**3
        dh0, dh1 = (-6 * s + 6 * s**2) / L, (1 - 4 * s + 3 * s**2) / L
        ddh0, ddh1 = (-6 + 12 * s) / L**2, (-4 + 6 * s) / L**2
        ref = np.r_[e * h0 + ed * L * h1, e * dh0 + ed * L * dh1, e * ddh0 + ed * L * ddh1]
        np.testing.assert_allclose(diff, ref if tau < sb else 0.0, atol=1e-10)
    ctrl.correction = None


def test_full_and_condensed_qp_ticks_agree(setup):
    """The controller's full-QP path (``qp = None``: any ``qpsolvers`` solver) and its
    condensed QP give the same tick."""
    ctrl, q, v, qvel = setup
    lib = ctrl.lib
    full = CassieController(PAPER_GAINS, lib, dynamics=CassieDynamics())
    full.qp = None
    cond = CassieController(PAPER_GAINS, lib, dynamics=CassieDynamics())
    for c in (full, cond):
        c.reset(0, 0.0, (0.0, 0.0))
    for t in (0.05, 0.0505):  # the second condensed tick steps from the first's solution
        (u_f, i_f), (u_c, i_c) = full.compute(t, q, v, qvel[:2]), cond.compute(t, q, v, qvel[:2])
    assert i_f["ok"] and i_c["ok"]
    np.testing.assert_allclose(u_c, u_f, atol=1e-5)
    np.testing.assert_allclose(i_c["lam"], i_f["lam"], atol=1e-4)
    np.testing.assert_allclose(i_c["x"][:22], i_f["x"][:22], atol=1e-5)
    assert i_c["V"] == pytest.approx(i_f["V"], rel=1e-12)
    assert i_c["Vdot"] == pytest.approx(i_f["Vdot"], rel=1e-6, abs=1e-6)
    np.testing.assert_array_equal(i_c["y"], i_f["y"])


def test_holding_the_swing_springs_plans_them_still_in_both_qp_forms(setup):
    """With ``hold_swing_springs`` (the default) the QP has two more multipliers, the
    planned swing-spring accelerations vanish (they do not without it, at a state whose
    swing springs carry a stance-like deflection), the dynamics hold, and the condensed QP
    agrees with the full."""
    from dataclasses import replace

    from robots.cassie.controller import ControllerConfig

    ctrl, q, v, qvel = setup
    dyn = ctrl.dyn
    swing = [dyn.v_index("right", j) for j in C.SPRING_JOINTS]  # left stance at reset
    q2 = q.copy()
    for j, dq in zip(C.SPRING_JOINTS, (-0.05, 0.05), strict=True):
        q2[dyn.q_index("right", j)] += dq
    hold = ControllerConfig()  # the default
    paper = replace(hold, hold_swing_springs=False)
    ticks = {}
    cases = (("paper", paper, False), ("hold", hold, False), ("full", hold, True))
    for name, config, full in cases:
        c = CassieController(PAPER_GAINS, ctrl.lib, config=config, dynamics=CassieDynamics())
        if full:
            c.qp = None
        c.reset(0, 0.0, (0.0, 0.0))
        for t in (0.05, 0.0505):
            u, info = c.compute(t, q2, v, qvel[:2])
        assert info["ok"]
        ticks[name] = (c, u, info)
    c, u, info = ticks["hold"]
    x = info["x"]
    assert c.n_lambda == N_LAMBDA + 2 and info["lam"].shape == (N_LAMBDA + 2,)
    M, H = c.dyn.mass_and_bias(q2, v)
    J, _ = c.holonomic(q2, v)
    assert J.shape == (N_LAMBDA + 2, 22)
    np.testing.assert_allclose(M @ x[:22] + H, c.dyn.B @ x[22:32] + J.T @ x[32:], atol=1e-6)
    # held: a soft cost against the tiny regularization (rad/s^2); free: hundreds
    assert np.max(np.abs(x[swing])) < 0.05
    assert np.max(np.abs(ticks["paper"][2]["x"][swing])) > 100.0
    _, u_f, i_f = ticks["full"]
    np.testing.assert_allclose(u, u_f, atol=1e-5)
    np.testing.assert_allclose(info["lam"], i_f["lam"], atol=1e-4)


def test_spring_compensation_moves_the_leg_lengths_by_the_springs_shortening(setup):
    """Off the desired leg lengths are the gait's; on, the stance leg's is
    raised and the swing leg's lowered by the measured shortening of the stance leg (rigid
    length minus the springs-read hip-to-foot distance): zero with the springs at rest,
    millimetres with the knee spring bent. Read after the post-impact correction has faded
    (it starts each step at the actual outputs, the compensation included)."""
    from dataclasses import replace

    setup_ctrl, q, v, qvel = setup
    off = replace(setup_ctrl.cfg, spring_compensation=0.0, swing_compensation=0.0)
    ctrl0 = CassieController(PAPER_GAINS, setup_ctrl.lib, off)
    ctrl = CassieController(
        PAPER_GAINS, setup_ctrl.lib, replace(off, spring_compensation=1.0,
                                             swing_compensation=0.5, spring_compensation_time=0.0)
    )  # fmt: skip
    shin = ctrl.dyn.q_index("left", "shin")
    t_late = 0.9 * ctrl0.gait.step_time  # past correction_phase
    for deflection in (0.0, -0.05):
        qs = q.copy()
        qs[shin] = deflection
        desired = []
        for c in (ctrl0, ctrl):
            c.reset(0, 0.0, (0.0, 0.0))
            c.qp_input(0.001, qs, v, qvel[:2])  # latches the correction
            inp, _ = c.qp_input(t_late, qs, v, qvel[:2])
            desired.append(c.outputs(qs, v)[0][2:4] - inp.eta[2:4])  # y_d = y - eta
        stance_rise, swing_rise = desired[1] - desired[0]
        shortening = ctrl._buffers.shared["shortening"][0]
        assert stance_rise == pytest.approx(shortening, rel=1e-9, abs=1e-12)
        assert swing_rise == pytest.approx(-0.5 * stance_rise, rel=1e-9, abs=1e-12)
        if deflection:
            assert 0.001 < stance_rise < 0.05  # the bent knee spring shortens the leg
        else:
            assert abs(stance_rise) < 1e-9


@pytest.mark.parametrize("extension", [0.0, 0.3])
def test_a_late_strike_keeps_the_swing_leg_reaching_with_consistent_rates(setup, extension):
    """Past phase 1 the swing leg lengthens at the gait's touchdown rate (plus
    ``swing_extension`` per step time), the desired rate is that position's derivative and
    the other outputs are held (rates and accelerations zero)."""
    from dataclasses import replace

    ctrl0 = setup[0]
    ctrl = CassieController(PAPER_GAINS, ctrl0.lib, replace(ctrl0.cfg, swing_extension=extension))
    ctrl.reset(0, 0.0, (0.0, 0.0))
    T = ctrl.gait.step_time
    v = np.zeros(2)
    y1, yd1, _ = ctrl.desired(1.0, v)
    ya, yda, ydda = ctrl.desired(1.02, v)
    yb, _, _ = ctrl.desired(1.06, v)
    rate = yd1[3] + extension / T
    assert yda[3] == pytest.approx(rate, rel=1e-12)
    assert (yb[3] - ya[3]) / (0.04 * T) == pytest.approx(rate, rel=1e-9)
    others = np.r_[0:3, 4:9]
    assert np.allclose(ya[others], y1[others], atol=1e-12)
    assert np.all(yda[others] == 0.0) and np.all(ydda == 0.0)


@pytest.mark.parametrize("stance", [0, 1])
def test_the_compiled_sole_rows_equal_pinocchios_frame_terms(setup, stance):
    """_sole_terms (views of Pinocchio's joint terms) gives the sole's Jacobian, placement
    and classical acceleration that Pinocchio's frame functions give, up to round-off."""
    import pinocchio as pin

    ctrl, q, v, _ = setup
    rng = np.random.default_rng(stance)
    vr = v + rng.normal(scale=0.5, size=v.shape)
    ctrl.stance = stance
    J, Jdv = ctrl.holonomic(q, vr)
    m, d = ctrl.dyn.model, ctrl.dyn.data
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    fid = ctrl.sole_frame[C.LEGS[stance]]
    pin.forwardKinematics(m, d, q, vr, np.zeros(m.nv))  # Pinocchio's frame functions read a
    H = pin.updateFramePlacement(m, d, fid).homogeneous
    J6 = pin.getFrameJacobian(m, d, fid, lwa)
    acc = pin.getFrameClassicalAcceleration(m, d, fid, lwa).vector
    J6_kernel, H_kernel = ctrl.stance_sole
    np.testing.assert_allclose(H_kernel, H, rtol=0, atol=1e-14)
    np.testing.assert_allclose(J6_kernel, J6, rtol=0, atol=1e-13)
    S5 = np.zeros((5, 6))
    S5[:3, :3] = np.eye(3)
    S5[3, 3:] = H[:3, 1]
    S5[4, 5] = 1.0
    np.testing.assert_allclose(J[:5], S5 @ J6, rtol=0, atol=1e-13)
    np.testing.assert_allclose(Jdv[:5], S5 @ acc, rtol=0, atol=1e-12 * max(1, abs(acc).max()))
    ctrl.stance = 0


def test_the_compiled_tick_is_the_python_tick_bit_for_bit(setup, monkeypatch):
    """compute's one compiled call (``tick_qp``: from Pinocchio's passes to the built
    condensed QP) gives exactly what the Python path (the same kernels one after another)
    gives: torques, solution, QP, outputs, foot placement and the filter's state, over a
    walk's ticks that cross stance switches and the post-impact correction's end."""
    import robots.cassie.controller as controller_module
    from robots.cassie.simulate import simulate

    lib = setup[0].lib
    tr = simulate(PAPER_GAINS, duration=0.9, command=(0.3, 0.0))
    q, v = tr.extra["controller_q"], tr.extra["controller_v"]
    assert len(set(tr.stance.tolist())) == 2
    fused, python = (CassieController(PAPER_GAINS, lib, dynamics=CassieDynamics()) for _ in "ab")
    python._fused = False
    calls = []
    kernel = controller_module.tick_qp
    monkeypatch.setattr(controller_module, "tick_qp", lambda *a: calls.append(1) or kernel(*a))
    for c in (fused, python):
        c.reset(0, 0.0, (0.0, 0.0))
    for k in range(0, len(tr.t), 3):
        for c in (fused, python):
            if int(tr.stance[k]) != c.stance:
                c.switch_stance(tr.t[k], q[k, :2], 0.0)
        n, latched = len(calls), fused.correction is not None  # (latched in Python)
        (u_a, a), (u_b, b) = (c.compute(tr.t[k], q[k], v[k], tr.v[k, :2]) for c in (fused, python))
        assert len(calls) == n + latched
        for key in ("y", "dy", "u_ff", "lam", "x"):
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
        np.testing.assert_array_equal(u_a, u_b)
        assert (a["V"], a["Vdot"]) == (b["V"], b["Vdot"])
        for name in ("P", "c", "G_rhs"):
            np.testing.assert_array_equal(getattr(a["qp"], name), getattr(b["qp"], name))
        np.testing.assert_array_equal(fused.offset, python.offset)
        np.testing.assert_array_equal(fused.stance_sole[0], python.stance_sole[0])
    assert len(calls) > 0.9 * len(range(0, len(tr.t), 3))  # most ticks took the compiled call
    shared = (fused._buffers.shared, python._buffers.shared)
    np.testing.assert_array_equal(shared[0]["shortening"], shared[1]["shortening"])
