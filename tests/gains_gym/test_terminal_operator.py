"""The terminal operator with scripted input."""

import io

import numpy as np
import pytest

from gains_core.errors import OperatorClosed
from gains_core.feedback import PREFER_FIRST, PREFER_SECOND
from gains_core.spaces import Gain, GainSpace
from gains_gym.operators import make_operator


class _Experiment:
    class tuner:  # noqa: N801
        space = GainSpace((Gain("kp", 10.0, 50.0, 5, "1/s^2"), Gain("kd", 1.0, 9.0, 5, "1/s")))


def _operator(text):
    out = io.StringIO()
    op = make_operator("terminal", None, seed=0, stdin=io.StringIO(text), stdout=out)
    op.bind(_Experiment())
    return op, out


A, B = np.array([30.0, 5.0]), np.array([20.0, 5.0])


def test_valid_answers_and_display():
    op, out = _operator("m\n3\nsmooth\n")
    r = op.respond(A, B, {"rms": 0.25}, iteration=2)
    assert r.feedback.preference.outcome == PREFER_FIRST and r.feedback.ordinal.level == 3
    assert r.notes == "smooth" and not r.unsafe
    text = out.getvalue()
    assert "kp  30 1/s^2  (changed +10 1/s^2)" in text and "kd  5 1/s  (unchanged)" in text
    assert "rms: 0.25" in text


def test_first_episode_asks_only_the_level():
    op, _ = _operator("2\n\n")
    r = op.respond(A, None, iteration=0)
    assert r.feedback.preference is None and r.feedback.ordinal.level == 2 and r.notes == ""


def test_invalid_then_valid():
    op, out = _operator("maybe\nl\n7\nx\n1\n\n")
    r = op.respond(A, B, iteration=1)
    assert r.feedback.preference.outcome == PREFER_SECOND and r.feedback.ordinal.level == 1
    assert out.getvalue().count("Please answer") == 3


def test_unsafe():
    op, _ = _operator("u\nknee shakes\n")
    r = op.respond(A, B, iteration=1)
    assert r.unsafe and r.notes == "knee shakes"
    assert r.feedback.ordinal.level == 1 and r.feedback.preference.outcome == PREFER_SECOND


def test_eof_raises():
    op, _ = _operator("m\n")
    with pytest.raises(OperatorClosed):
        op.respond(A, B, iteration=1)


def test_the_question_names_what_the_episode_is_compared_with():
    op, out = _operator("m\n3\n\n")
    op.respond(A, B, iteration=1)
    assert "Compared with the last episode:" in out.getvalue()

    class _IncumbentExperiment:
        class tuner(_Experiment.tuner):  # noqa: N801
            compare_with = "best"

    op, out = _operator("m\n3\n\n")
    op.bind(_IncumbentExperiment())
    op.respond(A, B, iteration=1)
    assert "Compared with the best episode so far" in out.getvalue()


def test_a_three_way_question_names_the_episodes_and_takes_a_pick():
    from gains_gym.operators.base import Shown

    C = np.array([40.0, 7.0])
    shown = [Shown(B, {"distance": 0.5}, 6), Shown(C, None, 4)]
    op, out = _operator("4\nm\n2\n3\n\n")  # two bad answers first
    fb = op.respond(A, None, {"distance": 0.2}, iteration=7, shown=shown).feedback
    text = out.getvalue()
    assert "[1] this one (episode 7), [2] episode 6, [3] episode 4" in text
    assert text.count("Please answer 1..3, n or u") == 2 and "distance 0.5" in text
    assert fb.preference is None and fb.choice.options == (tuple(A), tuple(B), tuple(C))
    assert fb.choice.chosen == 1 and fb.ordinal.level == 3
    op, _ = _operator("n\n2\n\n")
    assert op.respond(A, iteration=7, shown=shown).feedback.choice.chosen is None
    op, _ = _operator("u\n\n")  # unsafe: the lowest level, the first episode shown picked
    response = op.respond(A, iteration=7, shown=shown)
    assert response.unsafe and response.feedback.choice.chosen == 1
    assert response.feedback.ordinal.level == 1
