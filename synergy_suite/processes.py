"""Worker process pools that Ctrl-C and SIGTERM stop cleanly, for actors and searches.

Workers are spawned (JAX is not fork-safe) and ignore SIGINT: Ctrl-C reaches the
whole process group, and the main process alone handles it, stopping the workers,
so none prints a KeyboardInterrupt traceback of its own.
"""

import concurrent.futures
import contextlib
import multiprocessing
import signal
from typing import Callable, Tuple


def _initialize(initializer, initargs):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    initializer(*initargs)


def spawn_pool(workers: int, initializer: Callable,
               initargs: Tuple = ()) -> concurrent.futures.ProcessPoolExecutor:
    """`workers` spawned processes, each running `initializer(*initargs)` once."""
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
        initializer=_initialize, initargs=(initializer, initargs))


def stop_pool(pool: concurrent.futures.ProcessPoolExecutor, terminate: bool = False):
    """Shuts `pool` down: after its running tasks, or with `terminate` at once (an
    interrupted run: the workers are killed mid-task and reaped)."""
    if not terminate:
        pool.shutdown(wait=True, cancel_futures=True)
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(timeout=10)
    # The pool's manager thread closes its wake-up pipe when it sees the workers gone;
    # concurrent.futures' exit hook writes to that pipe, and if the two race the exit
    # prints an "OSError: Bad file descriptor" traceback. Wait for the thread first.
    if manager is not None:
        manager.join(timeout=10)


def _no_setup():
    pass


@contextlib.contextmanager
def worker_pool(workers: int, initializer: Callable = _no_setup, initargs: Tuple = ()):
    """A spawn_pool for a `with` block: shut down after its tasks on a normal exit,
    terminated at once on any exception (Ctrl-C, SIGTERM), so no worker outlives it."""
    pool = spawn_pool(workers, initializer, initargs)
    try:
        yield pool
    except BaseException:
        stop_pool(pool, terminate=True)
        raise
    stop_pool(pool)
