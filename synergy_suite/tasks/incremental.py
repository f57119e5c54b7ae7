"""Incremental commands: the policy's action moves the hand's last command.

Why: in the paper's action spaces a command is an absolute position target, so a
fresh policy (output near zero) commands every joint to the middle of its range.
Started with the object in the hand (a start-state curriculum), its first step
swings the arm away and opens the grip, and no start counts as a success. Here
the action is added to the command in force, so a zero action keeps every servo
at its target: the hand stays where it is and a grip keeps its squeeze (targets
beyond contact, which commanding the fingers to their own angles would lose). The
policy observes the command it moves (`last_command`, in the task's action space),
so its input stays Markov.

The command of an episode's first step is read from the physics' controls, which
a start state restores with the rest of its snapshot: exact in joint space; in
the synergy spaces the arm and wrist are exact and the synergy coordinates are
the point of a grid whose decoded fingers lie nearest the controls. No plan or
teacher enters the base, so the policy acts alone.
"""

import collections
import itertools

import dm_env
import numpy as np
from dm_env import specs

from synergy_suite.tasks import action_wrappers
from synergy_suite.tasks.action_spaces import ARM_AND_WRIST

OBSERVATION = "last_command"
_GRID = 5  # points per synergy coordinate of the nearest-fingers grid


class IncrementalEnvironment(action_wrappers.OffsetActionEnvironment):
    """A relocate environment whose action is added to its last command.

    The action's bounds are the width of the task's spec on either side (for
    [-1, 1]: [-2, 2]), so one step can reach anywhere in the spec. Everything
    else (physics, task, random_state) is the wrapped environment's; its
    observations gain `last_command`.
    """

    kind = "incremental"

    def __init__(self, env, grid: int = _GRID):
        super().__init__(env)
        self._grid_size = grid
        self._grid = None  # (synergy points, their decoded fingers / range), built once
        self._command = None

    @property
    def command(self) -> np.ndarray:
        """The command in force, in the task's action space."""
        if self._command is None:
            raise RuntimeError("reset the environment first")
        return self._command.copy()

    def command_of_controls(self, control) -> np.ndarray:
        """The action of the task's space that commands `control` (30 actuators)."""
        space = self._env.task.action_space
        control = np.asarray(control, np.float64)
        if space.name == "joints":
            return self._clipped(space.from_control(control))
        if self._grid is None:
            points = np.array(list(itertools.product(
                np.linspace(-1.0, 1.0, self._grid_size), repeat=space.synergy_size)))
            width = space.finger_ranges[:, 1] - space.finger_ranges[:, 0]
            self._grid = (points, np.array([space.finger_targets(p) for p in points]) / width,
                          width)
        points, fingers, width = self._grid
        scaled = control[ARM_AND_WRIST:] / width
        nearest = int(np.argmin(np.sum((fingers - scaled) ** 2, axis=1)))
        return np.concatenate([points[nearest],
                               space.arm_action(control[:ARM_AND_WRIST])])

    def _observe(self, timestep):
        observation = collections.OrderedDict(timestep.observation)
        observation[OBSERVATION] = self._command.copy()
        return timestep._replace(observation=observation)

    def reset(self) -> dm_env.TimeStep:
        timestep = self._env.reset()
        self._command = self.command_of_controls(self._env.physics.data.ctrl)
        return self._observe(timestep)

    def step(self, action) -> dm_env.TimeStep:
        if self._command is None:
            return self.reset()
        action = self._checked(action)
        self._command = self._clipped(self._command + action)
        timestep = self._observe(self._env.step(self._command))
        if timestep.last():
            self._command = None  # the next step resets, as composer's does
        return timestep

    def observation_spec(self):
        spec = collections.OrderedDict(self._env.observation_spec())
        spec[OBSERVATION] = specs.Array(self._spec.shape, np.float64, name=OBSERVATION)
        return spec
