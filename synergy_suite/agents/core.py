"""Acme-shaped interfaces, written here (dm-acme pins old JAX and has no wheels).

Actor: acts in one environment and records what it saw. Learner: turns batches of
episodes into new parameters and serves them (a VariableSource). VariableClient:
the actor's handle on a source, pulling parameters every `update_period` calls.
EnvironmentLoop: reset, observe_first, then select_action / step / observe until
the episode ends. One deviation from Acme: an on-policy learner is handed each
iteration's episodes (`step(episodes)`) instead of pulling from a replay dataset.
"""

import abc
import dataclasses
from typing import Any, Dict, List, Optional, Sequence

import dm_env
import numpy as np


@dataclasses.dataclass
class Episode:
    """One episode as the learner needs it."""
    observations: np.ndarray  # (T + 1, obs_dim): includes the final observation
    actions: np.ndarray  # (T, act_dim)
    rewards: np.ndarray  # (T,)
    terminated: bool  # a true termination (bootstrap 0), not a time-limit truncation
    success: bool  # the task's own verdict, if it has one
    seed: int  # the per-episode seed it was collected with
    outcome: str = ""  # the task's episode_outcome (where it failed), if it has one

    @property
    def length(self) -> int:
        return len(self.rewards)

    @property
    def episode_return(self) -> float:
        return float(np.sum(self.rewards))


class VariableSource(abc.ABC):
    @abc.abstractmethod
    def get_variables(self, names: Sequence[str]) -> List[Any]:
        """The current values of the named variables (plain NumPy, picklable)."""


class Learner(VariableSource):
    @abc.abstractmethod
    def step(self, episodes: Sequence[Episode]) -> Dict[str, float]:
        """One update from a batch of episodes; returns metrics."""

    @abc.abstractmethod
    def save(self) -> Dict[str, Any]:
        """Everything needed to continue exactly where this learner is."""

    @abc.abstractmethod
    def restore(self, state: Dict[str, Any]):
        """The inverse of save()."""


class Actor(abc.ABC):
    @abc.abstractmethod
    def select_action(self, observation) -> np.ndarray:
        ...

    @abc.abstractmethod
    def observe_first(self, timestep: dm_env.TimeStep):
        ...

    @abc.abstractmethod
    def observe(self, action: np.ndarray, next_timestep: dm_env.TimeStep):
        ...

    @abc.abstractmethod
    def update(self, wait: bool = False):
        """Pull fresh parameters from the variable source."""


class VariableClient:
    """Caches variables from a source; refreshes every `update_period` updates."""

    def __init__(self, source: VariableSource, names: Sequence[str], update_period: int = 1):
        self._source, self._names, self._period = source, list(names), update_period
        self._calls = 0
        self._values: Optional[List[Any]] = None

    def update(self, wait: bool = False):
        if self._values is None or wait or self._calls % self._period == 0:
            self._values = self._source.get_variables(self._names)
        self._calls += 1

    @property
    def params(self) -> List[Any]:
        if self._values is None:
            self.update(wait=True)
        return self._values


class StaticSource(VariableSource):
    """A fixed snapshot, for actors that live in another process."""

    def __init__(self, variables: Dict[str, Any]):
        self._variables = variables

    def get_variables(self, names):
        return [self._variables[name] for name in names]


class EnvironmentLoop:
    """Runs an actor in an environment, one episode at a time."""

    def __init__(self, environment: dm_env.Environment, actor: Actor):
        self._environment, self._actor = environment, actor

    def run_episode(self) -> dm_env.TimeStep:
        timestep = self._environment.reset()
        self._actor.observe_first(timestep)
        while not timestep.last():
            action = self._actor.select_action(timestep.observation)
            timestep = self._environment.step(action)
            self._actor.observe(action, timestep)
        return timestep
