"""Cassie's rigid (springs-locked) model as symbolic CasADi expressions, for gait design.

The 16 coordinates are ``[x, y, z, yaw, pitch, roll]`` of the pelvis (position in the
world, ZYX Euler angles: ``R = Rz(yaw) Ry(pitch) Rx(roll)``) followed by the five motor
joints of each leg (hip roll, hip yaw, hip pitch, knee, foot; left then right). The
shin and heel springs are locked at 0 and the closed chain gives
``tarsus = 13 deg - knee``. The generalized velocity is the time derivative of these
coordinates.

``pinocchio.casadi`` is not available, so the dynamics are a recursive Newton-Euler
algorithm written here with CasADi operations over the kinematic tree, reading joint
placements, axes and link inertias numerically from the Pinocchio model that is built
from the project's MJCF (the same numbers MuJoCo simulates). Motions are ``(v, w)`` and
forces ``(f, n)``, both in the body frame at the body origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from robots.cassie import constants as C
from robots.cassie.dynamics import CassieDynamics
from robots.cassie.model import sole_geometry

__all__ = ["RigidCassie", "N_RIGID", "RIGID_NAMES", "euler_zyx_to_matrix"]

N_RIGID = 16
RIGID_NAMES = ("x", "y", "z", "yaw", "pitch", "roll") + tuple(
    f"{leg}_{j}" for leg in C.LEGS for j in C.MOTOR_JOINTS
)


def _rot(axis: np.ndarray, angle):
    """Rotation matrix about a unit ``axis`` (numeric) by a symbolic ``angle``."""
    a = np.asarray(axis, dtype=float)
    K = ca.DM([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def euler_zyx_to_matrix(yaw, pitch, roll):
    """``Rz(yaw) Ry(pitch) Rx(roll)`` (CasADi or numbers)."""
    return _rot([0, 0, 1], yaw) @ _rot([0, 1, 0], pitch) @ _rot([1, 0, 0], roll)


@dataclass(frozen=True)
class _Body:
    name: str
    parent: int  # index into the body list, -1 for the world
    R0: np.ndarray  # placement rotation in the parent frame
    p0: np.ndarray  # placement translation in the parent frame
    S: np.ndarray  # motion subspace (v, w), shape (6,)
    coord: object  # function q16 -> joint value (symbolic)
    dcoord: np.ndarray  # d joint value / d q16, shape (16,)
    mass: float
    com: np.ndarray
    inertia: np.ndarray  # about the CoM, body axes


class RigidCassie:
    """Symbolic rigid model with inverse dynamics, contact points and a mass matrix.

    Args:
        dynamics: the Pinocchio model to read the tree from (default: a fresh one).
    """

    def __init__(self, dynamics: CassieDynamics | None = None):
        self.dyn = dynamics or CassieDynamics()
        self.bodies = self._tree()
        sole = sole_geometry()
        self.toe_local = sole["toe"]
        self.heel_local = sole["heel"]
        self.foot_body = {leg: self._index(f"{leg}_foot") for leg in C.LEGS}
        self.hip_pitch_body = {leg: self._index(f"{leg}_hip_pitch") for leg in C.LEGS}
        # actuation: u (10) = motor joints left then right, columns of the 16 coordinates
        self.B = np.zeros((N_RIGID, 10))
        self.B[6:, :] = np.eye(10)
        #: joint armature (rotor inertia; tarsus coupled to the knee) in the 16
        #: coordinates, read from the Pinocchio model [kg m^2]
        self.armature = np.zeros(N_RIGID)
        arm = np.asarray(self.dyn.model.armature)
        for b, jid in zip(self.bodies[6:], range(2, self.dyn.model.njoints), strict=True):
            self.armature += arm[self.dyn.model.joints[jid].idx_v] * b.dcoord**2

    # ------------------------------------------------------------------ tree
    def _index(self, name: str) -> int:
        return [b.name for b in self.bodies].index(name)

    def _tree(self) -> list[_Body]:
        m = self.dyn.model
        bodies: list[_Body] = []
        e = np.eye(N_RIGID)
        # massless virtual chain x, y, z (prismatic), yaw, pitch, roll (revolute)
        for k, (lin, ang) in enumerate(
            [
                ((1, 0, 0), None),
                ((0, 1, 0), None),
                ((0, 0, 1), None),
                (None, (0, 0, 1)),
                (None, (0, 1, 0)),
                (None, (1, 0, 0)),
            ]
        ):
            S = np.zeros(6)
            if lin is not None:
                S[:3] = lin
            else:
                S[3:] = ang
            bodies.append(
                _Body(
                    RIGID_NAMES[k],
                    k - 1,
                    np.eye(3),
                    np.zeros(3),
                    S,
                    k,
                    e[k],
                    0.0,
                    np.zeros(3),
                    np.zeros((3, 3)),
                )
            )
        motor_col = {
            f"{leg}_{j}": 6 + 5 * i + k
            for i, leg in enumerate(C.LEGS)
            for k, j in enumerate(C.MOTOR_JOINTS)
        }
        pin_to_body = {1: 5}  # the pelvis sits on the roll joint
        pelvis_inertia = m.inertias[1]
        bodies[5] = _Body(
            "pelvis",
            4,
            np.eye(3),
            np.zeros(3),
            bodies[5].S,
            5,
            e[5],
            float(pelvis_inertia.mass),
            np.array(pelvis_inertia.lever),
            np.array(pelvis_inertia.inertia),
        )
        for jid in range(2, m.njoints):
            name = m.names[jid]
            joint = m.joints[jid]
            jd = joint.createData()
            joint.calc(jd, np.zeros(joint.nq))
            S = np.array(jd.S).reshape(6)
            leg, jn = name.split("_", 1)
            if jn in C.MOTOR_JOINTS:
                d = e[motor_col[name]]
            elif jn == "tarsus":
                d = -e[motor_col[f"{leg}_knee"]]
            else:  # locked springs
                d = np.zeros(N_RIGID)
            offset = C.TARSUS_OFFSET if jn == "tarsus" else 0.0
            placement = m.jointPlacements[jid]
            inertia = m.inertias[jid]
            bodies.append(
                _Body(
                    name,
                    pin_to_body[m.parents[jid]],
                    np.array(placement.rotation),
                    np.array(placement.translation),
                    S,
                    (offset, d),
                    d,
                    float(inertia.mass),
                    np.array(inertia.lever),
                    np.array(inertia.inertia),
                )
            )
            pin_to_body[jid] = len(bodies) - 1
        return bodies

    def _joint_value(self, b: _Body, q):
        if isinstance(b.coord, int):
            return q[b.coord]
        offset, d = b.coord
        return offset + ca.dot(ca.DM(d), q)

    def _joint_transform(self, b: _Body, qj):
        """Child rotation and origin in the parent frame for joint value ``qj``."""
        if np.any(b.S[:3]):
            return ca.DM(b.R0), ca.DM(b.p0) + ca.DM(b.R0 @ b.S[:3]) * qj
        return ca.DM(b.R0) @ _rot(b.S[3:], qj), ca.DM(b.p0)

    # ------------------------------------------------------------------ kinematics
    def placements(self, q):
        """World rotation and position of every body frame: two lists."""
        Rw, pw = [], []
        for b in self.bodies:
            R, p = self._joint_transform(b, self._joint_value(b, q))
            if b.parent < 0:
                Rw.append(R)
                pw.append(p)
            else:
                Rw.append(Rw[b.parent] @ R)
                pw.append(pw[b.parent] + Rw[b.parent] @ p)
        return Rw, pw

    def foot_points(self, q) -> dict[str, tuple]:
        """World positions of each foot's toe and heel contact points: ``{leg: (toe, heel)}``."""
        Rw, pw = self.placements(q)
        out = {}
        for leg, i in self.foot_body.items():
            toe = pw[i] + Rw[i] @ ca.DM(self.toe_local)
            heel = pw[i] + Rw[i] @ ca.DM(self.heel_local)
            out[leg] = (toe, heel)
        return out

    # ------------------------------------------------------------------ dynamics
    def inverse_dynamics(self, q, v, a):
        """``M(q) a + h(q, v)`` in the 16 coordinates (RNEA), gravity included."""
        n = len(self.bodies)
        vel, acc, frc, Rs, ps = [None] * n, [None] * n, [None] * n, [None] * n, [None] * n
        g = ca.DM([0, 0, C.GRAVITY])
        for i, b in enumerate(self.bodies):
            qj = self._joint_value(b, q)
            dq = ca.dot(ca.DM(b.dcoord), v)
            ddq = ca.dot(ca.DM(b.dcoord), a)
            R, p = self._joint_transform(b, qj)
            Rs[i], ps[i] = R, p
            if b.parent < 0:
                vp, wp = ca.DM.zeros(3), ca.DM.zeros(3)
                ap, alp = g, ca.DM.zeros(3)
            else:
                vp, wp = vel[b.parent]
                ap, alp = acc[b.parent]
            Sv, Sw = ca.DM(b.S[:3]), ca.DM(b.S[3:])
            w = R.T @ wp + Sw * dq
            vv = R.T @ (vp + ca.cross(wp, p)) + Sv * dq
            al = R.T @ alp + Sw * ddq + ca.cross(w, Sw * dq)
            aa = (
                R.T @ (ap + ca.cross(alp, p))
                + Sv * ddq
                + ca.cross(w, Sv * dq)
                + ca.cross(vv, Sw * dq)
            )
            vel[i], acc[i] = (vv, w), (aa, al)
            if b.mass > 0:
                c = ca.DM(b.com)
                Ic = ca.DM(b.inertia)
                lin = b.mass * (vv - ca.cross(c, w))
                ang = Ic @ w + ca.cross(c, lin)
                f = b.mass * (aa - ca.cross(c, al))
                nn = Ic @ al + ca.cross(c, f)
                frc[i] = (f + ca.cross(w, lin), nn + ca.cross(w, ang) + ca.cross(vv, lin))
            else:
                frc[i] = (ca.DM.zeros(3), ca.DM.zeros(3))
        tau = ca.SX.zeros(N_RIGID) if isinstance(q, ca.SX) else ca.MX.zeros(N_RIGID)
        for i in range(n - 1, -1, -1):
            b = self.bodies[i]
            f, nn = frc[i]
            tj = ca.dot(ca.DM(b.S[:3]), f) + ca.dot(ca.DM(b.S[3:]), nn)
            tau = tau + ca.DM(b.dcoord) * tj
            if b.parent >= 0:
                fp = Rs[i] @ f
                np_ = Rs[i] @ nn + ca.cross(ps[i], fp)
                f0, n0 = frc[b.parent]
                frc[b.parent] = (f0 + fp, n0 + np_)
        return tau + ca.DM(self.armature) * a

    # ------------------------------------------------------------------ functions
    def functions(self) -> dict[str, ca.Function]:
        """Compiled numeric/symbolic functions of the model.

        ``id(q, v, a) -> tau`` (16); ``feet(q) -> [lt, lh, rt, rh]`` (3 each);
        ``mass(q) -> M`` (16, 16); ``jac_feet(q) -> J`` (12, 16) of the stacked points;
        ``jdot_v(q, v) -> Jdot v`` (12).
        """
        q = ca.SX.sym("q", N_RIGID)
        v = ca.SX.sym("v", N_RIGID)
        a = ca.SX.sym("a", N_RIGID)
        tau = self.inverse_dynamics(q, v, a)
        pts = self.foot_points(q)
        stacked = ca.vertcat(pts["left"][0], pts["left"][1], pts["right"][0], pts["right"][1])
        J = ca.jacobian(stacked, q)
        jdv = ca.jacobian(J @ v, q) @ v
        Mq = ca.jacobian(tau, a)
        return {
            "id": ca.Function("rigid_id", [q, v, a], [tau]),
            "feet": ca.Function("rigid_feet", [q], [stacked]),
            "jac_feet": ca.Function("rigid_jac_feet", [q], [J]),
            "jdot_v": ca.Function("rigid_jdot_v", [q, v], [jdv]),
            "mass": ca.Function("rigid_mass", [q], [ca.substitute(Mq, v, ca.DM.zeros(16))]),
        }

    # ------------------------------------------------------------------ maps
    def to_pinocchio(self, q16: np.ndarray, v16: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rigid coordinates and rates -> Pinocchio ``(q (23,), v (22,))`` (springs at 0)."""
        q16 = np.asarray(q16, dtype=float)
        v16 = np.asarray(v16, dtype=float)
        yaw, pitch, roll = q16[3:6]
        R = np.array(euler_zyx_to_matrix(yaw, pitch, roll))
        quat = pin.Quaternion(R)
        q = np.zeros(23)
        q[:3] = q16[:3]
        q[3:7] = [quat.x, quat.y, quat.z, quat.w]
        v = np.zeros(22)
        v[:3] = R.T @ v16[:3]
        v[3:6] = euler_rates_to_body(pitch, roll) @ v16[3:6]
        for i, leg in enumerate(C.LEGS):
            for k, j in enumerate(C.MOTOR_JOINTS):
                q[self.dyn.q_index(leg, j)] = q16[6 + 5 * i + k]
                v[self.dyn.v_index(leg, j)] = v16[6 + 5 * i + k]
            q[self.dyn.q_index(leg, "tarsus")] = C.TARSUS_OFFSET - q16[6 + 5 * i + 3]
            v[self.dyn.v_index(leg, "tarsus")] = -v16[6 + 5 * i + 3]
        return q, v


def euler_rates_to_body(pitch: float, roll: float) -> np.ndarray:
    """``E`` with ``w_body = E [yaw_dot, pitch_dot, roll_dot]`` for ZYX Euler angles."""
    sp, cp = np.sin(pitch), np.cos(pitch)
    sr, cr = np.sin(roll), np.cos(roll)
    return np.array([[-sp, 0.0, 1.0], [cp * sr, cr, 0.0], [cp * cr, -sr, 0.0]])
