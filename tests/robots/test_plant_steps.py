"""The steps an episode took are recorded on its own plant (the model the hardware preset
built, with its per-tick friction), only inside a recording block, and recording them
changes nothing of the walk."""

import numpy as np

from gains_gym.envs.amber import PAPER_GAINS as AMBER_GAINS
from robots import plant_steps
from robots.amber.hardware import IDEAL as AMBER_IDEAL
from robots.amber.simulate import SimulationConfig
from robots.amber.simulate import simulate as amber_simulate
from robots.cassie.controller import PAPER_GAINS as CASSIE_GAINS
from robots.cassie.simulate import simulate as cassie_simulate


def test_amber_steps_are_the_compliant_plants_and_replay_on_it():
    config = SimulationConfig(duration=0.1)
    plain = amber_simulate(AMBER_GAINS, config)
    with plant_steps.recording() as steps:
        recorded = amber_simulate(AMBER_GAINS, config)
    assert np.array_equal(plain.q, recorded.q) and np.array_equal(plain.u, recorded.u)
    assert len(steps) == len(recorded.t)
    model = steps[0].model
    assert model.nq == 11 and steps[0].qpos.shape == (11,)  # links and motors, not the 7
    frictions = np.array([s.frictionloss for s in steps])
    assert np.ptp(frictions, axis=0).max() > 0  # the gear friction follows the load
    assert np.isfinite(plant_steps.bare_step_us(steps))
    with plant_steps.recording() as rigid:
        amber_simulate(AMBER_GAINS, SimulationConfig(duration=0.05, hardware=AMBER_IDEAL))
    assert rigid[0].model.nq == 7
    amber_simulate(AMBER_GAINS, SimulationConfig(duration=0.05))  # outside: not recorded
    assert len(steps) == len(recorded.t)


def test_cassie_steps_carry_the_lab_plants_joint_friction():
    with plant_steps.recording() as steps:
        tr = cassie_simulate(CASSIE_GAINS, duration=0.05)
    assert len(steps) == len(tr.t)
    assert steps[0].model.dof_frictionloss.max() > 0 and steps[0].frictionloss.max() > 0
    assert np.array_equal(steps[1].qpos, tr.q[0])  # the trajectory keeps the state after a step
