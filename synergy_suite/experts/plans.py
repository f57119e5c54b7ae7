"""A scripted relocation policy that acts through any action space.

Why: before any learning, it measures what each action space allows. One plan
(hover over the object, descend, close the fingers, carry to the target) runs
through every space; the arm is steered the same way in all of them, and only
the fingers differ:
- `joints`: the open hand blends into a scripted power grasp;
- `synergy_grip`: z at the plan's grasp synergy (default: the centre of the
  latent box), grip from the open hand (-1) through R(z) to the squeeze (+1);
- `synergy`, `pca`: these spaces decode no open hand, so the coordinates move
  from the most open pose the space can decode (searched on a grid over
  [-1, 1]^k) to the grasp synergy.
A grasp-aligned plan also presents the hand as the grasp data saw it: turned
to the object's yaw and set back by the object's own distance.
It reads the object and target positions from physics (privileged state), so
it is a reference, not an agent.
"""

import dataclasses
import itertools
from typing import Optional, Tuple

import mujoco
import numpy as np
from dm_control import mjcf

from synergy_suite import portable
from synergy_suite.tasks import adroit, kinematics
from synergy_suite.tasks.kinematics import grasp_yaw
from synergy_suite.tasks.action_spaces import ARM_AND_WRIST


@dataclasses.dataclass(frozen=True)
class RelocatePlan:
    set_back: float = 0.02  # m the grasp point sits behind the object (towards the arm)
    hover: float = 0.08  # m above the grasp point while approaching
    descend_at: int = 45  # control steps: hover until here, then descend
    close_at: int = 70  # the fingers close from close_at to carry_at
    carry_at: int = 90
    ramp_steps: int = 20  # arm commands move linearly to each new goal (less overshoot)
    integral_gain: float = 0.01  # per step, on the joint error: removes the servos' sag
    replan_every: int = 10  # steps between IK solves while carrying
    closure: float = 0.9  # joints: finger flexion of the power grasp
    open_grid: int = 5  # grid points per synergy coordinate for the most open pose
    # Grasp-aligned plans (`grasp_aligned`): turn the hand (ARRy) so the object lies
    # across the fingers as in the grasp data, trying yaw fractions 1, 3/4, ... 0
    # of the full turn until the palm can still reach within reach_tolerance.
    align_yaw: bool = False
    yaw_steps: int = 4
    reach_tolerance: float = 0.01  # m
    # The synergy coordinates the fingers close to (synergy spaces and pca; for
    # synergy_grip without the grip); None: the centre of the box, 0.
    grasp_synergy: Optional[Tuple[float, ...]] = None
    # synergy_grip: the grip the fingers close to, 0 (R(z), first contact) to 1 (the
    # full squeeze past it); the grasp synergy chooses which grasp.
    grip: float = 0.0
    # Wrist flexion WRJ0 (rad; negative lifts the fingers) held while approaching
    # and returned to home while closing: a hand that cannot open (synergy, pca)
    # then comes down without its half-closed fingers pushing the object away, and
    # in any space the closing fingertips sweep down onto the table, under the edge
    # of a flat object. None: home throughout.
    approach_wrist: Optional[float] = None
    # Feed the arm's bias forces (gravity, Coriolis; from physics) forward into its
    # commands. Without it the hand hangs tilted (ARRx) and, carrying, the vertical
    # slide trails its goal by about 0.1 m until the slow integral term catches up,
    # so objects arrive late (too few steps at the target) or not at all.
    gravity_compensation: bool = False
    # m the palm aims below the grasp centre when it comes down (thin objects).
    grasp_depth: float = 0.0
    # Re-grasps: if the object has not risen by lift_height (m) lift_check steps after
    # carry_at, the hand opens and the plan starts again from the object's current pose,
    # up to `retries` times. Why: about half the teachers' failures on the camera, hammer
    # and flashlight are grasps that never lift; at the paper's horizon (1000 steps, not
    # DAPG's 200) there is time for several attempts. 0: one attempt (DAPG's horizon).
    retries: int = 0
    lift_check: int = 30
    lift_height: float = 0.02
    # Grasp-aligned plans: the wrist's sideways joint WRJ1 takes as much of the turn as
    # its range allows (-30 to +10 degrees), ARRy the rest. Why: ARRy pivots 0.5 m behind
    # the palm, so its turn swings the palm sideways by 0.5 sin(turn) m and ARTx (+-0.25 m)
    # runs out at turns of 20-40 degrees; the plan then falls back to a smaller turn.
    # WRJ1 pivots 12 cm behind the palm.
    wrist_turn: bool = False
    # Grasp-aligned plans: turn the palm about the vertical and keep its pitch and roll
    # as at no turn (IK on the palm's orientation over ARRx, ARRy and ARRz). Why: ARRy
    # turns about the pitched hand's own axis, so a hand turned by 40 degrees also rolls
    # by about 12 and its fingers close unevenly on a thin handle.
    level_turn: bool = False
    # Grasp-aligned plans: the grasp point sits set_back behind the object along the
    # world's -y (towards the arm), whatever the turn, not along the turned hand. Why:
    # the palm comes to rest 3-6 cm past its goal along the world's +y (the fingertips
    # land on the table first), so a set-back along the hand only fits the unturned hand.
    # With level_turn and wrist_turn it lifts the elliptic-cone hammer teachers from 27
    # and 30 % to 34 and 43 %, and the flashlight ones (set back 6 cm) from 54 and 41 %
    # to 74 and 65 %; alone or without it, the turns gain little (docs/findings.md).
    world_set_back: bool = False
    # Raise the grasp point, in 5 mm steps up to the object's top, until the hand
    # there lies clear of the object, as the grasp data's placements are raised. Why:
    # the palm sits above its grasp point, so on an object taller than that gap a
    # hand aimed at the centre comes down on the object's top and tips it over.
    clear_placement: bool = False

    def __post_init__(self):
        if not 0 < self.descend_at < self.close_at < self.carry_at:
            raise ValueError("need 0 < descend_at < close_at < carry_at, got "
                             f"{self.descend_at}, {self.close_at}, {self.carry_at}")
        if (self.ramp_steps < 1 or self.replan_every < 1 or self.open_grid < 2
                or self.yaw_steps < 1):
            raise ValueError("ramp_steps, replan_every and yaw_steps must be >= 1, "
                             "open_grid >= 2")
        if not 0.0 <= self.grip <= 1.0:
            raise ValueError(f"grip must lie in [0, 1] (R(z) to the full squeeze), got {self.grip}")
        if self.retries < 0 or self.lift_check < 1 or not self.lift_height > 0:
            raise ValueError("retries must be >= 0, lift_check >= 1 and lift_height > 0; got "
                             f"{self.retries}, {self.lift_check}, {self.lift_height}")
        for name in ("wrist_turn", "level_turn", "world_set_back"):
            if getattr(self, name) and not self.align_yaw:
                raise ValueError(f"{name} turns the hand to the object's yaw: it needs a "
                                 "grasp-aligned plan (align_yaw=True)")

    @classmethod
    def grasp_aligned(cls, set_back: float, **overrides) -> "RelocatePlan":
        """The plan that presents the hand as the grasp data saw it: set back as the
        object's grasp attempts were (grasp_data_set_back) and the yaw turned."""
        return cls(**{"set_back": float(set_back), "align_yaw": True, **overrides})


def grasp_data_set_back(env, progress: bool = False, pilot=None) -> float:
    """The middle of the set-back band of the grasp data of `env`'s object.

    Read from the synergy bundle the grasp data made (the action space's own, else
    the package's for this object), where it records the band; else the set-back
    pilot (data/set_back.py) chooses it now, about a minute: for a mesh, as its grasp
    data would (the synthesis scene and cone, the same seeds), whatever scene and
    cone `env` trains in; for a prop given directly, on `env` itself. `pilot`: a
    set_back.Pilot in place of the default.
    """
    from tqdm import tqdm

    from synergy_suite.data import grasps, set_back, synthesis
    from synergy_suite.models import decoder as decoder_lib  # NumPy only
    name = env.task.prop.mjcf_model.model
    for folder in (getattr(env.task.action_space, "bundle_dir", None),
                   decoder_lib.default_bundle_dir(name)):
        band = None if folder is None else set_back.recorded_band(folder)
        if band is not None:
            return (band[0] + band[1]) / 2
    pilot = pilot or set_back.Pilot()
    bands = tqdm(list(range(len(pilot.bands))), desc=f"set-back pilot, {name}", unit="band",
                 disable=not progress)
    source = env.task.source
    if source is not None:
        config = synthesis.GenerationConfig(objects=(source,), pilot=pilot)
        kept = [synthesis.run_pilot_band(source, i, config) for i in bands]
    else:
        mesh = grasps.densified_mesh(env.task.prop)
        kept = [set_back.kept_in_band(env, mesh, pilot.bands[i], pilot.seeds(0, i))
                for i in bands]
    low, high = set_back.choose(pilot, kept)
    return (low + high) / 2


def grasp_synergy_size(action_space) -> int:
    """How many synergy coordinates a grasp has in this space (synergy_grip: not the grip)."""
    return action_space.synergy_size - (action_space.name == "synergy_grip")


def most_open_synergy(action_space, grid: int = 5) -> np.ndarray:
    """The synergy action (on a grid) whose fingers are closest to the open hand."""
    points = np.array(list(itertools.product(np.linspace(-1.0, 1.0, grid),
                                             repeat=action_space.synergy_size)))
    ranges = action_space.finger_ranges
    width = ranges[:, 1] - ranges[:, 0]
    flexion = [np.sum(np.abs(action_space.finger_targets(p) - action_space.open_fingers)
                      / width) for p in points]
    return points[int(np.argmin(flexion))]


class ScriptedRelocatePolicy:
    """Callable from a TimeStep to an action of `env`'s action space.

    It keeps the episode's plan, so it belongs to one environment; a first
    TimeStep starts a new plan.
    """

    def __init__(self, env, plan: RelocatePlan = RelocatePlan()):
        self._env, self._plan = env, plan
        self._space = env.task.action_space
        self._open_synergy, self._grasp = None, None
        if self._space.name != "joints":
            size = grasp_synergy_size(self._space)
            self._grasp = np.zeros(size) if plan.grasp_synergy is None else np.asarray(
                plan.grasp_synergy, np.float64)
            if self._grasp.shape != (size,):
                raise ValueError(f"the {self._space.name} space closes to {size} synergy "
                                 f"coordinates; the plan gives {self._grasp.size}")
        if self._space.name in ("synergy", "pca"):
            self._open_synergy = most_open_synergy(self._space, plan.open_grid)

    def _fingers_action(self, closure: float, control: np.ndarray) -> np.ndarray:
        """The whole action for arm and wrist `control` (8) and a closure in [0, 1]."""
        space = self._space
        if space.name == "joints":
            full = self._home + closure * (self._closed - self._home)
            full[:ARM_AND_WRIST] = control
            return space.from_control(np.clip(full, self._ranges[:, 0], self._ranges[:, 1]))
        if space.name == "synergy_grip":  # from the open hand (-1) to the plan's grip
            synergy = np.append(self._grasp, closure * (1.0 + self._plan.grip) - 1.0)
        else:  # from the most open pose to the grasp
            synergy = (1.0 - closure) * self._open_synergy + closure * self._grasp
        return np.concatenate([synergy, space.arm_action(control)])

    def _start(self):
        physics, task, plan = self._env.physics, self._env.task, self._plan
        hand = task.hand
        self._ranges = hand.control_ranges(physics)
        self._home = hand.home_control(physics)
        self._closed = kinematics.closed_hand(self._home, self._ranges, plan.closure)
        self._target = np.array(physics.bind(task.target_site).xpos)
        self._bias = np.zeros(6)
        self._goal = None
        self._arm_gain = np.array(physics.bind(hand.arm_actuators).gainprm[:, 0])
        # Addresses read once: each step then indexes MjData, no MJCF binding.
        arm = physics.bind(hand.arm_joints)
        self._arm_qpos, self._arm_dofs = np.array(arm.qposadr), np.array(arm.dofadr)
        self._palm_id = int(physics.bind(hand.palm_site).element_id)
        self._object_qpos = int(physics.bind(
            mjcf.get_frame_freejoint(task.prop.mjcf_model)).qposadr)
        self._rest_height = float(task.prop.get_pose(physics)[0][2])
        self._retries_left = plan.retries
        self._episode_step, self._attempt_starts = 0, []
        self._plan_grasp()

    def _plan_grasp(self):
        """Aims an attempt at the object where it lies now; the attempt's clock restarts."""
        physics, task, plan = self._env.physics, self._env.task, self._plan
        hand = task.hand
        self._step = 0
        self._attempt_starts.append(self._episode_step)
        self._fixed, self._placing, self._carrying = None, kinematics.PLACING_JOINTS, \
            adroit.ARM_JOINTS
        self._wrist_turn = self._home[6]  # WRJ1's command
        self._level_turn = None  # rad the palm turns about the vertical (level turns)
        position, quaternion = task.prop.get_pose(physics)
        rotation = np.empty(9)
        mujoco.mju_quat2Mat(rotation, np.asarray(quaternion, np.float64))
        center = position + portable.matvec(rotation.reshape(3, 3),
                                            kinematics.grasp_center(task.prop))
        center = center - [0.0, 0.0, plan.grasp_depth]
        top = float(position[2]) + kinematics.top_above_centre(task.prop, quaternion)
        if not plan.align_yaw:
            self._grasp_point = self._cleared(center + np.array([0.0, -plan.set_back, 0.0]),
                                              top)
            self._set_goal(kinematics.solve_arm(physics, hand,
                                              self._grasp_point + [0.0, 0.0, plan.hover]))
            return
        full = grasp_yaw(quaternion)
        set_back = plan.set_back
        if not plan.level_turn:  # the yaw stays fixed from here on; the others place and carry
            self._placing = tuple(j for j in kinematics.PLACING_JOINTS if j != "ARRy")
            self._carrying = tuple(j for j in adroit.ARM_JOINTS if j != "ARRy")
        for fraction in np.linspace(1.0, 0.0, plan.yaw_steps + 1):
            turn = fraction * full
            wrist = {}
            if plan.wrist_turn:  # WRJ1 takes what it can of the turn, ARRy the rest
                self._wrist_turn = float(np.clip(turn, *self._ranges[6]))
                wrist = {"WRJ1": self._wrist_turn}
            self._fixed = dict(wrist)
            if plan.level_turn:  # ARRy moves with the others; the palm's orientation is aimed
                self._level_turn = turn
            else:
                self._fixed["ARRy"] = turn - wrist.get("WRJ1", 0.0)
            behind = 0.0 if plan.world_set_back else turn
            self._grasp_point = self._cleared(center + set_back * np.array(
                [np.sin(behind), -np.cos(behind), 0.0]), top)
            hover = self._grasp_point + [0.0, 0.0, plan.hover]
            q = self._solve(hover, self._placing)
            if kinematics.reach_error(physics, hand, q, hover, wrist) < plan.reach_tolerance:
                break
        self._set_goal(q)

    def _cleared(self, point, top: float) -> np.ndarray:
        """`point`, raised until the hand there lies clear of the object where the plan
        asks (clear_placement); as high as the top where nothing lower clears."""
        if not self._plan.clear_placement:
            return point
        physics, task = self._env.physics, self._env.task
        wrist = {"WRJ1": self._wrist_turn, "WRJ0": self._home[7]}
        clear = lambda p: not kinematics.arm_penetrates(
            physics, task.hand, task.prop, self._solve(p, self._placing), wrist)
        raised = kinematics.raised_until_clear(point, top, clear)
        return np.array([point[0], point[1], top]) if raised is None else raised

    def _solve(self, target, joints) -> np.ndarray:
        """The arm joint goal that puts the palm at `target`, by IK over `joints`."""
        physics, hand = self._env.physics, self._env.task.hand
        palm_quat = None
        if self._level_turn is not None:
            palm_quat = np.empty(4)
            mujoco.mju_mulQuat(palm_quat, np.array(
                [np.cos(self._level_turn / 2), 0.0, 0.0, np.sin(self._level_turn / 2)]),
                self._unturned_palm(target, joints))
        return kinematics.solve_arm(physics, hand, target, joints, self._fixed, palm_quat)

    def _unturned_palm(self, target, joints) -> np.ndarray:
        """The palm's orientation at `target` with no turn and no roll (ARRy, ARRz and
        WRJ1 at home): what a level turn turns about the vertical."""
        physics, hand = self._env.physics, self._env.task.hand
        home = {"ARRy": 0.0, "ARRz": 0.0, "WRJ1": self._home[6]}
        q = kinematics.solve_arm(physics, hand, target, tuple(j for j in joints if j not in home),
                               home)
        return kinematics.palm_quaternion(physics, hand, q, {"WRJ1": self._home[6]})

    @property
    def attempt_starts(self) -> Tuple[int, ...]:
        """The episode steps at which this episode's grasp attempts began (first: 0)."""
        return tuple(self._attempt_starts)

    def _lost(self, physics) -> bool:
        """Whether the object lies on the table (risen less than lift_height) away from
        the target: the grasp missed or dropped it."""
        task = self._env.task
        risen = physics.data.ptr.qpos[self._object_qpos + 2] - self._rest_height
        return bool(risen < self._plan.lift_height and not task.goal_achieved(physics))

    def _set_goal(self, q, restart_ramp=True):
        if restart_ramp:
            previous = q if self._goal is None else self._goal
            self._ramp_from = previous / kinematics.SERVO_RATIO
            self._ramp_start = self._step
        self._goal = q

    def __call__(self, timestep) -> np.ndarray:
        if timestep.first():
            self._start()
        physics, task, plan = self._env.physics, self._env.task, self._plan
        hand = task.hand
        if (self._retries_left and self._step >= plan.carry_at + plan.lift_check
                and self._lost(physics)):
            self._retries_left -= 1
            self._plan_grasp()
        k = self._step
        if k == plan.descend_at:
            self._set_goal(self._solve(self._grasp_point, self._placing))
        if k >= plan.carry_at and (k - plan.carry_at) % plan.replan_every == 0:
            # The object sits where it sits in the hand: carry the palm so the object
            # lands on the target.
            data = physics.data.ptr
            offset = (data.site_xpos[self._palm_id]
                      - data.qpos[self._object_qpos:self._object_qpos + 3])
            self._set_goal(self._solve(self._target + offset, self._carrying),
                           restart_ramp=k == plan.carry_at)
        ramp = min(1.0, (k - self._ramp_start + 1) / plan.ramp_steps)
        feed_forward = self._ramp_from + ramp * (self._goal / kinematics.SERVO_RATIO
                                                 - self._ramp_from)
        if ramp >= 1.0:
            self._bias += plan.integral_gain * (
                self._goal - physics.data.ptr.qpos[self._arm_qpos])
        closure = np.clip((k - plan.close_at + 1) / (plan.carry_at - plan.close_at), 0.0, 1.0)
        wrist = self._home[6:ARM_AND_WRIST].copy()
        wrist[0] = self._wrist_turn
        if plan.approach_wrist is not None:
            wrist[1] += (1.0 - closure) * (plan.approach_wrist - wrist[1])
        arm = feed_forward + self._bias
        if plan.gravity_compensation:
            arm = arm + physics.data.ptr.qfrc_bias[self._arm_dofs] / self._arm_gain
        control = np.concatenate([arm, wrist])
        self._step += 1
        self._episode_step += 1
        return self._fingers_action(float(closure), control)
