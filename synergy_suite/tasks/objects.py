"""The paper's six objects, modelled with trimesh from convex primitives.

ContactDB's scans cannot be downloaded here, so each object is built at a
real-world size from solids that are convex by construction: every primitive
is one collision part, which is exact where a decomposition would approximate.
Each mesh is built in the object's resting orientation (flat faces down where
a real object has one) so that it rests stably on the table at any yaw.

The ADROIT hand is about 1.2-1.5x a human hand (fingers ~10 cm). Objects
that would be small for it are scaled up, as GRAFF scaled ContactDB objects
1.2-1.6x for the same hand; `SPECS` records every real size, factor and mass.
"""

import dataclasses
from typing import Callable, Dict, List, Tuple

import numpy as np
import trimesh

from synergy_suite import portable
from synergy_suite.tasks import props


@dataclasses.dataclass(frozen=True)
class ObjectSpec:
    """What a paper object is: its real size, the hand scale factor and mass."""
    name: str
    real_size_m: Tuple[float, float, float]  # x, y, z extents before scaling
    scale: float  # factor applied for the ADROIT hand
    mass_kg: float  # of the scaled object
    note: str


def _ring(radius_y, radius_z, x, sides, flat_bottom=None):
    """Polygon in the plane x=const; a face (not a vertex) points down."""
    angles = -np.pi / 2 + (np.arange(sides) + 0.5) * 2 * np.pi / sides
    points = np.stack([np.full(sides, x), radius_y * np.cos(angles),
                       radius_z * np.sin(angles)], axis=1)
    if flat_bottom is not None:
        points[:, 2] = np.maximum(points[:, 2], flat_bottom)
    return points


def _hull(*point_sets) -> trimesh.Trimesh:
    return trimesh.Trimesh(np.concatenate(point_sets)).convex_hull


def _frustum_x(x0, x1, r0, r1, sides=16, rz0=None, rz1=None):
    """Convex prism/frustum along x (polygonal, a flat face down)."""
    return _hull(_ring(r0, r0 if rz0 is None else rz0, x0, sides),
                 _ring(r1, r1 if rz1 is None else rz1, x1, sides))


def _frustum_z(z0, z1, r0, r1, sides=16):
    """Convex prism/frustum standing along z."""
    part = _frustum_x(z0, z1, r0, r1, sides)
    return props.transformed(part, trimesh.transformations.rotation_matrix(-np.pi / 2,
                                                                        [0, 1, 0]))


def _box(extents, center):
    return trimesh.creation.box(extents=extents).apply_translation(center)


def _apple():
    radius = 0.04
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    points = sphere.vertices * [1.0, 1.0, 0.92]
    points[:, 2] = np.maximum(points[:, 2], -0.8 * radius)  # flat base
    body = _hull(points)
    stem = _frustum_z(0.9 * 0.92 * radius, 0.9 * 0.92 * radius + 0.012, 0.0025, 0.002, 8)
    red, brown = (0.75, 0.1, 0.1, 1), (0.35, 0.2, 0.1, 1)
    return [body], [(body, red), (stem, brown)]


def _banana():
    length, bend_radius, parts = 0.19, 0.13, 6
    span = length / bend_radius
    s = np.linspace(0, 1, parts + 1)
    theta = (s - 0.5) * span
    taper = 0.35 + 0.65 * np.sin(np.pi * np.clip(s, 0.03, 0.97)) ** 0.5
    rings = []
    for t, k in zip(theta, taper):
        ring = _ring(0.019 * k, 0.016 * k, 0.0, 12, flat_bottom=-0.011)
        # Bend the tube around the z axis: ring plane contains the radius.
        placement = trimesh.transformations.rotation_matrix(t, [0, 0, 1])
        placement[:3, 3] = bend_radius * np.array([np.sin(t), -np.cos(t), 0.0])
        rings.append(portable.transform_points(ring, placement))
    segments = [_hull(a, b) for a, b in zip(rings[:-1], rings[1:])]
    yellow = (0.95, 0.85, 0.2, 1)
    return segments, [(m, yellow) for m in segments]


def _flashlight():
    body = _frustum_x(0.0, 0.15, 0.014, 0.014, 16)
    head = _frustum_x(0.15, 0.19, 0.016, 0.021, 8)  # octagonal: it does not roll
    dark, silver = (0.15, 0.15, 0.17, 1), (0.7, 0.7, 0.75, 1)
    return [body, head], [(body, dark), (head, silver)]


def _camera():
    body = _box((0.11, 0.045, 0.065), (0.0, 0.0, 0.0325))
    lens = props.transformed(_frustum_x(0.0, 0.03, 0.024, 0.022, 16),
                             trimesh.transformations.rotation_matrix(-np.pi / 2, [0, 0, 1])
                             ).apply_translation((0.012, -0.0225, 0.0325))
    grip = _box((0.02, 0.016, 0.06), (-0.042, -0.028, 0.0325))
    black, grey = (0.1, 0.1, 0.1, 1), (0.3, 0.3, 0.32, 1)
    return [body, lens, grip], [(body, black), (lens, grey), (grip, grey)]


def _lightbulb():
    base = _frustum_z(0.0, 0.025, 0.0135, 0.0135, 16)
    neck = _frustum_z(0.025, 0.045, 0.0135, 0.02, 16)
    bulb = trimesh.creation.icosphere(subdivisions=3, radius=0.03).apply_translation(
        (0, 0, 0.072))
    metal, glass = (0.7, 0.7, 0.72, 1), (0.95, 0.95, 0.85, 0.8)
    return [base, neck, bulb], [(base, metal), (neck, glass), (bulb, glass)]


def _hammer():
    handle = _frustum_x(0.0, 0.28, 0.015, 0.016, 12, rz0=0.011, rz1=0.012)
    head = _box((0.026, 0.11, 0.032), (0.293, 0.0, 0.0))
    wood, steel = (0.6, 0.4, 0.2, 1), (0.45, 0.45, 0.5, 1)
    return [handle, head], [(handle, wood), (head, steel)]


SPECS: Dict[str, ObjectSpec] = {
    s.name: s for s in (
        ObjectSpec("apple", (0.08, 0.08, 0.069), 1.0, 0.20,
                   "8 cm across, flat-bottomed; one convex part"),
        ObjectSpec("banana", (0.19, 0.06, 0.026), 1.0, 0.12,
                   "19 cm long along the curve; six convex segments"),
        ObjectSpec("flashlight", (0.19, 0.04, 0.04), 1.2, 0.18,
                   "19 cm long, 2.8 cm body; octagonal head; two parts"),
        ObjectSpec("camera", (0.11, 0.075, 0.065), 1.0, 0.35,
                   "compact camera body with lens and grip; three parts"),
        ObjectSpec("lightbulb", (0.06, 0.06, 0.102), 1.2, 0.06,
                   "E27 bulb, 6 cm glass, standing on its base; three parts"),
        ObjectSpec("hammer", (0.306, 0.11, 0.032), 1.0, 0.45,
                   "30 cm hammer (handle and head) lying flat; two parts"),
    )
}

_BUILDERS: Dict[str, Callable[[], Tuple[List, List]]] = {
    "apple": _apple, "banana": _banana, "flashlight": _flashlight,
    "camera": _camera, "lightbulb": _lightbulb, "hammer": _hammer,
}
NAMES = tuple(SPECS)


def check_names(names) -> tuple:
    """`names` as a tuple if every one is a paper object, else a ValueError listing them."""
    unknown = [n for n in names if n not in SPECS]
    if unknown:
        raise ValueError(f"unknown objects {unknown}; known: {', '.join(NAMES)}")
    return tuple(names)


def parse_names(value: str) -> tuple:
    """A flag value, 'all' or a comma list of objects, as checked names."""
    names = NAMES if value.strip() == "all" else tuple(
        n.strip() for n in value.split(",") if n.strip())
    if not names:
        raise ValueError(f"no objects given; use 'all' or some of {', '.join(NAMES)}")
    return check_names(names)


def make(name: str) -> props.MeshProp:
    """A fresh prop of one of the paper's six objects."""
    if name not in _BUILDERS:
        raise ValueError(f"unknown object {name!r}; known objects: {', '.join(NAMES)}")
    spec = SPECS[name]
    collision, visual = _BUILDERS[name]()
    scaling = np.diag([spec.scale] * 3 + [1.0])
    collision = [props.transformed(m, scaling) for m in collision]
    visual = [props.VisualPart(props.transformed(m, scaling), rgba) for m, rgba in visual]
    return props.MeshProp(name=name, collision_parts=collision, visual_parts=visual,
                          mass=spec.mass_kg, source=f"synergy_suite object {name!r}")
