import numpy as np
import pytest

from gains_core.errors import InvalidFeedback
from gains_core.feedback import (
    Feedback,
    MetricReport,
    OrdinalLabel,
    Preference,
    feedback_from_dict,
    feedback_to_dict,
)


def test_round_trip_through_dict():
    fb = Feedback(
        (1.0, 2.0),
        preference=Preference((1.0, 2.0), (3.0, 4.0), -1),
        ordinal=OrdinalLabel((1.0, 2.0), 3),
        metrics=MetricReport((1.0, 2.0), {"speed": 0.3}, score=1.5),
    )
    assert feedback_from_dict(feedback_to_dict(fb)) == fb
    assert fb.preference.winner == (3.0, 4.0) and fb.preference.loser == (1.0, 2.0)
    assert fb.ordinal.name == "very good"


@pytest.mark.parametrize(
    "make",
    [
        lambda: Preference((1.0,), (2.0,), 2),
        lambda: Preference((1.0,), (2.0,), True),
        lambda: Preference((1.0,), (2.0, 3.0), 1),
        lambda: OrdinalLabel((1.0,), 0),
        lambda: OrdinalLabel((1.0,), 4, n_levels=3),
        lambda: OrdinalLabel((np.nan,), 1),
        lambda: MetricReport((1.0,), {}, score=float("nan")),
        lambda: Feedback((1.0,), ordinal=OrdinalLabel((2.0,), 1)),
        # the preference compares the current action (first) with another one
        lambda: Feedback((1.0,), preference=Preference((2.0,), (1.0,), 1)),
        lambda: feedback_from_dict({"ordinal": {"level": 1}}),
    ],
)
def test_invalid_feedback_is_rejected(make):
    with pytest.raises(InvalidFeedback):
        make()


def test_tie():
    p = Preference((1.0,), (2.0,), 0)
    assert p.is_tie and p.winner is None
