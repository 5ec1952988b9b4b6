"""The MuJoCo steps an episode took, recorded on request, to time the bare physics step.

A tick's cost is measured against the bare ``mj_step`` of *the episode's own plant* in *the
states it passed through*: the same model (a compliant AMBER's 11 degrees of freedom and
its load-dependent gear friction; Cassie's joint friction and mass errors), not the rigid
model file. The simulators call :func:`record` before each ``mj_step``; it does nothing
unless a :func:`recording` block is open (one global test per tick).

Usage (what ``benchmarks/tick_cost.py`` does)::

    with recording() as steps:
        simulate(...)
    bare_us = bare_step_us(steps)
"""

from __future__ import annotations

import copy
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["RecordedStep", "recording", "record", "bare_step_us"]


@dataclass(frozen=True)
class RecordedStep:
    """The input of one ``mj_step``: the model it stepped (shared by an episode's steps),
    and copies of ``qpos``, ``qvel``, ``ctrl``, ``xfrc_applied`` (pushes) and the model's
    ``dof_frictionloss`` (which AMBER's gear friction changes every tick)."""

    model: mujoco.MjModel
    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    xfrc_applied: np.ndarray
    frictionloss: np.ndarray


_steps: list[RecordedStep] | None = None


@contextmanager
def recording() -> Iterator[list[RecordedStep]]:
    """Within the block, append a :class:`RecordedStep` for every step :func:`record` sees."""
    global _steps
    outer, _steps = _steps, []
    try:
        yield _steps
    finally:
        _steps = outer


def record(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Keep the state ``data`` is about to be stepped from (only inside :func:`recording`)."""
    if _steps is None:
        return
    _steps.append(
        RecordedStep(
            model,
            data.qpos.copy(),
            data.qvel.copy(),
            data.ctrl.copy(),
            data.xfrc_applied.copy(),
            model.dof_frictionloss.copy(),
        )
    )


def bare_step_us(steps: list[RecordedStep]) -> float:
    """Median time [us] of ``mj_step`` alone from each recorded state, on a copy of the
    recorded model (its friction set as it was at that step); NaN for no steps."""
    copies: dict[int, tuple[mujoco.MjModel, mujoco.MjData]] = {}
    times = []
    for s in steps:
        key = id(s.model)
        if key not in copies:
            m = copy.deepcopy(s.model)
            copies[key] = (m, mujoco.MjData(m))
        m, d = copies[key]
        d.qpos[:] = s.qpos
        d.qvel[:] = s.qvel
        d.ctrl[:] = s.ctrl
        d.xfrc_applied[:] = s.xfrc_applied
        m.dof_frictionloss[:] = s.frictionloss
        t0 = time.perf_counter()
        mujoco.mj_step(m, d)
        times.append(time.perf_counter() - t0)
    return 1e6 * float(np.median(times)) if times else float("nan")
