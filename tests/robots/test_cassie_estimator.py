"""Cassie's floating-base estimator, open loop on a recorded walk (3 s at 0.3 m/s).

The controller's exact inputs (Pinocchio state, exact IMU of the previous physics step,
stance) are recorded once; IMU models and the estimator run on them and are compared
with the exact state. Measured on that walk (errors; the bounds in the tests leave about
a factor of two to three):
ideal IMU: roll / pitch <= 0.16 / 0.24 deg, velocity error RMS 0.020 m/s (per axis at
most 0.014, worst tick 0.036), yaw 0.004 deg, position 0.021 m (height);
VN-100, 3 seeds: roll / pitch <= 0.20 / 0.22 deg, velocity RMS 0.020 m/s, yaw within
0.016 deg of the bias's prediction; gyro biases of 0.5 deg/s per axis: roll / pitch
<= 0.48 deg while the yaw drifts by the bias times the time (to 0.006 deg);
a 2.8 deg initial tilt error: 0.1 to 0.3 deg after 1.5 s.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from gains_core.errors import InvalidConfiguration
from robots.cassie.controller import PAPER_GAINS
from robots.cassie.estimator import EstimatorConfig, FloatingBaseEstimator, steady_state_gains
from robots.cassie.hardware import IDEAL as IDEAL_HARDWARE
from robots.cassie.imu import IDEAL, VN100, Imu, ImuModel
from robots.cassie.simulate import simulate

DT = 0.0005


@pytest.fixture(scope="module")
def episode():
    # recorded with the exact-state controller: controller_q/v are then the true state
    traj = simulate(PAPER_GAINS, duration=3.0, command=(0.3, 0.0), hardware=IDEAL_HARDWARE)
    assert not traj.fell
    e = traj.extra
    return {
        "q": e["controller_q"],
        "v": e["controller_v"],
        "gyro": e["imu_gyro"],
        "accel": e["imu_accel"],
        "stance": [int(s) for s in traj.stance],
    }


def _run(ep, imu_model=IDEAL, seed=0, config=None):
    """Estimates ``Q (N, 23)``, ``V (N, 22)``, the IMU and the estimator after the run."""
    q, v = ep["q"], ep["v"]
    imu = Imu(imu_model, DT, np.random.default_rng(seed))
    est = FloatingBaseEstimator(config, DT)
    est.reset(q[0], v[0])
    imu.measure(ep["gyro"][0], ep["accel"][0])
    Q, V = q.copy(), v.copy()
    for k in range(1, len(q)):
        g, a = imu.measure(ep["gyro"][k], ep["accel"][k])
        Q[k], V[k] = est.update(g, a, q[k, 7:], v[k, 6:], ep["stance"][k])
    return Q, V, imu, est


def _euler(q):
    x, y, z, w = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees(np.stack([roll, pitch, yaw], axis=1))


def _errors(ep, Q, V):
    e = _euler(Q) - _euler(ep["q"])
    ev = V[:, :3] - ep["v"][:, :3]
    return {
        "roll": np.abs(e[:, 0]).max(),
        "pitch": np.abs(e[:, 1]).max(),
        "yaw_end": e[-1, 2],
        "v_rms": math.sqrt(np.mean(np.sum(ev**2, axis=1))),
        "v_rms_axis": np.sqrt(np.mean(ev**2, axis=0)),
        "v_max": np.abs(ev).max(),
        "position_end": np.abs(Q[-1, :3] - ep["q"][-1, :3]),
    }


def test_ideal_imu_tracks_the_truth_tightly(episode):
    Q, V, _, _ = _run(episode, IDEAL)
    err = _errors(episode, Q, V)
    assert err["roll"] < 0.5 and err["pitch"] < 0.5  # deg
    assert err["v_rms"] < 0.05 and np.all(err["v_rms_axis"] < 0.035)  # m/s
    assert err["v_max"] < 0.12
    assert abs(err["yaw_end"]) < 0.03  # deg
    assert np.all(err["position_end"] < 0.06)  # m
    # the joints pass through, the quaternion stays unit
    assert np.array_equal(Q[:, 7:], episode["q"][:, 7:])
    assert np.array_equal(V[:, 6:], episode["v"][:, 6:])
    assert np.allclose(np.linalg.norm(Q[:, 3:7], axis=1), 1.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_vn100_errors_are_bounded_and_yaw_drifts_with_the_bias(episode, seed):
    Q, V, imu, _ = _run(episode, VN100, seed)
    err = _errors(episode, Q, V)
    assert err["roll"] < 0.75 and err["pitch"] < 0.75
    assert err["v_rms"] < 0.05
    # yaw is never corrected: it drifts by the bias times the time, give or take the
    # angle random walk (N sqrt(T), 0.006 deg at 3 s) and the ideal IMU's own error
    T = (len(Q) - 1) * DT
    predicted = math.degrees(imu.bias[0][2] * T)
    assert abs(err["yaw_end"] - predicted) < 0.05


def test_large_gyro_bias_makes_yaw_wander_not_roll_and_pitch(episode):
    bias = math.radians(0.5)  # deg/s, far beyond the VN-100's 10 deg/h
    model = ImuModel(gyro_bias_initial=bias, rate=800.0)
    for seed in (0, 1):
        Q, V, imu, est = _run(episode, model, seed)
        err = _errors(episode, Q, V)
        T = (len(Q) - 1) * DT
        predicted = math.degrees(imu.bias[0][2] * T)
        assert abs(predicted) > 0.2  # the case is a real test of the drift
        assert abs(err["yaw_end"] - predicted) < 0.05 + 0.03 * abs(predicted)
        assert err["roll"] < 1.5 and err["pitch"] < 1.5
        assert err["v_rms"] < 0.06
        # the tilt-axis biases are being learned (same sign, under the true value)
        b_true, b_est = imu.bias[0][:2], est.gyro_bias[:2]
        assert np.all(np.sign(b_est) == np.sign(b_true))
        assert np.all(np.abs(b_est) < np.abs(b_true))


def test_initial_tilt_error_is_corrected_by_the_leg_kinematics(episode):
    # told a pose 2 deg off in roll and pitch, the estimate comes back within 1.5 s
    # (tilt time constant 1.1 s); the leg kinematics are the only source of that
    q, v = episode["q"], episode["v"]
    q0 = q[0].copy()
    R0 = pin.Quaternion(q0[6], q0[3], q0[4], q0[5]).toRotationMatrix()
    off = pin.Quaternion(R0 @ pin.rpy.rpyToMatrix(math.radians(2.0), math.radians(-2.0), 0.0))
    q0[3:7] = [off.x, off.y, off.z, off.w]
    est = FloatingBaseEstimator()
    est.reset(q0, v[0])

    def tilt(qq):  # angle between the estimated and the true gravity direction [deg]
        x, y, z, w = qq[3:7]
        return np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])

    errors = []
    for k in range(1, len(q)):
        qe, _ = est.update(
            episode["gyro"][k], episode["accel"][k], q[k, 7:], v[k, 6:], episode["stance"][k]
        )
        errors.append(math.degrees(math.acos(min(1.0, tilt(qe) @ tilt(q[k])))))
    errors = np.array(errors)
    assert errors[0] > 2.5
    assert np.all(errors[3000:] < 0.8)


def test_touchdown_window_keeps_impacts_out_of_the_estimate(episode):
    # at the strike the new stance foot still slides and sinks for ~25 ms (measured: the
    # velocity error RMS is 3x larger when its kinematics are trusted at once)
    Q, V, _, _ = _run(episode, IDEAL)
    Q0, V0, _, _ = _run(episode, IDEAL, config=EstimatorConfig(touchdown_window=0.0))
    assert 2 * _errors(episode, Q, V)["v_rms"] < _errors(episode, Q0, V0)["v_rms"]


def test_same_seed_same_estimate(episode):
    short = {k: v[:800] for k, v in episode.items()}
    a = _run(short, VN100, 7)
    b = _run(short, VN100, 7)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_read_outs_agree_with_the_state(episode):
    q, v = episode["q"], episode["v"]
    est = FloatingBaseEstimator()
    est.reset(q[0], v[0])
    for k in range(1, 400):
        qe, ve = est.update(
            episode["gyro"][k], episode["accel"][k], q[k, 7:], v[k, 6:], episode["stance"][k]
        )
    R = pin.Quaternion(qe[6], qe[3], qe[4], qe[5]).toRotationMatrix()
    assert np.allclose(est.rotation(), R)
    assert np.allclose(est.quaternion, qe[3:7])
    assert np.allclose(est.velocity_world_xy(), (R @ ve[:3])[:2])
    assert est.yaw() == pytest.approx(math.atan2(R[1, 0], R[0, 0]))
    # world velocity close to the truth (MuJoCo's qvel[:2] is what the controller read)
    Rt = pin.Quaternion(q[399, 6], q[399, 3], q[399, 4], q[399, 5]).toRotationMatrix()
    assert np.allclose(est.velocity_world_xy(), (Rt @ v[399, :3])[:2], atol=0.05)
    # the tick loop's views: the same numbers as the copies, rewritten by the next update
    qv, vv, vxy = est.latest_views()
    np.testing.assert_array_equal(qv, qe)
    np.testing.assert_array_equal(vv, ve)
    np.testing.assert_array_equal(vxy, est.velocity_world_xy())
    est.update(episode["gyro"][400], episode["accel"][400], q[400, 7:], v[400, 6:], 0)
    np.testing.assert_array_equal(qv, est.estimate()[0])
    assert not np.array_equal(qv, qe)


def _riccati_by_doubling(F, Q, H, R, n=40):
    """Steady state of ``P <- F (P - P H' (H P H' + R)^-1 H P) F' + Q`` by doubling.

    Each iteration of the structured doubling algorithm covers twice as many steps of the
    recursion as the last: 40 of them are 2**40 ticks, an independent check of the
    generalized-eigenvalue solver behind ``scipy.linalg.solve_discrete_are``.
    """
    A, G, X = F.T, H.T @ np.linalg.solve(R, H), Q
    eye = np.eye(len(F))
    for _ in range(n):
        W = np.linalg.inv(eye + G @ X)
        A, G, X = A @ W @ A, G + A @ W @ G @ A.T, X + A.T @ X @ W @ A
    return X


def test_gains_are_the_kalman_filters_steady_state():
    cfg = EstimatorConfig()
    g = cfg.gravity
    F = np.array([[1.0, g * DT, 0.0], [0.0, 1.0, -DT], [0.0, 0.0, 1.0]])
    Q = np.diag([cfg.accel_noise**2, cfg.gyro_noise**2, cfg.gyro_bias_walk**2]) * DT
    H = np.array([[1.0, 0.0, 0.0]])
    R = np.array([[cfg.leg_velocity_noise[0] ** 2]])
    P = _riccati_by_doubling(F, Q, H, R)
    # one more plain step leaves it unchanged: it is the fixed point
    S = H @ P @ H.T + R
    P1 = F @ (P - P @ H.T @ np.linalg.solve(S, H @ P)) @ F.T + Q
    assert np.allclose(P1, P, rtol=1e-9, atol=0)
    K = (P @ H.T / S).ravel()
    gains = steady_state_gains(cfg, DT)
    assert np.allclose(gains["forward"], K, rtol=1e-3)
    assert np.allclose(gains["lateral"], K * [1.0, -1.0, -1.0], rtol=1e-3)
    # the closed loop is stable in every channel
    for name, Fc in (("forward", F), ("vertical", np.array([[1.0, -DT], [0.0, 1.0]]))):
        k = gains[name]
        Hc = np.eye(1, len(k))
        assert np.max(np.abs(np.linalg.eigvals((np.eye(len(k)) - np.outer(k, Hc)) @ Fc))) < 1


def test_bad_input_is_refused(episode):
    est = FloatingBaseEstimator()
    q, v = episode["q"][0], episode["v"][0]
    with pytest.raises(InvalidConfiguration, match="reset"):
        est.update(np.zeros(3), np.zeros(3), q[7:], v[6:], 0)
    with pytest.raises(InvalidConfiguration, match=r"\(23,\)"):
        est.reset(q[:7], v)
    with pytest.raises(InvalidConfiguration, match=r"\(22,\)"):
        est.reset(q, np.append(v, 0.0))
    bad = q.copy()
    bad[3:7] = 0.0
    with pytest.raises(InvalidConfiguration, match="quaternion"):
        est.reset(bad, v)
    bad[3:7] = np.nan
    with pytest.raises(InvalidConfiguration):
        est.reset(bad, v)
    for kwargs in (
        {"accel_noise": 0.0},
        {"leg_velocity_noise": (0.05,)},
        {"position_time_constant": -1.0},
        {"touchdown_window": -0.1},
        {"touchdown_gate": 0.0},
    ):
        with pytest.raises(InvalidConfiguration):
            EstimatorConfig(**kwargs)
    with pytest.raises(InvalidConfiguration):
        FloatingBaseEstimator(dt=0.0)


def test_the_controllers_kinematics_give_the_estimators_own_correction(episode):
    """In the loop the estimator's leg step reads the soles from the controller's Pinocchio
    pass at the a priori estimate (world frame), folded into the next tick's predict; alone
    it makes a pass of its own (pelvis frame). Every way gives the same corrected state,
    touchdown windows included."""
    from robots.cassie.controller import CassieController
    from robots.cassie.gait_library import GaitLibrary

    q, v, stance = episode["q"], episode["v"], episode["stance"]
    ctrl = CassieController(PAPER_GAINS, GaitLibrary.load())
    alone, shared = FloatingBaseEstimator(), FloatingBaseEstimator(dynamics=ctrl.dyn)
    alone.reset(q[0], v[0])
    shared.reset(q[0], v[0])
    folded = None  # the last tick's correction, to pass to this tick's predict
    windows = corrected = 0
    for k in range(1, 1800):
        args = (episode["gyro"][k], episode["accel"][k], q[k, 7:], v[k, 6:], stance[k])
        qa, va = alone.update(*args)
        qp, vp = shared.predict(*args, *(folded or ()))
        folded = None
        windows += len(shared.legs) == 2
        ctrl.stance = stance[k]
        ctrl.holonomic(qp, vp)
        soles = np.zeros((2, 6))
        if k % 3 == 0:  # every sole from sole_kinematics
            ctrl.sole_kinematics(shared.legs, soles)
            shared.correct(soles)
        elif k % 3 == 1:  # the stance sole from the pass's own Jacobian and placement
            ctrl.sole_kinematics(shared.legs[1:], soles)
            shared.correct(soles, *ctrl.stance_sole)
        elif k % 6 == 2:  # the same, folded into the next predict (the simulation's way)
            ctrl.sole_kinematics(shared.legs[1:], soles)
            folded = (soles, *ctrl.stance_sole)
            continue
        else:  # every sole from sole_kinematics, folded into the next predict
            ctrl.sole_kinematics(shared.legs, soles)
            folded = (soles,)
            continue
        qs, vs = shared.estimate()
        assert np.allclose(qs, qa, rtol=0, atol=1e-12) and np.allclose(vs, va, rtol=0, atol=1e-12)
        corrected += not np.array_equal(vp, vs)
    assert windows > 200  # touchdown windows with both feet read were compared
    assert corrected > 1100  # the correction moved the prior (not in gated-out ticks)


def test_predict_and_correct_come_in_pairs(episode):
    q, v = episode["q"], episode["v"]
    est = FloatingBaseEstimator()
    est.reset(q[0], v[0])
    args = (episode["gyro"][1], episode["accel"][1], q[1, 7:], v[1, 6:], episode["stance"][1])
    est.predict(*args)
    with pytest.raises(InvalidConfiguration, match="correct"):
        est.predict(*args)  # the last correction is missing
    with pytest.raises(InvalidConfiguration, match=r"\(2, 6\)"):
        est.correct(np.zeros(6))
    with pytest.raises(InvalidConfiguration, match="both or neither"):
        est.correct(np.zeros((2, 6)), np.zeros((6, 22)))
    with pytest.raises(InvalidConfiguration, match=r"\(6, 22\)"):
        est.correct(np.zeros((2, 6)), np.zeros((3, 22)), np.eye(4))
    est.correct(np.zeros((2, 6)))
    with pytest.raises(InvalidConfiguration, match="predict"):
        est.correct(np.zeros((2, 6)))
    with pytest.raises(InvalidConfiguration, match="exactly when"):
        est.predict(*args, np.zeros((2, 6)), np.zeros((6, 22)), np.eye(4))  # nothing to fold
    est.predict(*args)
    with pytest.raises(InvalidConfiguration, match=r"\(4, 4\)"):
        est.predict(*args, np.zeros((2, 6)), np.zeros((6, 22)), np.eye(3))
    with pytest.raises(InvalidConfiguration, match="stance"):
        est.advance(2)
    est.correct(np.zeros((2, 6)))
    with pytest.raises(InvalidConfiguration, match="predict"):
        est.fold_buffers()  # no predict awaits its correction
