"""Workers end with the process that started them, also when it is killed."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from gains_gym.worker_pool import worker_pool

SCRIPT = textwrap.dedent(
    """
    import os, sys, time
    sys.path.insert(0, {root!r})
    from gains_gym.worker_pool import worker_pool

    def job(folder):
        open(os.path.join(folder, str(os.getpid())), "w").close()
        time.sleep(120)

    if __name__ == "__main__":
        with worker_pool(2) as pool:
            list(pool.map(job, [sys.argv[1]] * 2))
    """
)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is dead
        return f.read().rsplit(")", 1)[1].split()[0] != "Z"


def _square(x):
    return x * x


def test_a_pool_computes_its_jobs():
    with worker_pool(2) as pool:
        assert list(pool.map(_square, range(5))) == [0, 1, 4, 9, 16]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux's")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_killing_the_starting_process_ends_its_workers(tmp_path, sig):
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    script = tmp_path / "pool.py"
    script.write_text(SCRIPT.format(root=root))
    folder = tmp_path / "pids"
    folder.mkdir()
    main = subprocess.Popen([sys.executable, str(script), str(folder)])
    try:
        deadline = time.monotonic() + 60
        while len(os.listdir(folder)) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        workers = [int(p) for p in os.listdir(folder)]
        assert len(workers) == 2 and all(_alive(p) for p in workers)
        main.send_signal(sig)
        main.wait(timeout=30)
        deadline = time.monotonic() + 30
        while any(_alive(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(p) for p in workers)
    finally:
        if main.poll() is None:
            main.kill()
        for p in os.listdir(folder):
            try:
                os.kill(int(p), signal.SIGKILL)
            except ProcessLookupError:
                pass
