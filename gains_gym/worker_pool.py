"""Local worker processes that do not outlive the process that started them.

:func:`worker_pool` is a :class:`concurrent.futures.ProcessPoolExecutor` on a
``forkserver`` that has imported ``preload`` once (so a worker does not pay for importing
MuJoCo, Pinocchio and the robots again). Left alone, a fork server and its workers outlive
a benchmark or sweep killed by ``SIGTERM`` or ``SIGKILL`` and go on computing. Here each
link of the chain asks Linux (``prctl(PR_SET_PDEATHSIG)``) for ``SIGTERM`` when its parent
ends: the fork server (:mod:`gains_gym._pool_server`, imported first by it) when the
starting process ends, each worker (:func:`die_with_parent` as the pool's initializer) when
the fork server ends. Elsewhere than Linux they behave as a plain pool's.

The pool must be made on the starting process's main thread (Linux signals a child when
the *thread* that started it ends).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

__all__ = ["worker_pool", "die_with_parent", "OWNER_ENV"]

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
#: Environment variable that tells the fork server the pid of the process that owns it.
OWNER_ENV = "GAINS_GYM_POOL_OWNER"


def die_with_parent(expected_parent: int | None = None) -> None:
    """Get ``SIGTERM`` when this process's parent ends (Linux; elsewhere a no-op).

    Exits at once if the parent has already gone: if it is not ``expected_parent`` (when
    given), or if it changed while the request was made.
    """
    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):  # no prctl: a plain process
        return
    if os.getppid() != parent or (expected_parent is not None and parent != expected_parent):
        os._exit(1)


def worker_pool(workers: int, preload: Sequence[str] = ()) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes forked from a fork server that imported ``preload``;
    the server and its workers end when this process does."""
    import multiprocessing

    os.environ.setdefault("OMP_NUM_THREADS", "1")  # inherited by the workers
    os.environ[OWNER_ENV] = str(os.getpid())
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["gains_gym._pool_server", *preload])
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=die_with_parent)
