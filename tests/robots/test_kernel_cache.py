"""numba's cache of the package's kernels is dropped when any kernel source changes (numba
keys each kernel on its own file, so a kernel that compiles in another file's would keep
the old code)."""

from __future__ import annotations

from pathlib import Path

from robots.kernel_cache import drop_stale_kernel_cache, kernel_digest


def _package(root: Path) -> Path:
    (root / "sub" / "__pycache__").mkdir(parents=True)
    (root / "sub" / "kernel.py").write_text("import numba\n@numba.njit\ndef f(x):\n    return x\n")
    (root / "plain.py").write_text("X = 1\n")
    return root / "sub" / "__pycache__" / "kernel.f-3.py311.nbi"


def test_a_changed_kernel_source_drops_the_cached_kernels(tmp_path):
    index = _package(tmp_path)
    index.write_bytes(b"old")
    assert drop_stale_kernel_cache(tmp_path)  # no stamp yet: dropped
    assert not index.exists()
    index.write_bytes(b"compiled")
    assert not drop_stale_kernel_cache(tmp_path)  # unchanged sources: kept
    assert index.exists()
    (tmp_path / "plain.py").write_text("X = 2\n")  # not a kernel source
    assert not drop_stale_kernel_cache(tmp_path)
    kernel = tmp_path / "sub" / "kernel.py"
    kernel.write_text(kernel.read_text().replace("return x", "return 2 * x"))
    assert drop_stale_kernel_cache(tmp_path)
    assert not index.exists()


def test_the_digest_covers_kernel_files_only(tmp_path):
    _package(tmp_path)
    before = kernel_digest(tmp_path)
    (tmp_path / "plain.py").write_text("X = 3\n")
    assert kernel_digest(tmp_path) == before
    (tmp_path / "sub" / "kernel.py").write_text("import numba\n@numba.njit\ndef g():\n    pass\n")
    assert kernel_digest(tmp_path) != before
