"""Keeping numba's on-disk cache of the package's kernels consistent with their sources.

Numba keys a cached kernel on its own source file only. Many of the package's kernels call
kernels of other files (a controller's tick composes the dynamics', the outputs' and the
QP's), and numba compiles the callee into the caller: after a callee's file changes, the
caller's cache still holds the old callee, and reads the new buffers with the old layout
(seen: garbage QP bounds and a walk that differed from run to run). So at import
(:mod:`robots`), the digest of every kernel source of the package is compared with the one
stored beside the cache; when they differ, every cached kernel of the package is dropped
(recompiled once, then cached again).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["kernel_digest", "drop_stale_kernel_cache"]

_STAMP = "numba-kernels.sha256"


def kernel_digest(root: Path) -> str:
    """SHA-256 over the ``.py`` files under ``root`` that define numba kernels (their
    relative paths and contents, in sorted order)."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        text = path.read_bytes()
        if b"numba.njit" in text:
            h.update(path.relative_to(root).as_posix().encode() + b"\0" + text)
    return h.hexdigest()


def drop_stale_kernel_cache(root: Path) -> bool:
    """Delete numba's index and data files (``*.nbi``, ``*.nbc``) under ``root``'s
    ``__pycache__`` folders when the kernels' sources changed since the stamp in
    ``root/__pycache__`` was written, then write the stamp; True when it dropped them.
    Nothing happens where the package cannot be written (numba then caches elsewhere, and
    an installed package's files change together)."""
    cache = root / "__pycache__"
    stamp = cache / _STAMP
    digest = kernel_digest(root)
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for pattern in ("*.nbi", "*.nbc"):
            for path in root.rglob(f"__pycache__/{pattern}"):
                path.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        tmp = stamp.with_suffix(f".{hashlib.sha256(digest.encode()).hexdigest()[:8]}.tmp")
        tmp.write_text(digest)
        tmp.replace(stamp)  # atomic: a parallel worker sees the old stamp or the new one
    except OSError:
        return False
    return True
