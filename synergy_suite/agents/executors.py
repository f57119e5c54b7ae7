"""Where actors run: this process, local processes or a Ray cluster, one interface.

An executor collects one iteration's episodes: `collect(snapshot, seeds)` returns
them in seed order, whatever ran where. Each worker builds its environment once
from a picklable factory. A worker that dies is replaced and its episodes are
collected again (the per-episode seeds make the redo identical), and the log
says so.
"""

import abc
import concurrent.futures
from typing import Any, Callable, Dict, List, Sequence

from absl import logging

from synergy_suite import processes
from synergy_suite.agents import core
from synergy_suite.agents.npg import acting

MAX_RESTARTS = 3


def _chunks(items: Sequence, count: int) -> List[list]:
    count = max(1, min(count, len(items)))
    return [list(items[i::count]) for i in range(count)]


class Executor(abc.ABC):
    @abc.abstractmethod
    def collect(self, snapshot: Dict[str, Any], seeds: Sequence[int],
                deterministic: bool = False) -> List[core.Episode]:
        """One episode per seed, returned in the order of `seeds`."""

    def close(self, terminate: bool = False):
        """Releases the actors; `terminate`: without waiting for running episodes."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LocalExecutor(Executor):
    """Runs every episode in this process (debugging, tests, evaluation)."""

    def __init__(self, env_factory: Callable[[], Any]):
        self._env = env_factory()

    def collect(self, snapshot, seeds, deterministic=False):
        results = acting.collect(self._env, snapshot, list(enumerate(seeds)), deterministic)
        return [episode for _, episode in sorted(results, key=lambda r: r[0])]


# ---- local processes -------------------------------------------------------------------
_WORKER_ENV = None


def _init_worker(env_factory):
    global _WORKER_ENV  # one environment per worker process, built once
    _WORKER_ENV = env_factory()


def _worker_collect(snapshot, indexed_seeds, deterministic):
    return acting.collect(_WORKER_ENV, snapshot, indexed_seeds, deterministic)


class ProcessExecutor(Executor):
    """`num_actors` worker processes on this machine (spawned: JAX is not fork-safe)."""

    def __init__(self, env_factory: Callable[[], Any], num_actors: int):
        self._factory, self._num_actors = env_factory, num_actors
        self._pool = self._new_pool()
        self.restarts = 0

    def _new_pool(self):
        return processes.spawn_pool(self._num_actors, _init_worker, (self._factory,))

    def collect(self, snapshot, seeds, deterministic=False):
        pending = _chunks(list(enumerate(seeds)), self._num_actors * 2)
        done: Dict[int, core.Episode] = {}
        for attempt in range(MAX_RESTARTS + 1):
            futures = {self._pool.submit(_worker_collect, snapshot, chunk, deterministic): i
                       for i, chunk in enumerate(pending)}
            failed = []
            for future in concurrent.futures.as_completed(futures):
                try:
                    done.update(dict(future.result()))
                except concurrent.futures.process.BrokenProcessPool:
                    failed.append(pending[futures[future]])
            if not failed:
                return [done[i] for i in range(len(seeds))]
            lost = sum(len(chunk) for chunk in failed)
            logging.warning("an actor process died; restarting the pool and collecting "
                            "%d episode(s) again (restart %d of %d)", lost, attempt + 1,
                            MAX_RESTARTS)
            self.restarts += 1
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()
            pending = failed
        raise RuntimeError(f"actor processes kept dying ({MAX_RESTARTS} restarts); "
                           "see the log above")

    def close(self, terminate: bool = False):
        processes.stop_pool(self._pool, terminate)


# ---- Ray -------------------------------------------------------------------------------
class RayExecutor(Executor):
    """`num_actors` Ray actors (on a cluster at `address`, or a local one)."""

    def __init__(self, env_factory: Callable[[], Any], num_actors: int, address: str = ""):
        try:
            import ray
        except ImportError as e:
            raise ImportError("the Ray executor needs Ray: pip install -e '.[ray]'") from e
        self._ray = ray
        if not ray.is_initialized():
            ray.init(address=address or None, include_dashboard=False,
                     log_to_driver=False, ignore_reinit_error=True)
        self._factory, self._num_actors = env_factory, num_actors

        @ray.remote(num_cpus=1, max_restarts=0)
        class RemoteActor:
            def __init__(self, factory):
                self._env = factory()

            def collect(self, snapshot, indexed_seeds, deterministic):
                return acting.collect(self._env, snapshot, indexed_seeds, deterministic)

        self._remote_class = RemoteActor
        self._actors = [RemoteActor.remote(env_factory) for _ in range(num_actors)]
        self.restarts = 0

    def collect(self, snapshot, seeds, deterministic=False):
        ray = self._ray
        pending = _chunks(list(enumerate(seeds)), self._num_actors)
        snapshot_ref = ray.put(snapshot)
        done: Dict[int, core.Episode] = {}
        for attempt in range(MAX_RESTARTS + 1):
            refs = [(i, a.collect.remote(snapshot_ref, chunk, deterministic))
                    for i, (a, chunk) in enumerate(zip(self._actors, pending))]
            failed = []
            for i, ref in refs:
                try:
                    done.update(dict(ray.get(ref)))
                except ray.exceptions.RayActorError:
                    failed.append(i)
            if not failed:
                return [done[i] for i in range(len(seeds))]
            logging.warning("%d Ray actor(s) died; replacing them and collecting their "
                            "episodes again (restart %d of %d)", len(failed), attempt + 1,
                            MAX_RESTARTS)
            self.restarts += 1
            for i in failed:
                self._actors[i] = self._remote_class.remote(self._factory)
            pending = [pending[i] if i in failed else [] for i in range(len(pending))]
        raise RuntimeError(f"Ray actors kept dying ({MAX_RESTARTS} restarts)")

    def close(self, terminate: bool = False):
        for actor in self._actors:
            self._ray.kill(actor)


def make(name: str, env_factory, num_actors: int = 1, ray_address: str = "") -> Executor:
    if name == "local":
        return LocalExecutor(env_factory)
    if name == "process":
        return ProcessExecutor(env_factory, num_actors)
    if name == "ray":
        return RayExecutor(env_factory, num_actors, ray_address)
    raise ValueError(f"unknown executor {name!r}; known: local, process, ray")
