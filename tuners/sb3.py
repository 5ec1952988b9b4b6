"""Stable-Baselines3 agents as tuners.

The agent acts on the gain space as a one-step episodic task (a bandit): its action lives
in ``[-1, 1]^v`` and maps to unit coordinates, snapped to the grid; every episode starts
from the same observation. ``ask()`` samples the agent's policy; ``tell()`` stores the
reward; when the agent's batch is complete it trains -- PPO and A2C on a rollout of
``n_steps`` episodes, SAC and TD3 from a replay buffer after ``learning_starts`` episodes.

Two reward sources:

* ``"metric"`` -- the episode's metric score (``Feedback.metrics.score``);
* ``"preference"`` -- the posterior mean of a preference model (the ``ordinal`` tuner by
  default) that learns from the operator's preferences and labels, re-evaluated for the
  whole batch each time the agent trains, so an agent can learn from a person alone.

The best guess is the asked action with the highest reward under the current source.
Torch runs on the CPU with one thread. The agent draws from its own copies of the global
torch and numpy random states (swapped in and out around every use), so two agents in one
process, or a restored copy, do not disturb each other's sequence.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, ClassVar

import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration, InvalidFeedback, MissingDependency, UnknownName
from gains_core.feedback import Feedback
from gains_core.options import accepted_options, check_options
from tuners.base import Tuner

__all__ = ["SB3Tuner"]

ON_POLICY = ("PPO", "A2C")
OFF_POLICY = ("SAC", "TD3")


def _import_sb3():
    try:
        import stable_baselines3
        import torch
    except ImportError as exc:
        raise MissingDependency(
            "The sb3 tuner needs torch and stable-baselines3: "
            "pip install torch==2.13.0 && pip install -e '.[rl]'"
        ) from exc
    return stable_baselines3, torch


class SB3Tuner(Tuner):
    """A stable-baselines3 algorithm behind ask/tell.

    Args:
        space: gain space.
        seed: seeds the agent (torch, numpy) and the tuner.
        algorithm: ``"PPO"`` (default), ``"A2C"``, ``"SAC"`` or ``"TD3"``.
        reward: ``"metric"`` or ``"preference"``.
        preference_model: tuner name of the preference model (``"ordinal"`` or ``"preference"``).
        n_steps: episodes per on-policy update.
        learning_starts: episodes before off-policy training starts.
        algorithm_options: more keyword options of the SB3 algorithm, checked against its
            constructor (not ``seed``, ``device`` or ``verbose``, which the tuner sets).
    """

    name: ClassVar[str] = "sb3"
    replay_asks: ClassVar[bool] = True

    def __init__(
        self,
        space,
        *,
        seed: int | None = None,
        algorithm: str = "PPO",
        reward: str = "metric",
        preference_model: str = "ordinal",
        n_steps: int = 10,
        learning_starts: int = 10,
        algorithm_options: dict[str, Any] | None = None,
    ):
        super().__init__(
            space,
            seed=seed,
            algorithm=algorithm,
            reward=reward,
            preference_model=preference_model,
            n_steps=n_steps,
            learning_starts=learning_starts,
            algorithm_options=dict(algorithm_options or {}),
        )
        sb3, torch = _import_sb3()

        torch.set_num_threads(1)
        algorithm = str(algorithm).upper()
        if algorithm not in ON_POLICY + OFF_POLICY:
            raise UnknownName("SB3 algorithm", algorithm, ON_POLICY + OFF_POLICY)
        if not isinstance(reward, str) or reward not in ("metric", "preference"):
            raise UnknownName("sb3 reward source", str(reward), ("metric", "preference"))
        self.algorithm = algorithm
        self.reward_source = reward
        self.n_steps = values.integer("n_steps", n_steps, minimum=2)
        self.learning_starts = values.integer("learning_starts", learning_starts, minimum=0)
        self._obs = np.zeros((1, 1), dtype=np.float32)
        bandit = _BanditEnv(space.dim)
        options: dict[str, Any] = dict(algorithm_options or {})
        check_options(
            "SB3 algorithm",
            algorithm,
            options,
            accepted_options(getattr(sb3, algorithm), positional=2),  # policy, env
            reserved={
                "seed": "the tuner's seed",
                "device": "the tuner (always the CPU)",
                "verbose": "the tuner (always 0)",
            },
        )
        if algorithm in ON_POLICY:
            options.setdefault("n_steps", self.n_steps)
            if algorithm == "PPO":
                options.setdefault("batch_size", self.n_steps)
                options.setdefault("n_epochs", 10)
                options.setdefault("learning_rate", 3e-3)
        else:
            options.setdefault("learning_starts", self.learning_starts)
            options.setdefault("buffer_size", 100_000)
            options.setdefault("batch_size", 32)
            options.setdefault("learning_rate", 3e-3)
            options.setdefault("train_freq", 1)
        policy_seed = None if seed is None else int(seed)
        outside = (torch.get_rng_state(), np.random.get_state())
        self.model = getattr(sb3, algorithm)(
            "MlpPolicy", bandit, seed=policy_seed, device="cpu", verbose=0, **options
        )
        # SB3 samples from the global torch and numpy generators (replay buffers use
        # np.random); the agent keeps its own copies of both.
        self._global_states = (torch.get_rng_state(), np.random.get_state())
        torch.set_rng_state(outside[0])
        np.random.set_state(outside[1])
        from stable_baselines3.common.logger import Logger

        # A silent logger with no folder: SB3's ``configure(folder=None)`` would make an
        # empty ``SB3-<time>`` folder in the temporary directory for every tuner.
        self.model.set_logger(Logger(folder=None, output_formats=[]))
        self.model._current_progress_remaining = 1.0
        self._torch = torch
        self._preference = None
        if reward == "preference":
            from tuners.base import make_tuner

            self._preference = make_tuner(preference_model, space, seed=seed)
        self._pending: dict[tuple[int, ...], np.ndarray] = {}
        # Every told episode: (grid index, agent action in [-1, 1]^v, metric score or None).
        self._samples: list[tuple[tuple[int, ...], np.ndarray, float | None]] = []
        self._since_update = 0

    @contextmanager
    def _own_torch_rng(self) -> Iterator[None]:
        torch = self._torch
        outside = (torch.get_rng_state(), np.random.get_state())
        torch.set_rng_state(self._global_states[0])
        np.random.set_state(self._global_states[1])
        try:
            yield
        finally:
            self._global_states = (torch.get_rng_state(), np.random.get_state())
            torch.set_rng_state(outside[0])
            np.random.set_state(outside[1])

    # ------------------------------------------------------------------ actions
    def _to_index(self, action: np.ndarray) -> np.ndarray:
        unit = (np.clip(action, -1.0, 1.0) + 1.0) / 2.0
        return self.space.unit_to_index(unit)

    def _sample_action(self) -> np.ndarray:
        torch = self._torch
        if self.algorithm in ON_POLICY:
            with torch.no_grad():
                obs = torch.as_tensor(self._obs)
                actions, _, _ = self.model.policy(obs)
            return actions.cpu().numpy()[0].astype(float)
        if len(self._samples) < self.learning_starts:
            return self.rng.uniform(-1.0, 1.0, self.space.dim)
        action, _ = self.model.predict(self._obs, deterministic=False)
        action = np.asarray(action, dtype=float)[0]
        if self.algorithm == "TD3":
            action = action + 0.2 * self.rng.standard_normal(self.space.dim)
        return np.clip(action, -1.0, 1.0)

    def _ask_index(self) -> np.ndarray:
        with self._own_torch_rng():
            action = self._sample_action()
        index = self._to_index(action)
        self._pending[tuple(int(i) for i in index)] = action
        return index

    # ------------------------------------------------------------------ learning
    def _observe(self, feedback: Feedback, index: np.ndarray) -> None:
        key = tuple(int(i) for i in index)
        score = None if feedback.metrics is None else float(feedback.metrics.score)
        if self.reward_source == "metric" and score is None:
            raise InvalidFeedback(
                "The sb3 tuner with reward='metric' needs the episode's metrics score; "
                "use reward='preference' to learn from preferences and labels alone."
            )
        if self._preference is not None:
            self._preference.tell(feedback)
        action = self._pending.pop(key, None)
        if action is None:  # told about an action it did not ask: act as if it had
            action = 2.0 * self.space.index_to_unit(index) - 1.0
        self._samples.append((key, np.asarray(action, dtype=float), score))
        self._since_update += 1
        with self._own_torch_rng():
            if self.algorithm in ON_POLICY:
                if self._since_update >= self.n_steps:
                    self._train_on_policy()
            else:
                self._add_replay(action)
                if len(self._samples) >= self.learning_starts:
                    self._train_off_policy()

    def _rewards(self, keys: list[tuple[int, ...]], scores: list[float | None]) -> np.ndarray:
        if self.reward_source == "metric":
            return np.array(scores, dtype=float)
        values = self.space.index_to_value(np.array(keys, dtype=np.int64))
        return np.asarray(self._preference.posterior_mean(values), dtype=float)

    def _train_on_policy(self) -> None:
        torch = self._torch
        batch = self._samples[-self.n_steps :]
        rewards = self._rewards([k for k, _, _ in batch], [s for _, _, s in batch])
        buffer = self.model.rollout_buffer
        buffer.reset()
        self.model.policy.set_training_mode(False)
        obs = torch.as_tensor(self._obs)
        for (_, action, _), r in zip(batch, rewards, strict=True):
            act = torch.as_tensor(action[None], dtype=torch.float32)
            with torch.no_grad():
                values, log_prob, _ = self.model.policy.evaluate_actions(obs, act)
            buffer.add(self._obs, action[None], np.array([r]), np.array([True]), values, log_prob)
        buffer.compute_returns_and_advantage(
            last_values=torch.zeros((1, 1)), dones=np.array([True])
        )
        self.model.num_timesteps += len(batch)
        self.model.train()
        self._since_update = 0

    def _add_replay(self, action: np.ndarray) -> None:
        self.model.replay_buffer.add(
            self._obs, self._obs, action[None], np.array([0.0]), np.array([True]), [{}]
        )

    def _train_off_policy(self) -> None:
        keys = [k for k, _, _ in self._samples]
        rewards = self._rewards(keys, [s for _, _, s in self._samples])
        buf = self.model.replay_buffer
        n = len(self._samples)
        if n > buf.buffer_size:
            raise InvalidConfiguration("The sb3 replay buffer is full; raise buffer_size.")
        buf.rewards[:n, 0] = rewards.astype(buf.rewards.dtype)
        self.model.num_timesteps = n
        self.model.train(gradient_steps=1, batch_size=min(self.model.batch_size, n))
        self._since_update = 0

    def _best_index(self) -> np.ndarray:
        if not self._samples:
            return (self.space.levels - 1) // 2
        keys = [k for k, _, _ in self._samples]
        rewards = self._rewards(keys, [s for _, _, s in self._samples])
        mean: dict[tuple[int, ...], list[float]] = {}
        for k, r in zip(keys, rewards, strict=True):
            mean.setdefault(k, []).append(float(r))
        best = max(mean, key=lambda k: (np.mean(mean[k]), -keys[::-1].index(k)))
        return np.array(best, dtype=np.int64)


class _BanditEnv:
    """The gymnasium-shaped description SB3 needs to build its networks (never stepped)."""

    def __new__(cls, dim: int):
        import gymnasium as gym

        class Bandit(gym.Env):
            observation_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
            action_space = gym.spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)

            def reset(self, *, seed=None, options=None):
                super().reset(seed=seed)
                return np.zeros(1, dtype=np.float32), {}

            def step(self, action):
                return np.zeros(1, dtype=np.float32), 0.0, True, False, {}

        return Bandit()
