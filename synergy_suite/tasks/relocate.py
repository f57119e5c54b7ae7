"""Relocate: grasp an object from the table and carry it to a target in the air.

The reward is the paper's Eq. 10 and success is DAPG's criterion. The task owns
physics, reward and success bookkeeping; an agent sees only observations,
rewards and the `goal_achieved` / `episode_success` accessors.
"""

import collections
import dataclasses
import math
from typing import Callable, NamedTuple, Optional, Tuple, Union

import numpy as np
from dm_control import composer, mjcf
from dm_control.composer import initializers
from dm_control.composer.observation import observable
from dm_control.composer.variation import distributions

from synergy_suite.tasks import action_spaces as action_spaces_lib
from synergy_suite.tasks import adroit, arena as arena_lib, physics as physics_lib, start_states

CONTROL_TIMESTEP = physics_lib.CONTROL_TIMESTEP  # DAPG's 10 ms (frame skip 5 of 2 ms)
PLACEMENT_CLEARANCE = 0.001  # m above the table, so a new object never penetrates it
# How an episode ended, by the first stage it failed (`Relocate.episode_outcome`).
OUTCOMES = ("success", "no_lift", "dropped", "missed_target", "brief_at_target")
CONTACT_CONES = ("pyramidal", "elliptic")  # MuJoCo's friction cones (option.cone)


@dataclasses.dataclass(frozen=True)
class RelocateConfig:
    """Everything about an episode that a user may want to change."""
    time_limit: int = 200  # control steps
    object_x_range: Tuple[float, float] = (-0.15, 0.15)
    object_y_range: Tuple[float, float] = (-0.15, 0.3)
    target_x_range: Tuple[float, float] = (-0.2, 0.2)
    target_y_range: Tuple[float, float] = (-0.2, 0.2)
    target_z_range: Tuple[float, float] = (0.15, 0.35)
    lift_threshold: Optional[float] = None  # o_z; default rest height + lift_margin
    lift_margin: float = 0.04
    success_distance: float = 0.1  # a step achieves the goal within this of the target
    success_steps: int = 25  # an episode succeeds with MORE than this many such steps
    # Adds the observation `time_fraction` (steps / time_limit). Off in the paper; a
    # policy that imitates a plan timed by its step counter needs it (our extension).
    observe_time: bool = False
    # The steps time_fraction counts over: steps / clock_steps, 1 from there on. None:
    # time_limit. Why: a plan timed for DAPG's 200 steps keeps its phases as far apart
    # in the observation at the paper's horizon of 1000 (steps / 1000 squeezes them
    # into a fifth of the range, and clones of it failed).
    clock_steps: Optional[int] = None
    # MuJoCo's friction cone. DAPG's scene keeps the default, pyramidal; elliptic cones
    # model friction more faithfully (DexGraspBench-style grasp checks use them), and
    # the scripted hand lifts the camera about twice as often with them
    # (docs/findings.md).
    contact_cone: str = "pyramidal"
    # How the physics between control steps is integrated (tasks/physics.py): `fast`,
    # or `dapg`, the old scene of DAPG's files, kept for side-by-side checks; or any
    # PhysicsOptions, e.g. a candidate under test.
    physics: Union[str, physics_lib.PhysicsOptions] = physics_lib.DEFAULT_SCENE

    def __post_init__(self):
        if not (isinstance(self.time_limit, (int, np.integer)) and self.time_limit > 0):
            raise ValueError(f"time_limit must be a positive number of control steps, "
                             f"got {self.time_limit!r}")
        for name in ("object_x_range", "object_y_range", "target_x_range",
                     "target_y_range", "target_z_range"):
            low, high = getattr(self, name)
            if not low <= high:
                raise ValueError(f"{name} must be (low, high) with low <= high, got "
                                 f"{getattr(self, name)}")
        if self.clock_steps is not None and not (
                isinstance(self.clock_steps, (int, np.integer)) and self.clock_steps > 0):
            raise ValueError(f"clock_steps must be a positive number of control steps or "
                             f"None, got {self.clock_steps!r}")
        if not self.success_distance > 0:
            raise ValueError(f"success_distance must be positive, got {self.success_distance}")
        check_contact_cone(self.contact_cone)
        physics_lib.get(self.physics)

    @property
    def physics_options(self) -> physics_lib.PhysicsOptions:
        return physics_lib.get(self.physics)


def check_contact_cone(name: str) -> str:
    if name not in CONTACT_CONES:
        raise ValueError(f"unknown contact_cone {name!r}; known: {', '.join(CONTACT_CONES)}")
    return name


class UniformYaw:
    """A composer variation: quaternions of a uniform rotation about z."""

    def __call__(self, initial_value=None, current_value=None, random_state=None):
        yaw = random_state.uniform(-np.pi, np.pi)
        return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


class FusedHooks(NamedTuple):
    """A task's per-step work over one physics (Relocate.fused_hooks)."""
    before_step: Callable[[np.ndarray], None]  # validates the action, writes controls
    after_step: Callable[[], Tuple[float, float, bool]]  # reward, discount, terminating
    observe: Callable[[], "collections.OrderedDict[str, np.ndarray]"]


GRASP_CAMERA = "grasp"  # the videos' default camera
GRASP_CAMERA_POSITION = (0.5, 0.5, 0.45)  # m, world frame: ahead of the hand, to its right


class Relocate(composer.Task):
    """Move `prop` from a random spot on the table to a random target in the air."""

    def __init__(self, prop, action_space: str = "joints",
                 config: RelocateConfig = RelocateConfig(),
                 arena: Optional[arena_lib.TableArena] = None,
                 hand: Optional[adroit.AdroitHand] = None, source=None,
                 **action_space_kwargs):
        self._config = config
        self._source = source  # the MeshObject the prop was made from, if any
        self._arena = arena or arena_lib.TableArena()
        self._hand = hand or adroit.AdroitHand()
        self._prop = prop
        # composer attaches an entity to one parent only. Its `parent` is a weak reference
        # that a collected task drops while the MJCF model stays attached, so ask both.
        if prop.parent is not None or prop.mjcf_model.parent_model is not None:
            raise ValueError(
                f"prop {prop.mjcf_model.model!r} already belongs to another task; build a "
                "prop per task (MeshProp.from_file again: its convex parts come from "
                "the cache; or objects.make)")
        self._arena.attach(self._hand)
        self._arena.add_free_entity(self._prop)
        options = config.physics_options
        physics_lib.apply(options, self._arena.mjcf_model.option)
        self._arena.mjcf_model.option.cone = config.contact_cone
        self._target = self._arena.mjcf_model.worldbody.add(
            "site", name="target", type="sphere", size=(0.03,), rgba=(0.1, 0.9, 0.1, 0.35),
            group=0)
        # GRASP_CAMERA: from the side, slightly ahead and above, always aimed at the palm,
        # so the fingers and the object stay in view through the grasp and the carry
        # (the arena's `fixed` camera looks from behind the forearm).
        self._arena.mjcf_model.worldbody.add(
            "camera", name=GRASP_CAMERA, mode="targetbody", target=self._hand.palm_site.parent,
            pos=GRASP_CAMERA_POSITION, fovy=50)
        self._action_space_name = action_spaces_lib.check_name(action_space)
        self._action_space_kwargs = action_space_kwargs
        self._action_space = None  # needs the compiled control ranges

        self._lift_threshold = (config.lift_threshold if config.lift_threshold is not None
                                else prop.rest_height + config.lift_margin)
        self._object_placer = initializers.PropPlacer(
            props=[prop],
            position=distributions.Uniform(
                low=(config.object_x_range[0], config.object_y_range[0],
                     prop.rest_height + PLACEMENT_CLEARANCE),
                high=(config.object_x_range[1], config.object_y_range[1],
                      prop.rest_height + PLACEMENT_CLEARANCE)),
            quaternion=UniformYaw(), ignore_collisions=False, settle_physics=False,
            max_attempts_per_prop=100)
        self._target_low = np.array([config.target_x_range[0], config.target_y_range[0],
                                     config.target_z_range[0]])
        self._target_high = np.array([config.target_x_range[1], config.target_y_range[1],
                                      config.target_z_range[1]])

        self._hand.observables.joint_positions.enabled = True
        self._task_observables = collections.OrderedDict(
            palm_to_object=observable.Generic(self._palm_to_object),
            palm_to_target=observable.Generic(self._palm_to_target),
            object_to_target=observable.Generic(self._object_to_target),
            object_orientation=observable.Generic(self._object_quat),
            time_fraction=observable.Generic(lambda p: np.array([self.time_fraction])),
            goal_achieved=observable.Generic(
                lambda p: np.array([float(self.goal_achieved(p))])),
        )
        for name, obs in self._task_observables.items():
            obs.enabled = name not in ("goal_achieved", "time_fraction")
        self._task_observables["time_fraction"].enabled = config.observe_time

        self.set_timesteps(control_timestep=CONTROL_TIMESTEP,
                           physics_timestep=options.timestep)
        self._steps = 0
        self._goal_steps = 0
        self._lifted = False
        self._start_state = None  # start_states.StartState of the next episode only
        self._arrays_owner = None

    # ---- structure -------------------------------------------------------------
    @property
    def root_entity(self):
        return self._arena

    @property
    def arena(self):
        return self._arena

    @property
    def hand(self):
        return self._hand

    @property
    def prop(self):
        return self._prop

    @property
    def source(self):
        """The MeshObject the prop was made from (tasks.load of a mesh), else None:
        what rebuilds the same object in another scene."""
        return self._source

    @property
    def target_site(self):
        return self._target

    @property
    def config(self) -> RelocateConfig:
        return self._config

    @property
    def time_fraction(self) -> float:
        """The observation time_fraction: steps / clock_steps (default time_limit), at most 1."""
        clock = self._config.clock_steps or self._config.time_limit
        return min(self._steps / clock, 1.0)

    @property
    def lift_threshold(self) -> float:
        return self._lift_threshold

    @property
    def task_observables(self):
        return self._task_observables

    @property
    def action_space(self) -> action_spaces_lib.ActionSpace:
        if self._action_space is None:
            raise RuntimeError("the action space is built when the model compiles; "
                               "call env.reset() first")
        return self._action_space

    # ---- compiled-model bookkeeping: indices read once, used every step ----------
    def after_compile(self, physics, random_state):
        self._palm_id = int(physics.bind(self._hand.palm_site).element_id)
        self._target_id = int(physics.bind(self._target).element_id)
        frame = mjcf.get_attachment_frame(self._prop.mjcf_model)
        self._joint_positions_key = f"{self._hand.mjcf_model.model}/joint_positions"
        self._object_body_id = int(physics.bind(frame).element_id)
        ranges = self._hand.control_ranges(physics)
        self._action_space = action_spaces_lib.make(
            self._action_space_name, ranges, [a.full_identifier for a in self._hand.actuators],
            **self._action_space_kwargs)

    def _arrays(self, physics):
        """MuJoCo's own (site_xpos, xpos, xquat) arrays of this physics.

        Read several times per step: the raw arrays, kept per MjData, skip
        dm_control's wrapper (half the cost of each read). Any other physics
        handed in gets its own arrays.
        """
        data = physics.data.ptr
        if data is not self._arrays_owner:
            self._arrays_owner = data
            self._cached_arrays = (data.site_xpos, data.xpos, data.xquat)
        return self._cached_arrays

    def _palm_to_object(self, physics):
        site_xpos, xpos, _ = self._arrays(physics)
        return xpos[self._object_body_id] - site_xpos[self._palm_id]

    def _palm_to_target(self, physics):
        site_xpos, _, _ = self._arrays(physics)
        return site_xpos[self._target_id] - site_xpos[self._palm_id]

    def _object_to_target(self, physics):
        site_xpos, xpos, _ = self._arrays(physics)
        return site_xpos[self._target_id] - xpos[self._object_body_id]

    def _object_quat(self, physics):
        quat = self._arrays(physics)[2][self._object_body_id].copy()
        return quat if quat[0] >= 0 else -quat  # one sign per rotation

    def fused_hooks(self, physics) -> Optional["FusedHooks"]:
        """This task's step hooks, reward and default observation as closures over one
        physics's raw MjData, for an environment that steps nothing else (see
        environment.py). They do what before_step, after_step, get_reward,
        get_discount, should_terminate_episode and the default observables do, the
        same floats in the same order, with every address resolved here once. Why:
        the separate hooks each looked up the same addresses and read the same
        positions again at every control step, Python time that the step's physics
        waits for. None where the hand's joints or actuators are not consecutive in
        the model. Built anew each episode: the observation matches the observables
        enabled now."""
        data = physics.data.ptr
        ctrl, qpos = self._hand.ctrl_view(data), self._hand.qpos_view(data)
        if ctrl is None or qpos is None:
            return None
        palm, target = data.site_xpos[self._palm_id], data.site_xpos[self._target_id]
        obj, quat = data.xpos[self._object_body_id], data.xquat[self._object_body_id]
        before_step = self._action_space.controller(ctrl)
        config, lift_threshold = self._config, self._lift_threshold
        success_distance, time_limit = config.success_distance, config.time_limit
        clock = config.clock_steps or config.time_limit
        observe_time = self._task_observables["time_fraction"].enabled
        joints_key, dist = self._joint_positions_key, math.dist

        def after_step():
            """(reward, discount, terminating) after the physics stepped."""
            p, o, t = palm.tolist(), obj.tolist(), target.tolist()
            object_to_target = dist(o, t)
            self._steps += 1
            self._goal_steps += object_to_target < success_distance
            self._lifted = self._lifted or o[2] > lift_threshold
            r_po = dist(p, o)
            if o[2] <= lift_threshold:
                reward = -r_po
            else:
                reward = -r_po + 1.0 - dist(p, t) - object_to_target
            return reward, 1.0, self._steps >= time_limit

        ordered_dict = collections.OrderedDict

        def observe():
            # Item by item: a third of the keyword constructor's time.
            observation = ordered_dict()
            observation["palm_to_object"] = obj - palm
            observation["palm_to_target"] = target - palm
            observation["object_to_target"] = target - obj
            observation["object_orientation"] = quat.copy() if quat[0] >= 0 else -quat
            if observe_time:
                observation["time_fraction"] = np.array([min(self._steps / clock, 1.0)])
            observation[joints_key] = qpos.copy()
            return observation

        return FusedHooks(before_step, after_step, observe)

    # ---- episode ----------------------------------------------------------------
    def initialize_episode(self, physics, random_state):
        self._hand.go_home(physics)
        physics.bind(self._target).pos = random_state.uniform(self._target_low,
                                                              self._target_high)
        self._object_placer(physics, random_state)
        self._steps = 0
        self._goal_steps = 0
        self._lifted = False
        if self._start_state is not None:  # after the random draws: they stay the seed's
            start_states.restore(physics, self._target, self._start_state)
            self._lifted = self._start_state.lifted
            self._start_state = None

    def start_next_episode_at(self, state) -> None:
        """The next episode (only) starts from `state` (a start_states.StartState) in
        place of its own initial state; None: its own."""
        self._start_state = state

    @property
    def lifted(self) -> bool:
        """Whether the object has been above the lift threshold this episode."""
        return self._lifted

    def action_spec(self, physics):
        return self.action_space.action_spec()

    def before_step(self, physics, action, random_state):
        # Validate before anything touches physics: a NaN never reaches MuJoCo.
        action = self._action_space.validate(action)
        self._hand.set_control(physics, self._action_space.to_control(action))

    def after_step(self, physics, random_state):
        # goal_achieved and _object_lifted, from one read of the two positions.
        site_xpos, xpos, _ = self._arrays(physics)
        obj = xpos[self._object_body_id].tolist()
        self._steps += 1
        self._goal_steps += (math.dist(obj, site_xpos[self._target_id].tolist())
                             < self._config.success_distance)
        self._lifted = self._lifted or obj[2] > self._lift_threshold

    def _object_lifted(self, physics) -> bool:
        """The reward's lift indicator: o_z above the lift threshold."""
        return bool(self._arrays(physics)[1][self._object_body_id, 2] > self._lift_threshold)

    def _positions(self, physics):
        """Palm, object and target positions as lists (fast scalar math)."""
        site_xpos, xpos, _ = self._arrays(physics)
        return (site_xpos[self._palm_id].tolist(), xpos[self._object_body_id].tolist(),
                site_xpos[self._target_id].tolist())

    def get_reward(self, physics):
        """Eq. 10: -r_po + (1 - r_pt - r_ot) * I(o_z > lambda_th)."""
        palm, obj, target = self._positions(physics)
        r_po = math.dist(palm, obj)
        if obj[2] <= self._lift_threshold:
            return -r_po
        return -r_po + 1.0 - math.dist(palm, target) - math.dist(obj, target)

    def should_terminate_episode(self, physics):
        return self._steps >= self._config.time_limit

    def get_discount(self, physics):
        return 1.0  # the time limit truncates; nothing terminates an episode early

    # ---- success ------------------------------------------------------------------
    def goal_achieved(self, physics) -> bool:
        """This step's flag: the object is within success_distance of the target."""
        site_xpos, xpos, _ = self._arrays(physics)
        return (math.dist(xpos[self._object_body_id].tolist(),
                          site_xpos[self._target_id].tolist())
                < self._config.success_distance)

    @property
    def steps(self) -> int:
        return self._steps

    @property
    def goal_steps(self) -> int:
        """Steps of this episode so far that achieved the goal."""
        return self._goal_steps

    @property
    def episode_success(self) -> bool:
        """DAPG's verdict: more than `success_steps` steps achieved the goal."""
        return self._goal_steps > self._config.success_steps

    def episode_outcome(self, physics) -> str:
        """One of OUTCOMES, so far in this episode: where a relocation failed.

        `no_lift`: the object never rose above the lift threshold; `dropped`: it
        did, never came within success_distance of the target, and lies below the
        threshold now; `missed_target`: it is held but never reached the target;
        `brief_at_target`: it reached the target for too few steps (late, or lost
        there). Why: a success rate alone cannot say whether the grasp or the
        carry fails, and the two call for different fixes.
        """
        if self.episode_success:
            return "success"
        if not self._lifted:
            return "no_lift"
        if self._goal_steps:
            return "brief_at_target"
        return "missed_target" if self._object_lifted(physics) else "dropped"
