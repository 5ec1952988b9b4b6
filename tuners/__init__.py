"""Tuners: interchangeable search algorithms behind one ask/tell interface."""

from tuners.base import TUNERS, Tuner, list_tuners, make_tuner, register_tuner, tuner_options

__all__ = ["Tuner", "TUNERS", "make_tuner", "register_tuner", "list_tuners", "tuner_options"]
