"""The compiled parts of the Cassie controller's tick (:mod:`robots.cassie.controller`).

Each kernel is callable alone (the controller's slow path, the tests) and
:func:`tick_qp` composes them: from the arrays Pinocchio's passes left (``M^-1``, the bias,
the joints' placements, velocities, accelerations and Jacobians) to the condensed
ID-CLF-QP+ that PIQP solves, in one call. Its buffers are views of one float array and one
int array per controller (:class:`TickBuffers`), so that the call takes few arguments
(numba checks and unboxes each one, about 0.1 us an array).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from robots.cassie.dynamics import _bias
from robots.cassie.output_kernels import state_outputs_0, state_outputs_1
from robots.control.id_clf_qp import _build
from robots.control.point_motion import point_motion

__all__ = ["TickBuffers", "tick_qp", "filtered_shortening"]


@numba.njit(cache=True)
def _interpolate_nodes_into(nodes, steps, tau, out):  # pragma: no cover - compiled
    """``nodes (N + 1, k)`` linearly interpolated at the phase ``tau`` (clamped to
    [0, 1]) into ``out`` (k,), with ``steps = diff(nodes)``."""
    n = nodes.shape[0] - 1
    s = min(max(tau, 0.0), 1.0) * n
    i = min(int(s), n - 1)
    for j in range(nodes.shape[1]):
        out[j] = nodes[i, j] + (s - i) * steps[i, j]


# fmt: off
@numba.njit(cache=True)
def _desired_outputs(
    coeffs, tau, T, sign, vhx, vhy, table, steps, nodes, interpolate, command, v_prev,
    integral, turn, gains, offset,
):  # pragma: no cover - compiled
    # fmt: on
    """``[y_d, ydot_d, yddot_d]`` (3p,) of :meth:`CassieController._desired`, and the
    foot placement offsets ``(x, y)`` into ``offset`` (2,): the gait's polynomial
    ``coeffs`` (3p, M+1) at the clamped phase, the Raibert-style foot placement offsets
    (sagittal from the previous step's velocity error, its integral and the heading-frame
    velocity now; lateral mirrored by the stance ``sign``) blended in over the step with
    the heading correction ``turn``, and a late strike's reach for the ground. ``nodes``
    (k,): the gait's node series at ``tau`` (its pelvis velocity first), interpolated
    into it from ``table`` (N + 1, k) and ``steps`` when ``interpolate``. ``command``,
    ``v_prev``, ``integral`` (2,) each: the commanded velocity, the last step's velocity
    and the integral of the error [m/s]; ``gains``: ``(kp_x, kd_x, ki_x, kp_y, kd_y,
    ki_y, max x, max y, swing extension)``."""
    p = coeffs.shape[0] // 3
    kp_x, kd_x, ki_x, kp_y, kd_y, ki_y = gains[0], gains[1], gains[2], gains[3], gains[4], gains[5]
    mx, my, swing_extension = gains[6], gains[7], gains[8]
    vcx, vcy = command[0], command[1]
    vpx, vpy = v_prev[0], v_prev[1]
    vix, viy = integral[0], integral[1]
    if interpolate:
        _interpolate_nodes_into(table, steps, tau, nodes)
    node_vx, node_vy = nodes[0], nodes[1]
    ts = min(max(tau, 0.0), 1.0)
    Y = np.empty(coeffs.shape[0])
    for r in range(coeffs.shape[0]):
        acc = 0.0
        x = 1.0
        for k in range(coeffs.shape[1]):
            acc += coeffs[r, k] * x
            x *= ts
        Y[r] = acc
    ex_now = vhx - node_vx
    ey_now = sign * vhy - node_vy
    dx = kp_x * (vpx - vcx) + kd_x * ex_now + ki_x * vix
    dyl = sign * (kp_y * (vpy - vcy) + ki_y * viy) + kd_y * ey_now
    off_x = min(max(-dx, -mx), mx)
    off_y = min(max(-dyl, -my), my)
    # blend the offsets in over the step (smoothstep), derivatives from the blend only
    blend = (3 * ts**2 - 2 * ts**3, (6 * ts - 6 * ts**2) / T, (6 - 12 * ts) / T**2)
    for k in range(3):
        b = blend[k]
        Y[k * p + 4] += b * off_x
        Y[k * p + 5] += b * off_y
        Y[k * p + 6] += b * turn
    if tau > 1.0:  # late strike: the swing leg keeps reaching for the ground
        rate = Y[p + 3] + swing_extension / T  # the gait's touchdown rate, plus the option
        Y[3] += rate * T * (tau - 1.0)
        for r in range(p, 3 * p):  # the other outputs hold their touchdown values
            Y[r] = 0.0
        Y[p + 3] = rate
    offset[0] = off_x
    offset[1] = off_y
    return Y


@numba.njit(cache=True)
def _sole_terms(
    joint_jacobians, rotation, translation, velocity, acceleration_gf, constants, J6, H, J, Jdv
):  # pragma: no cover - compiled
    """The stance sole's rows of the holonomic constraints, in place: its
    LOCAL_WORLD_ALIGNED Jacobian ``J6`` (6, nv) and placement ``H`` (4, 4, homogeneous),
    then ``J[:5] = S5 J6`` and ``Jdv[:5] = S5 a`` with ``a`` its classical acceleration at
    ``qdd = 0`` (linear, angular) and ``S5 = [I 0; 0 lat'; 0 e_z']`` (the force, and the
    moments about the sole's lateral axis and the vertical).

    ``joint_jacobians`` (6, nv): the world-frame joint Jacobians (linear rows at the world
    origin); ``rotation`` (3, 3), ``translation`` (3,): the placement of the sole's joint;
    ``velocity``, ``acceleration_gf`` (6,): its spatial velocity and gravity-free
    acceleration at ``qdd = 0`` (linear, angular, in its own frame: Pinocchio's ``v`` and
    ``a_gf`` after ``nonLinearEffects``); ``constants``: 1.0 at the joint's supporting
    columns (nv,), the sole's offset (3,) and rotation (9, row-major) in the joint's
    frame, the gravity (3,) [m/s^2]."""
    n = joint_jacobians.shape[1]
    columns = constants[:n]
    r = constants[n : n + 3]
    Rf = constants[n + 3 : n + 12].reshape((3, 3))
    g = constants[n + 12 : n + 15]
    acceleration = np.empty(6)  # a = a_gf + R' g (linear part), the classical one
    for i in range(3):
        acc = acceleration_gf[i]
        for k in range(3):
            acc += rotation[k, i] * g[k]
        acceleration[i] = acc
        acceleration[3 + i] = acceleration_gf[3 + i]
    alpha = acceleration[3:]
    p = np.empty(3)
    a = np.empty(6)  # the classical acceleration in the world's axes (linear, angular)
    point_motion(rotation, translation, velocity, acceleration, r, p, a[:3])
    for i in range(3):
        acc_w = 0.0
        for j in range(3):
            acc_w += rotation[i, j] * alpha[j]
            acc_r = 0.0
            for k in range(3):
                acc_r += rotation[i, k] * Rf[k, j]
            H[i, j] = acc_r
        H[i, 3] = p[i]
        a[3 + i] = acc_w
    for j in range(3):
        H[3, j] = 0.0
    H[3, 3] = 1.0
    lat0, lat1, lat2 = H[0, 1], H[1, 1], H[2, 1]  # the sole's lateral axis
    for i in range(n):
        c = columns[i]
        wx, wy, wz = joint_jacobians[3, i], joint_jacobians[4, i], joint_jacobians[5, i]
        J6[0, i] = c * (joint_jacobians[0, i] + wy * p[2] - wz * p[1])
        J6[1, i] = c * (joint_jacobians[1, i] + wz * p[0] - wx * p[2])
        J6[2, i] = c * (joint_jacobians[2, i] + wx * p[1] - wy * p[0])
        J6[3, i] = c * wx
        J6[4, i] = c * wy
        J6[5, i] = c * wz
        J[0, i] = J6[0, i]
        J[1, i] = J6[1, i]
        J[2, i] = J6[2, i]
        J[3, i] = lat0 * J6[3, i] + lat1 * J6[4, i] + lat2 * J6[5, i]
        J[4, i] = J6[5, i]
    Jdv[0] = a[0]
    Jdv[1] = a[1]
    Jdv[2] = a[2]
    Jdv[3] = lat0 * a[3] + lat1 * a[4] + lat2 * a[5]
    Jdv[4] = a[5]


@numba.njit(cache=True)
def filtered_shortening(rigid_length, hip, foot, t, stance, T, state):  # pragma: no cover
    """How much the stance leg's springs shorten it [m], low-passed over ``T`` [s]: the
    rigid leg length (springs at rest) minus the distance from the hip-pitch joint
    ``hip`` (3,) to the foot joint ``foot`` (3,) [m]. ``state``: ``(last value, its time
    [s], its stance)`` (3,), in place; a NaN value, a new stance or ``T <= 0`` restarts
    the filter."""
    dx, dy, dz = foot[0] - hip[0], foot[1] - hip[1], foot[2] - hip[2]
    now = rigid_length - math.sqrt(dx * dx + dy * dy + dz * dz)
    prev = state[0]
    if not math.isnan(prev) and state[2] == stance and T > 0.0:
        now = prev + min(1.0, (t - state[1]) / T) * (now - prev)
    state[0] = now
    state[1] = t
    state[2] = stance
    return now


#: The controller's float arrays shared by both stances, in the buffer's order.
SHARED_PIECES = (
    "damping", "stiffness", "placement_gains", "compensation", "h", "sole_jacobian",
    "sole_placement", "nodes", "offset", "shortening", "lam_ref", "qdd_ref",
)  # fmt: skip
#: Its float arrays per stance (left, then right), in the buffer's order.
STANCE_PIECES = ("J_h", "Jdot_h_v", "outputs", "eta", "ydd_d", "u_ref", "u_min", "u_max")
_HEADER = 6 + len(SHARED_PIECES) + 2 * len(STANCE_PIECES) + 1  # sizes, offsets


class TickBuffers:
    """The arrays of a Cassie controller's tick as views of one float buffer
    (``floats``) and one int buffer (``ints``: the sizes, the offsets, then per stance
    the node series' index of each motor's nominal torque), which :func:`tick_qp` takes
    whole.

    Args:
        nv: velocities; n_lambda: multipliers; p: outputs; m: motors; n_nodes: columns
            of the gait's node series; n_out: length of the outputs kernel's result.
        u_ff_nodes: per stance, the node column of each motor's nominal torque (m,).

    Attributes:
        shared: name -> view, of :data:`SHARED_PIECES` (``damping``, ``stiffness`` (nv,):
            the passive coefficients; ``placement_gains`` (9,); ``compensation``: the
            spring and swing compensation and its time [s]; ``h`` (nv,): the bias;
            ``sole_jacobian`` (6, nv), ``sole_placement`` (4, 4): the stance sole's;
            ``nodes`` (n_nodes,): the node series at the phase; ``offset`` (2,): the foot
            placement offsets; ``shortening`` (3,): :func:`filtered_shortening`'s state;
            ``lam_ref`` (n_lambda,), ``qdd_ref`` (nv,): regularization targets).
        stance: per stance, name -> view, of :data:`STANCE_PIECES` (``J_h``
            (n_lambda, nv), ``Jdot_h_v`` (n_lambda,); ``outputs`` (n_out,); ``eta`` (2p,),
            ``ydd_d`` (p,); ``u_ref``, ``u_min``, ``u_max`` (m,)).
    """

    def __init__(self, nv, n_lambda, p, m, n_nodes, n_out, u_ff_nodes):
        shapes = {
            "damping": (nv,), "stiffness": (nv,), "placement_gains": (9,),
            "compensation": (3,), "h": (nv,), "sole_jacobian": (6, nv),
            "sole_placement": (4, 4), "nodes": (n_nodes,), "offset": (2,), "shortening": (3,),
            "lam_ref": (n_lambda,), "qdd_ref": (nv,), "J_h": (n_lambda, nv),
            "Jdot_h_v": (n_lambda,), "outputs": (n_out,), "eta": (2 * p,), "ydd_d": (p,),
            "u_ref": (m,), "u_min": (m,), "u_max": (m,),
        }  # fmt: skip
        order = list(SHARED_PIECES) + 2 * list(STANCE_PIECES)
        offsets = np.cumsum([0] + [int(np.prod(shapes[k])) for k in order])
        header = [nv, n_lambda, p, m, n_nodes, n_out, *offsets]
        assert len(header) == _HEADER  # as _tick_views reads it
        self.floats = np.zeros(offsets[-1])
        index = np.asarray(u_ff_nodes, dtype=np.int64).reshape(2, m)
        self.ints = np.concatenate([np.array(header, dtype=np.int64), index.ravel()])
        views = [_tick_views(self.floats, self.ints, st) for st in (0, 1)]
        k, n = len(SHARED_PIECES), len(STANCE_PIECES)
        self.shared = dict(zip(SHARED_PIECES, views[0][:k], strict=True))
        self.stance = tuple(
            dict(zip(STANCE_PIECES, each[k : k + n], strict=True)) for each in views
        )


@numba.njit(cache=True)
def _tick_views(floats, ints, st):  # pragma: no cover - compiled (and called as Python)
    """The views of a :class:`TickBuffers`' buffers: :data:`SHARED_PIECES`, then stance
    ``st``'s :data:`STANCE_PIECES`, then its node index of each motor's nominal torque."""
    nv, nl, m = ints[0], ints[1], ints[3]
    o = ints[6:35]  # the offsets: 12 shared pieces, 8 per stance, the end
    s = 12 + 8 * st  # the stance's first piece
    u_ff = ints[35 + st * m : 35 + (st + 1) * m]
    return (
        floats[o[0] : o[1]],  # damping
        floats[o[1] : o[2]],  # stiffness
        floats[o[2] : o[3]],  # placement_gains
        floats[o[3] : o[4]],  # compensation
        floats[o[4] : o[5]],  # h
        floats[o[5] : o[6]].reshape((6, nv)),  # sole_jacobian
        floats[o[6] : o[7]].reshape((4, 4)),  # sole_placement
        floats[o[7] : o[8]],  # nodes
        floats[o[8] : o[9]],  # offset
        floats[o[9] : o[10]],  # shortening
        floats[o[10] : o[11]],  # lam_ref
        floats[o[11] : o[12]],  # qdd_ref
        floats[o[s] : o[s + 1]].reshape((nl, nv)),  # J_h
        floats[o[s + 1] : o[s + 2]],  # Jdot_h_v
        floats[o[s + 2] : o[s + 3]],  # outputs
        floats[o[s + 3] : o[s + 4]],  # eta
        floats[o[s + 4] : o[s + 5]],  # ydd_d
        floats[o[s + 5] : o[s + 6]],  # u_ref
        floats[o[s + 6] : o[s + 7]],  # u_min
        floats[o[s + 7] : o[s + 8]],  # u_max
        u_ff,
    )


# fmt: off
@numba.njit(cache=True)
def tick_qp(
    st, q, v, nle, M_inv, joint_jacobians, rotation, translation, velocity, acceleration_gf,
    sole_constants, hip, foot, coeffs, table, steps, tau, T, t, vwx, vwy, turn, command,
    v_prev, integral, floats, ints, Pe, scales, qp_floats, qp_ints, x_last, ref_mode,
    vdot_row,
):  # pragma: no cover - compiled
    # fmt: on
    """One tick of :meth:`robots.cassie.controller.CassieController.compute` from
    Pinocchio's passes to the condensed QP (the composition of :func:`_bias`,
    :func:`_sole_terms`, the stance's outputs kernel, :func:`_desired_outputs`,
    :func:`filtered_shortening` and :func:`robots.control.id_clf_qp._build`, in the
    order and with the arithmetic of the controller's separate steps); returns ``(V,
    vdot_const)``.

    ``st``: the stance (0 left, 1 right); ``q`` (nq,), ``v`` (nv,): the Pinocchio state;
    ``nle`` (nv,), ``M_inv`` (nv, nv): Pinocchio's rigid bias and ``M^-1``; the next
    six: the stance sole's :func:`_sole_terms` arguments before its outputs; ``hip``,
    ``foot`` (3,): the stance leg's hip-pitch and foot joint positions [m]; ``coeffs``,
    ``table``, ``steps``: the gait's polynomial and node series; ``tau`` the phase, ``T``
    the step time [s], ``t`` the time [s]; ``vwx, vwy``: the pelvis's world velocity
    [m/s]; ``turn`` [rad], ``command``, ``v_prev``, ``integral`` (2,): the foot
    placement's inputs; ``floats``, ``ints``: the controller's :class:`TickBuffers`;
    the rest: :func:`robots.control.id_clf_qp._build`'s after ``M_inv``.
    """
    (damping, stiffness, gains, compensation, h, J6, H6, nodes, offset, shortening,
     lam_ref, qdd_ref, J_h, Jdv_h, out, eta, ydd_d, u_ref, u_min, u_max,
     u_ff) = _tick_views(floats, ints, st)  # fmt: skip
    nv = v.shape[0]
    p = eta.shape[0] // 2
    _bias(nle, damping, stiffness, q, v, h)
    _sole_terms(
        joint_jacobians, rotation, translation, velocity, acceleration_gf, sole_constants,
        J6, H6, J_h, Jdv_h,
    )  # fmt: skip
    if st == 0:
        state_outputs_0(q, v, out)
    else:
        state_outputs_1(q, v, out)
    c, s = math.cos(out[0]), math.sin(out[0])  # the yaw
    vhx, vhy = c * vwx + s * vwy, -s * vwx + c * vwy
    Y = _desired_outputs(
        coeffs, tau, T, 1.0 if st == 0 else -1.0, vhx, vhy, table, steps, nodes, True,
        command, v_prev, integral, turn, gains, offset,
    )  # fmt: skip
    k, ks = compensation[0], compensation[1]
    if k != 0.0 or ks != 0.0:
        shortening_now = filtered_shortening(
            out[4], hip, foot, t, st, compensation[2], shortening
        )  # out[4]: the rigid stance leg length
        Y[2] += k * shortening_now
        Y[3] -= ks * shortening_now
    for i in range(u_ff.shape[0]):
        u_ref[i] = nodes[u_ff[i]]
    lam_ref[2] = nodes[14] + nodes[16]  # the gait's nominal vertical foot force
    for i in range(2 * p):
        eta[i] = out[2 + i] - Y[i]
    for i in range(p):
        ydd_d[i] = Y[2 * p + i]
    J_y = out[2 + 3 * p :].reshape((nv, p)).T
    return _build(
        h, J_h, Jdv_h, J_y, out[2 + 2 * p : 2 + 3 * p], ydd_d, eta, u_min, u_max, qdd_ref,
        u_ref, lam_ref, M_inv, Pe, scales, qp_floats, qp_ints, x_last, ref_mode, vdot_row,
    )  # fmt: skip
