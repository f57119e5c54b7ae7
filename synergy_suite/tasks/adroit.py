"""The ADROIT hand on the relocate scene's 6-DoF arm mount, as a composer Robot.

The model files come from the installed `gymnasium-robotics` wheel (Apache-2.0,
Vikash Kumar) and are read at run time, never copied into this repository.
Their hand tree is an `<include>` inside a `<body>`, which dm_control's MJCF
parser refuses, so MuJoCo's own `MjSpec` flattens the scene first; everything
that is not the hand (table, ball, target, lights, cameras) is then dropped,
since the arena and the task own those.
"""

import functools
import importlib.util
import pathlib
import xml.etree.ElementTree as ET
from typing import Optional

import mujoco
import numpy as np
from dm_control import composer, mjcf
from dm_control.composer.observation import observable

_ASSET_PACKAGE = "gymnasium_robotics"
_ASSET_DIR = "envs/assets/adroit_hand"
_SCENE_FILE = "adroit_relocate.xml"
_MOUNT_BODY = "forearm"

ARM_JOINTS = ("ARTx", "ARTy", "ARTz", "ARRx", "ARRy", "ARRz")
WRIST_JOINTS = ("WRJ1", "WRJ0")
FINGER_JOINTS = (
    "FFJ3", "FFJ2", "FFJ1", "FFJ0",
    "MFJ3", "MFJ2", "MFJ1", "MFJ0",
    "RFJ3", "RFJ2", "RFJ1", "RFJ0",
    "LFJ4", "LFJ3", "LFJ2", "LFJ1", "LFJ0",
    "THJ4", "THJ3", "THJ2", "THJ1", "THJ0",
)
HAND_JOINTS = WRIST_JOINTS + FINGER_JOINTS
ALL_JOINTS = ARM_JOINTS + HAND_JOINTS
# DAPG's actuator order: arm (0-5), wrist (6-7), fingers (8-29).
ACTUATORS = tuple("A_" + j for j in ALL_JOINTS)
FINGERTIP_SITES = ("S_fftip", "S_mftip", "S_rftip", "S_lftip", "S_thtip")
PALM_SITE = "S_grasp"
TOUCH_SITES = tuple(
    f"Tch_{finger}{part}"
    for part in ("tip", "middle", "proximal", "metacarpal")
    for finger in ("ff", "mf", "rf", "lf", "th")
) + ("Tch_palm",)

# Arm-mount gains of the relocate scene, and the wrist override DAPG applies.
ARM_GAIN, ARM_BIAS = 500.0, -200.0
WRIST_GAIN, WRIST_BIAS = 10.0, -10.0


def asset_dir():
    """The folder of gymnasium-robotics' ADROIT files in the installed package."""
    # find_spec locates the package without importing it (its __init__ registers
    # gymnasium environments and prints a banner).
    spec = importlib.util.find_spec(_ASSET_PACKAGE)
    locations = list(spec.submodule_search_locations or []) if spec else []
    root = pathlib.Path(locations[0] if locations else "") / _ASSET_DIR
    if not locations or not root.is_dir():
        raise FileNotFoundError(
            f"ADROIT model files not found at {root}; install gymnasium-robotics "
            "(pip install -e .) to get them."
        )
    return root


def _referenced(element_tree, attribute):
    return {e.get(attribute) for e in element_tree.iter() if e.get(attribute)}


@functools.lru_cache(maxsize=1)
def _hand_xml_and_assets():
    """Flattened, hand-only MJCF text plus its mesh and texture bytes (cached)."""
    root = asset_dir()
    spec = mujoco.MjSpec.from_file(str(root / _SCENE_FILE))
    tree = ET.fromstring(spec.to_xml())
    tree.set("model", "adroit")

    # `user` data is DAPG bookkeeping; without <size nuser_*> it must go too.
    for element in tree.iter():
        element.attrib.pop("user", None)
    # Options, sizes and visual settings belong to the scene (the arena).
    for tag in ("size", "option", "visual", "statistic", "keyframe"):
        for element in tree.findall(tag):
            tree.remove(element)
    compiler = tree.find("compiler")
    for attribute in ("meshdir", "texturedir"):
        compiler.attrib.pop(attribute, None)

    worldbody = tree.find("worldbody")
    for child in list(worldbody):
        if not (child.tag == "body" and child.get("name") == _MOUNT_BODY):
            worldbody.remove(child)

    # Drop the scene's materials and textures that the hand does not use.
    asset = tree.find("asset")
    used_materials = _referenced(worldbody, "material")
    for default in tree.iter("default"):
        used_materials |= _referenced(default, "material")
    for material in asset.findall("material"):
        if material.get("name") not in used_materials:
            asset.remove(material)
    used_textures = _referenced(asset, "texture")
    for texture in asset.findall("texture"):
        if texture.get("name") not in used_textures:
            asset.remove(texture)

    files = {}
    for element in asset:
        name = element.get("file")
        if name:
            sub = "meshes" if element.tag == "mesh" else "textures"
            files[name] = (root / "resources" / sub / name).read_bytes()
    return ET.tostring(tree, encoding="unicode"), files


class AdroitHand(composer.Robot):
    """The 30-actuator ADROIT hand: 6-DoF arm mount, 2-DoF wrist, 22 finger joints."""

    def _build(self, name="adroit"):
        xml, assets = _hand_xml_and_assets()
        self._mjcf_root = mjcf.from_xml_string(xml, assets=assets)
        self._mjcf_root.model = name
        self._ctrl_owner = None
        self._scratch_model = self._scratch = None
        find = self._mjcf_root.find
        self._joints = tuple(find("joint", j) for j in ALL_JOINTS)
        self._actuators = tuple(find("actuator", a) for a in ACTUATORS)
        for actuator in self._actuators[:6]:
            actuator.gainprm = [ARM_GAIN, 0, 0]
            actuator.biasprm = [0, ARM_BIAS, 0]
        for actuator in self._actuators[6:8]:
            actuator.gainprm = [WRIST_GAIN, 0, 0]
            actuator.biasprm = [0, WRIST_BIAS, 0]
        self._palm_site = find("site", PALM_SITE)
        self._fingertip_sites = tuple(find("site", s) for s in FINGERTIP_SITES)
        self._touch_sensors = tuple(find("sensor", "ST_" + s) for s in TOUCH_SITES)
        missing = [n for n, e in zip(ALL_JOINTS + ACTUATORS,
                                     self._joints + self._actuators) if e is None]
        if missing or None in self._touch_sensors or None in self._fingertip_sites:
            raise RuntimeError(
                f"the installed gymnasium-robotics ADROIT model lacks {missing}; "
                "this release of synergy_suite expects gymnasium-robotics 1.2-1.4."
            )

    def _build_observables(self):
        return AdroitHandObservables(self)

    def after_compile(self, physics, random_state):
        # Addresses read once per compile: observables then index MjData
        # directly instead of going through an MJCF binding every step.
        joints = physics.bind(self._joints)
        self._qpos_index = as_slice(joints.qposadr)
        self._qvel_index = as_slice(joints.dofadr)
        self._ctrl_index = as_slice(physics.bind(self._actuators).element_id)
        self._ctrl_owner = None
        self._scratch_model = self._scratch = None

    def set_control(self, physics, control: np.ndarray):
        """Write the 30 actuator controls (DAPG order) into physics."""
        data = physics.data.ptr  # raw MjData: no wrapper cost
        if data is not self._ctrl_owner:  # its ctrl array, kept per MjData
            self._ctrl_owner, self._ctrl = data, data.ctrl
        self._ctrl[self._ctrl_index] = control

    def ctrl_view(self, data) -> Optional[np.ndarray]:
        """This hand's 30 entries of a raw MjData's ctrl as a writable view (DAPG
        order), or None where its actuators are not consecutive in the model."""
        return data.ctrl[self._ctrl_index] if isinstance(self._ctrl_index, slice) else None

    def qpos_view(self, data) -> Optional[np.ndarray]:
        """The 30 joints' entries of a raw MjData's qpos as a view (actuator order), or
        None where they are not consecutive."""
        return data.qpos[self._qpos_index] if isinstance(self._qpos_index, slice) else None

    def scratch_copy(self, physics):
        """A raw MjData of physics's model holding a copy of its state: one per model,
        kept and overwritten at every call, for kinematics that must leave physics
        untouched. Why: copying a dm_control Physics (what IK did) costs about 4 ms
        with its named indexers, mj_copyData into a kept MjData microseconds."""
        model = physics.model.ptr
        if self._scratch_model is not model:
            self._scratch_model, self._scratch = model, mujoco.MjData(model)
        mujoco.mj_copyData(self._scratch, model, physics.data.ptr)
        return self._scratch

    def go_home(self, physics):
        """DAPG's initial pose: every joint at 0, at rest, held there.

        0 lies inside every control range, so a position target of 0 holds it.
        """
        physics.data.qpos[self._qpos_index] = 0.0
        physics.data.qvel[self._qvel_index] = 0.0
        self.set_control(physics, self.home_control(physics))

    def home_control(self, physics) -> np.ndarray:
        """The 30 controls that hold the home pose."""
        ranges = self.control_ranges(physics)
        return np.clip(np.zeros(len(ranges)), ranges[:, 0], ranges[:, 1])

    def joint_positions(self, physics) -> np.ndarray:
        """qpos of the 30 joints, in actuator order."""
        return physics.data.ptr.qpos[self._qpos_index]

    def joint_velocities(self, physics) -> np.ndarray:
        return physics.data.ptr.qvel[self._qvel_index]

    @property
    def mjcf_model(self):
        return self._mjcf_root

    @property
    def joints(self):
        """All 30 joints, in actuator order: arm (6), wrist (2), fingers (22)."""
        return self._joints

    @property
    def arm_joints(self):
        return self._joints[:6]

    @property
    def hand_joints(self):
        """The 24 joints of the hand itself: wrist (2) and fingers (22)."""
        return self._joints[6:]

    @property
    def actuators(self):
        """All 30 actuators in DAPG's order."""
        return self._actuators

    @property
    def arm_actuators(self):
        return self._actuators[:6]

    @property
    def wrist_actuators(self):
        return self._actuators[6:8]

    @property
    def finger_actuators(self):
        return self._actuators[8:]

    @property
    def palm_site(self):
        """DAPG's palm reference point (`S_grasp`), used by the reward."""
        return self._palm_site

    @property
    def fingertip_sites(self):
        return self._fingertip_sites

    @property
    def touch_sensors(self):
        """The 21 touch sensors: tip, middle, proximal, metacarpal x 5 fingers, palm."""
        return self._touch_sensors

    def control_ranges(self, physics):
        """(30, 2) array of each actuator's [low, high] control range."""
        return np.array(physics.bind(self._actuators).ctrlrange)


def as_slice(indices):
    """A slice for consecutive indices (a view, no fancy-index copy), else the array."""
    indices = np.asarray(indices)
    if np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices


class AdroitHandObservables(composer.Observables):
    """Proprioception and touch. All disabled until a task enables them."""

    @composer.observable
    def joint_positions(self):
        return observable.Generic(self._entity.joint_positions)

    @composer.observable
    def joint_velocities(self):
        return observable.Generic(self._entity.joint_velocities)

    @composer.observable
    def palm_position(self):
        return observable.MJCFFeature("xpos", self._entity.palm_site)

    @composer.observable
    def fingertip_positions(self):
        return observable.MJCFFeature("xpos", self._entity.fingertip_sites)

    @composer.observable
    def touch(self):
        return observable.MJCFFeature("sensordata", self._entity.touch_sensors)
