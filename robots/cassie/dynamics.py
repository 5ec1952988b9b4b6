"""Controller dynamics of Cassie from Pinocchio, built from the same MJCF as MuJoCo.

The Pinocchio model is the full 22-DOF compliant tree (free-flyer pelvis + 8 joints per
leg); its mass matrix includes the motor armature (read from the MJCF). Pinocchio and
MuJoCo differ only in the free-flyer's coordinates: MuJoCo's quaternion is ``(w, x, y, z)``
and its linear velocity is in the world frame; Pinocchio's quaternion is ``(x, y, z, w)``
and its linear velocity is in the pelvis frame. :meth:`CassieDynamics.from_mujoco` converts.

In Pinocchio coordinates the dynamics read ``M(q) a + h(q, v) = B u + J' lambda`` with
``h = C v + g - passive(q, v)``, where ``passive`` holds the springs and the joint damping
of the MJCF (the same numbers MuJoCo applies).

:meth:`CassieDynamics.compute` is what a control tick needs, from Pinocchio's C++
algorithms in four calls: ``M^-1`` (the articulated-body algorithm's inverse), ``h``, and
the kinematics with the velocity (frame placements, joint Jacobians, bias accelerations)
for the contact Jacobians that follow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
import pinocchio as pin

from gains_core.errors import InvalidConfiguration
from robots.cassie import constants as C
from robots.cassie.model import MJCF_PATH, joint_name

__all__ = ["CassieDynamics", "mujoco_to_pinocchio"]


def quaternion_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion ``(w, x, y, z)``."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def mujoco_to_pinocchio(qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo ``(qpos (23,), qvel (22,))`` -> Pinocchio ``(q (23,), v (22,))`` (new arrays).

    The quaternion is normalized; the linear velocity is rotated into the pelvis frame,
    ``R' v = v - w t + u x t`` with ``t = 2 u x v`` for the quaternion ``(w, u)`` (one
    compiled kernel: this runs at every control tick).
    """
    q = np.array(qpos, dtype=float)
    v = np.array(qvel, dtype=float)
    if q.shape != (23,) or v.shape != (22,):  # the kernel does not check bounds
        raise InvalidConfiguration(
            f"Cassie's MuJoCo state is qpos (23,), qvel (22,); got {q.shape}, {v.shape}."
        )
    _to_pinocchio(q, v)
    return q, v


@numba.njit(cache=True)
def _to_pinocchio(q, v):  # pragma: no cover - compiled
    """In place: MuJoCo's quaternion ``q[3:7] = (w, x, y, z)`` normalized into Pinocchio's
    ``(x, y, z, w)``; the world linear velocity ``v[:3]`` into the pelvis frame."""
    w, x, y, z = q[3], q[4], q[5], q[6]
    k = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w * k, x * k, y * k, z * k
    q[3], q[4], q[5], q[6] = x, y, z, w
    a, b, c = v[0], v[1], v[2]
    tx, ty, tz = 2.0 * (y * c - z * b), 2.0 * (z * a - x * c), 2.0 * (x * b - y * a)
    v[0] = a - w * tx + (y * tz - z * ty)
    v[1] = b - w * ty + (z * tx - x * tz)
    v[2] = c - w * tz + (x * ty - y * tx)


@dataclass
class CassieDynamics:
    """Pinocchio model of Cassie with index maps.

    Attributes:
        model, data: the Pinocchio model (nq 23, nv 22) and its workspace.
        motor_v: velocity index of each motor, left leg then right leg, in the order
            ``constants.MOTOR_JOINTS``, shape ``(10,)``.
        B: actuation matrix ``(22, 10)`` (joint-side torques).
        stiffness, damping: per-velocity passive coefficients, shape ``(22,)``.
        closure: rows of the achilles-rod equality ``knee + shin + tarsus - heel``,
            shape ``(2, 22)`` (left, right); its value is ``TARSUS_OFFSET``.
    """

    model: pin.Model = field(default=None)  # type: ignore[assignment]
    data: pin.Data = field(init=False, repr=False)
    motor_v: np.ndarray = field(init=False)
    B: np.ndarray = field(init=False)
    stiffness: np.ndarray = field(init=False)
    damping: np.ndarray = field(init=False)
    closure: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if self.model is None:
            self.model = pin.buildModelFromMJCF(str(MJCF_PATH))
        self.data = self.model.createData()
        nv = self.model.nv
        self._lower = np.tril_indices(nv, -1)
        self.motor_v = np.array(
            [self.v_index(leg, j) for leg in C.LEGS for j in C.MOTOR_JOINTS], dtype=int
        )
        self.B = np.zeros((nv, len(self.motor_v)))
        self.B[self.motor_v, np.arange(len(self.motor_v))] = 1.0
        self.stiffness = np.zeros(nv)
        self.damping = np.zeros(nv)
        self.closure = np.zeros((2, nv))
        self._zero = np.zeros(nv)
        self._h = np.zeros(nv)
        for i, leg in enumerate(C.LEGS):
            for j in C.MOTOR_JOINTS:
                self.damping[self.v_index(leg, j)] = C.MOTOR_DAMPING
            for j in C.SPRING_JOINTS:
                self.stiffness[self.v_index(leg, j)] = C.SPRING_STIFFNESS[j]
                self.damping[self.v_index(leg, j)] = C.SPRING_DAMPING[j]
            self.damping[self.v_index(leg, "tarsus")] = C.TARSUS_DAMPING
            for j, c in (("knee", 1.0), ("shin", 1.0), ("tarsus", 1.0), ("heel_spring", -1.0)):
                self.closure[i, self.v_index(leg, j)] = c

    # ------------------------------------------------------------------ indices
    def v_index(self, leg: str, joint: str) -> int:
        """Velocity index of a leg joint."""
        jid = self.model.getJointId(joint_name(leg, joint))
        return int(self.model.joints[jid].idx_v)

    def q_index(self, leg: str, joint: str) -> int:
        """Configuration index of a leg joint."""
        jid = self.model.getJointId(joint_name(leg, joint))
        return int(self.model.joints[jid].idx_q)

    def frame_id(self, name: str) -> int:
        """Id of a body frame (bodies share names with their joints) or a site frame."""
        if self.model.existFrame(name, pin.FrameType.BODY):
            return int(self.model.getFrameId(name, pin.FrameType.BODY))
        return int(self.model.getFrameId(name))

    # ------------------------------------------------------------------ dynamics
    def passive(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Spring and damping generalized forces ``-k q - b v``, shape ``(22,)``."""
        qj = np.zeros(self.model.nv)
        qj[6:] = q[7:]
        return -self.stiffness * qj - self.damping * v

    def mass_and_bias(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``M (22, 22)`` with armature and ``h = C v + g - passive`` ``(22,)``."""
        M = pin.crba(self.model, self.data, q)
        low = self._lower
        M[low] = M.T[low]
        h = pin.nonLinearEffects(self.model, self.data, q, v) - self.passive(q, v)
        return M, h

    def compute(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``M^-1`` (22, 22) and ``h`` (22,) at ``(q, v)``, and the kinematics in ``data``.

        After the call ``data`` holds the joints' placements, velocities and Jacobians
        (for ``pin.getFrameJacobian``, ``pin.getFrameVelocity`` after
        ``pin.updateFramePlacement``) and their gravity-free accelerations at ``a = 0``,
        ``data.a_gf`` (the classical ones add the gravity: ``a = a_gf + R' g`` on the
        linear part): ``computeMinverse``'s pass leaves the placements,
        ``nonLinearEffects``' the velocities and accelerations, so a separate
        ``forwardKinematics`` would compute the same numbers again (tested). Both arrays
        are reused by the next call.
        """
        d = self.data
        self.run_passes(q, v)
        _bias(d.nle, self.damping, self.stiffness, q, v, self._h)
        return d.Minv.copy(), self._h

    def run_passes(self, q: np.ndarray, v: np.ndarray) -> None:
        """Pinocchio's passes of :meth:`compute` at ``(q, v)``, results left in ``data``:
        ``data.Minv`` (with armature, both triangles: the binding symmetrizes it),
        ``data.nle`` (the rigid bias, without the springs and dampers), the joints'
        placements, velocities, gravity-free accelerations and Jacobians."""
        m, d = self.model, self.data
        if q.shape != (m.nq,) or v.shape != (m.nv,):  # the kernels do not check bounds
            raise InvalidConfiguration(
                f"Cassie's dynamics need q ({m.nq},) and v ({m.nv},), got {q.shape}, {v.shape}."
            )
        pin.computeMinverse(m, d, q)
        pin.nonLinearEffects(m, d, q, v)
        pin.computeJointJacobians(m, d)  # on computeMinverse's placements

    from_mujoco = staticmethod(mujoco_to_pinocchio)


@numba.njit(cache=True)
def _bias(nle, damping, stiffness, q, v, h):  # pragma: no cover - compiled
    """``h = nle + b v + k q_joints`` (nv,) in place: the rigid bias forces and the passive
    springs' and dampers' (``-passive``), the joints' ``q[7:]`` after the free flyer."""
    for i in range(h.shape[0]):
        h[i] = nle[i] + damping[i] * v[i]
    for i in range(6, h.shape[0]):
        h[i] += stiffness[i] * q[i + 1]
