"""The base of environments whose action is added to a base command of the task's.

A residual (on a scripted plan) and an incremental policy (on its last command)
share it: the action's bounds are the width of the task's spec on either side
(for [-1, 1]: [-2, 2]), so one step can reach anywhere in the spec from any base,
and the sum is clipped to the spec. Everything else (physics, task,
random_state) is the wrapped environment's.
"""

import dm_env
import numpy as np
from dm_env import specs


class OffsetActionEnvironment(dm_env.Environment):
    """Wraps `env`; subclasses add their action to a base action of theirs."""

    kind: str  # names the action in errors and in its spec

    def __init__(self, env):
        self._env = env
        spec = env.action_spec()
        self._low = np.broadcast_to(spec.minimum, spec.shape).astype(np.float64)
        self._high = np.broadcast_to(spec.maximum, spec.shape).astype(np.float64)
        width = self._high - self._low
        self._spec = specs.BoundedArray(spec.shape, np.float64, -width, width,
                                        name=self.kind)

    @property
    def wrapped(self):
        """The environment whose actions this one offsets (what a scripted plan acts on)."""
        return self._env

    def _checked(self, action) -> np.ndarray:
        """The action as a float array, or a ValueError naming what is wrong."""
        action = np.asarray(action, np.float64)
        if action.shape != self._spec.shape:
            raise ValueError(f"{self.kind} action must have shape {self._spec.shape}, got "
                             f"{action.shape}")
        if not np.isfinite(action).all():
            bad = np.flatnonzero(~np.isfinite(action)).tolist()
            raise ValueError(f"non-finite {self.kind} action at indices {bad}: "
                             f"{action[bad].tolist()}")
        return action

    def _clipped(self, action) -> np.ndarray:
        return np.minimum(np.maximum(action, self._low), self._high)

    def action_spec(self):
        return self._spec

    def observation_spec(self):
        return self._env.observation_spec()

    def reward_spec(self):
        return self._env.reward_spec()

    def discount_spec(self):
        return self._env.discount_spec()

    def close(self):
        self._env.close()

    def __getattr__(self, name):  # physics, task, random_state, ...
        if name.startswith("__") or name == "_env":
            raise AttributeError(name)
        return getattr(self._env, name)
