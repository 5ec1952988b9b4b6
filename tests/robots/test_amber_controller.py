"""AMBER outputs and Lie derivatives (checked by finite differences) and the controller."""

import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration, InvalidGains
from robots.amber.controller import AmberController
from robots.amber.dynamics import AmberDynamics
from robots.amber.gait import load_gait
from robots.amber.outputs import AmberOutputs, BezierPolynomial
from robots.control.bezier import bezier

LEARNED = np.array([750.0, 100.0, 300.0, 100.0, 0.125, 2.0])


def test_fast_bezier_matches_the_shared_one():
    alpha = np.random.default_rng(0).normal(size=(4, 6))
    curve = BezierPolynomial(alpha)
    for s in (0.0, 0.17, 0.5, 1.0):
        for fast, ref in zip(curve(s), bezier(alpha, s, order=2), strict=True):
            np.testing.assert_allclose(fast, ref, atol=1e-12)


@pytest.mark.parametrize("stance,index", [(0, 5), (1, 20)])
def test_lie_derivatives_match_finite_differences(stance, index):
    """ydd = L_f^2 y + L_g L_f y u along the stance-constrained motion."""
    gait = load_gait()
    dyn = AmberDynamics()
    out = AmberOutputs(gait, dyn)
    q, v = gait.initial_state(stance=stance, index=index)
    rng = np.random.default_rng(stance)
    v = v + rng.normal(scale=0.1, size=7) * [0, 0, 1, 1, 1, 1, 1]
    # Keep the stance foot still: project v onto J v = 0 through the base velocity.
    J = dyn.compute(q, v, stance).J
    v[:2] -= np.linalg.solve(J[:, :2], J @ v)
    u = rng.normal(scale=5.0, size=4)
    s0 = out.evaluate(q, v, stance)
    tau = np.zeros(7)
    tau[[3, 4, 5, 6]] = 0.0
    from robots.amber.coordinates import actuated_indices

    tau[actuated_indices(stance)] = u
    qdd = dyn.compute(q, v, stance).qdd(tau)
    h = 1e-5
    dys = []
    ys = []
    for sgn in (-1.0, 1.0):
        qs = q + sgn * h * v + 0.5 * h**2 * qdd
        vs = v + sgn * h * qdd
        st = out.evaluate(qs, vs, stance)
        dys.append(st.dy.copy())
        ys.append(st.y.copy())
    np.testing.assert_allclose((ys[1] - ys[0]) / (2 * h), s0.dy, atol=1e-6)
    ydd = (dys[1] - dys[0]) / (2 * h)
    np.testing.assert_allclose(ydd, s0.lf2y + s0.lglfy @ u, rtol=1e-4, atol=1e-4)


def test_controller_validates_gains_and_maps_torques_to_actuators():
    gait = load_gait()
    with pytest.raises(InvalidGains):
        AmberController(gait, [1.0, 2.0])
    with pytest.raises(InvalidGains):
        AmberController(gait, [750, 100, 300, 100, np.nan, 2.0])
    ctrl = AmberController(gait, LEARNED)
    q, v = gait.initial_state()
    for stance in (0, 1):
        step = ctrl.step(q, v, stance)
        assert step.found
        assert np.all(np.abs(step.u) <= 22.0)
        assert 0.0 < step.solve_time <= step.qp_time  # the solver call is inside the QP's time
        # On the orbit the outputs are (almost) zero and V small.
        assert np.abs(step.outputs.y).max() < 1e-6 or stance == 1
    step = ctrl.step(q, v, 0)
    assert step.V < 1e-6
    # Near the orbit the torque is close to the gait's feed-forward torque.
    np.testing.assert_allclose(step.u[[1, 0, 2, 3]], gait.samples["u"][0], atol=1.0)


@pytest.mark.parametrize("stance", [0, 1])
def test_the_compiled_tick_equals_dynamics_outputs_and_qp_called_apart(stance):
    """AmberController.step's one compiled call gives what AmberOutputs.evaluate and
    ClfQpPlus.solve give when called one after the other (the same kernels)."""
    gait = load_gait()
    gains = np.array([750.0, 100.0, 300.0, 100.0, 0.125, 2.0])
    ctrl = AmberController(gait, gains)
    apart = AmberController(gait, gains)
    rng = np.random.default_rng(stance)
    for index in (3, 15, 28):
        q, v = gait.initial_state(stance=stance, index=index)
        v = v + rng.normal(scale=0.2, size=7)
        step = ctrl.step(q, v, stance)
        out = apart.outputs.evaluate(q, v, stance)
        sol = apart.qp.solve(np.r_[out.y, out.dy], out.lf2y, out.lglfy)
        np.testing.assert_array_equal(step.outputs.y, out.y)
        np.testing.assert_array_equal(step.outputs.lglfy, out.lglfy)
        assert (step.outputs.tau, step.V, step.Vdot) == (out.tau, sol.V, sol.Vdot)
        np.testing.assert_array_equal(step.u, sol.u.take(ctrl._perm[stance]))


def test_the_tick_refuses_a_state_of_the_wrong_shape_or_stance():
    ctrl = AmberController(load_gait(), np.array([750.0, 100.0, 300.0, 100.0, 0.125, 2.0]))
    with pytest.raises(InvalidConfiguration, match=r"\(7,\)"):
        ctrl.step(np.zeros(6), np.zeros(7), 0)
    with pytest.raises(InvalidConfiguration, match="stance"):
        ctrl.step(np.zeros(7), np.zeros(7), 2)
