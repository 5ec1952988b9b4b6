"""Errors and cost of Cassie's IMU + floating-base estimator on a recorded walking episode.

One episode under the paper's gains (``simulate``) records what the controller read
(exact Pinocchio state, exact IMU); the IMU models and the estimator then run open loop on
it and are compared with the exact state. Cases: the ideal IMU, the VN-100 (datasheet)
and the VN-100 with joint measurements through a stand-in encoder model (joint angles
quantized to ``2 pi / 2**16``, velocities from filtered finite differences at 100 Hz, as
AMBER's ``LAB`` hardware; Cassie's own encoder model belongs to ``robots.cassie.hardware``).
Each with several IMU seeds. Figures: roll / pitch error (max, RMS) [deg], yaw drift at the
end [deg], pelvis velocity error RMS (pelvis frame, per axis and overall) [m/s], position
error at the end [m], and the wall time of ``Imu.measure`` + ``update`` per tick [us] (one
core). Run::

    python benchmarks/cassie_estimator.py [--duration 10] [--vx 0.3] [--seeds 5] [--json out]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def euler_zyx(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (N, 3) [rad] of Pinocchio configurations (N, 23)."""
    x, y, z, w = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


def stand_in_encoders(q: np.ndarray, v: np.ndarray, dt: float, bits: int = 16, cutoff=100.0):
    """Quantized joint angles and filtered finite-difference velocities (N, 16) each."""
    step = 2 * math.pi / 2**bits
    qm = np.round(q / step) * step
    alpha = 1.0 - math.exp(-2 * math.pi * cutoff * dt)
    vm = np.empty_like(v)
    vm[0] = v[0]
    for k in range(1, len(q)):
        vm[k] = vm[k - 1] + alpha * ((qm[k] - qm[k - 1]) / dt - vm[k - 1])
    return qm, vm


def run_estimator(rec: dict, imu_model, seed: int, joints=None, config=None) -> dict:
    """Feed one recorded episode through an IMU model and the estimator (open loop)."""
    from robots.cassie.estimator import FloatingBaseEstimator
    from robots.cassie.imu import Imu

    cq, cv = rec["controller_q"], rec["controller_v"]
    gyro, accel, stance = rec["imu_gyro"], rec["imu_accel"], rec["stance"]
    qj, vj = (cq[:, 7:], cv[:, 6:]) if joints is None else joints
    dt = rec["dt"]
    imu = Imu(imu_model, dt, np.random.default_rng(seed))
    est = FloatingBaseEstimator(config, dt)
    n = len(cq)
    Q, V = np.empty_like(cq), np.empty_like(cv)
    est.reset(cq[0], cv[0])
    imu.measure(gyro[0], accel[0])  # the first tick's sample (reset gave its state)
    Q[0], V[0] = cq[0], cv[0]
    stance = [int(s) for s in stance]
    t0 = time.perf_counter()
    for k in range(1, n):
        g, a = imu.measure(gyro[k], accel[k])
        Q[k], V[k] = est.update(g, a, qj[k], vj[k], stance[k])
    wall = time.perf_counter() - t0
    e = euler_zyx(Q) - euler_zyx(cq)
    e = (e + np.pi) % (2 * np.pi) - np.pi
    ev = V[:, :3] - cv[:, :3]
    gyro_bias, _ = imu.bias
    return {
        "us_per_tick": 1e6 * wall / (n - 1),
        "roll_max_deg": float(np.degrees(np.abs(e[:, 0]).max())),
        "pitch_max_deg": float(np.degrees(np.abs(e[:, 1]).max())),
        "roll_rms_deg": float(np.degrees(np.sqrt(np.mean(e[:, 0] ** 2)))),
        "pitch_rms_deg": float(np.degrees(np.sqrt(np.mean(e[:, 1] ** 2)))),
        "yaw_end_deg": float(np.degrees(e[-1, 2])),
        "yaw_max_deg": float(np.degrees(np.abs(e[:, 2]).max())),
        "velocity_rms": float(np.sqrt(np.mean(np.sum(ev**2, axis=1)))),
        "velocity_rms_xyz": np.sqrt(np.mean(ev**2, axis=0)).tolist(),
        "velocity_max": float(np.abs(ev).max()),
        "position_end": (Q[-1, :3] - cq[-1, :3]).tolist(),
        "imu_gyro_bias_z": float(gyro_bias[2]),
    }


def record(duration: float, vx: float, vy: float) -> dict:
    from robots.cassie.controller import PAPER_GAINS
    from robots.cassie.hardware import IDEAL
    from robots.cassie.simulate import simulate

    # the exact-state controller, so that controller_q/v are the true state
    traj = simulate(PAPER_GAINS, duration=duration, command=(vx, vy), hardware=IDEAL)
    if traj.fell:
        raise SystemExit(f"the recorded episode fell at {traj.t[-1]:.2f} s")
    e = traj.extra
    return {
        "controller_q": e["controller_q"],
        "controller_v": e["controller_v"],
        "imu_gyro": e["imu_gyro"],
        "imu_accel": e["imu_accel"],
        "stance": traj.stance,
        "dt": float(traj.t[1] - traj.t[0]),
    }


def main() -> None:
    from benchmarks._cli import count, seconds

    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=seconds, default=10.0)
    parser.add_argument("--vx", type=float, default=0.3)
    parser.add_argument("--vy", type=float, default=0.0)
    parser.add_argument("--seeds", type=count, default=5)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    from robots.cassie.imu import IDEAL, VN100

    rec = record(args.duration, args.vx, args.vy)
    enc = stand_in_encoders(rec["controller_q"][:, 7:], rec["controller_v"][:, 6:], rec["dt"])
    cases = {
        "ideal": (IDEAL, None, 1),
        "vn100": (VN100, None, args.seeds),
        "vn100+encoders": (VN100, enc, args.seeds),
    }
    out = {"duration_s": args.duration, "command": [args.vx, args.vy], "cases": {}}
    for name, (model, joints, seeds) in cases.items():
        runs = [run_estimator(rec, model, seed, joints) for seed in range(seeds)]
        out["cases"][name] = runs
        keys = [k for k, v in runs[0].items() if isinstance(v, float)]
        print(f"{name} ({seeds} seed{'s' if seeds > 1 else ''}): worst | mean")
        for k in keys:
            vals = np.array([r[k] for r in runs])
            worst = vals[np.argmax(np.abs(vals))]
            print(f"  {k:>16}: {worst:9.4f} | {vals.mean():9.4f}")
        xyz = np.max([r["velocity_rms_xyz"] for r in runs], axis=0)
        print(f"  {'velocity_rms_xyz':>16}: {np.array2string(xyz, precision=4)} (worst)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
