"""Both robots on the arenas of ``robots.arenas``: each runs, a curb changes the walk, rough
ground is reproducible from its seed, bad terrain options are refused."""

import gymnasium as gym
import numpy as np
import pytest

import gains_gym  # noqa: F401  (registers the environments)
from gains_core.errors import InvalidConfiguration, UnknownName
from gains_gym.envs.amber import PAPER_GAINS as AMBER_GAINS
from gains_gym.envs.cassie import PAPER_GAINS_IN_BOX as CASSIE_GAINS

ROBOTS = {
    "amber": ("gains_gym/AmberGains-v0", AMBER_GAINS, {}),
    "cassie": ("gains_gym/CassieGains-v0", CASSIE_GAINS, {"command": (0.4, 0.0)}),
}
GROUND = ("slips", "slip_distance", "scuffs", "speed_kept")


def _metrics(robot: str, terrain, *, duration: float, seed: int = 0) -> dict[str, float]:
    env_id, gains, options = ROBOTS[robot]
    env = gym.make(env_id, duration=duration, terrain=terrain, **options)
    env.reset(seed=seed)
    return env.step(gains)[-1]["metrics"]


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize(
    "terrain",
    ["slope", {"kind": "slope", "angle": -4.0, "start": 0.3}, "rough", "step", "curb"],
    ids=["slope", "downhill", "rough", "step", "curb"],
)
def test_every_arena_builds_and_runs_an_episode(robot, terrain):
    m = _metrics(robot, terrain, duration=0.6)
    assert m["walked_time"] > 0.5
    assert all(np.isfinite(m[k]) for k in GROUND)


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_curb_of_a_few_centimetres_changes_the_walk(robot):
    curb = {"kind": "step", "height": 0.04, "start": 0.35, "length": 0.3}
    flat = _metrics(robot, "flat", duration=2.5)
    kerb = _metrics(robot, curb, duration=2.5)
    track = "tracking_rms" if robot == "amber" else "tuned_rms"
    assert flat["fell"] == 0.0
    changed = (
        kerb["fell"] > 0
        or kerb[track] > 1.2 * flat[track]
        or kerb["slips"] + kerb["scuffs"] > flat["slips"] + flat["scuffs"]
    )
    assert changed, (flat, kerb)


def test_rough_ground_gives_the_same_walk_for_the_same_seed_and_another_for_another():
    a = _metrics("amber", {"kind": "rough", "amplitude": 0.02, "seed": 1}, duration=2.0)
    b = _metrics("amber", {"kind": "rough", "amplitude": 0.02, "seed": 1}, duration=2.0)
    c = _metrics("amber", {"kind": "rough", "amplitude": 0.02, "seed": 2}, duration=2.0)
    assert a == b
    assert a["tracking_rms"] != c["tracking_rms"]


@pytest.mark.parametrize("env_id", [v[0] for v in ROBOTS.values()])
def test_bad_terrain_options_are_refused_at_make(env_id):
    with pytest.raises(UnknownName, match="rough"):
        gym.make(env_id, terrain="gravel")
    with pytest.raises(InvalidConfiguration, match="amplitude"):
        gym.make(env_id, terrain={"kind": "rough", "amplitude": 1.0})


@pytest.mark.slow
@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("terrain", ["flat", "slope", "rough", "step", "curb"])
def test_every_arena_runs_a_ten_second_episode(robot, terrain):
    m = _metrics(robot, terrain, duration=10.0)
    assert m["walked_time"] > 0.5 and all(np.isfinite(m[k]) for k in GROUND)
