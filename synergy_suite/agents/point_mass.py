"""A small, fast dm_env task for testing agents: steer a point mass to a goal.

2-D position and velocity, actions are accelerations in [-1, 1]^2, reward is
minus the distance to the goal. Pure NumPy: thousands of steps per millisecond
budget, so agent tests learn in seconds.
"""

import dataclasses

import dm_env
import numpy as np
from dm_env import specs


class PointMass(dm_env.Environment):
    def __init__(self, horizon: int = 50, dt: float = 0.1, seed=None):
        self._horizon, self._dt = horizon, dt
        self.random_state = np.random.RandomState(seed)
        self._t, self._reset_next = 0, True
        self._pos = self._vel = self._goal = np.zeros(2)

    def reset(self):
        self._t, self._reset_next = 0, False
        self._pos = self.random_state.uniform(-1, 1, 2)
        self._vel = np.zeros(2)
        self._goal = self.random_state.uniform(-1, 1, 2)
        return dm_env.restart(self._observation())

    def step(self, action):
        if self._reset_next:
            return self.reset()
        action = np.clip(np.asarray(action, np.float64), -1, 1)
        self._vel = 0.9 * self._vel + self._dt * action
        self._pos = self._pos + self._dt * self._vel
        self._t += 1
        reward = -float(np.linalg.norm(self._pos - self._goal))
        if self._t >= self._horizon:
            self._reset_next = True
            return dm_env.truncation(reward, self._observation())
        return dm_env.transition(reward, self._observation())

    def _observation(self):
        return {"position": self._pos.copy(), "velocity": self._vel.copy(),
                "to_goal": self._goal - self._pos}

    def observation_spec(self):
        return {k: specs.Array((2,), np.float64, k)
                for k in ("position", "velocity", "to_goal")}

    def action_spec(self):
        return specs.BoundedArray((2,), np.float64, -1.0, 1.0, "acceleration")


@dataclasses.dataclass(frozen=True)
class PointMassFactory:
    """Picklable, for actor processes."""
    horizon: int = 50

    def __call__(self):
        return PointMass(self.horizon)
