import numpy as np
import pytest

from gains_core.errors import InvalidGains
from gains_core.spaces import Gain, GainSpace
from gains_gym.banned_actions import BannedActions

SPACE = GainSpace((Gain("a", 0.0, 1.0, 3), Gain("b", 0.0, 10.0, 3)))


def test_a_banned_action_is_replaced_by_its_nearest_unbanned_grid_neighbour():
    banned = BannedActions(SPACE)
    assert banned.substitute(np.array([0.5, 5.0])) is None  # not banned
    banned.add(np.array([0.5, 5.0]))
    assert np.array([0.5, 5.0]) in banned
    # four neighbours at the same unit distance: the smallest grid index wins
    assert banned.substitute(np.array([0.5, 5.0])).tolist() == [0.0, 5.0]
    banned.add(np.array([0.0, 5.0]))
    assert banned.substitute(np.array([0.5, 5.0])).tolist() == [0.5, 0.0]


def test_when_everything_is_banned_the_error_says_so():
    banned = BannedActions(SPACE)
    for a in SPACE.gains[0].grid:
        for b in SPACE.gains[1].grid:
            banned.add(np.array([a, b]))
    with pytest.raises(InvalidGains, match="Every action"):
        banned.substitute(np.array([1.0, 10.0]))
