"""The ground family: each arena builds, compiles and holds a body where it says its
surface is; rough ground is reproducible from its seed; bad options are refused."""

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

from gains_core.errors import InvalidConfiguration, UnknownName
from robots.arenas import ARENAS, Rough, Slope, Step, as_arena, compile_model, ground_geoms

RADIUS = 0.01


def _ball_on(arena, x: float) -> float:
    """Height [m] at which a ball dropped at ``x`` comes to rest on ``arena``."""
    root = mjcf.RootElement(model="ball")
    root.option.timestep = 0.0005  # the robots' step
    arena.add_to(root, friction=(1.0, 0.005, 0.0001), material=None)
    body = root.worldbody.add(
        "body", name="ball", pos=[x, 0.0, arena.ground_height(x) + RADIUS + 0.02]
    )
    body.add("joint", name="z", type="slide", axis=[0, 0, 1])
    body.add("geom", name="ball", type="sphere", size=[RADIUS], mass=1.0)
    model = compile_model(root, arena)
    data = mujoco.MjData(model)
    for _ in range(3000):
        mujoco.mj_step(model, data)
    return float(data.xpos[model.body("ball").id, 2]) - RADIUS


@pytest.mark.parametrize(
    "arena",
    [as_arena(name) for name in (*ARENAS, "curb")]
    + [Slope(angle=-8.0), Rough(amplitude=0.03, seed=5)],
    ids=lambda a: f"{a.kind}",
)
@pytest.mark.parametrize("x", [0.0, 1.2, 3.0])
def test_a_body_rests_on_the_surface_the_arena_reports(arena, x):
    assert _ball_on(arena, x) == pytest.approx(arena.ground_height(x), abs=4e-3)


def test_ground_geoms_are_found_by_their_prefix():
    root = mjcf.RootElement(model="m")
    Slope().add_to(root, friction=(1, 0, 0), material=None)
    root.worldbody.add("geom", name="other", type="sphere", size=[0.1], pos=[0, 0, 1])
    model = compile_model(root, Slope())
    assert {model.geom(i).name for i in ground_geoms(model)} == {
        "floor", "floor_ramp", "floor_top"
    }  # fmt: skip


def test_rough_ground_is_reproducible_from_its_seed_and_flat_at_the_start():
    a, b, c = Rough(seed=1), Rough(seed=1), Rough(seed=2)
    assert np.array_equal(a.heights, b.heights)
    assert not np.allclose(a.heights, c.heights)
    assert np.sqrt(np.mean(a.heights**2)) == pytest.approx(0.01, rel=0.2)
    assert a.ground_height(0.0) == 0.0 and a.ground_height(0.3, 0.1) == 0.0
    models = []
    for arena in (a, b):
        root = mjcf.RootElement(model="m")
        arena.add_to(root, friction=(1, 0, 0), material=None)
        models.append(compile_model(root, arena))
    assert np.array_equal(models[0].hfield_data, models[1].hfield_data)
    assert models[0].hfield_data.min() == 0.0 and models[0].hfield_data.max() == 1.0


def test_bad_terrain_options_are_refused_with_the_valid_names():
    with pytest.raises(UnknownName, match="slope"):
        as_arena("hills")
    with pytest.raises(InvalidConfiguration, match="angel"):
        as_arena({"kind": "slope", "angel": 3})
    with pytest.raises(InvalidConfiguration, match="height"):
        Step(height=-0.1)
    with pytest.raises(InvalidConfiguration):
        Rough(amplitude=float("nan"))
    with pytest.raises(InvalidConfiguration, match="level"):
        Slope(start=0.0)  # the robots would start on the ramp


def test_no_module_builds_mjcf_by_string_or_elementtree():
    from pathlib import Path

    import robots

    root = Path(robots.__file__).parent
    for path in root.rglob("*.py"):
        text = path.read_text()
        for marker in ("xml.etree", "ElementTree", "<mujoco", "<body", "<geom", "<worldbody"):
            assert marker not in text, f"{path} builds MJCF by hand ({marker!r})"


@pytest.mark.parametrize(
    "arena",
    [as_arena(name) for name in (*ARENAS, "curb")] + [Slope(angle=-8.0), Rough(amplitude=0.03)],
    ids=lambda a: a.kind,
)
def test_no_ground_is_higher_than_the_arena_says(arena):
    """The fall checks look the ground up only below ``highest_height`` + the fall height."""
    xs = np.linspace(-3.0, 15.0, 181)
    assert max(arena.ground_height(x, 0.1) for x in xs) <= arena.highest_height() + 1e-12
