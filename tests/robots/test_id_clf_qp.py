"""The condensed ID-CLF-QP+ has the full QP's optimum (random QPs and Cassie's own ticks)."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from robots.cassie import constants as C
from robots.cassie.controller import PAPER_GAINS, CassieController
from robots.cassie.gait_library import GaitLibrary
from robots.cassie.simulate import simulate
from robots.control.clf import ResClf
from robots.control.id_clf_qp import (
    CondensedIdClfQp,
    IdClfQpInput,
    IdClfQpWeights,
    build_id_clf_qp,
)
from robots.control.qp import PiqpDense

TIGHT = {"eps_abs": 1e-12, "eps_rel": 1e-14, "max_iter": 500}


def full_solution(inp, clf, w):
    """The full QP ``[qdd, u, lambda]`` solved to PIQP's tightest tolerances, and its cost."""
    qp = build_id_clf_qp(inp, clf, w)
    pr = qp.problem
    res = PiqpDense(**TIGHT).solve(
        pr.P, pr.q, A=np.asfortranarray(pr.A), b=pr.b, G=np.asfortranarray(pr.G), h=pr.h,
        lb=pr.lb, ub=pr.ub,
    )  # fmt: skip
    assert res.found
    return qp, res.x


def cost(qp, x):
    pr = qp.problem
    return 0.5 * x @ pr.P @ x + pr.q @ x


def random_input(rng, n=8, m=4, h=5, p=3):
    """A well-conditioned random ID-CLF-QP+ with one fixed input, 2 multipliers free."""
    A = rng.normal(size=(n, n))
    M = A @ A.T + n * np.eye(n)
    B = np.zeros((n, m))
    B[n - m :, :] = np.eye(m)
    G_lam = np.zeros((4, h))
    G_lam[:, :3] = [[1, 0, -0.5], [-1, 0, -0.5], [0, 1, -0.5], [0, -1, -0.5]]
    u_max = np.full(m, 3.0)
    u_min = -u_max
    u_min[1] = u_max[1] = 0.7  # fixed input
    inp = IdClfQpInput(
        M=M,
        H=rng.normal(size=n) * 5,
        B=B,
        J_h=rng.normal(size=(h, n)),
        Jdot_h_v=rng.normal(size=h),
        J_y=rng.normal(size=(p, n)),
        Jdot_y_v=rng.normal(size=p),
        ydd_d=rng.normal(size=p),
        eta=rng.normal(scale=0.1, size=2 * p),
        u_min=u_min,
        u_max=u_max,
        G_lam=G_lam,
        qdd_ref=rng.normal(size=n) * 0.1,
        u_ref=rng.normal(size=m),
        lam_ref=rng.normal(size=h),
    )
    clf = ResClf.from_gains(np.r_[np.full(p, 100.0), np.full(p, 10.0)], 0.2)
    return inp, clf


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("actuation", ["joints", "coupled"])
def test_condensed_qp_has_the_optimum_of_the_full_qp(seed, actuation):
    """Whether ``B`` selects joints (the build copies ``M^-1``'s columns) or couples them
    (a general ``B``: one product)."""
    rng = np.random.default_rng(seed)
    inp, clf = random_input(rng)
    if actuation == "coupled":
        inp.B = inp.B + 0.3 * np.roll(inp.B, 1, axis=0)  # each input drives two joints
    w = IdClfQpWeights(holonomic=1.0, output=1.4, vdot=1.4, qdd=1e-2, u=1e-2, lam=1e-3)
    full, x_full = full_solution(inp, clf, w)
    cond = CondensedIdClfQp(clf, w, inp.B, inp.G_lam, solver=PiqpDense(**TIGHT))
    qp = cond.build(inp, np.linalg.inv(inp.M))
    assert qp.P.shape == (3 + 3, 3 + 3)  # 3 free inputs and the 3 multipliers with bounds
    res, x = cond.solve(qp)
    assert res.found
    np.testing.assert_allclose(x, x_full, atol=1e-7)
    assert cost(full, x) == pytest.approx(cost(full, x_full), rel=1e-12, abs=1e-9)
    assert qp.V == pytest.approx(full.V) and qp.vdot(x) == pytest.approx(full.vdot(x_full))
    # the dynamics hold exactly (qdd is computed from them), the fixed input is exact
    qdd, u, lam = x[:8], x[8:12], x[12:]
    np.testing.assert_allclose(inp.M @ qdd + inp.H, inp.B @ u + inp.J_h.T @ lam, atol=1e-9)
    assert u[1] == 0.7


def test_condensed_solution_does_not_depend_on_the_step_reference():
    """Stepping from the last solution (the next tick's a_ref) changes nothing but round-off."""
    inp, clf = random_input(np.random.default_rng(7))
    w = IdClfQpWeights()
    cond = CondensedIdClfQp(clf, w, inp.B, inp.G_lam, solver=PiqpDense(**TIGHT))
    M_inv = np.linalg.inv(inp.M)
    first = cond.solve(cond.build(inp, M_inv))[1]
    second = cond.solve(cond.build(inp, M_inv))[1]
    np.testing.assert_allclose(second, first, atol=1e-7)
    cond.reset()
    np.testing.assert_allclose(cond.solve(cond.build(inp, M_inv))[1], first, atol=1e-7)


def test_non_finite_data_is_a_failed_solve_not_an_exception():
    inp, clf = random_input(np.random.default_rng(3))
    inp.H = np.full_like(inp.H, np.nan)
    cond = CondensedIdClfQp(clf, IdClfQpWeights(), inp.B, inp.G_lam)
    res, x = cond.solve(cond.build(inp, np.linalg.inv(inp.M)))
    assert not res.found and x is None


@pytest.mark.parametrize("seed", range(8))
def test_interior_shortcut_takes_the_solvers_optimum_or_leaves_it_to_the_solver(seed):
    """Where the unconstrained minimizer is feasible the shortcut returns it (the solver's
    optimum up to its tolerance); where a bound or a friction inequality is active it
    calls the solver, with the same result as without the shortcut."""
    rng = np.random.default_rng(seed)
    inp, clf = random_input(rng)
    w = IdClfQpWeights(holonomic=1.0, output=1.4, vdot=1.4, qdd=1e-2, u=1e-2, lam=1e-3)
    M_inv = np.linalg.inv(inp.M)
    plain = CondensedIdClfQp(clf, w, inp.B, inp.G_lam, solver=PiqpDense(**TIGHT))
    short = CondensedIdClfQp(
        clf, w, inp.B, inp.G_lam, solver=PiqpDense(**TIGHT), interior_shortcut=True
    )
    kinds = set()
    for scale in (0.01, 100.0):  # torque bounds far out (interior), then tight (active)
        inp.u_max = np.full(4, 3.0 * scale)
        inp.u_min = -inp.u_max
        inp.u_min[1] = inp.u_max[1] = 0.7 * min(scale, 1.0)
        res_p, x_p = plain.solve(plain.build(inp, M_inv))
        qp = short.build(inp, M_inv)
        d = -np.linalg.solve(qp.P, qp.c)
        feasible = bool(np.all(qp.G @ d <= qp.G_rhs) and np.all(d >= qp.lb) and np.all(d <= qp.ub))
        res_s, x_s = short.solve(qp)
        assert res_p.found and res_s.found
        assert res_s.solver == ("interior" if feasible else "piqp")
        kinds.add(res_s.solver)
        np.testing.assert_allclose(x_s, x_p, atol=1e-6)
    assert "piqp" in kinds  # the tight bounds are active somewhere


def test_interior_shortcut_on_cassie_walks_as_every_tick_through_the_solver():
    """With exact sensing the shortcut's walk is the solver's walk within 1e-6 rad over
    1 s, most ticks skip the solver, and a full-QP solver refuses the option."""
    from gains_core.errors import InvalidConfiguration
    from robots.cassie.controller import ControllerConfig
    from robots.cassie.hardware import IDEAL
    from robots.control.qp import recording

    lib = GaitLibrary.load()
    runs = {}
    for on in (False, True):
        with recording() as qps:
            tr = simulate(
                PAPER_GAINS, duration=1.0, library=lib, hardware=IDEAL,
                config=ControllerConfig(qp_interior_shortcut=on),
            )  # fmt: skip
        runs[on] = (tr, len(qps))
    (a, calls_a), (b, calls_b) = runs[False], runs[True]
    assert not a.fell and not b.fell and calls_a == len(a.t)
    assert calls_b < 0.25 * len(b.t)
    np.testing.assert_allclose(b.q, a.q, atol=1e-6)
    with pytest.raises(InvalidConfiguration, match="piqp"):
        CassieController(
            PAPER_GAINS, lib, ControllerConfig(solver="osqp", qp_interior_shortcut=True)
        )


@pytest.fixture(scope="module")
def cassie_ticks():
    """Controller inputs of a short walk: ``(t, q, v, v_world_xy, stance)`` of some ticks."""
    lib = GaitLibrary.load()
    ideal = {}
    if "hardware" in inspect.signature(simulate).parameters:  # exact sensing, if modelled
        from robots.cassie.hardware import IDEAL

        ideal["hardware"] = IDEAL
    tr = simulate(PAPER_GAINS, duration=0.6, command=(0.3, 0.0), library=lib, **ideal)
    assert len(tr.t) == 1200, "the walk fell: these states are not walking states"
    q, v = tr.extra["controller_q"], tr.extra["controller_v"]
    v_world = np.vstack([tr.v[:1] * 0, tr.v[:-1]])[:, :2]  # the state each tick read
    ticks = [(tr.t[k], q[k], v[k], v_world[k], int(tr.stance[k])) for k in (5, 300, 650, 1100)]
    assert {t[-1] for t in ticks} == {0, 1}
    return lib, ticks


def test_cassie_condensed_qp_matches_the_full_qp_at_walking_states(cassie_ticks):
    lib, ticks = cassie_ticks
    ctrl = CassieController(PAPER_GAINS, lib)
    w = ctrl.cfg.weights
    for t, q, v, vw, stance in ticks:
        ctrl.reset(stance, t - 0.1)
        inp, M_inv = ctrl.qp_input(t, q, v, vw)
        M, H = ctrl.dyn.mass_and_bias(q, v)
        np.testing.assert_allclose(inp.H, H, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(M_inv @ M, np.eye(22), atol=1e-9)
        inp.M = M
        full, x_full = full_solution(inp, ctrl.clf, w)
        toe = (5 * stance + 4,)
        qp = ctrl.qp.build(inp, M_inv, fixed=toe)
        assert qp.P.shape == (14, 14)  # 9 torques, 5 foot wrench components
        res, x = ctrl.qp.solve(qp)
        assert res.found
        qp = ctrl.qp.build(inp, M_inv, fixed=toe)  # the next tick steps from this solution
        res, x = ctrl.qp.solve(qp)
        assert res.found
        # torques within 1e-5 N m (of up to 100), forces within 1e-4 N (of about 300)
        np.testing.assert_allclose(x[22:32], x_full[22:32], atol=1e-5)
        np.testing.assert_allclose(x[32:], x_full[32:], atol=1e-4)
        np.testing.assert_allclose(x[:22], x_full[:22], atol=1e-5)
        assert cost(full, x) == pytest.approx(cost(full, x_full), rel=1e-11)
        assert x[22 + toe[0]] == 0.0
        assert np.all(np.abs(x[22:32]) <= ctrl.u_max + 1e-9)
        lam = x[32:]
        assert np.all(ctrl.G_lam @ lam <= 1e-6)
        assert qp.vdot(x) == pytest.approx(full.vdot(x_full), rel=1e-6, abs=1e-6)


def test_cassie_tick_outputs_are_the_z_form_outputs(cassie_ticks):
    """The CasADi outputs of a Pinocchio state equal ``y(z)`` with ``J_y = dy/dz A``."""
    from robots.cassie.controller import euler_rates
    from robots.cassie.outputs import output_functions

    lib, ticks = cassie_ticks
    ctrl = CassieController(PAPER_GAINS, lib)
    f = output_functions()["all"]
    rng = np.random.default_rng(0)
    for _, q, v, _, stance in ticks:
        v = v + rng.normal(scale=0.3, size=22)
        ctrl.stance = stance
        x, y_, z_, w = q[3:7]
        R = np.array(
            [
                [1 - 2 * (y_**2 + z_**2), 2 * (x * y_ - w * z_), 2 * (x * z_ + w * y_)],
                [2 * (x * y_ + w * z_), 1 - 2 * (x**2 + z_**2), 2 * (y_ * z_ - w * x)],
                [2 * (x * z_ - w * y_), 2 * (y_ * z_ + w * x), 1 - 2 * (x**2 + y_**2)],
            ]
        )
        pitch, roll = np.arcsin(-R[2, 0]), np.arctan2(R[2, 1], R[2, 2])
        _, rates_dot, Einv = euler_rates(pitch, roll, v[3:6])
        s = 1.0 if stance == 0 else -1.0
        st, sw = C.LEGS[stance], C.LEGS[1 - stance]
        A = np.zeros((12, 22))
        A[0, 3:6], A[1, 3:6] = s * Einv[2], Einv[1]
        A[np.arange(2, 7), ctrl.leg_v[st]] = 1.0
        A[np.arange(7, 12), ctrl.leg_v[sw]] = 1.0
        z = np.r_[s * roll, pitch, q[ctrl.leg_q[st]], q[ctrl.leg_q[sw]]]
        y, Jz, jd = (np.array(a) for a in f(z, A @ v))
        Adv = np.r_[s * rates_dot[2], rates_dot[1], np.zeros(10)]
        y2, dy2, J2, jdv2, yaw = ctrl.outputs(q, v)
        np.testing.assert_allclose(y2, y.ravel(), atol=1e-12)
        np.testing.assert_allclose(J2, Jz @ A, atol=1e-12)
        np.testing.assert_allclose(dy2, Jz @ A @ v, atol=1e-11)
        np.testing.assert_allclose(jdv2, Jz @ Adv + jd.ravel(), atol=1e-10)
        assert yaw == pytest.approx(np.arctan2(R[1, 0], R[0, 0]), abs=1e-14)
