"""AMBER-3M dynamics: the MJCF file, Pinocchio vs MuJoCo, and the CasADi model vs both."""

import mujoco
import numpy as np
import pytest

from robots.amber.constants import DEFAULT_PARAMETERS as P
from robots.amber.coordinates import actuated_indices, mujoco_to_pinned, pinned_to_mujoco
from robots.amber.dynamics import AmberDynamics
from robots.amber.model import FOOT_SITES, MJCF_PATH, build_mjcf, load_mujoco
from robots.amber.symbolic import PlanarAmber


@pytest.fixture(scope="module")
def mj():
    return load_mujoco()


@pytest.fixture(scope="module")
def dyn():
    return AmberDynamics()


@pytest.fixture(scope="module")
def sym():
    return PlanarAmber(P)


def random_state(rng):
    q = rng.uniform(-0.8, 0.8, 7)
    q[[4, 6]] = rng.uniform(0.0, 1.4, 2)
    v = rng.normal(scale=2.0, size=7)
    return q, v


def test_mjcf_file_is_generated_from_parameters():
    assert MJCF_PATH.read_text() == build_mjcf(P)


def test_mujoco_model_masses_and_armature(mj):
    m, _ = mj
    assert m.nq == m.nv == 7 and m.nu == 4
    assert m.body_subtreemass[0] == pytest.approx(P.total_mass)
    np.testing.assert_allclose(m.dof_armature[3:], P.armature)
    np.testing.assert_allclose(m.dof_armature[:3], 0.0)


def test_pinocchio_mass_matrix_and_bias_match_mujoco(mj, dyn):
    m, d = mj
    rng = np.random.default_rng(0)
    np.testing.assert_allclose(dyn.model.armature, m.dof_armature)
    M = np.zeros((7, 7))
    for _ in range(10):
        q, v = random_state(rng)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        t = dyn.compute(q, v, stance=0)
        np.testing.assert_allclose(dyn.mass_matrix(q), M, atol=1e-10)
        # N = D^-1 - D^-1 J' (J D^-1 J')^-1 J D^-1 from MuJoCo's mass matrix.
        Mi = np.linalg.inv(M)
        K = Mi @ t.J.T @ np.linalg.inv(t.J @ Mi @ t.J.T)
        np.testing.assert_allclose(t.N, Mi - K @ t.J @ Mi, atol=1e-9)
        np.testing.assert_allclose(t.H, d.qfrc_bias, atol=1e-9)
        np.testing.assert_allclose(dyn.bias(q, v), d.qfrc_bias, atol=1e-9)
        for leg, site in enumerate(FOOT_SITES):
            np.testing.assert_allclose(
                dyn.foot_position(q, leg), d.site(site).xpos[[0, 2]], atol=1e-12
            )


def test_stance_foot_jacobian_and_drift(mj, dyn):
    m, d = mj
    rng = np.random.default_rng(1)
    for stance in (0, 1):
        q, v = random_state(rng)
        t = dyn.compute(q, v, stance)
        J0, Jdv = t.J.copy(), t.Jdv.copy()
        # MuJoCo's site Jacobian.
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        jacp = np.zeros((3, 7))
        mujoco.mj_jacSite(m, d, jacp, None, m.site(FOOT_SITES[stance]).id)
        np.testing.assert_allclose(J0, jacp[[0, 2]], atol=1e-12)
        # Jdot v by central differences of J(q) v along v.
        eps = 1e-6
        Jp = dyn.compute(q + eps * v, v, stance).J.copy()
        Jm = dyn.compute(q - eps * v, v, stance).J.copy()
        np.testing.assert_allclose((Jp - Jm) @ v / (2 * eps), Jdv, rtol=1e-6, atol=1e-6)


def test_constrained_acceleration_keeps_the_foot_still(dyn):
    rng = np.random.default_rng(2)
    q, v = random_state(rng)
    t = dyn.compute(q, v, stance=1)
    tau = np.zeros(7)
    tau[3:] = rng.normal(scale=10.0, size=4)
    qdd = t.qdd(tau)
    np.testing.assert_allclose(t.J @ qdd + t.Jdv, 0.0, atol=1e-9)
    lam = t.force(tau)
    D = dyn.mass_matrix(q)
    np.testing.assert_allclose(D @ qdd + t.H, tau + t.J.T @ lam, atol=1e-9)


def test_casadi_energies_match_mujoco(mj, sym):
    m, d = mj
    rng = np.random.default_rng(3)
    M = np.zeros((7, 7))
    for stance in (0, 1):
        q = rng.uniform(-0.5, 0.5, 5)
        q[[1, 4]] = np.abs(q[[1, 4]])
        qd = rng.normal(size=5)
        qpos, qvel = pinned_to_mujoco(q, qd, stance)
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        T, V = sym.energy(np.r_[0.0, 0.0, q], np.r_[0.0, 0.0, qd])
        assert float(T) == pytest.approx(0.5 * qvel @ M @ qvel, rel=1e-10)
        v_mj = sum(m.body_mass[i] * 9.81 * d.xipos[i][2] for i in range(m.nbody))
        # MuJoCo's feet stand on the floor with their sphere centre foot_radius high.
        assert float(V) == pytest.approx(v_mj - P.total_mass * 9.81 * P.foot_radius, rel=1e-10)
        q2, qd2 = mujoco_to_pinned(qpos, qvel, stance)
        np.testing.assert_allclose(q2, q, atol=1e-12)
        np.testing.assert_allclose(qd2, qd, atol=1e-12)
        swing = d.site(FOOT_SITES[1 - stance]).xpos[[0, 2]] - [0.0, P.foot_radius]
        np.testing.assert_allclose(np.asarray(sym.swing_foot(q)).ravel(), swing, atol=1e-12)


def test_casadi_pinned_dynamics_match_pinocchio_constrained(dyn, sym):
    rng = np.random.default_rng(4)
    for stance in (0, 1):
        q = rng.uniform(-0.5, 0.5, 5)
        q[[1, 4]] = np.abs(q[[1, 4]])
        qd = rng.normal(size=5)
        u = rng.normal(scale=10.0, size=4)  # [stance knee, stance hip, swing hip, swing knee]
        qpos, qvel = pinned_to_mujoco(q, qd, stance)
        t = dyn.compute(qpos, qvel, stance)
        tau = np.zeros(7)
        tau[actuated_indices(stance)] = u
        a = t.qdd(tau)
        qdd_pin = np.empty(5)
        qdd_pin[1:] = a[actuated_indices(stance)]
        qdd_pin[0] = -a[2] - qdd_pin[1] - qdd_pin[2]
        D = np.asarray(sym.D(q))
        H = np.asarray(sym.H(q, qd)).ravel()
        qdd_sym = np.linalg.solve(D, np.r_[0.0, u] - H)
        np.testing.assert_allclose(qdd_sym, qdd_pin, rtol=1e-9, atol=1e-9)
        # Stance force: the CasADi expression against Pinocchio's multiplier.
        lam_sym = np.asarray(sym.stance_force(q, qd, qdd_sym)).ravel()
        np.testing.assert_allclose(lam_sym, t.force(tau), rtol=1e-8, atol=1e-8)


def test_casadi_impact_matches_pinocchio(dyn, sym):
    rng = np.random.default_rng(5)
    q = np.array([-0.25, 0.2, 0.1, -0.3, 0.2])
    qd = rng.normal(size=5)
    stance = 0
    qdp, F = sym.impact(q, qd)
    qpos, qvel = pinned_to_mujoco(q, qd, stance)
    # Floating-base plastic impact at the swing foot with Pinocchio's D and J.
    t = dyn.compute(qpos, qvel, 1 - stance)
    D, E = dyn.mass_matrix(qpos), t.J.copy()
    A = np.block([[D, -E.T], [E, np.zeros((2, 2))]])
    x = np.linalg.solve(A, np.r_[D @ qvel, 0.0, 0.0])
    q_new, qd_new = mujoco_to_pinned(qpos, x[:7], stance)  # still labeled by the old stance
    np.testing.assert_allclose(qd_new, qdp[2:], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(x[7:], F, rtol=1e-9, atol=1e-9)


def test_compiled_constrained_terms_equal_pinocchios_contact_dynamics(dyn):
    """The kernel's foot position, Jacobian, ``Jdot v``, KKT inverse and drift are
    Pinocchio's frame placement, Jacobian, classical acceleration and contact dynamics
    (``forwardDynamics``, ``getKKTContactDynamicMatrixInverse``) up to round-off, for both
    stance feet."""
    import pinocchio as pin

    m, d = dyn.model, dyn.data
    frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    rng = np.random.default_rng(7)
    for k in range(20):
        q, v = random_state(rng)
        stance = k % 2
        t = dyn.compute(q, v, stance)
        fid = dyn.foot_frames[stance]
        J = pin.getFrameJacobian(m, d, fid, frame)[0:3:2]
        np.testing.assert_allclose(t.J, J, rtol=0, atol=1e-14)
        placement = pin.updateFramePlacement(m, d, fid)
        np.testing.assert_allclose(t.foot, placement.translation[0:3:2], rtol=0, atol=1e-15)
        jdv = pin.getFrameClassicalAcceleration(m, d, fid, frame).linear[0:3:2]
        np.testing.assert_allclose(t.Jdv, jdv, rtol=0, atol=1e-13 * max(1.0, abs(jdv).max()))
        qdd = pin.forwardDynamics(m, d, np.zeros(7), J, t.Jdv, 0.0)
        kkt = pin.getKKTContactDynamicMatrixInverse(m, d, J)
        scale = np.abs(kkt).max()
        np.testing.assert_allclose(t.kkt_inverse, kkt, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(t.drift, qdd, rtol=0, atol=1e-12 * np.abs(qdd).max())


def test_a_state_that_is_not_finite_is_a_linear_algebra_error(dyn):
    q, v = random_state(np.random.default_rng(1))
    q[3] = np.nan
    with pytest.raises(np.linalg.LinAlgError, match="not finite"):
        dyn.compute(q, v, 0)
