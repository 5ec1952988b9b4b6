"""Imported by :func:`gains_gym.worker_pool.worker_pool`'s fork server before anything else:
the server gets ``SIGTERM`` when the process that started it ends (Linux)."""

import os

from gains_gym.worker_pool import OWNER_ENV, die_with_parent

if os.environ.get(OWNER_ENV, "").isdigit():
    die_with_parent(int(os.environ[OWNER_ENV]))
