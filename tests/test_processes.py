"""Worker pools: an interrupted pool is stopped at once and leaves nothing running."""

import os
import subprocess
import sys
import time

from synergy_suite import processes

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_a_terminated_pool_leaves_no_worker_and_no_manager_thread():
    pool = processes.spawn_pool(2, time.sleep, (0.0,))
    futures = [pool.submit(time.sleep, 60) for _ in range(2)]
    while not all(f.running() for f in futures):
        time.sleep(0.05)
    workers = list(pool._processes.values())
    manager = pool._executor_manager_thread
    started = time.monotonic()
    processes.stop_pool(pool, terminate=True)
    assert time.monotonic() - started < 20  # not after the 60 s tasks
    assert not any(w.is_alive() for w in workers)
    # Its exit hook would otherwise race the thread for the pipe it closes.
    assert not manager.is_alive()


_INTERRUPTED = """
import time
from synergy_suite import cli, processes
try:
    with processes.worker_pool(2) as pool:  # terminated at once on the interrupt
        futures = [pool.submit(time.sleep, 60) for _ in range(2)]
        while not all(f.running() for f in futures):
            time.sleep(0.05)
        raise KeyboardInterrupt
except KeyboardInterrupt:
    cli.exit_interrupted("stopped")
"""


def test_an_interrupted_pool_exits_with_one_line_and_no_traceback():
    for _ in range(3):  # the race it guards against is timing-dependent: try it thrice
        result = subprocess.run([sys.executable, "-c", _INTERRUPTED], cwd=ROOT,
                                capture_output=True, text=True, timeout=120)
        assert result.returncode == 130, result.stderr
        assert result.stderr.strip() == "stopped"
