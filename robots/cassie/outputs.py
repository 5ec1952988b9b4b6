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
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from robots.cassie import constants as C

__all__ = ["OUTPUT_NAMES", "N_OUTPUTS", "TUNED", "leg_vector", "output_functions"]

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


def numeric_outputs(z: np.ndarray) -> np.ndarray:
    """Outputs of a left-stance ``z`` (12,) as numbers (9,) (convenience, slow)."""
    return np.array(output_functions()["y"](z)).ravel()
