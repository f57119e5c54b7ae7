"""The NPG actor: a NumPy Gaussian policy acting in one environment.

No JAX here: actor processes import this module only, so they start fast and
spend their time in physics.
"""

from typing import Any, Dict, List, Optional, Sequence, Tuple

import dm_env
import numpy as np

from synergy_suite import portable
from synergy_suite.agents import core
from synergy_suite.tasks.seeding import episode_seeds, seed_environment  # noqa: F401


def flatten_observation(observation) -> np.ndarray:
    """A composer observation dict (ordered) as one float vector."""
    if isinstance(observation, dict):
        return np.concatenate([np.ravel(v) for v in observation.values()]).astype(np.float64)
    return np.asarray(observation, np.float64).ravel()


def observation_size(spec) -> int:
    if isinstance(spec, dict):
        return int(sum(np.prod(s.shape) for s in spec.values()))
    return int(np.prod(spec.shape))


class NumpyPolicy:
    """The GaussianPolicy forward pass in NumPy, from a networks.policy_snapshot."""

    def __init__(self, snapshot: Dict[str, Any]):
        # CPU-independent sums (synergy_suite.portable): episodes replay on any machine.
        self._layers = [portable.Dense(w, b) for w, b in snapshot["weights"]]
        self._std = np.exp(np.asarray(snapshot["log_std"], np.float64))
        self._mean = np.asarray(snapshot["obs_mean"], np.float64)
        self._inv_std = 1.0 / np.asarray(snapshot["obs_std"], np.float64)
        self._clip = float(snapshot["clip"])

    def mean(self, observation: np.ndarray) -> np.ndarray:
        x = np.clip((observation - self._mean) * self._inv_std, -self._clip, self._clip)
        for dense in self._layers[:-1]:
            x = np.tanh(dense(x))
        return self._layers[-1](x)

    def sample(self, observation: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.mean(observation) + self._std * rng.standard_normal(self._std.shape)


class NPGActor(core.Actor):
    """Samples from (or, deterministic, takes the mean of) the current policy."""

    def __init__(self, client: core.VariableClient, deterministic: bool = False):
        self._client = client
        self._deterministic = deterministic
        self._policy: Optional[NumpyPolicy] = None
        self._rng = np.random.default_rng(0)
        self._observations: List[np.ndarray] = []
        self._actions: List[np.ndarray] = []
        self._rewards: List[float] = []

    def seed(self, seed: int):
        """The exploration noise of the next episode."""
        self._rng = np.random.default_rng(seed)

    def update(self, wait: bool = False):
        self._client.update(wait)
        self._policy = NumpyPolicy(self._client.params[0])

    def select_action(self, observation) -> np.ndarray:
        if self._policy is None:
            self.update(wait=True)
        obs = self._observations[-1] if self._observations else flatten_observation(observation)
        if self._deterministic:
            return self._policy.mean(obs)
        return self._policy.sample(obs, self._rng)

    def observe_first(self, timestep: dm_env.TimeStep):
        self._observations = [flatten_observation(timestep.observation)]
        self._actions, self._rewards = [], []

    def observe(self, action, next_timestep: dm_env.TimeStep):
        self._actions.append(np.asarray(action, np.float64))
        self._rewards.append(float(next_timestep.reward))
        self._observations.append(flatten_observation(next_timestep.observation))

    def episode(self, last: dm_env.TimeStep, success: bool, seed: int,
                outcome: str = "") -> core.Episode:
        return core.Episode(
            observations=np.stack(self._observations), actions=np.stack(self._actions),
            rewards=np.array(self._rewards), terminated=bool(last.discount == 0.0),
            success=bool(success), seed=seed, outcome=outcome)


def episode_success(env) -> bool:
    """The task's verdict where it has one (Relocate), else False."""
    task = getattr(env, "task", None)
    return bool(getattr(task, "episode_success", False))


def episode_outcome(env) -> str:
    """Where the episode failed, in the task's words (Relocate.episode_outcome: success,
    no_lift, dropped, ...), else ""."""
    outcome = getattr(getattr(env, "task", None), "episode_outcome", None)
    return "" if outcome is None else str(outcome(env.physics))


def collect(env, snapshot: Dict[str, Any], seeds: Sequence[Tuple[int, Any]],
            deterministic: bool = False) -> List[Tuple[int, core.Episode]]:
    """Run one episode per (index, seed) with a fixed policy snapshot. A seed may be a
    (seed, start state) pair: that episode starts from the state (tasks/start_states.py;
    None: its own initial state)."""
    actor = NPGActor(core.VariableClient(core.StaticSource({"policy": snapshot}), ["policy"]),
                     deterministic=deterministic)
    actor.update(wait=True)
    loop = core.EnvironmentLoop(env, actor)
    out = []
    for index, seed in seeds:
        seed, start = seed if isinstance(seed, tuple) else (seed, None)
        seed_environment(env, seed)
        if start is not None:
            env.task.start_next_episode_at(start)
        actor.seed(seed + 1)
        last = loop.run_episode()
        out.append((index, actor.episode(last, episode_success(env), seed,
                                         episode_outcome(env))))
    return out
