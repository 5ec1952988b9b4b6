"""Problems: what an experiment tunes -- a gain space, how an action is evaluated, and the
hidden utility a synthetic operator has by default.

* ``check-12`` / ``check-6``: the paper's simulated check (``f = -||x - x*||`` in unit
  coordinates) on the Cassie-shaped (12 gains, d = 8) or AMBER-shaped space; an episode
  "measures" the distance to ``x*`` with noise, so metric-based tuners have a number.
* ``check-12-<shape>`` / ``check-6-<shape>``: the check with a hidden utility of another
  shape (``multimodal``, ``irrelevant``, ``scales``, ``one-label``, ``narrow``; see
  :mod:`gains_gym.check_shapes`), normalised so that regrets compare across shapes.
* ``amber`` / ``cassie``: one episode of the robot's gains environment.

Options are checked by name before anything is built (:meth:`Registry.make
<gains_core.registry.Registry.make>`): a check problem takes ``metric_noise``; an
environment problem takes ``utility_weights`` and ``workers`` and the keyword parameters of
its environment's constructor (:meth:`EnvProblem.options_of`), which ``gym.make`` receives.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration, UnknownName
from gains_core.options import accepted_options, check_options, signature_options
from gains_core.registry import Registry, load_target
from gains_core.spaces import GainSpace, make_space
from gains_gym.check_shapes import CHECK_SHAPES, CheckShape, DistanceShape, make_check_shape
from gains_gym.operators.synthetic import DEFAULT_THRESHOLDS
from gains_gym.utilities import MetricUtility, Utility

__all__ = [
    "Evaluation",
    "Problem",
    "CheckProblem",
    "CheckProblemFactory",
    "EnvProblem",
    "EnvProblemFactory",
    "GymProblem",
    "GymProblemFactory",
    "PROBLEMS",
    "make_problem",
    "problem_options",
]


@dataclass(frozen=True)
class Evaluation:
    """The outcome of one episode.

    Attributes:
        metrics: named metrics (finite floats).
        score: the scalar a metric-based tuner maximizes (an environment's reward).
        info: anything else (the environment's ``info``).
    """

    metrics: Mapping[str, float]
    score: float
    info: Mapping[str, Any] = field(default_factory=dict)


class Problem(ABC):
    """A tuning problem: :attr:`space`, :meth:`evaluate` and a default :attr:`utility`."""

    name: str = "problem"
    space: GainSpace
    utility: Utility

    @abstractmethod
    def evaluate(self, gains: np.ndarray, *, iteration: int | None = None) -> Evaluation:
        """Run one episode with ``gains`` ``(v,)``.

        ``iteration`` seeds the episode's randomness; ``None`` gives the reference episode
        (used to score a tuner's best guess), the same every time.
        """

    def evaluate_batch(self, gains: np.ndarray, iterations: list[int]) -> list[Evaluation]:
        """Episodes for the rows of ``gains`` ``(k, v)``; the same as :meth:`evaluate` row
        by row (problems that can run episodes in parallel override this)."""
        return [
            self.evaluate(g, iteration=i)
            for g, i in zip(np.asarray(gains), iterations, strict=True)
        ]

    def close(self) -> None:  # noqa: B027 - optional hook, nothing to release by default
        """Release resources (simulators, renderers)."""

    def describe(self) -> dict[str, Any]:
        """JSON-ready description of the problem instance."""
        return {"name": self.name, "space": self.space.to_config()}


class CheckProblem(Problem):
    """The paper's check, utility ``-||x - x*||`` with ``x*`` a random grid action, or a
    check of another shape (:mod:`gains_gym.check_shapes`).

    Args:
        space: ``"cassie"`` (12 gains, d = 8) or ``"amber"`` (6 gains), or a GainSpace.
        seed: picks ``x*`` (and the shape's other parameters) and seeds the measurement
            noise.
        metric_noise: standard deviation of the noise on the measured ``-utility`` reported
            as the ``distance`` metric (for ``distance``: the distance to ``x*`` in unit
            coordinates; else normalised units).
        shape: one of :data:`~gains_gym.check_shapes.CHECK_SHAPES`. ``"distance"`` keeps
            the paper's un-normalised :class:`~gains_gym.utilities.DistanceUtility` as
            :attr:`utility` (the numbers of earlier ``check-12`` / ``check-6`` runs); any
            other shape's utility is normalised (a random action at about -1).

    Attributes:
        check_shape: the normalised :class:`~gains_gym.check_shapes.CheckShape` (for
            ``"distance"`` the same optimum as :attr:`utility`).
        regret_normaliser: utility units per normalised unit: the normalised regret of a
            guess ``x`` is ``-utility(x) / regret_normaliser`` (the median random distance
            for ``"distance"``, 1 for the other shapes).

    Raises:
        UnknownName: ``shape`` is not a check shape (the message lists them).
    """

    def __init__(
        self,
        space: str | GainSpace = "cassie",
        *,
        seed: int = 0,
        metric_noise: float = 0.05,
        shape: str = "distance",
    ):
        metric_noise = values.nonnegative("metric_noise", metric_noise)
        if shape not in CHECK_SHAPES:
            raise UnknownName("check shape", str(shape), CHECK_SHAPES)
        self.space = make_space(space) if isinstance(space, str) else space
        self.shape = shape
        self.name = check_problem_name(self.space.dim, shape)
        self.seed = values.integer("seed", seed, minimum=0)
        self.metric_noise = metric_noise
        # distance: the optimum is the generator's first draw, as it always was
        rng = np.random.default_rng([self.seed, 0x0C4EC])
        self.check_shape: CheckShape = make_check_shape(shape, self.space, rng)
        self.utility: Utility
        if type(self.check_shape) is DistanceShape:  # the paper's, un-normalised
            self.utility = self.check_shape.distance
            self.regret_normaliser = self.check_shape.normaliser
        else:
            self.utility = self.check_shape
            self.regret_normaliser = 1.0

    def evaluate(self, gains: np.ndarray, *, iteration: int | None = None) -> Evaluation:
        return distance_evaluation(self.utility, gains, self.seed, self.metric_noise, iteration)

    def describe(self) -> dict[str, Any]:
        """The problem, with ``shape``, ``regret_normaliser``, the synthetic operator's
        default ``label_thresholds`` (utility units) and the normalised ``check_shape``."""
        thresholds = getattr(self.utility, "label_thresholds", None) or DEFAULT_THRESHOLDS
        return {
            **super().describe(),
            "optimum": self.check_shape.optimum.tolist(),
            "metric_noise": self.metric_noise,
            "shape": self.shape,
            "regret_normaliser": self.regret_normaliser,
            "label_thresholds": list(thresholds),
            "check_shape": self.check_shape.describe(),
        }


def distance_evaluation(
    utility: Utility,
    gains: np.ndarray,
    seed: int,
    metric_noise: float,
    iteration: int | None,
) -> Evaluation:
    """The episode of a check problem: the measured ``distance = -utility(gains)``, with
    ``N(0, metric_noise^2)`` noise (folded to >= 0) seeded by ``seed`` and ``iteration``
    when an iteration is given (a reference episode is noise-free); score ``-distance``."""
    distance = -utility(gains)
    if iteration is not None and metric_noise > 0:
        rng = np.random.default_rng([seed, 0x0EA1, int(iteration)])
        distance = abs(distance + metric_noise * rng.standard_normal())
    return Evaluation(metrics={"distance": float(distance)}, score=-float(distance))


def check_problem_name(dim: int, shape: str) -> str:
    """``check-<dim>`` for the paper's shape, else ``check-<dim>-<shape>``."""
    return f"check-{dim}" if shape == "distance" else f"check-{dim}-{shape}"


class CheckProblemFactory:
    """Builds :class:`CheckProblem` of one space and shape; registered as a problem, it
    takes ``metric_noise`` (and the seed), not the shape, which its name says."""

    def __init__(self, space: str, shape: str = "distance"):
        if shape not in CHECK_SHAPES:
            raise UnknownName("check shape", str(shape), CHECK_SHAPES)
        self.space = space
        self.shape = shape

    def __call__(self, *, seed: int = 0, metric_noise: float = 0.05) -> CheckProblem:
        return CheckProblem(self.space, seed=seed, metric_noise=metric_noise, shape=self.shape)

    def option_names(self) -> frozenset[str]:
        return frozenset({"seed", "metric_noise"})

    def __repr__(self) -> str:
        return f"CheckProblemFactory({self.space!r}, {self.shape!r})"


def box_check_name(dim: int, where: str) -> str:
    """``box-<dim>-<where>`` (:mod:`gains_gym.box_checks`)."""
    return f"box-{dim}-{where}"


#: How many times finer the grid of the ``fine-6`` checks is than AMBER's.
FINE_FACTOR = 4


class FineCheckFactory:
    """Builds a :class:`CheckProblem` of one shape on AMBER's grid made
    :data:`FINE_FACTOR` times finer (``amber_space().refined(4)``: 13-17 levels per gain),
    whose optimum is a fine grid action, most often between the levels of AMBER's grid:
    for adaptive granularity (``coarse_step=4, refine=True``) against the fixed coarse
    grid (``coarse_step=4``) and the fixed fine one. Registered as ``fine-6`` (the paper's
    distance) and ``fine-6-<shape>``; it takes ``metric_noise`` (and the seed)."""

    def __init__(self, shape: str = "distance"):
        if shape not in CHECK_SHAPES:
            raise UnknownName("check shape", str(shape), CHECK_SHAPES)
        self.shape = shape

    @property
    def name(self) -> str:
        return "fine-6" if self.shape == "distance" else f"fine-6-{self.shape}"

    def __call__(self, *, seed: int = 0, metric_noise: float = 0.05) -> CheckProblem:
        space = make_space("amber").refined(FINE_FACTOR)
        problem = CheckProblem(space, seed=seed, metric_noise=metric_noise, shape=self.shape)
        problem.name = self.name
        return problem

    def option_names(self) -> frozenset[str]:
        return frozenset({"seed", "metric_noise"})

    def __repr__(self) -> str:
        return f"FineCheckFactory({self.shape!r})"


def metric_check_name(dim: int, kind: str) -> str:
    """``metric-<dim>-<kind>`` (:mod:`gains_gym.metric_checks`)."""
    return f"metric-{dim}-{kind}"


class SizedCheckFactory:
    """Builds a check problem class of one size and variant, ``target(dim, variant, seed=,
    metric_noise=)`` (``target`` a ``"module:Class"`` string, imported when first built:
    :class:`~gains_gym.box_checks.BoxCheckProblem`,
    :class:`~gains_gym.metric_checks.MetricCheckProblem`); registered as a problem, it
    takes ``metric_noise`` (and the seed)."""

    def __init__(self, target: str, dim: int, variant: str):
        self.target, self.dim, self.variant = str(target), int(dim), str(variant)

    def __call__(self, *, seed: int = 0, metric_noise: float = 0.05) -> Problem:
        cls = load_target(self.target)
        return cls(self.dim, self.variant, seed=seed, metric_noise=metric_noise)

    def option_names(self) -> frozenset[str]:
        return frozenset({"seed", "metric_noise"})

    def __repr__(self) -> str:
        return f"SizedCheckFactory({self.target!r}, {self.dim}, {self.variant!r})"


class EnvProblem(Problem):
    """One episode of a registered gains environment per evaluation.

    Args:
        env_id: Gymnasium id, e.g. ``"gains_gym/AmberGains-v0"``.
        seed: root of the episodes' seeds.
        utility_weights: weights of the operator's hidden utility over metrics (default:
            the environment's ``default_utility_weights``).
        workers: episodes run in parallel by :meth:`evaluate_batch`, on that many processes
            of a ``gymnasium.vector.AsyncVectorEnv`` (1: in this process). Each episode is
            seeded by its iteration, so the results do not depend on ``workers``.
        **env_options: passed to ``gymnasium.make``: keyword parameters of the
            environment's constructor.

    Raises:
        UnknownOption: an option neither this class nor the environment takes (checked
            before the environment is made; the message lists :meth:`options_of`).
    """

    def __init__(
        self,
        env_id: str,
        *,
        seed: int = 0,
        utility_weights: Mapping[str, float] | None = None,
        workers: int = 1,
        **env_options: Any,
    ):
        import gymnasium as gym

        import gains_gym  # noqa: F401  (registers the environments)

        self.env_id = env_id
        self.name = env_id.split("/")[-1]
        check_options("environment", env_id, env_options, _env_options(env_id))
        self.seed = int(seed)
        self.env_options = dict(env_options)
        if int(workers) != workers or workers < 1:
            raise InvalidConfiguration(f"workers must be a positive integer, got {workers}.")
        self.workers = int(workers)
        self._vector_env: Any = None
        self.env = gym.make(env_id, **env_options)
        base = self.env.unwrapped
        self.space = self._space(base)
        weights = utility_weights
        if weights is None:
            weights = getattr(base, "default_utility_weights", None)
        if weights is None:
            weights = self._default_weights()
        if weights is None:
            raise InvalidConfiguration(
                f"{env_id} defines no default_utility_weights; pass utility_weights."
            )
        thresholds = None
        if utility_weights is None:  # the weights' calibrated label thresholds, if any
            thresholds = getattr(base, "default_label_thresholds", None)
        self.utility = MetricUtility(
            dict(weights), label_thresholds=None if thresholds is None else tuple(thresholds)
        )

    def _space(self, base: Any) -> GainSpace:
        return base.space

    def _default_weights(self) -> Mapping[str, float] | None:
        return None

    def _metrics(self, info: Mapping[str, Any], reward: float) -> dict[str, float]:
        return dict(info["metrics"])

    @staticmethod
    def options_of(env_id: str) -> frozenset[str] | None:
        """Every option of an :class:`EnvProblem` of ``env_id`` (``seed`` included): this
        class's and the environment constructor's keyword parameters; ``None`` when the
        environment takes any keyword (its options cannot be checked)."""
        env = _env_options(env_id)
        if env is None:
            return None
        own, _ = signature_options(EnvProblem.__init__, skip=2)  # self, env_id
        return own | env

    def episode_seed(self, iteration: int | None) -> int:
        """Seed of the episode of ``iteration`` (``None``: the reference episode)."""
        return self.seed * 1_000_003 + (0 if iteration is None else int(iteration) + 1)

    def evaluate(self, gains: np.ndarray, *, iteration: int | None = None) -> Evaluation:
        self.env.reset(seed=self.episode_seed(iteration))
        _, reward, _, _, info = self.env.step(np.asarray(gains, dtype=float))
        return Evaluation(metrics=self._metrics(info, reward), score=float(reward), info=info)

    def evaluate_batch(self, gains: np.ndarray, iterations: list[int]) -> list[Evaluation]:
        """Episodes of the rows of ``gains`` ``(k, v)``, ``workers`` at a time in parallel."""
        gains = np.asarray(gains, dtype=float)
        if self.workers == 1 or len(gains) == 1:
            return super().evaluate_batch(gains, iterations)
        for row in gains:  # refuse bad gains here, not inside a worker process
            self.space.validate(row)
        vec = self._vectorized()
        out: list[Evaluation] = []
        for start in range(0, len(gains), self.workers):
            rows = gains[start : start + self.workers]
            its = list(iterations[start : start + self.workers])
            pad = self.workers - len(rows)
            rows = np.concatenate([rows, np.repeat(rows[-1:], pad, axis=0)])
            its = its + [its[-1]] * pad
            vec.reset(seed=[self.episode_seed(i) for i in its])
            _, rewards, _, _, info = vec.step(rows)
            final = info["final_info"]
            for j in range(self.workers - pad):
                metrics = {
                    k: float(v[j]) for k, v in final["metrics"].items() if not k.startswith("_")
                }
                out.append(Evaluation(metrics=metrics, score=float(rewards[j])))
        return out

    def _vectorized(self):
        if self._vector_env is None:
            import gymnasium as gym
            from gymnasium.vector import AutoresetMode

            self._vector_env = gym.make_vec(
                self.env_id,
                num_envs=self.workers,
                vectorization_mode="async",
                vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
                **self.env_options,
            )
        return self._vector_env

    def close(self) -> None:
        self.env.close()
        if self._vector_env is not None:
            self._vector_env.close()
            self._vector_env = None

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "env_id": self.env_id, "env_options": self.env_options}


def _env_options(env_id: str) -> frozenset[str] | None:
    """Keyword parameters of the constructor of the registered environment ``env_id`` (and
    its registered default keywords); ``None`` if it takes any or cannot be read."""
    import gymnasium as gym

    import gains_gym  # noqa: F401  (registers the environments)

    try:
        spec = gym.spec(env_id)
    except gym.error.Error:
        return None  # gym.make says what is wrong with the id
    creator = spec.entry_point
    if isinstance(creator, str):
        creator = load_target(creator)
    names = accepted_options(creator)
    return None if names is None else names | frozenset(spec.kwargs)


class EnvProblemFactory:
    """Builds :class:`EnvProblem` of one environment id; registered as a problem, it says
    which options it takes (:attr:`option_names`) so that they are checked by name."""

    def __init__(self, env_id: str):
        self.env_id = env_id

    def __call__(self, **options: Any) -> EnvProblem:
        return EnvProblem(self.env_id, **options)

    def option_names(self) -> frozenset[str] | None:
        return EnvProblem.options_of(self.env_id)

    def __repr__(self) -> str:
        return f"EnvProblemFactory({self.env_id!r})"


class GymProblem(EnvProblem):
    """Any Gymnasium environment as a problem (``--robot gym:ID``): one ``step`` per episode.

    The gains are the environment's ``space`` (a :class:`GainSpace`, as the project's own
    environments have) or else its 1-D ``Box`` action space: gains ``a0 .. a{n-1}`` with the
    Box's bounds (finite) and ``levels`` grid values each. The metrics are ``info["metrics"]``
    when the environment gives them, else ``{"reward": reward}``; the score is the reward.
    The synthetic operator's hidden utility is ``utility_weights``, else the environment's
    ``default_utility_weights``, else the reward (``{"reward": 1}``; the reward is then
    added to the metrics). Episodes are seeded as :class:`EnvProblem`'s, so
    ``gym:gains_gym/AmberGains-v0`` gives the numbers of ``amber``.

    Args:
        env_id: the Gymnasium id (registered, or ``module:Env-v0`` as ``gym.make`` takes).
        levels: grid values per gain of a Box action space (default 5).
        **options: as :class:`EnvProblem`.
    """

    def __init__(self, env_id: str, *, levels: int = 5, **options: Any):
        if isinstance(levels, bool) or int(levels) != levels or levels < 2:
            raise InvalidConfiguration(f"levels must be an integer >= 2, got {levels!r}.")
        self.levels = int(levels)
        self._reward_metric = False
        super().__init__(env_id, **options)
        self.name = f"gym:{env_id}"

    def _space(self, base: Any) -> GainSpace:
        own = getattr(base, "space", None)
        if isinstance(own, GainSpace):
            return own
        import gymnasium as gym

        box = self.env.action_space
        if not isinstance(box, gym.spaces.Box) or len(box.shape) != 1:
            raise InvalidConfiguration(
                f"{self.env_id}: its action space {box} is not a 1-D Box; gym: problems tune "
                f"the numbers of a Box action."
            )
        low, high = np.asarray(box.low, dtype=float), np.asarray(box.high, dtype=float)
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise InvalidConfiguration(
                f"{self.env_id}: its Box action space has infinite bounds; the gains need "
                f"finite ones."
            )
        names = [f"a{i}" for i in range(len(low))]
        return GainSpace.box(low.tolist(), high.tolist(), self.levels, names, self.env_id)

    def _default_weights(self) -> Mapping[str, float]:
        self._reward_metric = True
        return {"reward": 1.0}

    def _metrics(self, info: Mapping[str, Any], reward: float) -> dict[str, float]:
        metrics = info.get("metrics")
        out = {"reward": float(reward)} if metrics is None else dict(metrics)
        if self._reward_metric:
            out.setdefault("reward", float(reward))
        return out

    @staticmethod
    def options_of(env_id: str) -> frozenset[str] | None:  # type: ignore[override]
        names = EnvProblem.options_of(env_id)
        return None if names is None else names | {"levels"}

    def evaluate_batch(self, gains: np.ndarray, iterations: list[int]) -> list[Evaluation]:
        if self.workers == 1 or len(gains) == 1:
            return Problem.evaluate_batch(self, gains, iterations)
        return super().evaluate_batch(gains, iterations)


class GymProblemFactory(EnvProblemFactory):
    """Builds :class:`GymProblem` of one environment id (the ``gym:ID`` problems)."""

    def __call__(self, **options: Any) -> GymProblem:
        return GymProblem(self.env_id, **options)

    def option_names(self) -> frozenset[str] | None:
        return GymProblem.options_of(self.env_id)

    def __repr__(self) -> str:
        return f"GymProblemFactory({self.env_id!r})"


class ProblemRegistry(Registry[Problem]):
    """The problem registry, where every ``gym:ID`` names the :class:`GymProblem` of the
    Gymnasium environment ``ID`` without being registered."""

    PREFIX = "gym:"

    def target(self, name: str) -> Any:
        if isinstance(name, str) and name.startswith(self.PREFIX) and len(name) > len(self.PREFIX):
            return GymProblemFactory(name[len(self.PREFIX) :])
        return super().target(name)

    def __contains__(self, name: object) -> bool:
        if isinstance(name, str) and name.startswith(self.PREFIX) and len(name) > len(self.PREFIX):
            return True
        return super().__contains__(name)


PROBLEMS: Registry[Problem] = ProblemRegistry("problem", group="gains_gym.problems")
for _shape in CHECK_SHAPES:
    PROBLEMS.register(check_problem_name(12, _shape), CheckProblemFactory("cassie", _shape))
    PROBLEMS.register(check_problem_name(6, _shape), CheckProblemFactory("amber", _shape))
del _shape
for _dim in (6, 12):
    for _where in ("outside", "inside"):
        PROBLEMS.register(
            box_check_name(_dim, _where),
            SizedCheckFactory("gains_gym.box_checks:BoxCheckProblem", _dim, _where),
        )
    for _kind in ("blind", "misleading"):
        PROBLEMS.register(
            metric_check_name(_dim, _kind),
            SizedCheckFactory("gains_gym.metric_checks:MetricCheckProblem", _dim, _kind),
        )
del _dim, _where, _kind
for _shape in ("distance", "narrow"):
    PROBLEMS.register(FineCheckFactory(_shape).name, FineCheckFactory(_shape))
del _shape
PROBLEMS.register("amber", EnvProblemFactory("gains_gym/AmberGains-v0"))
PROBLEMS.register("cassie", EnvProblemFactory("gains_gym/CassieGains-v0"))
PROBLEMS.register("external", "gains_gym.external:ExternalProblem")

#: Keyword arguments of a problem that are not options.
_RESERVED_OPTIONS = {"seed": "the seed argument (the experiment's seed)"}


def problem_options(name: str) -> list[str] | None:
    """The option names the problem ``name`` takes (sorted, ``seed`` left out), or ``None``
    when it takes any."""
    names = PROBLEMS.option_names(name)
    return None if names is None else sorted(names - set(_RESERVED_OPTIONS))


def make_problem(name: str, *, seed: int = 0, **options: Any) -> Problem:
    """Build the problem registered as ``name``.

    Raises:
        UnknownName: no problem is registered as ``name``.
        UnknownOption: an option the problem does not take (checked before anything is
            built; the message lists :func:`problem_options`).
    """
    PROBLEMS.check_options(name, options, reserved=_RESERVED_OPTIONS)
    return PROBLEMS.make(name, seed=seed, **options)
