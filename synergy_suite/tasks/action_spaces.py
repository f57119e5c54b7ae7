"""Action spaces: how a policy's action becomes the hand's 30 actuator controls.

A task takes an action space by name. Each is a small object with the policy's
action spec and a `to_control` map:
- `joints`: the 30 normalized actuator commands (the paper's standard DRL);
- `synergy`: a latent z plus the 8 arm and wrist commands; the fingers get
  R(z), the regressor of the object's synergy bundle (the paper's method);
- `synergy_grip`: `synergy` plus a grip g that runs from the open hand through
  R(z) to a squeeze beyond it (our extension: R(z) decodes first-contact poses only);
- `pca`: 4 joint-angle PCA synergies (eigengrasps) plus arm and wrist.
Every policy output is in [-1, 1] (clipped), scaled to the range the synergy
coordinates took on the training data. Decoding runs in NumPy.
"""

import abc
import math
from typing import Callable, Dict, Optional, Sequence, Type

import mujoco
import numpy as np
from dm_env import specs

try:  # The clip ufunc itself: np.clip's Python dispatch costs 5x the clipping.
    from numpy._core.umath import clip as _clip
except ImportError:  # numpy < 2
    from numpy.core.umath import clip as _clip


class ActionSpace(abc.ABC):
    """Maps a policy action to actuator controls; knows nothing of physics."""

    name: str

    def __init__(self, control_ranges: np.ndarray, actuator_names: Sequence[str],
                 object_name: Optional[str] = None, synergy_dir=None):
        control_ranges = np.asarray(control_ranges, np.float64)
        self._low, self._high = control_ranges[:, 0], control_ranges[:, 1]
        self._mid = (self._low + self._high) / 2
        self._half_range = (self._high - self._low) / 2
        self._actuator_names = tuple(actuator_names)
        self._spec = self._make_spec()
        self._shape = self._spec.shape
        self._zeros = np.zeros(self._shape)

    def action_spec(self) -> specs.BoundedArray:
        """What the policy outputs (built once: specs are costly to construct)."""
        return self._spec

    @abc.abstractmethod
    def _make_spec(self) -> specs.BoundedArray:
        """The action spec of this space."""

    @property
    def bundle_fingerprint(self) -> Optional[str]:
        """The synergy bundle's fingerprint (SynergyDecoder.fingerprint) for the spaces
        that decode one, else None."""
        decoder = getattr(self, "decoder", None)
        return None if decoder is None else decoder.fingerprint

    @abc.abstractmethod
    def to_control(self, action: np.ndarray) -> np.ndarray:
        """Actuator controls (one per actuator, inside their ranges)."""

    def control_into(self, action: np.ndarray, out: np.ndarray) -> None:
        """Writes to_control(action) into `out` (e.g. a view of MuJoCo's ctrl), the same
        values. Why: a space that computes in place skips a temporary and its copy on
        every control step."""
        out[...] = self.to_control(action)

    def controller(self, out: np.ndarray) -> Callable[[np.ndarray], None]:
        """A function that validates an action and writes its controls into `out`:
        validate then control_into, in one call. Why: an environment calls it on
        every control step, and each Python call and attribute lookup it saves
        is time the physics step waits for."""
        validate, control_into = self.validate, self.control_into

        def write(action):
            control_into(validate(action), out)
        return write

    def arm_action(self, arm_and_wrist_control) -> np.ndarray:
        """The normalized action part that commands these 8 arm and wrist controls.

        Every space puts the arm and wrist last, normalized as DAPG does, so a
        scripted controller can steer the arm the same way in all of them.
        """
        control = np.asarray(arm_and_wrist_control, np.float64)
        k = ARM_AND_WRIST
        return (np.clip(control, self._low[:k], self._high[:k]) - self._mid[:k]) / (
            self._half_range[:k])

    def validate(self, action) -> np.ndarray:
        """The action as a float array, or a ValueError naming what is wrong."""
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self._shape:
            raise ValueError(f"{self.name} action must have shape {self._shape}, "
                             f"got {action.shape}")
        # One BLAS call (a quarter of isfinite().all() on every step): a . 0 is 0
        # unless an entry is NaN or inf, and it cannot overflow.
        if not math.isfinite(action.dot(self._zeros)):
            bad = np.flatnonzero(~np.isfinite(action)).tolist()
            raise ValueError(f"non-finite {self.name} action at indices {bad}: "
                             f"{action[bad].tolist()}")
        return action


class JointActionSpace(ActionSpace):
    """DAPG's normalized joint commands: ctrl = mid + a * half_range, a in [-1, 1].

    Values outside [-1, 1] are clipped, as DAPG does.
    """

    name = "joints"

    def __init__(self, control_ranges, actuator_names, **kwargs):
        super().__init__(control_ranges, actuator_names, **kwargs)
        self._ones = np.ones(self._shape)
        self._minus_ones = -self._ones

    def _make_spec(self):
        return specs.BoundedArray(
            shape=self._mid.shape, dtype=np.float64, minimum=-1.0, maximum=1.0,
            name="\t".join(self._actuator_names))

    def to_control(self, action):
        return self._mid + _clip(action, -1.0, 1.0) * self._half_range

    def control_into(self, action, out):
        # (clip * half) + mid: to_control's sums (IEEE addition commutes), in place;
        # array bounds clip in half the time of scalar ones (no conversion per call).
        _clip(action, self._minus_ones, self._ones, out)
        out *= self._half_range
        out += self._mid

    def controller(self, out):
        # validate and control_into inlined; any bad action goes to validate's errors.
        asarray, float64, isfinite = np.asarray, np.float64, math.isfinite
        shape, zeros, validate = self._shape, self._zeros, self.validate
        low, high, half_range, mid = self._minus_ones, self._ones, self._half_range, self._mid
        multiply, add = np.multiply, np.add

        def write(action):
            action = asarray(action, float64)
            if action.shape != shape or not isfinite(action.dot(zeros)):
                validate(action)  # raises the ValueError naming the problem
            _clip(action, low, high, out)
            multiply(out, half_range, out)
            add(out, mid, out)
        return write

    def from_control(self, control) -> np.ndarray:
        """The normalized action that commands `control` (inverse of to_control)."""
        return (np.asarray(control) - self._mid) / self._half_range


ARM_AND_WRIST = 8  # the first 8 actuators: arm mount (6) and wrist (2)


class _SynergyBase(ActionSpace):
    """Shared by the synergy spaces: [synergy coordinates..., arm and wrist (8)]."""

    def __init__(self, control_ranges, actuator_names, object_name=None, synergy_dir=None):
        from synergy_suite.models import decoder as decoder_lib  # NumPy only
        if object_name is None:
            raise ValueError(f"the {self.name} action space needs the object's name to find "
                             "its synergy bundle")
        directory = (decoder_lib.default_bundle_dir(object_name) if synergy_dir is None
                     else _bundle_in(synergy_dir, object_name))
        self.decoder = decoder_lib.load_decoder(directory, object_name)
        self.bundle_dir = directory
        super().__init__(control_ranges, actuator_names)
        self._finger_low = self._low[ARM_AND_WRIST:]
        self._finger_high = self._high[ARM_AND_WRIST:]
        self._arm_mid = self._mid[:ARM_AND_WRIST].copy()
        self._arm_half_range = self._half_range[:ARM_AND_WRIST].copy()
        self._open = np.clip(0.0, self._finger_low, self._finger_high)  # DAPG's open hand
        # The decoder's input vector holds the whole clipped action: one clip per step
        # serves the synergy coordinates, the grip and the arm.
        self._decode = self._make_decoder(width=self._shape[0])
        self._unit_action = self._decode.inputs
        self._unit_synergy = self._unit_action[:self.synergy_size]
        # The arm's commands from the same vector in one product: mid + u half per row
        # (the same bits as the NumPy sums: the other terms are exact zeros).
        self._arm_rows = np.zeros((ARM_AND_WRIST, len(self._decode.input_vector)))
        arm_columns = np.arange(self.synergy_size, self.synergy_size + ARM_AND_WRIST)
        self._arm_rows[np.arange(ARM_AND_WRIST), arm_columns] = self._arm_half_range
        self._arm_rows[:, -1] = self._arm_mid
        self._out = None  # the control array of the last call, and its two views

    synergy_size: int

    def _make_spec(self):
        names = [f"synergy_{i}" for i in range(self.synergy_size)] + list(
            self._actuator_names[:ARM_AND_WRIST])
        return specs.BoundedArray(shape=(len(names),), dtype=np.float64, minimum=-1.0,
                                  maximum=1.0, name="\t".join(names))

    def _make_decoder(self, width: int):
        """The UnitDecoder of this space's synergy coordinates, inputs `width` wide."""
        raise NotImplementedError

    def _fingers_into(self, out: np.ndarray) -> None:
        """The 22 finger joint targets of the clipped action in `_unit_action`, before
        clipping to their ranges, written into `out` (22,)."""
        self._decode.from_inputs(out)

    def finger_targets(self, synergy_action) -> np.ndarray:
        """The 22 finger controls this synergy action commands (inside their ranges)."""
        self._unit_action[:] = 0.0  # the arm's entries: finite (their weights are zero)
        _clip(np.asarray(synergy_action, np.float64), -1.0, 1.0, out=self._unit_synergy)
        fingers = np.empty(len(self._finger_low))
        self._fingers_into(fingers)
        return _clip(fingers, self._finger_low, self._finger_high, out=fingers)

    @property
    def open_fingers(self) -> np.ndarray:
        """DAPG's open hand: the finger controls of the home pose."""
        return self._open.copy()

    @property
    def finger_ranges(self) -> np.ndarray:
        """(22, 2) control range of each finger actuator."""
        return np.stack([self._finger_low, self._finger_high], axis=1)

    def to_control(self, action):
        control = np.empty(len(self._low))
        self.control_into(self.validate(action), control)
        return control

    def control_into(self, action, out):
        # Callers pass finite actions (validate): a NaN kept in the decoder's input
        # would poison every later decode through its zero weights.
        _clip(action, -1.0, 1.0, out=self._unit_action)
        if out is not self._out:  # an environment passes the same array every step
            self._out, self._out_arm, self._out_fingers = (
                out, out[:ARM_AND_WRIST], out[ARM_AND_WRIST:])
        mujoco.mju_mulMatVec(self._out_arm, self._arm_rows, self._decode.input_vector)
        fingers = self._out_fingers
        self._fingers_into(fingers)
        _clip(fingers, self._finger_low, self._finger_high, out=fingers)


def _bundle_in(synergy_dir, object_name):
    """`synergy_dir` itself if it holds a bundle, else its `<object>_z4` folder."""
    import pathlib
    from synergy_suite.models import decoder as decoder_lib
    root = pathlib.Path(synergy_dir)
    if (root / decoder_lib.DECODER_FILE).exists():
        return root
    return decoder_lib.default_bundle_dir(object_name, root=root)


class SynergyActionSpace(_SynergyBase):
    """[z (z_dim), arm and wrist (8)]: fingers = R(z)."""

    name = "synergy"

    @property
    def synergy_size(self):
        return self.decoder.z_dim

    def _make_decoder(self, width):
        return self.decoder.unit_joint_angles(width=width)


GRIP_SQUEEZE = 1.5  # rad past the grasp pose at grip +1: the grasp synthesizer's squeeze
_GRIP_DEADBAND = 0.05  # rad: a joint R(z) leaves nearer the open hand is not squeezed


class SynergyGripActionSpace(SynergyActionSpace):
    """[z (z_dim), grip g, arm and wrist (8)]: z chooses the grasp, g how far the hand
    is in it. g from -1 to 0 runs from the pre-shape (DAPG's open hand) to R(z), the
    grasp pose at first contact; from 0 to +1 every joint R(z) flexes away from the
    open hand goes up to GRIP_SQUEEZE further. Why the squeeze: position servos press
    only as hard as their targets lead the angles, and the grasp data were held by
    commands that led R(z)'s angles by that squeeze."""

    name = "synergy_grip"

    @property
    def synergy_size(self):
        return self.decoder.z_dim + 1

    def _make_decoder(self, width):
        self._away, self._flexed = np.empty(len(self._open)), np.empty(len(self._open))
        self._deadband = np.full(len(self._open), _GRIP_DEADBAND)  # arrays clip faster
        self._minus_deadband = -self._deadband
        self._grip_index = self.decoder.z_dim
        return self.decoder.unit_joint_angles(minus=self._open, width=width)  # R(z) - open

    def _fingers_into(self, out):
        grip = self._unit_action.item(self._grip_index)
        away = self._decode.from_inputs(self._away)
        if grip <= 0.0:
            mujoco.mju_addScl(out, self._open, away, 1.0 + grip)
            return
        # sign(away) where |away| > the deadband, else 0: the sign of what lies beyond it
        flexed = _clip(away, self._minus_deadband, self._deadband, out=self._flexed)
        np.sign(np.subtract(away, flexed, out=flexed), out=flexed)
        mujoco.mju_addScl(out, away, flexed, grip * GRIP_SQUEEZE)
        out += self._open


class EigengraspActionSpace(_SynergyBase):
    """[4 eigengrasp coefficients, arm and wrist (8)]: fingers = mean + c V."""

    name = "pca"

    @property
    def synergy_size(self):
        return len(self.decoder.pca_components)

    def _make_decoder(self, width):
        return self.decoder.unit_eigengrasp_angles(width=width)


ACTION_SPACES: Dict[str, Type[ActionSpace]] = {
    space.name: space for space in (JointActionSpace, SynergyActionSpace,
                                    SynergyGripActionSpace, EigengraspActionSpace)}


def check_name(name: str) -> str:
    """`name` if it is a known action space, else a ValueError listing them."""
    if name not in ACTION_SPACES:
        raise ValueError(f"unknown action space {name!r}; known: "
                         f"{', '.join(sorted(ACTION_SPACES))}")
    return name


def make(name: str, control_ranges, actuator_names, **kwargs) -> ActionSpace:
    return ACTION_SPACES[check_name(name)](control_ranges, actuator_names, **kwargs)
