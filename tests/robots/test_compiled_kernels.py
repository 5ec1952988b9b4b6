"""The tick's compiled (numba) kernels: the same results as their Python source, and a
clear error for inputs of the wrong shape (a compiled kernel does not check bounds)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import robots.amber.controller as amber_controller
import robots.amber.dynamics as amber_dynamics
import robots.amber.hardware as amber_hardware
import robots.amber.outputs as amber_outputs
import robots.amber.simulate as amber_simulate_module
import robots.cassie.controller as cassie_controller
import robots.cassie.dynamics as cassie_dynamics
import robots.cassie.estimator as cassie_estimator
import robots.cassie.hardware as cassie_hardware
import robots.cassie.imu as cassie_imu
import robots.cassie.output_kernels as cassie_output_kernels
import robots.cassie.simulate as cassie_simulate
import robots.control.clf_qp as clf_qp
import robots.control.id_clf_qp as id_clf_qp
from gains_core.errors import InvalidConfiguration

KERNELS = [
    (amber_hardware, "_measure"),
    (amber_hardware, "_actuate"),
    (amber_simulate_module, "_gather_links"),
    (amber_dynamics, "_constrained_terms"),
    (amber_controller, "_tick_terms"),
    (amber_outputs, "_outputs"),
    (clf_qp, "_build"),
    (cassie_hardware, "_measure"),
    (cassie_hardware, "_actuate"),
    (cassie_imu, "_sample_tick"),
    (cassie_estimator, "_predict"),
    (cassie_estimator, "_correct"),
    (cassie_estimator, "_folded_predict"),
    (cassie_dynamics, "_to_pinocchio"),
    (cassie_dynamics, "_bias"),
    (cassie_controller, "_desired_outputs"),
    (cassie_controller, "_sole_terms"),
    (cassie_controller, "_bias"),
    (cassie_controller, "filtered_shortening"),
    (cassie_controller, "tick_qp"),
    (cassie_simulate, "_sense"),
    (cassie_output_kernels, "state_outputs_0"),
    (cassie_output_kernels, "state_outputs_1"),
    (id_clf_qp, "_build"),
    (id_clf_qp, "_recover"),
    (id_clf_qp, "_interior_minimizer"),
]


def _close(a, b) -> bool:
    if isinstance(a, np.ndarray):  # round-off relative to the array's scale (cancellation)
        finite = np.abs(b[np.isfinite(b)]) if b.dtype.kind == "f" else np.abs(b)
        scale = float(np.max(finite, initial=1.0))
        return a.shape == b.shape and np.allclose(
            a, b, rtol=1e-9, atol=1e-9 * scale, equal_nan=True
        )
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float):
        return bool(np.isclose(a, b, rtol=1e-9, atol=1e-9, equal_nan=True))
    return a == b


@pytest.fixture
def twinned(monkeypatch):
    """Every kernel runs compiled on its arguments and as Python on copies of them; the
    results and every array written in place are compared. Yields the call counts."""
    # compiled first: a kernel that calls another by its global name is typed at its
    # first call, and would then see the Python twin
    _run_kernels(duration=0.05)
    calls: dict[str, int] = {}
    mismatches: list[str] = []
    for module, name in KERNELS:
        kernel = getattr(module, name)
        key = f"{module.__name__}.{name}"

        def twin(*args, _kernel=kernel, _key=key):
            shadow = copy.deepcopy(args)
            out = _kernel(*args)
            ref = _kernel.py_func(*shadow)
            calls[_key] = calls.get(_key, 0) + 1
            same = _close(out, ref) and all(
                _close(a, s) for a, s in zip(args, shadow, strict=True) if isinstance(a, np.ndarray)
            )
            if not same:
                mismatches.append(_key)
            return out

        monkeypatch.setattr(module, name, twin)
    yield calls, mismatches


def _run_kernels(duration: float = 0.5) -> None:
    """A workload that calls every kernel of KERNELS: walks of both robots (Cassie's of
    ``duration`` s, under ``lab``: encoders, estimator, a stance switch), and the kernels
    that the ticks call only inside other compiled kernels, on their own."""
    from robots.amber.controller import AmberController
    from robots.amber.gait import load_gait
    from robots.amber.simulate import SimulationConfig
    from robots.amber.simulate import simulate as amber_simulate
    from robots.cassie.controller import PAPER_GAINS, ControllerConfig
    from robots.cassie.simulate import simulate as cassie_simulate

    gains = np.array([750.0, 100.0, 300.0, 100.0, 0.125, 2.0])
    amber_simulate(gains, SimulationConfig(min(0.3, duration)))
    cassie_simulate(PAPER_GAINS, duration=0.05, config=ControllerConfig(qp_interior_shortcut=True))
    tr = cassie_simulate(PAPER_GAINS, duration=duration)
    # the estimator's own kernels outside the loop's compiled tick: update, then the fold
    est = cassie_estimator.FloatingBaseEstimator()
    q, v = tr.extra["controller_q"], tr.extra["controller_v"]
    est.reset(q[0], v[0])
    gyro, accel = tr.extra["imu_gyro"], tr.extra["imu_accel"]
    for k in range(1, 4):
        est.update(gyro[k], accel[k], q[k, 7:], v[k, 6:], 0)
    est.predict(gyro[4], accel[4], q[4, 7:], v[4, 6:], 0)
    est.predict(gyro[5], accel[5], q[5, 7:], v[5, 6:], 0, np.zeros((2, 6)))
    cassie_dynamics.CassieDynamics().compute(q[5], v[5])  # the tick's bias is in tick_qp
    # AMBER's kernels that its tick calls inside _tick_terms, on their own
    gait = load_gait()
    ctrl = AmberController(gait, gains)
    q, v = gait.initial_state(stance=1, index=5)
    out = ctrl.outputs.evaluate(q, v, 1)
    ctrl.qp.solve(np.r_[out.y, out.dy], out.lf2y, out.lglfy)


def test_compiled_kernels_compute_what_their_python_source_does(twinned):
    calls, mismatches = twinned
    _run_kernels()
    assert not mismatches, sorted(set(mismatches))
    for module, name in KERNELS:
        assert calls.get(f"{module.__name__}.{name}", 0) > 0, name


def test_wrong_shapes_are_refused_before_a_kernel_reads_them():
    from robots.amber.model import load_plant
    from robots.cassie.dynamics import CassieDynamics
    from robots.cassie.estimator import FloatingBaseEstimator

    rng = np.random.default_rng(0)
    sensors = amber_hardware.Sensors(amber_hardware.LAB, 5e-4, rng)
    with pytest.raises(InvalidConfiguration, match=r"\(7,\)"):
        sensors.measure(np.zeros(6), np.zeros(7))
    m, d = load_plant()
    with pytest.raises(InvalidConfiguration, match=r"\(4,\)"):
        amber_hardware.Actuators(m, amber_hardware.IDEAL, 22.0).apply(d, np.zeros(3))
    qp = clf_qp.ClfQpPlus(clf_qp.ResClf.from_gains(np.ones(8), 0.1), 1.0, -np.ones(4), np.ones(4))
    with pytest.raises(InvalidConfiguration, match="eta"):
        qp.build(np.zeros(7), np.zeros(4), np.zeros((4, 4)))

    dyn = CassieDynamics()
    order = [name.split("_", 1)[1] for name in list(dyn.model.names)[2:]]
    encoders = cassie_hardware.Encoders(cassie_hardware.LAB, 5e-4, order)
    with pytest.raises(InvalidConfiguration, match="shape"):
        encoders.measure(np.zeros(15), np.zeros(16))
    est = FloatingBaseEstimator(dynamics=dyn)
    q = np.zeros(23)
    q[6] = 1.0
    est.reset(q, np.zeros(22))
    with pytest.raises(InvalidConfiguration, match="gyro"):
        est.update(np.zeros(2), np.zeros(3), np.zeros(16), np.zeros(16), 0)
    with pytest.raises(InvalidConfiguration, match="stance"):
        est.update(np.zeros(3), np.zeros(3), np.zeros(16), np.zeros(16), 2)
