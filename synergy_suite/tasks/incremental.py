"""Incremental commands: the policy's action moves the hand's last command.

Why: in the paper's action spaces a command is an absolute position target, so a
fresh policy (output near zero) commands every joint to the middle of its range.
Started with the object in the hand (a start-state curriculum), its first step
swings the arm away and opens the grip, and no start counts as a success. Here
the action is added to the command in force, so a zero action keeps every servo
at its target: the hand stays where it is and a grip keeps its squeeze (targets
beyond contact, which commanding the fingers to their own angles loses:
results/hold_check.md). The policy observes the command it moves
(`last_command`, in the task's action space), so its input stays Markov.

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

from synergy_suite.tasks.action_spaces import ARM_AND_WRIST

OBSERVATION = "last_command"
_GRID = 5  # points per synergy coordinate of the nearest-fingers grid


class IncrementalEnvironment(dm_env.Environment):
    """A relocate environment whose action is added to its last command.

    The action's bounds are the width of the task's spec on either side (for
    [-1, 1]: [-2, 2]), so one step can reach anywhere in the spec. Everything
    else (physics, task, random_state) is the wrapped environment's; its
    observations gain `last_command`.
    """

    def __init__(self, env, grid: int = _GRID):
        self._env = env
        spec = env.action_spec()
        self._low = np.broadcast_to(spec.minimum, spec.shape).astype(np.float64)
        self._high = np.broadcast_to(spec.maximum, spec.shape).astype(np.float64)
        width = self._high - self._low
        self._spec = specs.BoundedArray(spec.shape, np.float64, -width, width,
                                        name="increment")
        self._grid_size = grid
        self._grid = None  # (synergy points, their decoded fingers / range), built once
        self._command = None

    @property
    def wrapped(self):
        """The environment whose commands this one moves (what a scripted plan acts on)."""
        return self._env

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
            return np.clip(space.from_control(control), self._low, self._high)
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
        action = np.asarray(action, np.float64)
        if action.shape != self._spec.shape:
            raise ValueError(f"incremental action must have shape {self._spec.shape}, got "
                             f"{action.shape}")
        if not np.isfinite(action).all():
            bad = np.flatnonzero(~np.isfinite(action)).tolist()
            raise ValueError(f"non-finite incremental action at indices {bad}: "
                             f"{action[bad].tolist()}")
        self._command = np.minimum(np.maximum(self._command + action, self._low), self._high)
        timestep = self._observe(self._env.step(self._command))
        if timestep.last():
            self._command = None  # the next step resets, as composer's does
        return timestep

    def action_spec(self):
        return self._spec

    def observation_spec(self):
        spec = collections.OrderedDict(self._env.observation_spec())
        spec[OBSERVATION] = specs.Array(self._spec.shape, np.float64, name=OBSERVATION)
        return spec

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
