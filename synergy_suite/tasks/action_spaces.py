"""Action spaces: how a policy's action becomes the hand's 30 actuator controls.

A task takes an action space by name. Each is a small object with the policy's
action spec and a `to_control` map; the synergy spaces of later issues plug in
here beside `joints`.
"""

import abc
import math
from typing import Dict, Sequence, Type

import numpy as np
from dm_env import specs


class ActionSpace(abc.ABC):
    """Maps a policy action to actuator controls; knows nothing of physics."""

    name: str

    def __init__(self, control_ranges: np.ndarray, actuator_names: Sequence[str]):
        control_ranges = np.asarray(control_ranges, np.float64)
        self._low, self._high = control_ranges[:, 0], control_ranges[:, 1]
        self._mid = (self._low + self._high) / 2
        self._half_range = (self._high - self._low) / 2
        self._actuator_names = tuple(actuator_names)
        self._spec = self._make_spec()

    def action_spec(self) -> specs.BoundedArray:
        """What the policy outputs (built once: specs are costly to construct)."""
        return self._spec

    @abc.abstractmethod
    def _make_spec(self) -> specs.BoundedArray:
        """The action spec of this space."""

    @abc.abstractmethod
    def to_control(self, action: np.ndarray) -> np.ndarray:
        """Actuator controls (one per actuator, inside their ranges)."""

    def validate(self, action) -> np.ndarray:
        """The action as a float array, or a ValueError naming what is wrong."""
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self._spec.shape:
            raise ValueError(f"{self.name} action must have shape {self._spec.shape}, "
                             f"got {action.shape}")
        # One BLAS call first (cheaper than isfinite().all() on every step): a . a
        # is finite unless an entry is NaN or inf, or a huge finite entry
        # overflows, which the exact second check lets through.
        if not math.isfinite(action @ action) and not np.isfinite(action).all():
            bad = np.flatnonzero(~np.isfinite(action)).tolist()
            raise ValueError(f"non-finite {self.name} action at indices {bad}: "
                             f"{action[bad].tolist()}")
        return action


class JointActionSpace(ActionSpace):
    """DAPG's normalized joint commands: ctrl = mid + a * half_range, a in [-1, 1].

    Values outside [-1, 1] are clipped, as DAPG does.
    """

    name = "joints"

    def _make_spec(self):
        return specs.BoundedArray(
            shape=self._mid.shape, dtype=np.float64, minimum=-1.0, maximum=1.0,
            name="\t".join(self._actuator_names))

    def to_control(self, action):
        # minimum(maximum()) is np.clip without its dispatch overhead.
        return self._mid + np.minimum(np.maximum(action, -1.0), 1.0) * self._half_range

    def from_control(self, control) -> np.ndarray:
        """The normalized action that commands `control` (inverse of to_control)."""
        return (np.asarray(control) - self._mid) / self._half_range


ACTION_SPACES: Dict[str, Type[ActionSpace]] = {JointActionSpace.name: JointActionSpace}


def check_name(name: str) -> str:
    """`name` if it is a known action space, else a ValueError listing them."""
    if name not in ACTION_SPACES:
        raise ValueError(f"unknown action space {name!r}; known: "
                         f"{', '.join(sorted(ACTION_SPACES))}")
    return name


def make(name: str, control_ranges, actuator_names, **kwargs) -> ActionSpace:
    return ACTION_SPACES[check_name(name)](control_ranges, actuator_names, **kwargs)
