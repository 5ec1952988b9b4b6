"""Symbolic Lagrangian dynamics of planar AMBER-3M in CasADi (for the gait optimizer).

``pinocchio.casadi`` is not available, so the five-link model is written out here and
checked numerically against Pinocchio and MuJoCo in the tests.

Coordinates (the paper's pinned model, see :mod:`robots.amber.constants`):

* pinned ``q = [q_sf, q_sk, q_sh, q_nsh, q_nsk]`` (5): stance-foot (shank) angle, stance
  knee, stance hip, swing hip, swing knee;
* extended ``qe = [p_x, p_z, q]`` (7): the stance foot position [m] added in front.

Absolute link angles ``theta = [q_sf, q_sf + q_sk, q_sf + q_sk + q_sh,
pi + theta_3 - q_nsh, theta_4 - q_nsk]``; a link with angle ``theta`` points along
``(-sin theta, cos theta)`` (from its lower to its upper joint on the stance side, from
hip to foot on the swing side). The MuJoCo pitch of a link is ``-theta``.

The equations of motion are ``D(q) qdd + H(q, qd) = B u`` with ``B = [0; I_4]`` on the
pinned model; on the extended model the stance foot force ``lambda`` (2) enters
``J' lambda`` with ``J = [I_2, 0]``. Reflected rotor inertia (armature) adds
``armature * qd_j^2 / 2`` per actuated joint to the kinetic energy, as in MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from robots.amber.constants import DEFAULT_PARAMETERS, AmberParameters

__all__ = ["PlanarAmber", "relabel_matrix", "GRAVITY"]

GRAVITY = 9.81  # [m/s^2]


def _e(theta):
    """Unit vector of a link at absolute angle ``theta``: ``(-sin, cos)``."""
    return ca.vertcat(-ca.sin(theta), ca.cos(theta))


def relabel_matrix() -> np.ndarray:
    """``R`` (5, 5) with ``q+ = R q- `` after an impact: the legs swap roles.

    ``q_sf+ = theta_5 - pi = q_sf + q_sk + q_sh - q_nsh - q_nsk``, then stance knee/hip
    and swing hip/knee trade places.
    """
    return np.array(
        [
            [1.0, 1.0, 1.0, -1.0, -1.0],
            [0.0, 0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0, 0.0],
        ]
    )


@dataclass(frozen=True)
class _Links:
    points: dict
    coms: list
    masses: list
    inertias: list
    angles: list


class PlanarAmber:
    """CasADi functions of the planar model.

    Attributes (all ``casadi.Function``):
        D_ext(qe) -> (7, 7); H_ext(qe, qde) -> (7,): extended model.
        D(q) -> (5, 5); H(q, qd) -> (5,); G(q) -> (5,): pinned model (stance foot fixed).
        swing_foot(q) -> (2,): swing foot position relative to the stance foot [m].
        hip(q) -> (2,): hip position relative to the stance foot [m].
        hip_velocity(q, qd) -> (2,): its rate [m/s].
        com(q) -> (2,): centre of mass relative to the stance foot [m].
        energy(qe, qde) -> (T, V): kinetic and potential energy [J].
        swing_foot_jacobian(q) -> (2, 7): Jacobian of the swing foot on the extended model.
    """

    def __init__(self, params: AmberParameters = DEFAULT_PARAMETERS):
        self.params = params
        qe = ca.SX.sym("qe", 7)
        qde = ca.SX.sym("qde", 7)
        links = self._links(qe)
        T, V = self._energies(links, qe, qde)
        D = ca.hessian(T, qde)[0]
        D = ca.simplify(D)
        # d/dt(dT/dqd) - dT/dq + dV/dq with qdd removed:
        H = ca.jtimes(ca.mtimes(D, qde), qe, qde) - ca.gradient(T, qe) + ca.gradient(V, qe)
        self.D_ext = ca.Function("D_ext", [qe], [D])
        self.H_ext = ca.Function("H_ext", [qe, qde], [H])
        self.energy = ca.Function("energy", [qe, qde], [T, V])

        q = ca.SX.sym("q", 5)
        qd = ca.SX.sym("qd", 5)
        qe_p = ca.vertcat(0, 0, q)
        qde_p = ca.vertcat(0, 0, qd)
        Dp = self.D_ext(qe_p)
        Hp = self.H_ext(qe_p, qde_p)
        self.D = ca.Function("D", [q], [Dp[2:, 2:]])
        self.H = ca.Function("H", [q, qd], [Hp[2:]])
        self.G = ca.Function("G", [q], [self.H_ext(qe_p, ca.DM.zeros(7))[2:]])
        # Stance force: rows 0..1 of the extended equations with the foot fixed.
        qdd = ca.SX.sym("qdd", 5)
        lam = ca.mtimes(Dp[:2, 2:], qdd) + Hp[:2]
        self.stance_force = ca.Function("stance_force", [q, qd, qdd], [lam])

        lp = self._links(qe_p)
        self.swing_foot = ca.Function("swing_foot", [q], [lp.points["swing_foot"]])
        self.hip = ca.Function("hip", [q], [lp.points["hip"]])
        self.hip_velocity = ca.Function(
            "hip_velocity", [q, qd], [ca.jtimes(lp.points["hip"], q, qd)]
        )
        m_tot = sum(lp.masses)
        com = sum(m * c for m, c in zip(lp.masses, lp.coms, strict=True)) / m_tot
        self.com = ca.Function("com", [q], [com])
        self.torso_angle = ca.Function("torso_angle", [q], [lp.angles[2]])

        # Swing foot Jacobian on the extended model (for the plastic impact).
        E = ca.jacobian(links.points["swing_foot"], qe)
        self.swing_foot_jacobian = ca.Function(
            "swing_foot_jacobian", [q], [ca.substitute(E, qe, qe_p)]
        )

    # ------------------------------------------------------------------ construction
    def _links(self, qe) -> _Links:
        p = self.params
        foot = qe[0:2]
        q_sf, q_sk, q_sh, q_nsh, q_nsk = (qe[i] for i in range(2, 7))
        th1 = q_sf
        th2 = th1 + q_sk
        th3 = th2 + q_sh
        th4 = ca.pi + th3 - q_nsh
        th5 = th4 - q_nsk
        knee_st = foot + p.shank_length * _e(th1)
        hip = knee_st + p.thigh_length * _e(th2)
        knee_sw = hip + p.thigh_length * _e(th4)
        swing_foot = knee_sw + p.shank_length * _e(th5)
        coms = [
            foot + (p.shank_length - p.shank_com) * _e(th1),
            knee_st + (p.thigh_length - p.thigh_com) * _e(th2),
            hip + p.torso_com * _e(th3),
            hip + p.thigh_com * _e(th4),
            knee_sw + p.shank_com * _e(th5),
        ]
        return _Links(
            points={"knee_st": knee_st, "hip": hip, "knee_sw": knee_sw, "swing_foot": swing_foot},
            coms=coms,
            masses=[p.shank_mass, p.thigh_mass, p.torso_mass, p.thigh_mass, p.shank_mass],
            inertias=[
                p.shank_inertia,
                p.thigh_inertia,
                p.torso_inertia,
                p.thigh_inertia,
                p.shank_inertia,
            ],
            angles=[th1, th2, th3, th4, th5],
        )

    def _energies(self, links: _Links, qe, qde):
        T = 0
        V = 0
        for c, m, inertia, th in zip(
            links.coms, links.masses, links.inertias, links.angles, strict=True
        ):
            v = ca.jtimes(c, qe, qde)
            w = ca.jtimes(th, qe, qde)
            T += 0.5 * m * ca.dot(v, v) + 0.5 * inertia * w**2
            V += m * GRAVITY * c[1]
        T += 0.5 * self.params.armature * ca.sumsqr(qde[3:7])
        return T, V

    # ------------------------------------------------------------------ numeric helpers
    def impact(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Plastic impact of the swing foot, before relabeling.

        Solves ``D_e (qde+ - qde-) = E' F``, ``E qde+ = 0`` on the extended model with the
        stance foot at rest before the strike.

        Args:
            q, qd: pre-impact pinned state, shapes ``(5,)``.

        Returns:
            ``qde+`` (7,) (``[:2]``: the old stance foot's velocity) and the impulse on the
            striking foot ``F`` [N s] (2,).
        """
        qe = np.concatenate([[0.0, 0.0], np.asarray(q, float)])
        qde = np.concatenate([[0.0, 0.0], np.asarray(qd, float)])
        De = np.asarray(self.D_ext(qe))
        E = np.asarray(self.swing_foot_jacobian(q))
        A = np.block([[De, -E.T], [E, np.zeros((2, 2))]])
        x = np.linalg.solve(A, np.concatenate([De @ qde, np.zeros(2)]))
        return x[:7], x[7:]

    def impact_relabeled(
        self, q: np.ndarray, qd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Impact then relabeling: ``(q+, qd+, F)``, shapes (5,), (5,), (2,)."""
        qdp, F = self.impact(q, qd)
        R = relabel_matrix()
        return R @ np.asarray(q, float), R @ qdp[2:], F
