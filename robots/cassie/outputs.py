"""Cassie's nine walking outputs (virtual constraints), written once in CasADi.

The outputs are functions of ``z = [pelvis roll, pelvis pitch, stance leg (5), swing leg
(5)]`` (motor joints in the order ``constants.MOTOR_JOINTS``), in *left-stance form*: a
right-stance state is mirrored first (pelvis roll negated, legs swapped; both legs share
joint conventions, so nothing else changes). The legs are taken rigid (springs at rest,
``tarsus = 13 deg - knee``): the outputs then depend on motor positions only and have
relative degree two through the motors, and the spring deflections are left to the
dynamics.

Order (the paper's six tuned outputs first, then the three fixed ones):
``pelvis_roll, pelvis_pitch, stance_leg_length, swing_leg_length, swing_leg_angle,
swing_hip_roll, stance_hip_yaw, swing_hip_yaw, swing_foot_pitch`` [rad, rad, m, m, rad,
rad, rad, rad, rad]. Leg length and angle come from the vector ``r`` from the hip-pitch
joint to the foot joint in the pelvis frame: ``length = |r|``,
``angle = atan2(-r_x, -r_z)`` (positive with the foot behind the hip).

:func:`output_functions` gives ``y(z)`` and its derivatives over ``z``;
:func:`state_output_function` composes them with the map from a Pinocchio state (ZYX Euler
angles of the pelvis quaternion and their rates from the body angular velocity) into one
CasADi function per stance leg, so that a control tick gets ``y``, ``ydot``, ``J_y`` and
``Jdot_y v`` in Pinocchio's velocity coordinates from one evaluation.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from robots.cassie import constants as C

__all__ = [
    "OUTPUT_NAMES",
    "N_OUTPUTS",
    "TUNED",
    "leg_vector",
    "output_functions",
    "state_output_function",
    "state_output_kernels",
    "kernel_module_source",
    "KERNEL_MODULE",
]

OUTPUT_NAMES = (
    "pelvis_roll",
    "pelvis_pitch",
    "stance_leg_length",
    "swing_leg_length",
    "swing_leg_angle",
    "swing_hip_roll",
    "stance_hip_yaw",
    "swing_hip_yaw",
    "swing_foot_pitch",
)
N_OUTPUTS = len(OUTPUT_NAMES)
#: The outputs whose Q entries the paper tunes (a1..a6 positions, a7..a12 velocities).
TUNED = slice(0, 6)


def _step(a, along: float, perp: float):
    """A planar link offset at cumulative angle ``a``: (forward X, up Z)."""
    return along * ca.vertcat(ca.sin(a), -ca.cos(a)) + perp * ca.vertcat(ca.cos(a), ca.sin(a))


def leg_vector(q_leg, side: float = 1.0):
    """Hip-pitch joint -> foot joint in the pelvis frame, rigid leg (CasADi, shape (3,)).

    Args:
        q_leg: ``[hip roll, hip yaw, hip pitch, knee, foot]`` [rad].
        side: +1 for the left leg, -1 for the right (mirrored roll and yaw axes).
    """
    hr, hy, hp, kn = q_leg[0], q_leg[1], q_leg[2], q_leg[3]
    p = _step(hp, C.THIGH_LENGTH, 0.0)
    p = p + _step(hp + kn, *C.KNEE_TO_SHIN)
    p = p + _step(hp + kn, C.SHIN_LENGTH, 0.0)
    p = p + _step(hp + C.TARSUS_OFFSET, *C.TARSUS_TO_FOOT)
    X, Z = p[0], p[1]
    # yaw about the pelvis z axis (side-signed), then roll about x (side-signed)
    a = ca.cos(hy) * X
    b = side * ca.sin(hy) * X
    y = ca.cos(hr) * b - side * ca.sin(hr) * Z
    z = side * ca.sin(hr) * b + ca.cos(hr) * Z
    return ca.vertcat(a, y, z)


def outputs_left_stance(z):
    """The nine outputs of a left-stance state ``z`` (12,), CasADi expression (9,)."""
    roll, pitch = z[0], z[1]
    st, sw = z[2:7], z[7:12]
    r_st = leg_vector(st, 1.0)
    r_sw = leg_vector(sw, -1.0)
    return ca.vertcat(
        roll,
        pitch,
        ca.norm_2(r_st),
        ca.norm_2(r_sw),
        ca.atan2(-r_sw[0], -r_sw[2]),
        sw[0],
        st[1],
        sw[1],
        sw[4],
    )


def output_functions() -> dict[str, ca.Function]:
    """``y(z)`` (9), ``J(z)`` (9, 12), ``jdot_zdot(z, zdot)`` (9) as CasADi Functions."""
    z = ca.SX.sym("z", 12)
    zd = ca.SX.sym("zd", 12)
    y = outputs_left_stance(z)
    J = ca.jacobian(y, z)
    jd = ca.jacobian(J @ zd, z) @ zd
    return {
        "y": ca.Function("cassie_outputs", [z], [y]),
        "J": ca.Function("cassie_output_jacobian", [z], [J]),
        "all": ca.Function(
            "cassie_output_all", [z, zd], [ca.densify(y), ca.densify(J), ca.densify(jd)]
        ),
    }


def _euler_zyx(quat_xyzw, w):
    """Pelvis ``yaw, pitch, roll``, their rates ``Einv w`` and ``d/dt(Einv) w`` (CasADi).

    ``quat_xyzw``: unit quaternion in Pinocchio's order; ``w``: body angular velocity (3,).
    The same formulas as :func:`robots.cassie.controller.euler_rates`.
    """
    x, y, z, qw = (quat_xyzw[i] for i in range(4))
    r00 = 1 - 2 * (y * y + z * z)
    r10 = 2 * (x * y + qw * z)
    r20 = 2 * (x * z - qw * y)
    r21 = 2 * (y * z + qw * x)
    r22 = 1 - 2 * (x * x + y * y)
    pitch = ca.asin(ca.fmin(ca.fmax(-r20, -1.0), 1.0))
    roll = ca.atan2(r21, r22)
    yaw = ca.atan2(r10, r00)
    sp, cp, sr, cr = ca.sin(pitch), ca.cos(pitch), ca.sin(roll), ca.cos(roll)
    tp = sp / cp
    Einv = ca.vertcat(
        ca.horzcat(0.0, sr / cp, cr / cp),
        ca.horzcat(0.0, cr, -sr),
        ca.horzcat(1.0, sr * tp, cr * tp),
    )
    rates = Einv @ w
    pd, rd = rates[1], rates[2]
    sec2 = 1.0 / cp**2
    dE_dp = ca.vertcat(
        ca.horzcat(0.0, sr * tp / cp, cr * tp / cp),
        ca.horzcat(0.0, 0.0, 0.0),
        ca.horzcat(0.0, sr * sec2, cr * sec2),
    )
    dE_dr = ca.vertcat(
        ca.horzcat(0.0, cr / cp, -sr / cp),
        ca.horzcat(0.0, -sr, -cr),
        ca.horzcat(0.0, cr * tp, -sr * tp),
    )
    return yaw, pitch, roll, Einv, rates, (dE_dp * pd + dE_dr * rd) @ w


def state_output_function(
    stance: int, leg_q: tuple[np.ndarray, np.ndarray], leg_v: tuple[np.ndarray, np.ndarray]
) -> ca.Function:
    """The outputs of a Pinocchio state ``(q (23,), v (22,))`` with ``stance`` (0 left, 1 right).

    Args:
        stance: the stance leg; a right-stance state is mirrored (roll negated, legs
            swapped) into the left-stance form.
        leg_q, leg_v: configuration and velocity indices (5,) of each leg's motor joints
            (left, right) in the order ``constants.MOTOR_JOINTS``.

    Returns:
        ``f(q, v) -> (out,)`` with ``out`` a dense column (2 + 9 + 9 + 9 + 9 * 22): the pelvis
        yaw [rad], a zero, ``y`` (9), ``ydot = J_y v`` (9), ``Jdot_y v`` (9) and ``J_y``
        (9, 22) in column-major order, with ``z = [s roll, pitch, stance leg, swing leg]``,
        ``zdot = A v`` and ``J_y = dy/dz A``.
    """
    q = ca.SX.sym("q", 23)
    v = ca.SX.sym("v", 22)
    s = 1.0 if stance == 0 else -1.0
    st, sw = (0, 1) if stance == 0 else (1, 0)
    yaw, pitch, roll, Einv, _, rates_dot = _euler_zyx(q[3:7], v[3:6])
    sel = lambda x, idx: ca.vertcat(*(x[int(i)] for i in idx))  # noqa: E731
    z = ca.vertcat(s * roll, pitch, sel(q, leg_q[st]), sel(q, leg_q[sw]))
    A = ca.SX.zeros(12, 22)
    A[0, 3:6] = s * Einv[2, :]
    A[1, 3:6] = Einv[1, :]
    for row, idx in ((2, leg_v[st]), (7, leg_v[sw])):
        for k, i in enumerate(idx):
            A[row + k, int(i)] = 1.0
    zd = A @ v
    Adv = ca.vertcat(s * rates_dot[2], rates_dot[1], ca.SX.zeros(10))
    y, Jz, jd = output_functions()["all"](z, zd)
    J = Jz @ A
    out = ca.vertcat(yaw, 0.0, y, Jz @ zd, Jz @ Adv + jd, ca.vec(J))
    return ca.Function(f"cassie_state_outputs_{stance}", [q, v], [ca.densify(out)])


def numeric_outputs(z: np.ndarray) -> np.ndarray:
    """Outputs of a left-stance ``z`` (12,) as numbers (9,) (convenience, slow)."""
    return np.array(output_functions()["y"](z)).ravel()


#: The compiled state-output kernels, generated from :func:`state_output_function` by
#: ``python -m robots.cassie.outputs`` (checked in, so that numba's cache keeps them).
KERNEL_MODULE = Path(__file__).with_name("output_kernels.py")


def _index_tuples(legs) -> tuple[tuple[int, ...], ...]:
    """Per-leg joint indices as plain tuples (how :data:`KERNEL_MODULE` records them)."""
    return tuple(tuple(int(i) for i in x) for x in legs)


def kernel_module_source(
    leg_q: tuple[np.ndarray, np.ndarray], leg_v: tuple[np.ndarray, np.ndarray]
) -> str:
    """The source of :data:`KERNEL_MODULE`: ``state_outputs_0/1(q, v, out)``, the compiled
    :func:`state_output_function` of each stance for these motor-joint indices (CasADi's
    instructions after common-subexpression elimination, in CasADi's order)."""
    from robots.control.casadi_numba import numba_source

    q = ca.SX.sym("q", 23)
    v = ca.SX.sym("v", 22)
    parts = [
        '"""Generated by ``python -m robots.cassie.outputs`` from\n'
        ":func:`robots.cassie.outputs.state_output_function` (CasADi "
        f"{ca.__version__}); do not edit.\n\n"
        "``state_outputs_<stance>(q (23,), v (22,), out (227,))`` writes CasADi's result of\n"
        "that stance's function into ``out``; :data:`LEG_Q`, :data:`LEG_V` are the motor\n"
        'joints\' indices (left, right) it was generated for.\n"""\n',
        "# ruff: noqa\n# fmt: off\n",
        "import math\n\nimport numba\n\n",
        f"LEG_Q = {_index_tuples(leg_q)!r}\n",
        f"LEG_V = {_index_tuples(leg_v)!r}\n",
    ]
    for stance in (0, 1):
        fn = state_output_function(stance, leg_q, leg_v)
        flat = ca.Function(f"state_outputs_{stance}", [q, v], [ca.cse(fn(q, v))])
        parts.append("\n\n@numba.njit(cache=True)\n")
        parts.append(numba_source(flat, f"state_outputs_{stance}"))
    return "".join(parts)


def state_output_kernels(leg_q, leg_v):
    """The compiled ``(state_outputs_0, state_outputs_1)`` of :data:`KERNEL_MODULE`, or
    None when it was generated for other joint indices (then evaluate
    :func:`state_output_function` through CasADi)."""
    from robots.cassie import output_kernels as K

    same = _index_tuples(leg_q) == K.LEG_Q and _index_tuples(leg_v) == K.LEG_V
    return (K.state_outputs_0, K.state_outputs_1) if same else None


def _default_leg_indices():
    """The motor joints' configuration and velocity indices (left, right) of the
    project's Cassie model."""
    from robots.cassie.dynamics import CassieDynamics

    dyn = CassieDynamics()
    leg_q = tuple(np.array([dyn.q_index(leg, j) for j in C.MOTOR_JOINTS]) for leg in C.LEGS)
    leg_v = tuple(np.array([dyn.v_index(leg, j) for j in C.MOTOR_JOINTS]) for leg in C.LEGS)
    return leg_q, leg_v


def main(argv: list[str] | None = None) -> int:
    """``python -m robots.cassie.outputs [--check]``: write :data:`KERNEL_MODULE` (or, with
    ``--check``, exit 1 when it differs from what would be written)."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m robots.cassie.outputs")
    parser.add_argument("--check", action="store_true", help="compare, do not write")
    args = parser.parse_args(argv)
    source = kernel_module_source(*_default_leg_indices())
    if args.check:
        same = KERNEL_MODULE.exists() and KERNEL_MODULE.read_text() == source
        print(f"{KERNEL_MODULE}: {'up to date' if same else 'differs: regenerate it'}")
        return 0 if same else 1
    KERNEL_MODULE.write_text(source)
    print(f"wrote {KERNEL_MODULE} ({source.count(chr(10))} lines)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
