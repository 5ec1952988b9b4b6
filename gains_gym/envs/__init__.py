"""Gymnasium environments over controller gains (registered on ``import gains_gym``)."""

from gains_gym.envs.base import GainsEnv

__all__ = ["GainsEnv"]
