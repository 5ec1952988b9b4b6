"""CasADi SX functions translated to numba: the same numbers as CasADi, a clear error for
what cannot be translated, and Cassie's generated output kernels current and exact."""

from __future__ import annotations

import math

import casadi as ca
import numba
import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration
from robots.control.casadi_numba import SUPPORTED_OPERATIONS, numba_source


def _compile(fn: ca.Function, name: str = "kernel"):
    namespace = {"math": math}
    exec(numba_source(fn, name), namespace)  # noqa: S102 - the translator's own output
    return numba.njit(namespace[name])


def test_every_supported_operation_gives_casadis_numbers():
    x = ca.SX.sym("x", 3)
    y = ca.SX.sym("y", 2, 2)  # a matrix input: read by its nonzeros, column-major
    a, b, c = x[0], x[1], x[2]
    exprs = [
        a + b, a - b, a * b, a / b, a**b, a**3, ca.atan2(a, b), ca.fmin(a, b), ca.fmax(a, b),
        ca.hypot(a, b), ca.copysign(a, -b), -a, a**2, 2 * a, 1 / a, ca.sqrt(a), ca.fabs(-a),
        ca.exp(a), ca.log(a), ca.sin(a), ca.cos(a), ca.tan(a), ca.asin(c), ca.acos(c),
        ca.atan(a), ca.sinh(a), ca.cosh(a), ca.tanh(a), y[0, 1] * y[1, 0] + 7.25, a,
    ]  # fmt: skip
    out = ca.vertcat(*exprs)
    fn = ca.Function("f", [x, y], [ca.densify(out), ca.densify(y.T @ x[:2])])
    used = {fn.instruction_id(k) for k in range(fn.n_instructions())}
    assert used <= SUPPORTED_OPERATIONS
    kernel = _compile(fn)
    rng = np.random.default_rng(0)
    for _ in range(5):
        xv = np.array([rng.uniform(0.5, 2.0), rng.uniform(0.5, 2.0), rng.uniform(-0.9, 0.9)])
        yv = rng.normal(size=(2, 2))
        r0, r1 = np.zeros(len(exprs)), np.zeros(2)
        kernel(xv, yv.ravel(order="F"), r0, r1)
        ref0, ref1 = (np.array(r).ravel() for r in fn(xv, yv))
        np.testing.assert_allclose(r0, ref0, rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(r1, ref1, rtol=1e-15, atol=1e-15)


def test_what_cannot_be_translated_is_refused_with_the_supported_list():
    x = ca.SX.sym("x")
    with pytest.raises(InvalidConfiguration, match=r"cannot translate CasADi.s OP_LT .*supported"):
        numba_source(ca.Function("f", [x], [ca.if_else(x > 0, x, 0)]), "f")
    m = ca.MX.sym("m")
    with pytest.raises(InvalidConfiguration, match="SX"):
        numba_source(ca.Function("g", [m], [2 * m]), "g")
    with pytest.raises(InvalidConfiguration, match="identifier"):
        numba_source(ca.Function("h", [x], [2 * x]), "not a name")


def test_non_finite_constants_read_back():
    x = ca.SX.sym("x")
    fn = ca.Function("f", [x], [ca.vertcat(x + np.inf, x * 0 + np.nan)])
    r = np.zeros(2)
    _compile(fn)(np.array([1.0]), r)
    assert r[0] == np.inf and np.isnan(r[1])


@pytest.fixture(scope="module")
def cassie_outputs():
    from robots.cassie.controller import PAPER_GAINS, CassieController
    from robots.cassie.gait_library import GaitLibrary

    return CassieController(PAPER_GAINS, GaitLibrary.load())


def test_cassies_generated_output_kernels_are_current_and_exact(cassie_outputs):
    from robots.cassie import output_kernels
    from robots.cassie.outputs import KERNEL_MODULE, kernel_module_source

    ctrl = cassie_outputs
    legs = (
        tuple(ctrl.leg_q[leg] for leg in ("left", "right")),
        tuple(ctrl.leg_v[leg] for leg in ("left", "right")),
    )
    if f"(CasADi {ca.__version__})" in KERNEL_MODULE.read_text():
        # regenerate with `python -m robots.cassie.outputs` after changing the outputs
        assert kernel_module_source(*legs) == KERNEL_MODULE.read_text()
    rng = np.random.default_rng(1)
    q0 = ctrl.lib.gait(0.0, 0.0).q0
    from robots.cassie.dynamics import mujoco_to_pinocchio
    from robots.cassie.simulate import rigid_to_mujoco

    q_ref, v_ref = mujoco_to_pinocchio(*rigid_to_mujoco(ctrl.dyn, q0, np.zeros_like(q0)))
    for stance, kernel in enumerate(
        (output_kernels.state_outputs_0, output_kernels.state_outputs_1)
    ):
        fn = ctrl._out[stance][0]
        for _ in range(20):
            q = q_ref + rng.normal(scale=0.1, size=23)
            q[3:7] /= np.linalg.norm(q[3:7])
            v = rng.normal(size=22)
            out = np.zeros(fn.size1_out(0))
            kernel(q, v, out)
            np.testing.assert_allclose(out, np.array(fn(q, v)).ravel(), rtol=1e-13, atol=1e-13)


def test_the_controller_uses_the_kernels_only_for_the_joints_they_were_made_for():
    from robots.cassie.outputs import _default_leg_indices, state_output_kernels

    leg_q, leg_v = _default_leg_indices()
    assert state_output_kernels(leg_q, leg_v) is not None
    swapped = (leg_q[1], leg_q[0])
    assert state_output_kernels(swapped, leg_v) is None


def test_the_compiled_outputs_refuse_a_state_of_the_wrong_shape(cassie_outputs):
    with pytest.raises(InvalidConfiguration, match=r"\(23,\)"):
        cassie_outputs.outputs(np.zeros(22), np.zeros(22))
