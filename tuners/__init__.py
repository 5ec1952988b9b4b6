"""Tuners: interchangeable search algorithms behind one ask/tell interface."""

from tuners.base import TUNERS, Tuner, list_tuners, make_tuner, register_tuner

__all__ = ["Tuner", "TUNERS", "make_tuner", "register_tuner", "list_tuners"]
