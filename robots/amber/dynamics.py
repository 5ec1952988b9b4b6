"""Controller dynamics of AMBER-3M from Pinocchio, with the stance foot as a holonomic constraint.

The model is built from the same MJCF file as the simulation (armature included). For
the floating planar coordinates ``q = qpos`` (7), ``v = qvel`` (7):

    D(q) qdd + H(q, v) = B u + J(q)' lambda,      J(q) qdd + Jdot(q, v) v = 0,

with ``J`` the stance foot's ``(x, z)`` Jacobian (2, 7) and ``B`` (7, 4) selecting the
actuated joints. Eliminating ``lambda`` gives ``qdd = a(x) + N(q) B u`` with
``N = D^-1 - D^-1 J' (J D^-1 J')^-1 J D^-1`` and ``a = -N H - D^-1 J' (J D^-1 J')^-1 Jdot v``.

Pinocchio computes all of it in C++ (one ``computeAllTerms`` pass, then its contact
dynamics): ``N`` is the upper-left block of the inverse KKT matrix ``[[D, J'], [J, 0]]^-1``
and ``a`` the constrained acceleration at ``u = 0``, so the controller's tick spends a few
microseconds here instead of a dozen small NumPy products.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from robots.amber.model import FOOT_SITES, MJCF_PATH

__all__ = ["AmberDynamics", "ConstrainedDynamics"]


@dataclass(slots=True)
class ConstrainedDynamics:
    """Terms of the stance-constrained dynamics at one state (arrays are reused per call).

    Attributes:
        H: bias forces (7,). J: stance foot Jacobian (2, 7). Jdv: ``Jdot v`` of the
        stance foot (2,). kkt_inverse: ``[[D, J'], [J, 0]]^-1`` (9, 9). N: constrained
        inverse inertia (7, 7). drift: ``qdd`` at ``u = 0`` (7,). foot: stance foot
        position ``(x, z)`` [m] (2,). block: ``[N | drift]`` (7, 8); ``N`` and ``drift``
        are views into it.
    """

    H: np.ndarray
    J: np.ndarray
    Jdv: np.ndarray
    kkt_inverse: np.ndarray
    N: np.ndarray
    drift: np.ndarray
    foot: np.ndarray
    block: np.ndarray

    def qdd(self, tau: np.ndarray) -> np.ndarray:
        """Constrained acceleration for generalized joint forces ``tau`` (7,)."""
        return self.drift + self.N @ tau

    def force(self, tau: np.ndarray) -> np.ndarray:
        """Stance foot force ``lambda`` (2,) [N] for generalized forces ``tau`` (7,).

        From the KKT system ``[[D, J'], [J, 0]] [qdd; -lambda] = [tau - H; -Jdot v]``.
        """
        rhs = np.concatenate([np.asarray(tau, dtype=float) - self.H, -self.Jdv])
        return -(self.kkt_inverse @ rhs)[-2:]


class AmberDynamics:
    """Pinocchio model of AMBER-3M and its stance-constrained dynamics.

    Args:
        mjcf_path: the MJCF file (default: the package model).
    """

    def __init__(self, mjcf_path: str | Path = MJCF_PATH):
        self.model = pin.buildModelFromMJCF(str(mjcf_path))
        self.data = self.model.createData()
        self.foot_frames = tuple(self.model.getFrameId(name) for name in FOOT_SITES)
        nv = self.model.nv
        self._zero = np.zeros(nv)
        self._frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._lower = np.tril(np.ones((nv, nv), dtype=bool), -1)
        # N and the drift share one block, [N | drift] (nv, nv + 1), so that outputs can
        # read both with one product.
        self._block = np.zeros((nv, nv + 1))
        self.terms = ConstrainedDynamics(
            H=np.zeros(nv),
            J=np.zeros((2, nv)),
            Jdv=np.zeros(2),
            kkt_inverse=np.zeros((nv + 2, nv + 2)),
            N=self._block[:, :nv],
            drift=self._block[:, nv],
            foot=np.zeros(2),
            block=self._block,
        )

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``D(q)`` (7, 7), symmetric, armature included."""
        M = pin.crba(self.model, self.data, q).copy()
        np.copyto(M, M.T, where=self._lower)
        return M

    def bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``H(q, v)`` (7,): Coriolis, centrifugal and gravity forces."""
        return pin.nonLinearEffects(self.model, self.data, q, v).copy()

    def foot_position(self, q: np.ndarray, leg: int) -> np.ndarray:
        """World position ``(x, z)`` of foot ``leg``'s sphere centre [m] (2,)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.foot_frames[leg]].translation[[0, 2]].copy()

    def compute(self, q: np.ndarray, v: np.ndarray, stance: int) -> ConstrainedDynamics:
        """Evaluate the constrained dynamics at ``(q, v)`` with foot ``stance`` on the ground.

        The returned object is reused by the next call.
        """
        m, d, t = self.model, self.data, self.terms
        fid = self.foot_frames[stance]
        # Kinematics with the velocity, joint Jacobians, D (upper triangle) and H.
        pin.computeAllTerms(m, d, q, v)
        pin.updateFramePlacement(m, d, fid)
        J, nv = t.J, m.nv
        J[:] = pin.getFrameJacobian(m, d, fid, self._frame)[0:3:2]  # rows x, z
        # Classical acceleration of the foot at qdd = 0: Jdot v.
        t.Jdv[:] = pin.getFrameClassicalAcceleration(m, d, fid, self._frame).linear[0:3:2]
        t.foot[:] = d.oMf[fid].translation[0:3:2]
        t.H[:] = d.nle
        # J qdd + Jdot v = 0 with u = 0 gives the drift; the KKT inverse gives N.
        t.drift[:] = pin.forwardDynamics(m, d, self._zero, J, t.Jdv, 0.0)
        t.kkt_inverse[:] = pin.getKKTContactDynamicMatrixInverse(m, d, J)
        t.N[:] = t.kkt_inverse[:nv, :nv]
        return t
