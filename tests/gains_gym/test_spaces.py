import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration, InvalidGains, UnknownName
from gains_core.spaces import Gain, GainSpace, amber_space, cassie_space, make_space


def test_paper_spaces_have_the_papers_shape():
    amber = amber_space()
    assert amber.dim == 6
    assert amber.levels.tolist() == [4, 4, 5, 5, 4, 5]
    assert amber.size == 8000
    cassie = cassie_space()
    assert cassie.dim == 12 and set(cassie.levels.tolist()) == {8}
    assert cassie.size == 8**12
    assert cassie.low[2] == 4000 and cassie.high[3] == 20000


def test_index_value_unit_round_trip():
    space = amber_space()
    rng = np.random.default_rng(0)
    idx = space.sample_index(rng, 50)
    values = space.index_to_value(idx)
    np.testing.assert_array_equal(space.value_to_index(values), idx)
    unit = space.index_to_unit(idx)
    assert unit.min() >= 0 and unit.max() <= 1
    np.testing.assert_array_equal(space.unit_to_index(unit), idx)
    np.testing.assert_allclose(space.from_unit(space.to_unit(values)), values)
    np.testing.assert_array_equal(space.unravel(space.ravel(idx)), idx)


def test_grid_endpoints_are_the_bounds():
    space = amber_space()
    np.testing.assert_allclose(space.index_to_value(np.zeros(6, int)), space.low)
    np.testing.assert_allclose(space.index_to_value(space.levels - 1), space.high)
    np.testing.assert_allclose(space.grid("epsilon"), [0.08, 0.12, 0.16, 0.2])


@pytest.mark.parametrize(
    "bad, match",
    [
        ([1.0, 2.0], "shape"),
        ([np.nan, 100, 10, 10, 0.1, 1], "NaN"),
        ([2000, 100, 10, 10, 0.1, 1], "q_knee_pos=2000"),
        ("abc", "must be"),
    ],
)
def test_validate_rejects_bad_gains(bad, match):
    with pytest.raises(InvalidGains, match=match):
        amber_space().validate(bad)


def test_validate_accepts_papers_learned_gains_off_grid():
    space = amber_space()
    learned = [750, 100, 300, 100, 0.125, 2]
    np.testing.assert_allclose(space.validate(learned), learned)
    with pytest.raises(InvalidGains, match="not on the grid"):
        space.validate(learned, on_grid=True)
    snapped = space.snap(learned)
    space.validate(snapped, on_grid=True)


def test_dict_forms_and_unknown_names():
    space = amber_space()
    x = space.index_to_value(np.zeros(6, int))
    assert np.allclose(space.from_dict(space.as_dict(x)), x)
    with pytest.raises(UnknownName, match="Did you mean 'epsilon'"):
        space.from_dict({**space.as_dict(x), "epsilonn": 0.1})
    with pytest.raises(UnknownName):
        space.grid("nope")
    with pytest.raises(UnknownName, match="Valid choices: amber, cassie"):
        make_space("ambr")
    with pytest.raises(InvalidGains, match=r"must have shape \(6,\)"):
        space.as_dict(x[:3])


def test_config_round_trip():
    space = cassie_space()
    assert GainSpace.from_config(space.to_config()) == space


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(low=1.0, high=1.0, levels=3),
        dict(low=0.0, high=1.0, levels=1),
        dict(low=np.nan, high=1, levels=2),
    ],
)
def test_bad_gain_definitions(kwargs):
    with pytest.raises(InvalidConfiguration):
        Gain("g", **kwargs)


def test_indices_out_of_range_rejected():
    space = amber_space()
    with pytest.raises(InvalidGains, match="out of range"):
        space.index_to_value([4, 0, 0, 0, 0, 0])
    with pytest.raises(InvalidGains, match="integers"):
        space.index_to_value([0.5, 0, 0, 0, 0, 0])
