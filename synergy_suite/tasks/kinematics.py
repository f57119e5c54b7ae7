"""Hand kinematics: place the palm by IK, close the fingers, lift; object yaws.

The smallest physical proof that the hand can pick an object up, and the seed
of the grasp synthesizer. Two facts of DAPG's arm servos (gain 500, bias -200)
shape it: a horizontal arm joint settles at 2.5x its command, so holding a pose
q takes the command q / 2.5; and ARTy, which lifts the hand, also carries the
forearm's weight, so lifting takes its largest command.
"""

import dataclasses
from typing import Dict, Optional

import mujoco
import numpy as np

from synergy_suite import portable
from synergy_suite.tasks import adroit, ik

# The hand reaches down by pitching (ARRx); ARTy only lifts from home.
PLACING_JOINTS = ("ARTx", "ARTz", "ARRx", "ARRy", "ARRz")
SERVO_RATIO = 500.0 / 200.0
_CLOSING_JOINTS = ("J2", "J1", "J0")  # flexion of FF, MF, RF, LF
THUMB_OPPOSED = {"A_THJ4": 1.0, "A_THJ3": 1.1, "A_THJ2": 0.1, "A_THJ1": 0.4,
                  "A_THJ0": -0.8}


@dataclasses.dataclass(frozen=True)
class TopGrasp:
    set_back: float = 0.02  # m the grasp point sits behind the object (towards the arm)
    height: float = 0.0  # m of the grasp point above the object's centre
    closure: float = 0.9  # fraction of each finger's flexion range
    close_steps: int = 100
    lift_steps: int = 200
    hold_steps: int = 100


def grasp_center(prop) -> np.ndarray:
    """Where to aim the grasp, in the body frame: the centre of mass if it lies in
    the object, else the nearest surface vertex (a banana's COM is in the air)."""
    com = np.zeros(3)  # the body frame sits at the centre of mass
    for part in prop.collision_parts:
        if np.all(np.einsum("ij,ij->i", part.face_normals, com - part.triangles[:, 0]) <= 0):
            return com
    vertices = np.concatenate([p.vertices for p in prop.collision_parts])
    return vertices[np.argmin(np.linalg.norm(vertices - com, axis=1))]


_POSABLE_JOINTS = adroit.ARM_JOINTS + adroit.WRIST_JOINTS


def _posed_copy(physics, hand, joints: Dict[str, float]):
    """The hand's scratch MjData (AdroitHand.scratch_copy) holding physics's state,
    with the arm or wrist `joints` (name -> qpos) set and mj_forward run."""
    unknown = sorted(set(joints) - set(_POSABLE_JOINTS))
    if unknown:
        raise ValueError(f"joints {unknown} are neither arm nor wrist joints; known: "
                         f"{', '.join(_POSABLE_JOINTS)}")
    data = hand.scratch_copy(physics)
    adr = physics.bind(hand.joints[:len(_POSABLE_JOINTS)]).qposadr
    for name, value in joints.items():
        data.qpos[adr[_POSABLE_JOINTS.index(name)]] = value
    mujoco.mj_forward(physics.model.ptr, data)
    return data


def _palm_id(physics, hand) -> int:
    return int(physics.bind(hand.palm_site).element_id)


def solve_arm(physics, hand, target, joints=PLACING_JOINTS,
              fixed: Optional[Dict[str, float]] = None,
              target_quat: Optional[np.ndarray] = None) -> np.ndarray:
    """The 6 arm joint positions that put `S_grasp` at `target`; physics is untouched.

    IK over `joints`; the rest keep their positions, or the values in `fixed`
    (arm or wrist joint name -> qpos: a turned wrist moves the palm). With
    `target_quat` the palm's orientation is aimed too. Clipped to the joint ranges
    (the IK ignores them; plans aim beyond the arm's reach on purpose).
    """
    if target_quat is None and target is None:  # before any copy is made
        raise ValueError("IK needs a target position or a target quaternion")
    data = _posed_copy(physics, hand, fixed) if fixed else hand.scratch_copy(physics)
    dofs = ik.joint_dofs(physics, [f"{hand.mjcf_model.model}/{j}" for j in joints])
    result = ik.solve_site(physics.model.ptr, data, _palm_id(physics, hand), dofs,
                           target_pos=target, target_quat=target_quat, tol=1e-4,
                           max_steps=200, copy_qpos=False)
    arm = physics.bind(hand.arm_joints)
    return np.clip(result.qpos[arm.qposadr], arm.range[:, 0], arm.range[:, 1])


def palm_quaternion(physics, hand, q, wrist: Optional[Dict[str, float]] = None) -> np.ndarray:
    """The palm site's orientation (w, x, y, z) with the arm at `q` and the `wrist`
    joints (name -> qpos; default: as they are); physics untouched."""
    data = _posed_copy(physics, hand, {**dict(zip(adroit.ARM_JOINTS, q)), **(wrist or {})})
    quaternion = np.empty(4)
    mujoco.mju_mat2Quat(quaternion, np.asarray(data.site_xmat[_palm_id(physics, hand)],
                                               np.float64))
    return quaternion


def reach_error(physics, hand, q, target,
                wrist: Optional[Dict[str, float]] = None) -> float:
    """How far (m) `S_grasp` lands from `target` with the arm at `q` and the `wrist`
    joints (name -> qpos; default: as they are); physics untouched."""
    data = _posed_copy(physics, hand, {**dict(zip(adroit.ARM_JOINTS, q)), **(wrist or {})})
    return portable.norm(data.site_xpos[_palm_id(physics, hand)] - target)


def place_grasp_point(physics, hand, target) -> np.ndarray:
    """Moves the arm (kinematically) so the grasp point `S_grasp` is at `target`.

    IK over the joints that reach down, clipped to the joint ranges (dm_control's
    IK ignores them); returns the 6 arm joint positions.
    """
    q = solve_arm(physics, hand, target)
    physics.data.qpos[physics.bind(hand.arm_joints).qposadr] = q
    physics.forward()
    return q


RAISE_STEP = 0.005  # m: a placement in the object is raised by this, again and again


def top_above_centre(prop, quaternion) -> float:
    """How far the object's highest collision vertex lies above its body origin
    when it is turned by `quaternion` (w, x, y, z)."""
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, np.asarray(quaternion, np.float64))
    rotation = rotation.reshape(3, 3)
    return max(float(np.max((part.vertices @ rotation.T)[:, 2]))
               for part in prop.collision_parts)


def object_penetrated(physics, prop, tolerance: float = 0.01, data=None) -> bool:
    """Whether anything lies more than `tolerance` m inside the object
    (DexGraspBench's rejection rule for an initial placement), in physics or in
    `data`, a raw MjData of its model."""
    prop_geoms = set(physics.bind(prop.collision_geoms).element_id)
    data = physics.data if data is None else data
    for contact in data.contact[:data.ncon]:
        if (contact.geom1 in prop_geoms) != (contact.geom2 in prop_geoms):
            if contact.dist < -tolerance:
                return True
    return False


def raised_until_clear(target, top: float, clear) -> Optional[np.ndarray]:
    """`target` or, where `clear(point)` says the hand placed there lies in the object,
    the point as little higher (in RAISE_STEP steps, at most to `top`) as clears it;
    None where none does. Why: the hand's palm sits above its grasp point, so on an
    object taller than that gap the palm would start inside it."""
    point = np.array(target, np.float64)
    while not clear(point):
        if point[2] >= top:
            return None
        point[2] = min(point[2] + RAISE_STEP, top)
    return point


def arm_penetrates(physics, hand, prop, q, wrist: Optional[Dict[str, float]] = None) -> bool:
    """Whether the hand, with the arm at `q` and the `wrist` joints (name -> qpos;
    default: as they are), would lie in the object; physics untouched."""
    posed = _posed_copy(physics, hand, {**dict(zip(adroit.ARM_JOINTS, q)), **(wrist or {})})
    return object_penetrated(physics, prop, data=posed)


def closed_hand(open_control: np.ndarray, ranges: np.ndarray, closure: float) -> np.ndarray:
    """The 30 controls of a power grasp: fingers flexed by `closure`, thumb opposed."""
    closed = np.array(open_control, np.float64)
    for i, name in enumerate(adroit.ACTUATORS):
        if name[2:4] in ("FF", "MF", "RF", "LF") and name[4:] in _CLOSING_JOINTS:
            closed[i] = closure * ranges[i, 1]
        elif name in THUMB_OPPOSED:
            closed[i] = THUMB_OPPOSED[name]
    return closed


def step(env, control):
    task = env.task
    env.step(task.action_space.from_control(control))


def top_grasp_and_lift(env, grasp: TopGrasp = TopGrasp()) -> float:
    """Runs the grasp on a reset environment; returns how far the object rose (m)."""
    physics, task = env.physics, env.task
    hand = task.hand
    start = task.prop.get_pose(physics)[0].copy()
    q = place_grasp_point(physics, hand,
                          start + np.array([0.0, -grasp.set_back, grasp.height]))

    ranges = hand.control_ranges(physics)
    open_hand = hand.home_control(physics)
    open_hand[:6] = q / SERVO_RATIO
    for _ in range(50):
        step(env, open_hand)
    closed = closed_hand(open_hand, ranges, grasp.closure)
    for k in range(1, grasp.close_steps + 1):
        step(env, open_hand + (closed - open_hand) * k / grasp.close_steps)
    lifting = closed.copy()
    arty = adroit.ARM_JOINTS.index("ARTy")
    for k in range(1, grasp.lift_steps + 1):
        lifting[arty] = closed[arty] + (ranges[arty, 1] - closed[arty]) * k / grasp.lift_steps
        step(env, lifting)
    for _ in range(grasp.hold_steps):
        step(env, lifting)
    return float(task.prop.get_pose(physics)[0][2] - start[2])


def object_yaw(quaternion) -> float:
    """The yaw (rad, in [-pi, pi]) of a body's x axis about the vertical."""
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, np.asarray(quaternion, np.float64))
    return float(np.arctan2(rotation[3], rotation[0]))


def fold_yaw(yaw):
    """A yaw (rad) folded to [-pi/2, pi/2): an object turned by pi lies the same way
    across the fingers."""
    return (np.asarray(yaw, np.float64) + np.pi / 2) % np.pi - np.pi / 2


def grasp_yaw(quaternion) -> float:
    """The hand yaw (rad, in [-pi/2, pi/2)) that lays the object across the fingers
    as the grasp data hold it: object yaw 0 or pi relative to the hand."""
    return float(fold_yaw(object_yaw(quaternion)))
