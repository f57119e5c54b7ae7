"""Grasp synthesis in MuJoCo with the ADROIT hand, and the contact maps of kept grasps.

One attempt (deterministic for its seed):
1. the object lies at a fixed spot with a random yaw (so the hand approaches it
   from a random direction in the table plane);
2. IK over the arm joints puts DAPG's grasp point `S_grasp` at a random offset
   from the object's centre, raised where the hand would lie in the object until
   it is clear (a tall object, a bowl's rim); the wrist is jittered; the hand
   opens;
3. the fingers close along one coupled, human-like motion (each finger's joints
   flex together; the thumb opposes), each finger stopping once its touch
   sensors report contact, plus a squeeze; a random share of attempts closes
   only index, middle and thumb, the others tucked in (precision). The closing
   holds nothing random: what varies a pose is where the hand meets the object,
   which its contact map shows, so R(z) can recover the pose from the map;
4. the arm lifts, holds and shakes; the grasp is kept only if the object stays
   lifted and in the hand.
A kept grasp records its pre-shape (the 22 finger commands of the closing
motion just before the first finger met the object: the open hand shaped for
this grasp), its 22 finger joint angles (after closing, before the lift), the
22 finger commands that held it (the servos' targets lead the
angles by the squeeze: commanding the angles alone drops most camera grasps),
the hand-object contact points and a per-vertex contact map: on a
densified object mesh, c = 1 - 2 (sigmoid(k d) - 0.5) of the distance d from each
vertex to the hand's collision capsules and boxes (k = 150 / m: contact fades
within about 1-2 cm, like a thermal print).
"""

import dataclasses
from typing import Callable, Dict, Optional

import numpy as np
import trimesh

from synergy_suite.tasks import adroit, kinematics
from synergy_suite.tasks.action_spaces import ARM_AND_WRIST

CONTACT_SHARPNESS = 150.0  # 1/m
MESH_EDGE = 0.004  # m, densified object mesh for contact maps
_FINGERS = ("FF", "MF", "RF", "LF")
_TOUCH_OF_FINGER = {f: tuple(i for i, s in enumerate(adroit.TOUCH_SITES)
                             if s.startswith(f"Tch_{f.lower()}")) for f in _FINGERS + ("TH",)}


@dataclasses.dataclass(frozen=True)
class GraspSampler:
    """Ranges the attempts are drawn from (uniform). The set-back band is chosen per
    object by trial (data/set_back.py); this default spans all its candidates.

    The hand cannot yaw about the vertical, and its fingers close around what
    lies across them, so the object's yaw is drawn around 0 or pi (long axis
    across the fingers) within +-yaw_spread.
    """
    set_back: tuple = (0.01, 0.09)
    yaw_spread: float = 0.6
    height: tuple = (-0.005, 0.02)
    closure: float = 1.0  # share of each finger's flexion range the closing aims at
    distal_coupling: float = 1.0  # J1, J0 flexion relative to J2
    wrist_jitter: float = 0.15
    precision_share: float = 0.3
    touch_threshold: float = 0.05  # N on a finger's sensors to stop closing it
    squeeze: float = 1.5  # rad beyond first contact: the servo (gain 1) squeezes this hard

    def sample(self, rng: np.random.Generator) -> Dict[str, object]:
        u = lambda r: float(rng.uniform(*r))
        return dict(
            yaw=float(rng.choice([0.0, np.pi]) + rng.uniform(-self.yaw_spread, self.yaw_spread)),
            set_back=u(self.set_back),
            height=u(self.height),
            wrist=rng.uniform(-self.wrist_jitter, self.wrist_jitter, size=2),
            precision=bool(rng.uniform() < self.precision_share))


@dataclasses.dataclass
class GraspRecord:
    seed: int
    pre_shape: np.ndarray  # (22,) finger commands before the first contact, FINGER_JOINTS order
    joint_angles: np.ndarray  # (22,) finger joints, adroit.FINGER_JOINTS order
    finger_commands: np.ndarray  # (22,) finger actuator targets held while lifting, same order
    contact_points: np.ndarray  # (k, 3) object frame
    contact_map: np.ndarray  # (V,) per vertex of the object's densified mesh
    precision: bool


def densified_mesh(prop) -> trimesh.Trimesh:
    """The prop's visual surface (body frame) with edges of at most MESH_EDGE."""
    mesh = trimesh.util.concatenate([v.mesh for v in prop.visual_parts])
    vertices, faces = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, MESH_EDGE)
    return trimesh.Trimesh(vertices, faces, process=False)


def _segment_distance(points, a, b):
    ab = b - a
    t = np.clip(((points - a) @ ab) / max(ab @ ab, 1e-12), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def hand_geometry(physics, hand):
    """A snapshot of the hand's collision capsules and boxes: (type, pos, mat, size)."""
    model, data = physics.model, physics.data
    return [(int(model.geom_type[i]), data.geom_xpos[i].copy(),
             data.geom_xmat[i].reshape(3, 3).copy(), model.geom_size[i].copy())
            for i in hand_collision_geoms(physics, hand) if model.geom_type[i] in (3, 6)]


def hand_distance(geometry, points_world) -> np.ndarray:
    """Distance from each point to the nearest geom of a `hand_geometry` snapshot."""
    best = np.full(len(points_world), np.inf)
    for geom_type, pos, mat, size in geometry:
        if geom_type == 3:  # capsule along its local z
            axis = mat[:, 2] * size[1]
            d = _segment_distance(points_world, pos - axis, pos + axis) - size[0]
        else:  # box
            local = (points_world - pos) @ mat
            outside = np.maximum(np.abs(local) - size, 0.0)
            d = np.linalg.norm(outside, axis=1) + np.minimum(
                np.max(np.abs(local) - size, axis=1), 0.0)
        best = np.minimum(best, d)
    return best


def hand_collision_geoms(physics, hand):
    prefix = f"{hand.mjcf_model.model}/C_"
    return [i for i in range(physics.model.ngeom)
            if (physics.model.id2name(i, "geom") or "").startswith(prefix)
            and "forearm" not in physics.model.id2name(i, "geom")]


def contact_values(distances: np.ndarray) -> np.ndarray:
    """1 at contact (or inside), fading with distance: 1 - 2 (sigmoid(k d) - 0.5)."""
    d = np.maximum(distances, 0.0)
    return 1.0 - 2.0 * (1.0 / (1.0 + np.exp(-CONTACT_SHARPNESS * d)) - 0.5)


def _touch(physics, hand):
    return np.asarray(physics.bind(hand.touch_sensors).sensordata)


HOLD_WITH = ("commands", "angles")


# How an attempt ended, in the order of its stages (attempt_outcome).
OUTCOMES = ("no clear placement", "no finger met it", "under two contacts", "not lifted",
            "slipped from the palm", "kept")


def attempt(env, seed: int, sampler: GraspSampler = GraspSampler(),
            mesh: Optional[trimesh.Trimesh] = None,
            observer: Optional[Callable] = None,
            hold_with: str = "commands") -> Optional[GraspRecord]:
    """One grasp attempt on `env` (a relocate environment); the record if it held.

    `observer(physics)`, if given, sees the closed hand before the lift (to render it).
    `hold_with="angles"` asks what a regressor of the joint angles could hold at
    best: before the lift the fingers are commanded to the angles they reached,
    with no squeeze, for 20 steps.
    """
    return attempt_outcome(env, seed, sampler, mesh, observer, hold_with)[0]


def attempt_outcome(env, seed: int, sampler: GraspSampler = GraspSampler(),
                    mesh: Optional[trimesh.Trimesh] = None,
                    observer: Optional[Callable] = None,
                    hold_with: str = "commands"):
    """`attempt`, and how it ended (one of OUTCOMES): (record or None, outcome).
    Why: a shape that keeps few grasps shows at which stage they fail."""
    if hold_with not in HOLD_WITH:
        raise ValueError(f"hold_with must be one of {HOLD_WITH}, got {hold_with!r}")
    rng = np.random.default_rng(seed)
    params = sampler.sample(rng)
    physics, task = env.physics, env.task
    hand, prop = task.hand, task.prop
    env.random_state.seed(seed % 2 ** 32)
    env.reset()
    quat = np.array([np.cos(params["yaw"] / 2), 0, 0, np.sin(params["yaw"] / 2)])
    prop.set_pose(physics, position=np.array([0.0, 0.05, prop.rest_height + 0.001]),
                  quaternion=quat)
    physics.forward()
    start = prop.get_pose(physics)[0].copy()
    center = start + _quat_to_matrix(quat) @ kinematics.grasp_center(prop)

    q = _clear_placement(physics, hand, prop,
                         center + np.array([0.0, -params["set_back"], params["height"]]),
                         top=start[2] + kinematics.top_above_centre(prop, quat))
    if q is None:
        return None, OUTCOMES[0]

    ranges = hand.control_ranges(physics)
    control = hand.home_control(physics)
    control[:6] = q / kinematics.SERVO_RATIO
    control[6:8] = np.clip(control[6:8] + params["wrist"], ranges[6:8, 0], ranges[6:8, 1])
    # Where each finger's coupled closing aims; the thumb opposes.
    names = adroit.ACTUATORS
    goal = control.copy()
    for f in _FINGERS:
        for joint, factor in (("J2", 1.0), ("J1", sampler.distal_coupling),
                              ("J0", sampler.distal_coupling)):
            i = names.index(f"A_{f}{joint}")
            goal[i] = min(sampler.closure * factor * ranges[i, 1], ranges[i, 1])
    for name, value in kinematics.THUMB_OPPOSED.items():
        i = names.index(name)
        goal[i] = np.clip(value, ranges[i, 0], ranges[i, 1])
    active = ("FF", "MF") if params["precision"] else _FINGERS
    # A precision grasp tucks the idle fingers in while the hand settles, as a
    # hand does for a pinch: to the commands a power grasp's finger that misses the
    # object ends at (goal and squeeze), so the map (no contact there) tells where
    # they are either way.
    tucked = [i for i, n in enumerate(names) if n[2:4] in set(_FINGERS) - set(active)]
    control[tucked] = _squeezed(goal[tucked], control[tucked], goal[tucked], sampler.squeeze,
                                ranges[tucked])
    for _ in range(30):
        kinematics.step(env, control)

    # Coupled closing, finger by finger, until touch.
    closing = list(active) + ["TH"]
    finger_of = {i: n[2:4] for i, n in enumerate(names) if n[2:4] in closing}
    open_hand, frozen, steps = control.copy(), set(), 80
    pre_shape = None  # the closing's commands while no finger was on the object yet
    finger_geoms = _finger_geoms(physics, hand)
    prop_geoms = set(physics.bind(prop.collision_geoms).element_id)
    for k in range(1, steps + 1):
        touch = _touch(physics, hand)
        on_object = _fingers_on(physics, finger_geoms, prop_geoms)
        if on_object and pre_shape is None:
            pre_shape = control[ARM_AND_WRIST:].copy()
        # Touch sensors also fire on the table: a finger stops only on the object.
        frozen |= {f for f in closing if f in on_object
                   and touch[list(_TOUCH_OF_FINGER[f])].sum() > sampler.touch_threshold}
        for i, f in finger_of.items():
            if f not in frozen:  # a touching finger stops where it is
                control[i] = open_hand[i] + (goal[i] - open_hand[i]) * k / steps
        kinematics.step(env, control)
    if pre_shape is None:  # no finger met the object while closing
        return None, OUTCOMES[1]
    closed = list(finger_of)  # squeeze: a little further than first contact
    control[closed] = _squeezed(control[closed], open_hand[closed], goal[closed],
                                sampler.squeeze, ranges[closed])
    for _ in range(20):
        kinematics.step(env, control)
    finger_joints = physics.bind(hand.joints[8:])
    joint_angles = np.array(finger_joints.qpos, np.float64)
    finger_commands = control[ARM_AND_WRIST:].copy()  # the lift moves only the arm
    contact_points = _contact_points(physics, hand, prop)
    if len(contact_points) < 2:
        return None, OUTCOMES[2]

    # The object's frame and the hand's geometry now, for the contact map,
    # which is computed only for grasps that hold.
    position, orientation = [x.copy() for x in prop.get_pose(physics)]
    geometry = hand_geometry(physics, hand)
    if observer is not None:
        observer(physics)
    if hold_with == "angles":
        control[ARM_AND_WRIST:] = joint_angles
        for _ in range(20):
            kinematics.step(env, control)
    failed = _lift_and_shake(env, control, start)
    if failed:
        return None, failed
    if mesh is None:
        mesh = densified_mesh(prop)
    rotation = _quat_to_matrix(orientation)
    world = mesh.vertices @ rotation.T + position
    contact_map = contact_values(hand_distance(geometry, world))
    local_contacts = (contact_points - position) @ rotation
    return GraspRecord(seed=seed, pre_shape=pre_shape, joint_angles=joint_angles,
                       finger_commands=finger_commands, contact_points=local_contacts,
                       contact_map=contact_map, precision=params["precision"]), OUTCOMES[-1]


def _squeezed(command, start, goal, squeeze, ranges):
    """`command` moved `squeeze` rad further in the closing's direction (start to goal)."""
    return np.clip(command + squeeze * np.sign(goal - start), ranges[:, 0], ranges[:, 1])


def _finger_geoms(physics, hand):
    """Collision geom ids of each finger (FF, MF, RF, LF, TH)."""
    prefix = f"{hand.mjcf_model.model}/C_"
    out = {f: set() for f in _FINGERS + ("TH",)}
    for i in hand_collision_geoms(physics, hand):
        finger = physics.model.id2name(i, "geom")[len(prefix):len(prefix) + 2].upper()
        if finger in out:
            out[finger].add(i)
    return out


def _fingers_on(physics, finger_geoms, prop_geoms):
    touching = set()
    for contact in physics.data.contact[:physics.data.ncon]:
        for a, b in ((contact.geom1, contact.geom2), (contact.geom2, contact.geom1)):
            if b in prop_geoms:
                touching |= {f for f, ids in finger_geoms.items() if a in ids}
    return touching


def _quat_to_matrix(quat):
    return trimesh.transformations.quaternion_matrix(quat)[:3, :3]


def _clear_placement(physics, hand, prop, target, top: float):
    """The arm joints that put the grasp point at `target` or, where the hand would
    then lie in the object, as little higher as clears it (kinematics.raised_until_clear);
    None where none does. The hand is left placed there."""
    placed = {}

    def clear(point):
        placed["q"] = kinematics.place_grasp_point(physics, hand, point)
        return not kinematics.object_penetrated(physics, prop)
    return None if kinematics.raised_until_clear(target, top, clear) is None else placed["q"]


def _contact_points(physics, hand, prop):
    prop_geoms = set(physics.bind(prop.collision_geoms).element_id)
    hand_geoms = set(hand_collision_geoms(physics, hand))
    points = [c.pos.copy() for c in physics.data.contact[:physics.data.ncon]
              if (c.geom1 in prop_geoms and c.geom2 in hand_geoms)
              or (c.geom2 in prop_geoms and c.geom1 in hand_geoms)]
    return np.array(points).reshape(-1, 3)


def _lift_and_shake(env, control, start, lift_steps=100, shake_steps=100) -> Optional[str]:
    """Lifts and shakes the held object; None if it stays lifted and in the hand,
    else the outcome that says how it failed."""
    physics, task = env.physics, env.task
    ranges = task.hand.control_ranges(physics)
    arty = adroit.ARM_JOINTS.index("ARTy")
    base = control.copy()
    for k in range(1, lift_steps + 1):
        control[arty] = base[arty] + (ranges[arty, 1] - base[arty]) * k / lift_steps
        kinematics.step(env, control)
    lifted = control.copy()
    for k in range(shake_steps):  # 2.5 Hz side-to-side and a small twist
        phase = np.sin(2 * np.pi * 2.5 * k * 0.01)
        control[0] = np.clip(lifted[0] + 0.02 * phase, ranges[0, 0], ranges[0, 1])
        control[5] = np.clip(lifted[5] + 0.1 * phase, ranges[5, 0], ranges[5, 1])
        kinematics.step(env, control)
    position = task.prop.get_pose(physics)[0]
    palm = physics.bind(task.hand.palm_site).xpos
    if position[2] - start[2] <= 0.08:
        return OUTCOMES[3]
    return None if np.linalg.norm(palm - position) < 0.06 else OUTCOMES[4]
