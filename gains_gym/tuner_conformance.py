"""The conformance suite every registered tuner must pass.

Each check takes a tuner name (or a factory ``f(space, seed=...) -> Tuner``) and raises
:class:`ConformanceError` (an ``AssertionError``) with a message when the tuner breaks the
ask/tell contract of :mod:`tuners.base`. A package that registers a tuner can run the suite
from its own tests::

    import pytest
    from gains_gym.tuner_conformance import CHECKS

    @pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.__name__)
    def test_my_tuner(check):
        check("my-tuner")

The checks use a small gain space and the paper's check utility (negative distance to a
hidden grid action, :class:`~gains_gym.utilities.DistanceUtility`) answered by a noise-free
:class:`~gains_gym.operators.synthetic.SyntheticOperator`; the feedback carries a
preference, an ordinal label and a numeric score, so that every kind of tuner learns.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import numpy as np

from gains_core.errors import InvalidConfiguration, InvalidFeedback, InvalidGains
from gains_core.feedback import Choice, Feedback, MetricReport, OrdinalLabel, Preference
from gains_core.questions import QuestionRule
from gains_core.spaces import GainSpace
from gains_gym.experiment import run_experiment
from gains_gym.operators.base import Shown
from gains_gym.operators.synthetic import SyntheticOperator
from gains_gym.problems import CheckProblem
from tuners.base import TUNERS, Tuner, make_tuner

__all__ = [
    "ConformanceError",
    "small_space",
    "feedback_stream",
    "check_ask_on_grid",
    "check_best_on_grid",
    "check_rejects_bad_feedback",
    "check_takes_k_way_choices",
    "check_same_seed_same_asks",
    "check_state_round_trip",
    "check_finds_known_optimum",
    "check_rejects_unknown_options",
    "CHECKS",
    "run_checks",
]

TunerFactory = Callable[..., Tuner]


class ConformanceError(AssertionError):
    """A tuner broke the ask/tell contract."""


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConformanceError(message)


def _factory(tuner: str | TunerFactory) -> TunerFactory:
    if isinstance(tuner, str):
        return lambda space, seed=None: make_tuner(tuner, space, seed=seed)
    return tuner


def _name(tuner: str | TunerFactory) -> str:
    return tuner if isinstance(tuner, str) else getattr(tuner, "__name__", repr(tuner))


def small_space() -> GainSpace:
    """Three gains with 5, 4 and 6 grid levels (120 actions) and different units."""
    return GainSpace.box([0.0, 10.0, -1.0], [1.0, 200.0, 1.0], [5, 4, 6], name="conformance")


def feedback_stream(space: GainSpace, seed: int, n: int) -> list[Feedback]:
    """``n`` feedback records about random grid actions (preference vs the previous one,
    ordinal label and score), from a noise-free operator; the same for the same seed."""
    problem = CheckProblem(space, seed=seed, metric_noise=0.0)
    operator = SyntheticOperator(problem.utility, seed=seed)
    rng = np.random.default_rng([seed, 7])
    out: list[Feedback] = []
    previous = None
    for i in range(n):
        gains = space.index_to_value(space.sample_index(rng))
        resp = operator.respond(gains, previous, iteration=i)
        score = problem.evaluate(gains).score
        fb = resp.feedback
        out.append(
            Feedback(
                fb.gains,
                preference=fb.preference,
                ordinal=fb.ordinal,
                metrics=MetricReport(fb.gains, {"distance": -score}, score),
            )
        )
        previous = gains
    return out


def _on_grid(space: GainSpace, x: Any, what: str) -> None:
    _require(
        isinstance(x, np.ndarray) and x.shape == (space.dim,),
        f"{what} must be a numpy array of shape ({space.dim},), got {type(x).__name__} "
        f"{getattr(x, 'shape', None)}.",
    )
    try:
        space.validate(x, on_grid=True)
    except InvalidGains as exc:
        raise ConformanceError(f"{what} is not on the grid: {exc}") from exc


def check_ask_on_grid(tuner: str | TunerFactory, seed: int = 0) -> None:
    """``ask()`` returns grid actions of shape ``(v,)``, before and after feedback."""
    space = small_space()
    t = _factory(tuner)(space, seed=seed)
    _on_grid(space, t.ask(), f"{_name(tuner)}: first ask()")
    for fb in feedback_stream(space, seed, 8):
        t.tell(fb)
        _on_grid(space, t.ask(), f"{_name(tuner)}: ask() after {t.n_told} tells")


def check_best_on_grid(tuner: str | TunerFactory, seed: int = 0) -> None:
    """``best()`` is a grid action before any feedback and after each tell."""
    space = small_space()
    t = _factory(tuner)(space, seed=seed)
    _on_grid(space, t.best(), f"{_name(tuner)}: best() before feedback")
    for fb in feedback_stream(space, seed, 6):
        t.tell(fb)
        _on_grid(space, t.best(), f"{_name(tuner)}: best() after {t.n_told} tells")


def _expect_rejected(t: Tuner, bad: Any, what: str) -> None:
    try:
        t.tell(bad)
    except InvalidFeedback:
        return
    except Exception as exc:  # noqa: BLE001 - the wrong exception type is the failure
        raise ConformanceError(
            f"{type(t).__name__}: {what} raised {type(exc).__name__} instead of InvalidFeedback."
        ) from exc
    raise ConformanceError(f"{type(t).__name__}: {what} was accepted; expected InvalidFeedback.")


def check_rejects_bad_feedback(tuner: str | TunerFactory, seed: int = 0) -> None:
    """``tell`` rejects a non-Feedback, off-grid, out-of-bounds or wrong-shape feedback with
    :class:`InvalidFeedback`, and a rejected tell changes nothing."""
    space = small_space()
    make = _factory(tuner)
    stream = feedback_stream(space, seed, 5)
    t = make(space, seed=seed)
    for fb in stream[:3]:
        t.tell(fb)
    good = stream[3]
    on_grid = np.asarray(good.gains)
    off_grid = on_grid.copy()
    off_grid[0] = 0.5 * (space.grid(0)[0] + space.grid(0)[1])
    out_of_bounds = on_grid.copy()
    out_of_bounds[1] = space.high[1] + 50.0
    bad = [
        ("a dict", {"gains": on_grid.tolist()}),
        ("a gain vector", on_grid),
        ("None", None),
        ("off-grid gains", Feedback(tuple(off_grid))),
        ("out-of-bounds gains", Feedback(tuple(out_of_bounds))),
        ("gains of the wrong length", Feedback(tuple(on_grid[:-1]))),
        (
            "a preference with an off-grid side",
            Feedback(tuple(on_grid), preference=Preference(tuple(on_grid), tuple(off_grid), 1)),
        ),
        (
            "an ordinal label with off-grid gains",
            Feedback(tuple(off_grid), ordinal=OrdinalLabel(tuple(off_grid), 2)),
        ),
        (
            "a k-way choice with an off-grid option",
            Feedback(tuple(on_grid), choice=Choice((tuple(on_grid), tuple(off_grid)), 1)),
        ),
    ]
    for what, value in bad:
        _expect_rejected(t, value, what)
    _require(t.n_told == 3, f"{_name(tuner)}: rejected feedback was counted (n_told={t.n_told}).")
    asked, best = t.ask(), t.best()
    t.tell(good)  # still usable afterwards
    # A twin that never saw the bad feedback (built afterwards: tuners may seed global
    # generators at construction) asks and guesses the same.
    twin = make(space, seed=seed)
    for fb in stream[:3]:
        twin.tell(fb)
    _require(
        np.array_equal(asked, twin.ask()) and np.array_equal(best, twin.best()),
        f"{_name(tuner)}: a rejected tell changed the tuner's next ask or best.",
    )


def check_takes_k_way_choices(tuner: str | TunerFactory, seed: int = 6) -> None:
    """A tuner told best-of-3 choices about what it asked (:class:`~gains_core.feedback.
    Choice`, issue 17) keeps asking and guessing on the grid, and its state round-trips; a
    tuner that does not learn from comparisons ignores them."""
    space = small_space()
    t = _factory(tuner)(space, seed=seed)
    problem = CheckProblem(space, seed=seed, metric_noise=0.0)
    operator = SyntheticOperator(problem.utility, seed=seed)
    rule = QuestionRule(3)
    choices = 0
    for i in range(8):
        gains = t.ask()
        _on_grid(space, gains, f"{_name(tuner)}: ask() after {t.n_told} tells with choices")
        shown = [Shown(np.array(g)) for g in rule.shown_with(t.feedback)[0]]
        shown = [s for s in shown if not np.allclose(s.gains, gains)]
        fb = operator.respond(gains, iteration=i, shown=shown or None).feedback
        score = problem.evaluate(gains).score
        metrics = MetricReport(fb.gains, {"distance": -score}, score)
        t.tell(Feedback(fb.gains, ordinal=fb.ordinal, metrics=metrics, choice=fb.choice))
        choices += fb.choice is not None
        _on_grid(space, t.best(), f"{_name(tuner)}: best() after {t.n_told} tells with choices")
    _require(choices >= 6, f"conformance: only {choices} choices were told.")
    twin = type(t).from_state(json.loads(json.dumps(t.get_state())))
    _require(
        np.array_equal(twin.ask(), t.ask()) and np.array_equal(twin.best(), t.best()),
        f"{_name(tuner)}: a state with choices does not round-trip.",
    )


def _drive(t: Tuner, space: GainSpace, seed: int, n: int) -> list[np.ndarray]:
    """Ask/tell ``n`` times against the noise-free check operator; the asked actions."""
    problem = CheckProblem(space, seed=seed, metric_noise=0.0)
    operator = SyntheticOperator(problem.utility, seed=seed)
    history = run_experiment(t, operator, n, evaluate=problem)
    return [np.asarray(r.gains) for r in history.records]


def check_same_seed_same_asks(tuner: str | TunerFactory, seed: int = 3) -> None:
    """Two tuners built with one seed and told the same feedback ask the same actions."""
    space = small_space()
    make = _factory(tuner)
    a = _drive(make(space, seed=seed), space, seed, 12)
    b = _drive(make(space, seed=seed), space, seed, 12)
    for i, (x, y) in enumerate(zip(a, b, strict=True)):
        _require(
            np.array_equal(x, y),
            f"{_name(tuner)}: with seed {seed} the asks differ at iteration {i}: "
            f"{x.tolist()} vs {y.tolist()}.",
        )


def check_grid_index_api(tuner: str | TunerFactory, seed: int = 4) -> None:
    """``ask_index()`` and ``best_index()`` are the grid indices of the actions ``ask()`` and
    ``best()`` give: two tuners with one seed, told the same feedback, one asked by value and
    one by index, agree at every iteration."""
    space = small_space()
    make = _factory(tuner)
    by_value, by_index = make(space, seed=seed), make(space, seed=seed)
    for i, fb in enumerate(feedback_stream(space, seed, 8)):
        index = by_index.ask_index()
        _require(
            isinstance(index, np.ndarray) and index.dtype == np.int64 and index.shape == (3,),
            f"{_name(tuner)}: ask_index() must be an int64 array of shape (3,), got {index!r}.",
        )
        value = by_value.ask()
        _require(
            np.array_equal(space.index_to_value(index), value),
            f"{_name(tuner)}: at iteration {i} ask_index() gives {index.tolist()} but ask() "
            f"gives {value.tolist()}.",
        )
        for t in (by_value, by_index):
            t.tell(fb)
        best = by_index.best_index()
        _require(
            np.array_equal(space.index_to_value(best), by_value.best()),
            f"{_name(tuner)}: at iteration {i} best_index() is not the index of best().",
        )


def check_state_round_trip(tuner: str | TunerFactory, seed: int = 5) -> None:
    """``get_state()`` is JSON-ready, and ``from_state`` rebuilds a tuner with the same next
    asks and best guesses as the original."""
    space = small_space()
    t = _factory(tuner)(space, seed=seed)
    _drive(t, space, seed, 10)
    state = json.loads(json.dumps(t.get_state()))
    restored = type(t).from_state(state)
    _require(type(restored) is type(t), f"{_name(tuner)}: from_state built {type(restored)}.")
    _require(restored.n_told == t.n_told, f"{_name(tuner)}: restored n_told differs.")
    _require(
        np.array_equal(restored.best(), t.best()),
        f"{_name(tuner)}: restored best() {restored.best().tolist()} != {t.best().tolist()}.",
    )
    stream = feedback_stream(space, seed + 1, 3)
    for k, fb in enumerate(stream):
        x, y = t.ask(), restored.ask()
        _require(
            np.array_equal(x, y),
            f"{_name(tuner)}: after restore, ask {k} differs: {x.tolist()} vs {y.tolist()}.",
        )
        t.tell(fb)
        restored.tell(fb)
        _require(
            np.array_equal(restored.best(), t.best()),
            f"{_name(tuner)}: after restore and {k + 1} tells, best() differs.",
        )


def check_finds_known_optimum(
    tuner: str | TunerFactory, seeds: tuple[int, ...] = (11, 12), iterations: int = 30
) -> None:
    """On the small space with a noise-free operator, the best guess after ``iterations``
    is better than the best guess before any feedback and than 3/4 of all grid actions
    (averaged over ``seeds``)."""
    space = small_space()
    make = _factory(tuner)
    grid = space.index_to_value(space.unravel(np.arange(space.size)))
    before, after, quartile = [], [], []
    for seed in seeds:
        problem = CheckProblem(space, seed=seed, metric_noise=0.0)
        t = make(space, seed=seed)
        before.append(problem.utility(t.best()))
        operator = SyntheticOperator(problem.utility, seed=seed)
        history = run_experiment(t, operator, iterations, evaluate=problem)
        after.append(history.best_utilities()[-1])
        quartile.append(np.quantile([problem.utility(g) for g in grid], 0.75))
    mean_after = float(np.mean(after))
    _require(
        mean_after > float(np.mean(before)),
        f"{_name(tuner)}: the best guess did not improve in {iterations} iterations "
        f"(true utility {np.mean(before):.3f} before, {mean_after:.3f} after).",
    )
    _require(
        mean_after >= float(np.mean(quartile)),
        f"{_name(tuner)}: after {iterations} iterations the best guess (true utility "
        f"{mean_after:.3f}) is worse than a quarter of the grid ({np.mean(quartile):.3f}).",
    )


def _misspelled(option: str, valid: set[str]) -> str:
    """``option`` with one letter dropped, not itself a valid name."""
    for k in range(len(option) // 2, len(option)):
        typo = option[:k] + option[k + 1 :]
        if typo and typo not in valid:
            return typo
    return option + "x"


def check_rejects_unknown_options(tuner: str | TunerFactory, seed: int = 0) -> None:
    """Building the tuner with a misspelled option, an unknown one or one without a name
    raises :class:`~gains_core.errors.InvalidConfiguration` (``UnknownOption``) whose
    message names it, suggests the misspelled option's valid name and lists every valid
    option (:meth:`Tuner.option_names`), instead of running with the defaults.

    Checks a tuner given by name or by class (a factory function takes no options); a tuner
    with ``free_options = True`` must still refuse an option without a name.
    """
    space = small_space()
    if isinstance(tuner, str):
        cls = TUNERS.get(tuner)

        def build(**options: Any) -> Tuner:
            return make_tuner(tuner, space, seed=seed, **options)

    elif isinstance(tuner, type) and issubclass(tuner, Tuner):
        cls = tuner

        def build(**options: Any) -> Tuner:
            return cls(space, seed=seed, **options)

    else:
        return
    names = cls.option_names()
    valid = None if names is None else set(names) - {"seed"}
    cases: list[tuple[str, str, str | None]] = [("", "an option without a name", None)]
    if valid is not None:
        cases.append(("no_such_option", "an unknown option", None))
        if valid:
            option = max(sorted(valid), key=len)
            cases.append((_misspelled(option, valid), f"{option!r} misspelled", option))
    for key, what, meant in cases:
        try:
            build(**{key: 1})
        except InvalidConfiguration as exc:
            message = str(exc)
        except Exception as exc:  # noqa: BLE001 - the wrong exception type is the failure
            raise ConformanceError(
                f"{_name(tuner)}: {what} ({key!r}) raised {type(exc).__name__} instead of "
                f"InvalidConfiguration: {exc}"
            ) from exc
        else:
            raise ConformanceError(
                f"{_name(tuner)}: {what} ({key!r}) was accepted; expected "
                "InvalidConfiguration naming the valid options."
            )
        _require(
            key == "" or repr(key) in message,
            f"{_name(tuner)}: the message for {what} does not name {key!r}: {message}",
        )
        if valid is not None:
            missing = [n for n in sorted(valid) if n not in message]
            _require(
                "Valid options:" in message and not missing,
                f"{_name(tuner)}: the message for {what} does not list the valid options "
                f"{missing or sorted(valid)}: {message}",
            )
        if meant is not None:
            _require(
                f"Did you mean {meant!r}" in message,
                f"{_name(tuner)}: the message for {what} does not suggest {meant!r}: {message}",
            )


CHECKS: tuple[Callable[..., None], ...] = (
    check_ask_on_grid,
    check_best_on_grid,
    check_rejects_bad_feedback,
    check_same_seed_same_asks,
    check_grid_index_api,
    check_state_round_trip,
    check_finds_known_optimum,
    check_rejects_unknown_options,
    check_takes_k_way_choices,
)


def run_checks(tuner: str | TunerFactory) -> None:
    """Run every check on ``tuner``; raises the first :class:`ConformanceError`."""
    for check in CHECKS:
        check(tuner)
