"""Residual control: the policy's action corrects a scripted plan's action.

Why: cloning a scripted teacher loses much of it (docs/findings.md): a 64x64
network does not reproduce the plan's per-episode inverse kinematics to the
centimetre a grasp needs. In
residual policy learning (Silver et al. 2018, Johannink et al. 2019) the
environment runs the plan and the policy adds to its action, so a policy whose
output is zero is the teacher, and NPG improves on the teacher itself rather
than on its clone. The sum acts in the task's own action space (for `synergy`:
z plus the arm and wrist commands), clipped to its spec.

The plan reads the object's pose from physics, as the scripted policy always
does. The policy observes that pose too (object_orientation, palm_to_object),
so the base action is a function of what the policy sees and of the episode's
step count (time_fraction, which residual runs should observe).
"""

import dm_env
import numpy as np
from dm_env import specs


class ResidualEnvironment(dm_env.Environment):
    """A relocate environment whose action is added to its scripted plan's.

    The residual's bounds are the width of the task's spec on either side (for
    [-1, 1]: [-2, 2]), so it can move the plan's action anywhere in the spec.
    Everything else (physics, task, random_state, observations) is the wrapped
    environment's.
    """

    def __init__(self, env, plan):
        from synergy_suite.experts import plans
        self._env = env
        self._expert = plans.ScriptedRelocatePolicy(env, plan)
        self._plan = plan
        spec = env.action_spec()
        self._low = np.broadcast_to(spec.minimum, spec.shape).astype(np.float64)
        self._high = np.broadcast_to(spec.maximum, spec.shape).astype(np.float64)
        width = self._high - self._low
        self._spec = specs.BoundedArray(spec.shape, np.float64, -width, width,
                                        name="residual")
        self._base = None

    @property
    def plan(self):
        return self._plan

    @property
    def base_action(self) -> np.ndarray:
        """The plan's action for the current step (the residual is added to it)."""
        if self._base is None:
            raise RuntimeError("reset the environment first: the plan starts at reset")
        return self._base.copy()

    def _plan_step(self, timestep):
        self._base = None if timestep.last() else np.clip(
            self._expert(timestep), self._low, self._high)
        return timestep

    def reset(self) -> dm_env.TimeStep:
        return self._plan_step(self._env.reset())

    def step(self, action) -> dm_env.TimeStep:
        if self._base is None:
            return self.reset()  # as composer does after an episode's last step
        action = np.asarray(action, np.float64)
        if action.shape != self._spec.shape:
            raise ValueError(f"residual action must have shape {self._spec.shape}, got "
                             f"{action.shape}")
        if not np.isfinite(action).all():
            bad = np.flatnonzero(~np.isfinite(action)).tolist()
            raise ValueError(f"non-finite residual action at indices {bad}: "
                             f"{action[bad].tolist()}")
        return self._plan_step(self._env.step(
            np.minimum(np.maximum(self._base + action, self._low), self._high)))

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
