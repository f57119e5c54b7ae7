"""Relocate tasks for the ADROIT hand, registered like dm_control.manipulation.

    env = synergy_suite.tasks.load("relocate_flashlight", seed=0)
    env = synergy_suite.tasks.load(MeshObject.describe("mug.stl", scale=0.001), seed=0)

`ALL` lists every task name and `TAGS` maps a tag to its task names.
"""

import dataclasses
from typing import Callable, Dict, Tuple

from dm_control import composer

from synergy_suite.tasks import environment, objects
from synergy_suite.tasks.action_spaces import ACTION_SPACES
from synergy_suite.tasks.adroit import AdroitHand
from synergy_suite.tasks.arena import TableArena
from synergy_suite.tasks.mesh_object import MeshObject
from synergy_suite.tasks.props import MeshError, MeshProp
from synergy_suite.tasks.relocate import Relocate, RelocateConfig

_CONSTRUCTORS: Dict[str, Callable[..., Relocate]] = {}
_TAGS: Dict[str, Tuple[str, ...]] = {}


def _register(name, constructor, *tags):
    _CONSTRUCTORS[name] = constructor
    _TAGS[name] = tags


def _relocate(object_name):
    def constructor(action_space="joints", synergy_dir=None, **config_kwargs):
        return Relocate(objects.make(object_name), action_space=action_space,
                        config=RelocateConfig(**config_kwargs), object_name=object_name,
                        synergy_dir=synergy_dir)
    constructor.__name__ = f"relocate_{object_name}"
    constructor.__doc__ = f"Relocate the {object_name} ({objects.SPECS[object_name].note})."
    return constructor


for _name in objects.NAMES:
    _register(f"relocate_{_name}", _relocate(_name), "relocate", "paper", _name)

ALL: Tuple[str, ...] = tuple(_CONSTRUCTORS)
TAGS: Dict[str, Tuple[str, ...]] = {
    tag: tuple(n for n in ALL if tag in _TAGS[n])
    for tag in sorted({t for tags in _TAGS.values() for t in tags})}


def _check_name(name):
    if name not in _CONSTRUCTORS:
        raise ValueError(f"unknown task {name!r}; known tasks: {', '.join(ALL)}")


def build_task(name, **task_kwargs) -> Relocate:
    """The composer task behind `name`, a registered task's name or a MeshObject (no
    environment around it)."""
    if isinstance(name, MeshObject):
        synergy_dir = task_kwargs.pop("synergy_dir", None)
        action_space = task_kwargs.pop("action_space", "joints")
        return Relocate(name.make_prop(), action_space=action_space,
                        config=RelocateConfig(**task_kwargs), source=name,
                        object_name=name.label, synergy_dir=synergy_dir)
    _check_name(name)
    try:
        return _CONSTRUCTORS[name](**task_kwargs)
    except TypeError as e:
        fields = ["action_space", "synergy_dir"] + [f.name for f in dataclasses.fields(RelocateConfig)]
        raise TypeError(f"bad task_kwargs for {name!r} ({e}); accepted: "
                        f"{', '.join(fields)}") from e


def load(name, seed=None, **task_kwargs) -> composer.Environment:
    """A composer.Environment for a registered task, or for a MeshObject's prop.

    task_kwargs: `action_space` (joints, synergy, synergy_grip, pca),
    `synergy_dir` (a bundle, or a folder of `<object>_z4` bundles; default: the
    shipped ones) and any RelocateConfig field, e.g. `time_limit=500`.
    """
    return environment.make(build_task(name, **task_kwargs), seed=seed)


__all__ = ["ALL", "TAGS", "ACTION_SPACES", "AdroitHand", "TableArena", "MeshProp",
           "MeshError", "MeshObject", "Relocate", "RelocateConfig", "build_task", "environment", "load"]
