"""Controller dynamics of AMBER-3M from Pinocchio, with the stance foot as a holonomic constraint.

The model is built from the same MJCF file as the simulation (armature included). For
the floating planar coordinates ``q = qpos`` (7), ``v = qvel`` (7):

    D(q) qdd + H(q, v) = B u + J(q)' lambda,      J(q) qdd + Jdot(q, v) v = 0,

with ``J`` the stance foot's ``(x, z)`` Jacobian (2, 7) and ``B`` (7, 4) selecting the
actuated joints. Eliminating ``lambda`` gives ``qdd = a(x) + N(q) B u`` with
``N = D^-1 - D^-1 J' (J D^-1 J')^-1 J D^-1`` and ``a = -N H - D^-1 J' (J D^-1 J')^-1 Jdot v``.

Pinocchio computes the terms in C++: one ``computeAllTerms`` pass gives ``D`` (its upper
triangle), ``H`` and the joint Jacobians, from which the foot's Jacobian follows, and
``getFrameClassicalAcceleration`` gives ``Jdot v``. One compiled kernel
(:func:`_constrained_terms`) then reads them through views of Pinocchio's arrays (kept
from the start: fetching an array from ``pinocchio.Data`` costs about 0.4 us a call) and
forms the inverse KKT matrix ``[[D, J'], [J, 0]]^-1`` by the Cholesky factor of ``D`` and
the Schur complement ``J D^-1 J'``: ``N`` is its upper-left block and ``a`` the
constrained acceleration at ``u = 0``. Pinocchio's own contact dynamics
(``forwardDynamics`` and ``getKKTContactDynamicMatrixInverse``) give the same numbers to
round-off (tested) at twice the cost of a tick's dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
import pinocchio as pin

from robots.amber.model import FOOT_SITES, MJCF_PATH
from robots.control.cholesky import cholesky, cholesky_solve
from robots.control.point_motion import point_motion

__all__ = ["AmberDynamics", "ConstrainedDynamics"]


@dataclass(slots=True)
class ConstrainedDynamics:
    """Terms of the stance-constrained dynamics at one state (arrays are reused per call).

    Attributes:
        H: bias forces (7,). J: stance foot Jacobian (2, 7). Jdv: ``Jdot v`` of the
        stance foot (2,). kkt_inverse: ``[[D, J'], [J, 0]]^-1`` (9, 9). N: constrained
        inverse inertia (7, 7). drift: ``qdd`` at ``u = 0`` (7,). foot: stance foot
        position ``(x, z)`` [m] (2,). block: ``[N | drift]`` (7, 8); ``N`` and ``drift``
        are views into it. buffer: the one array all of them view (:func:`terms_views`),
        which the compiled kernels take as one argument.
    """

    H: np.ndarray
    J: np.ndarray
    Jdv: np.ndarray
    kkt_inverse: np.ndarray
    N: np.ndarray
    drift: np.ndarray
    foot: np.ndarray
    block: np.ndarray
    buffer: np.ndarray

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
        self._data = self.model.createData()
        self.foot_frames = tuple(self.model.getFrameId(name) for name in FOOT_SITES)
        nv = self.model.nv
        self._zero = np.zeros(nv)
        self._frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._lower = np.tril(np.ones((nv, nv), dtype=bool), -1)
        # Views of Pinocchio's arrays, written by each pass: D' (its lower triangle holds
        # D's upper one), H, the joint Jacobians in the world frame (6, nv) and each
        # foot's position.
        self._d_transposed = self.data.M.T
        self._nle = self.data.nle
        self._joint_jacobians = self.data.J
        # each foot's parent joint: its placement (rotation (3, 3), translation (3,)), its
        # spatial velocity and acceleration (6,: linear, angular, in the joint's frame),
        # and the foot's offset in that frame (3,) (constant)
        self._foot_joints = tuple(self._joint_views(f) for f in self.foot_frames)
        # per foot: the columns of the joints that move it (1.0; its Jacobian is zero
        # elsewhere), then its offset in its joint's frame (3,)
        self._foot_constants = tuple(
            np.concatenate([self._supporting_columns(f), j[4]])
            for f, j in zip(self.foot_frames, self._foot_joints, strict=True)
        )
        self._terms_buffer = np.zeros(terms_size(nv))
        H, J, Jdv, foot, kkt, block = terms_views(self._terms_buffer, nv)
        self.terms = ConstrainedDynamics(
            H=H, J=J, Jdv=Jdv, kkt_inverse=kkt, N=block[:, :nv], drift=block[:, nv],
            foot=foot, block=block, buffer=self._terms_buffer,
        )  # fmt: skip
        #: per stance foot, the arguments of :func:`_constrained_terms` (views and buffers
        #: kept for the model's life)
        self.kernel_arguments = tuple(
            (self._d_transposed, self._nle, self._joint_jacobians)
            + self._foot_joints[st][:4]
            + (self._foot_constants[st], self._terms_buffer)
            for st in (0, 1)
        )

    @property
    def data(self) -> pin.Data:
        """Pinocchio's workspace (not replaceable: :attr:`kernel_arguments` views it)."""
        return self._data

    def _joint_views(self, frame: int) -> tuple[np.ndarray, ...]:
        """Views of ``frame``'s parent joint's placement, velocity and acceleration in
        ``data``, and the frame's offset in the joint (a copy)."""
        d, j = self.data, self.model.frames[frame].parentJoint
        offset = self.model.frames[frame].placement.translation.copy()
        return d.oMi[j].rotation, d.oMi[j].translation, d.v[j].vector, d.a[j].vector, offset

    def _supporting_columns(self, frame: int) -> np.ndarray:
        """1.0 at the velocity columns of the joints between the world and ``frame``, 0.0
        elsewhere (nv,)."""
        columns = np.zeros(self.model.nv)
        for j in self.model.supports[self.model.frames[frame].parentJoint]:
            joint = self.model.joints[j]
            columns[joint.idx_v : joint.idx_v + joint.nv] = 1.0  # the universe has nv 0
        return columns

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

    def kinematics(self, q: np.ndarray, v: np.ndarray) -> None:
        """Pinocchio's pass at ``(q, v)``: ``D`` (upper triangle), ``H``, the joint
        Jacobians and the joints' placements, velocities and accelerations at ``qdd = 0``
        in ``data``, which :attr:`kernel_arguments` views."""
        pin.computeAllTerms(self.model, self.data, q, v)

    def compute(self, q: np.ndarray, v: np.ndarray, stance: int) -> ConstrainedDynamics:
        """Evaluate the constrained dynamics at ``(q, v)`` with foot ``stance`` on the ground.

        The returned object is reused by the next call.

        Raises:
            numpy.linalg.LinAlgError: ``D`` not positive definite or ``J D^-1 J'``
                singular (a state that is not finite or not physical).
        """
        self.kinematics(q, v)
        if not _constrained_terms(*self.kernel_arguments[stance]):
            raise np.linalg.LinAlgError(NOT_PHYSICAL)
        return self.terms


def terms_size(n: int) -> int:
    """Length of the buffer of :func:`terms_views` for ``n`` velocities."""
    return n + 2 * n + 2 + 2 + (n + 2) ** 2 + n * (n + 1)


@numba.njit(cache=True)
def terms_views(terms, n):  # pragma: no cover - compiled (and called as Python)
    """``(H (n,), J (2, n), Jdot v (2,), foot (2,), KKT inverse (n + 2, n + 2), [N | drift]
    (n, n + 1))`` as views of the buffer ``terms`` (:func:`terms_size`)."""
    a = n + 2 * n
    b = a + 4
    c = b + (n + 2) ** 2
    return (
        terms[:n],
        terms[n:a].reshape((2, n)),
        terms[a : a + 2],
        terms[a + 2 : b],
        terms[b:c].reshape((n + 2, n + 2)),
        terms[c : c + n * (n + 1)].reshape((n, n + 1)),
    )


NOT_PHYSICAL = (
    "AMBER's mass matrix is not positive definite at this state, or its foot Jacobian is "
    "singular: the state is not finite or not physical."
)


@numba.njit(cache=True)
def _constrained_terms(
    d_transposed,
    nle,
    joint_jacobians,
    rotation,
    translation,
    velocity,
    acceleration,
    constants,
    terms,
):  # pragma: no cover - compiled
    """The :class:`ConstrainedDynamics` arrays in place (the buffer ``terms``,
    :func:`terms_views`) from Pinocchio's terms; False where ``D`` is not positive
    definite or ``J D^-1 J'`` is singular (or not finite).

    ``d_transposed`` (nv, nv): ``D'``, read in its lower triangle; ``nle`` (nv,): ``H``;
    ``joint_jacobians`` (6, nv): the world-frame joint Jacobians (linear rows at the world
    origin, then angular); ``rotation`` (3, 3), ``translation`` (3,) [m]: the placement
    of the foot's joint; ``velocity``, ``acceleration`` (6,): its spatial velocity and
    acceleration at ``qdd = 0`` (linear, angular; in its own frame); ``constants``
    (nv + 3,): 1.0 at the foot's supporting joints' columns, then the foot's offset in
    its joint's frame [m]."""
    n = nle.shape[0]
    H, J, Jdv, foot, kkt, block = terms_views(terms, n)
    columns = constants[:n]
    # the foot's position and classical acceleration at qdd = 0 (world axes)
    p = np.empty(3)
    a = np.empty(3)
    point_motion(rotation, translation, velocity, acceleration, constants[n:], p, a)
    Jdv[0] = a[0]
    Jdv[1] = a[2]
    for i in range(n):
        # the foot's (x, z) velocity column: v_origin + omega x p, on the supporting joints
        w0, w1, w2 = joint_jacobians[3, i], joint_jacobians[4, i], joint_jacobians[5, i]
        J[0, i] = columns[i] * (joint_jacobians[0, i] + w1 * p[2] - w2 * p[1])
        J[1, i] = columns[i] * (joint_jacobians[2, i] + w0 * p[1] - w1 * p[0])
        H[i] = nle[i]
    foot[0] = p[0]
    foot[1] = p[2]
    L = np.zeros((n, n))
    if not cholesky(d_transposed, L):
        return False
    # D^-1 by columns, then X = D^-1 J' (n, 2) and the Schur complement S = J X (2, 2)
    unit = np.zeros(n)
    d_inverse = np.empty((n, n))
    for c in range(n):
        unit[c] = 1.0
        cholesky_solve(L, unit, d_inverse[:, c])
        unit[c] = 0.0
    X = np.zeros((n, 2))
    for i in range(n):
        for r in range(2):
            acc = 0.0
            for j in range(n):
                acc += d_inverse[i, j] * J[r, j]
            X[i, r] = acc
    s00 = s01 = s11 = 0.0
    for j in range(n):
        s00 += J[0, j] * X[j, 0]
        s01 += J[0, j] * X[j, 1]
        s11 += J[1, j] * X[j, 1]
    det = s00 * s11 - s01 * s01
    if not (abs(det) > 0.0 and np.isfinite(det)):
        return False
    i00, i01, i11 = s11 / det, -s01 / det, s00 / det  # S^-1
    # [[D, J'], [J, 0]]^-1 = [[D^-1 - X S^-1 X', X S^-1], [S^-1 X', -S^-1]]
    for i in range(n):
        y0 = X[i, 0] * i00 + X[i, 1] * i01
        y1 = X[i, 0] * i01 + X[i, 1] * i11
        for j in range(n):
            kkt[i, j] = d_inverse[i, j] - (y0 * X[j, 0] + y1 * X[j, 1])
            block[i, j] = kkt[i, j]
        kkt[i, n] = kkt[n, i] = y0
        kkt[i, n + 1] = kkt[n + 1, i] = y1
    kkt[n, n] = -i00
    kkt[n, n + 1] = kkt[n + 1, n] = -i01
    kkt[n + 1, n + 1] = -i11
    # the drift: [qdd; -lambda] = K^-1 [-H; -Jdot v] at u = 0
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc -= kkt[i, j] * H[j]
        block[i, n] = acc - kkt[i, n] * Jdv[0] - kkt[i, n + 1] * Jdv[1]
    return True
