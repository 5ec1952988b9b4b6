"""The episodes of the AMBER experiment: tuning cells, seeded starts, and a local process pool.

* :func:`run_tuning_cell` -- one tuner x seed experiment (``Experiment.from_config``: the
  ``amber`` problem, the synthetic operator), returned with every iteration's sampled
  gains, outcome (:func:`gains_gym.envs.amber.amber_outcome`), metrics, label and best guess;
* :func:`run_start` -- one gain vector walked from one seeded, perturbed start (the final
  best guesses are judged on several), with its cadence;
* :func:`episode` -- one episode as the experiment's problem runs it, with its trajectory
  (for the figures);
* :data:`PRELOAD` -- the modules that :func:`benchmarks._parallel.parallel_map`'s workers
  import once for these jobs.

What an episode's seed randomizes: ``AmberGainsEnv`` draws one simulation seed from
``reset(seed=...)``; ``robots.amber.simulate`` uses it only for the sensor noise
(``HardwareModel.angle_noise``) and for the initial-state perturbation
(``InitialState.position_noise`` / ``velocity_noise``). Both are 0 unless set, so under a
noise-free preset an episode depends on its gains alone; the seeded starts therefore add an
explicit initial-state perturbation.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "LEVEL_NAMES",
    "run_tuning_cell",
    "run_start",
    "episode",
    "START_KEYS",
    "PRELOAD",
]

#: Ordinal levels of the synthetic operator (3 categories), as the paper names them.
LEVEL_NAMES = {1: "very bad", 2: "neutral", 3: "very good"}


def outcome_function(problem: str):
    """The episode classifier of a robot problem: ``amber_outcome`` or ``cassie_outcome``."""
    if problem == "cassie":
        from gains_gym.envs.cassie import cassie_outcome

        return cassie_outcome
    from gains_gym.envs.amber import amber_outcome

    return amber_outcome


def _iteration_entry(
    record: Any, best_metrics: Mapping[str, float] | None, outcome=None
) -> dict[str, Any]:
    """One :class:`~gains_gym.experiment.IterationRecord` as the JSON of this benchmark
    (``iteration`` 1-based); ``best_metrics``: those of the best guess's reference episode;
    ``outcome``: the episode classifier (default AMBER's)."""
    classify = outcome or outcome_function("amber")
    feedback = record.feedback
    ordinal = feedback.get("ordinal")
    preference = feedback.get("preference")
    return {
        "iteration": record.iteration + 1,
        "gains": [float(g) for g in record.gains],
        "outcome": classify(record.metrics),
        "metrics": {k: float(v) for k, v in record.metrics.items()},
        "label": None if ordinal is None else int(ordinal["level"]),
        "preference": None if preference is None else int(preference["outcome"]),
        "utility": float(record.utility),
        "best": [float(g) for g in record.best],
        "best_utility": float(record.best_utility),
        "best_outcome": classify(best_metrics) if best_metrics else None,
        "seconds": {k: float(v) for k, v in record.timings.items()},
    }


def run_tuning_cell(config: Mapping[str, Any]) -> dict[str, Any]:
    """Run one experiment (an :class:`~gains_gym.experiment.ExperimentConfig` as a dict; its
    problem ``amber`` or ``cassie``, whose classifier names the outcomes).

    Returns:
        ``{"seed", "tuner", "iterations": [per-iteration entries], "wall_seconds"}``; an
        entry has ``iteration`` (1-based), ``gains``, ``outcome`` (AMBER: walk / chatter /
        stall / trip / fall; Cassie: walk / chatter / wander / fall), ``metrics``,
        ``label`` (1 very bad, 2 neutral, 3 very good), ``preference``
        (+1: this action preferred to the previous one, -1: the previous, 0: none; ``None``
        on the first), ``utility`` (the operator's hidden utility), ``best`` (the tuner's
        best guess after it), ``best_utility`` (its utility on the reference episode),
        ``best_outcome`` (that episode's outcome) and
        ``seconds`` (ask, evaluate, respond, tell, best).
    """
    from gains_gym.experiment import Experiment, ExperimentConfig

    t0 = time.perf_counter()
    outcome = outcome_function(str(config["problem"]))
    experiment = Experiment.from_config(ExperimentConfig.from_dict(config))
    try:
        history = experiment.run()
        iterations = [
            _iteration_entry(
                r, None if r.best is None else experiment.reference_metrics(r.best), outcome
            )
            for r in history.records
        ]
    finally:
        experiment.close()
    return {
        "seed": int(config["seed"]),
        "tuner": str(config["tuner"]),
        "iterations": iterations,
        "wall_seconds": time.perf_counter() - t0,
    }


def episode(
    gains: Sequence[float],
    *,
    seed: int,
    iteration: int | None,
    duration: float,
    preset: str,
    position_noise: float = 0.0,
    velocity_noise: float = 0.0,
) -> dict[str, Any]:
    """One episode of ``gains`` as the ``amber`` problem of ``seed`` runs it.

    ``iteration`` picks the episode's seed as in the experiment (``None``: the reference
    episode a best guess is scored on); the start is the gait's orbit perturbed by
    ``position_noise`` [rad] and ``velocity_noise`` [rad/s] (standard deviations, drawn
    from the episode's seed; 0: the experiment's start), for ``duration`` [s] on the
    hardware ``preset``.

    Returns:
        ``{"metrics", "utility" (the problem's hidden utility), "trajectory", "gait"}``.
    """
    from gains_gym.problems import make_problem

    problem = make_problem(
        "amber",
        seed=int(seed),
        duration=float(duration),
        hardware=preset,
        initial_state={"position_noise": position_noise, "velocity_noise": velocity_noise},
    )
    try:
        evaluation = problem.evaluate(np.asarray(gains, dtype=float), iteration=iteration)
        env = problem.env.unwrapped
        metrics = dict(evaluation.metrics)
        return {
            "metrics": metrics,
            "utility": float(problem.utility(np.asarray(gains, dtype=float), metrics)),
            "trajectory": env.last_trajectory,
            "gait": env.gait,
        }
    finally:
        problem.close()


#: Keys of a start job that set up its episode (the others are labels, passed through).
START_KEYS = ("duration", "preset", "position_noise", "velocity_noise")


def run_start(job: Mapping[str, Any]) -> dict[str, Any]:
    """One seeded start of one gain vector: episode ``start`` of the ``amber`` problem of
    seed 0 (the same starts for every gain vector), from a perturbed initial state.

    Args:
        job: ``{"gains", "start", "duration" [s], "preset", "position_noise" [rad],
            "velocity_noise" [rad/s]}`` plus any labels, which are passed through.

    Returns:
        the job's labels, ``outcome``, ``metrics``, ``utility`` and ``cadence``
        (:func:`benchmarks._amber_cadence.cadence`).
    """
    from benchmarks._amber_cadence import cadence
    from gains_gym.envs.amber import amber_outcome

    ep = episode(
        job["gains"], seed=0, iteration=int(job["start"]), **{k: job[k] for k in START_KEYS}
    )
    return {
        **{k: v for k, v in job.items() if k not in START_KEYS},
        "outcome": amber_outcome(ep["metrics"]),
        "metrics": ep["metrics"],
        "utility": ep["utility"],
        "cadence": cadence(ep["trajectory"], ep["gait"]),
    }


#: Modules the workers' forkserver imports once.
PRELOAD = ("gains_gym.experiment", "gains_gym.envs.amber", "tuners.ordinal", __name__)
