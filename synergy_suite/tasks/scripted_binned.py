"""A scripted teacher whose plan is a function of the object's initial yaw.

Why: how often a plan lifts the camera or the hammer depends strongly on how
the object lies (the camera joints teacher: 81 % of the episodes with the
object's yaw in [-90, -45) degrees, 0 % in [0, 45)), and different plans suit
different yaws. The lookahead teacher exploits that per episode but follows
a choice the policy cannot see, and its clones got worse. Here the choice is
a step function of something the policy observes (the object's orientation):
the full turn is cut into equal yaw bins, and each bin has one plan, chosen by
trial (agents/npg/teacher.py).
"""

import dataclasses
import math
from typing import Dict, Optional, Tuple

import numpy as np

from synergy_suite.tasks import scripted_policy


def yaw_bin(yaw: float, bins: int) -> int:
    """Which of `bins` equal sectors of the full turn, starting at -pi, holds `yaw`."""
    return int((yaw + math.pi) % (2 * math.pi) / (2 * math.pi) * bins) % bins


@dataclasses.dataclass(frozen=True)
class YawBinnedPlan:
    """`plans[choice[k]]` runs the episodes whose object starts in yaw bin k."""
    plans: Tuple[scripted_policy.RelocatePlan, ...]
    choice: Tuple[int, ...]

    def __post_init__(self):
        if not self.plans or not self.choice:
            raise ValueError("a yaw-binned plan needs plans and at least one bin")
        bad = [c for c in self.choice if not 0 <= c < len(self.plans)]
        if bad:
            raise ValueError(f"yaw bins choose plans {bad}; there are {len(self.plans)}")

    @property
    def bins(self) -> int:
        return len(self.choice)


class YawBinnedPolicy:
    """Callable from a TimeStep to an action of `env`'s action space: at each first
    TimeStep it reads the object's yaw and follows that bin's scripted plan."""

    def __init__(self, env, binned: YawBinnedPlan):
        self._env, self._binned = env, binned
        self._policies: Dict[int, scripted_policy.ScriptedRelocatePolicy] = {}
        self._policy: Optional[scripted_policy.ScriptedRelocatePolicy] = None
        self.plan_index: Optional[int] = None  # the current episode's plan

    def __call__(self, timestep) -> np.ndarray:
        if timestep.first():
            quaternion = self._env.task.prop.get_pose(self._env.physics)[1]
            yaw = scripted_policy.object_yaw(quaternion)
            self.plan_index = self._binned.choice[yaw_bin(yaw, self._binned.bins)]
            if self.plan_index not in self._policies:
                self._policies[self.plan_index] = scripted_policy.ScriptedRelocatePolicy(
                    self._env, self._binned.plans[self.plan_index])
            self._policy = self._policies[self.plan_index]
        return self._policy(timestep)
