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

from synergy_suite.tasks import action_wrappers


class ResidualEnvironment(action_wrappers.OffsetActionEnvironment):
    """A relocate environment whose action is added to its scripted plan's.

    The residual's bounds are the width of the task's spec on either side (for
    [-1, 1]: [-2, 2]), so it can move the plan's action anywhere in the spec.
    Everything else (physics, task, random_state, observations) is the wrapped
    environment's.
    """

    kind = "residual"

    def __init__(self, env, plan):
        from synergy_suite.experts import plans
        super().__init__(env)
        self._expert = plans.ScriptedRelocatePolicy(env, plan)
        self._plan = plan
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
        self._base = None if timestep.last() else self._clipped(self._expert(timestep))
        return timestep

    def reset(self) -> dm_env.TimeStep:
        return self._plan_step(self._env.reset())

    def step(self, action) -> dm_env.TimeStep:
        if self._base is None:
            return self.reset()  # as composer does after an episode's last step
        action = self._checked(action)
        return self._plan_step(self._env.step(self._clipped(self._base + action)))
