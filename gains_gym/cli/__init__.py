"""The ``gains-gym`` command.

Sub-commands::

    gains-gym tune    run a tuning experiment (robot or check problem, tuner, operator)
    gains-gym resume  continue an interrupted experiment from its store
    gains-gym play    run one gain vector: a metrics table and a video of the episode
    gains-gym serve   the operator's web page for a stored, running or resumed experiment
    gains-gym bench   run the benchmark commands in benchmarks/ by name
    gains-gym list    registered robots/problems, tuners, operators and benchmarks

An experiment folder (``--out``) holds ``experiment.sqlite`` (the store: configuration,
every query, answer and best guess, timings, artifacts), ``summary.json``,
``final_gains.json``, ``plots/`` and ``videos/``.

Exit codes (scripts may rely on them):

    0    success
    2    bad usage: unknown option or name (robot, tuner, operator, benchmark), invalid
         configuration or option value
    3    a gains-gym error: unreadable, corrupt or foreign store, store exists already,
         the experiment run by another live process (``resume --force`` takes it over),
         invalid gains, a failed simulation, no answer in time
    4    ``bench``: a benchmark command failed (its own output says why)
    130  interrupted (Ctrl-C); the store keeps every finished iteration and every answer

The command is split by concern: ``common`` (exit codes, option parsing, messages, the
progress bar, tables), ``experiments`` (tune, resume, serve), ``results`` (a finished
experiment's outputs and summary), ``play``, ``benchmarks`` (bench and list) and ``parser``
(the argument parser and :func:`main`).
"""

from gains_gym.cli.common import EXIT_BENCH_FAILED as EXIT_BENCH_FAILED
from gains_gym.cli.common import EXIT_ERROR as EXIT_ERROR
from gains_gym.cli.common import EXIT_INTERRUPTED as EXIT_INTERRUPTED
from gains_gym.cli.common import EXIT_OK as EXIT_OK
from gains_gym.cli.common import EXIT_USAGE as EXIT_USAGE
from gains_gym.cli.common import STORE_NAME as STORE_NAME
from gains_gym.cli.common import VIDEO_CHOICES as VIDEO_CHOICES
from gains_gym.cli.common import Progress
from gains_gym.cli.common import _parse_options as _parse_options
from gains_gym.cli.parser import build_parser, main

__all__ = ["main", "build_parser", "Progress"]
