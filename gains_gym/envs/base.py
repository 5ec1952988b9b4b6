"""The base of every gains environment: one step is one whole episode with one gain vector.

``reset()`` prepares the robot; ``step(gains)`` walks it for the configured time under
those gains and returns the episode's named metrics as the observation, a score as the
reward, ``terminated=True``, and ``info`` with every metric, the reward terms and (when
asked for) the trajectory. Gains are validated against the environment's
:class:`~gains_core.spaces.GainSpace` and rejected with :class:`~gains_core.errors.InvalidGains`.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any

import gymnasium as gym
import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration, UnknownName
from gains_core.options import accepted_options, check_options
from gains_core.spaces import GainSpace
from gains_gym.metrics import ScoreTerms
from robots.trajectory import Trajectory

__all__ = ["GainsEnv", "dataclass_option", "episode_seed"]


def dataclass_option(value: Any, cls, name: str, presets: Mapping[str, Any] | None = None):
    """An environment option that is a frozen dataclass: an instance, a preset name, a
    mapping of its fields (changes to the default instance ``cls()``), or ``None`` (the
    default); anything else, an unknown preset or an unknown field raises."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, str) and presets is not None:
        if value not in presets:
            raise UnknownName(name, value, presets)
        return presets[value]
    if isinstance(value, Mapping):
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(value) - known)
        if unknown:
            raise UnknownName(f"{name} option", unknown[0], known)
        return replace(cls(), **values.fields_of(name, cls, value))
    raise InvalidConfiguration(
        f"{name} must be a {cls.__name__}, a mapping of its fields or None; got {value!r}."
    )


def episode_seed(rng: np.random.Generator) -> int:
    """A seed for one episode's randomness, drawn from the environment's generator."""
    return int(rng.integers(0, 2**31 - 1))


class GainsEnv(gym.Env):
    """One-step episodic environment over controller gains.

    Subclasses set :attr:`metric_names` and implement :meth:`_simulate` and
    :meth:`_metrics`; they may override :meth:`_render_frames`.

    Args:
        space: the gains accepted (physical bounds; the grid is not enforced).
        score: the reward as named terms over metrics.
        render_mode: ``None``, ``"rgb_array"`` (last frame) or ``"rgb_array_list"``
            (every frame of the last episode).
        return_trajectory: put the trajectory (a dict of arrays) in ``info["trajectory"]``.
        timings_in_info: put the episode's wall-clock split in ``info["timings"]`` (off by
            default so that ``info`` is deterministic, as Gymnasium's checker requires;
            ``env.last_trajectory.timings`` always has it).
    """

    metadata = {"render_modes": ["rgb_array", "rgb_array_list"], "render_fps": 30}
    #: Names of the observation entries, in order.
    metric_names: tuple[str, ...] = ()

    def __new__(cls, *args: Any, **options: Any):
        """Refuse an option the environment does not take before anything is built: with
        ``gym.make(env_id, hardwre="lab")`` Python's own ``TypeError`` would name neither
        the valid options nor the closest one."""
        check_options(
            "environment", cls.__name__, options, accepted_options(cls.__init__, positional=1)
        )
        return super().__new__(cls)

    def __init__(
        self,
        space: GainSpace,
        score: ScoreTerms,
        *,
        render_mode: str | None = None,
        return_trajectory: bool = False,
        timings_in_info: bool = False,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise UnknownName("render mode", render_mode, self.metadata["render_modes"])
        self.space = space
        self.score = dataclass_option(score, ScoreTerms, "score")
        self.render_mode = render_mode
        self.return_trajectory = values.flag("return_trajectory", return_trajectory)
        self.timings_in_info = values.flag("timings_in_info", timings_in_info)
        self.action_space = gym.spaces.Box(space.low, space.high, dtype=np.float64)
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, shape=(len(self.metric_names),), dtype=np.float64
        )
        self.last_trajectory: Trajectory | None = None
        self._frames: list[np.ndarray] = []

    # ------------------------------------------------------------------ subclass hooks
    @abstractmethod
    def _simulate(self, gains: np.ndarray) -> Trajectory:
        """Walk the robot with ``gains`` (validated, shape ``(v,)``) for one episode."""

    @abstractmethod
    def _metrics(self, traj: Trajectory) -> dict[str, float]:
        """Finite named metrics of an episode; keys include :attr:`metric_names`."""

    def _render_frames(self, traj: Trajectory) -> list[np.ndarray]:
        """RGB frames ``(H, W, 3)`` uint8 of an episode."""
        return []

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Seed the next episode. ``options`` must be empty: an environment's options
        (``hardware``, ``pushes``, ``command``, ...) are fixed when it is made, and an
        option ignored here would walk another robot than the one the caller asked for."""
        if options:
            raise InvalidConfiguration(
                f"{type(self).__name__}.reset() takes no options (got {sorted(options)}): "
                f"pass them when making the environment, e.g. "
                f"gym.make(env_id, {next(iter(sorted(options)))}=...)."
            )
        super().reset(seed=seed)
        self.last_trajectory = None
        self._frames = []
        obs = np.zeros(len(self.metric_names), dtype=np.float64)
        return obs, {"metrics": {}}

    def step(self, action):
        gains = self.space.validate(action)
        traj = self._simulate(gains)
        metrics = self._metrics(traj)
        obs = self.observation(metrics)
        terms = self.score.terms(metrics)
        reward = float(sum(terms.values()))
        self.last_trajectory = traj
        self._frames = []
        info: dict[str, Any] = {
            "metrics": metrics,
            "reward_terms": terms,
            "gains": self.space.as_dict(gains),
        }
        if self.timings_in_info:
            info["timings"] = dict(traj.timings)
        if self.return_trajectory:
            info["trajectory"] = traj.as_dict()
            if not self.timings_in_info:
                info["trajectory"].pop("timings", None)
        return obs, reward, True, False, info

    def observation(self, metrics: Mapping[str, float]) -> np.ndarray:
        """Metrics dict -> observation vector ``(len(metric_names),)``."""
        return np.array([float(metrics[k]) for k in self.metric_names], dtype=np.float64)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'.")
            return None
        if self.last_trajectory is None:
            return None if self.render_mode == "rgb_array" else []
        if not self._frames:
            self._frames = self._render_frames(self.last_trajectory)
        if self.render_mode == "rgb_array":
            return self._frames[-1] if self._frames else None
        return list(self._frames)
