"""Free-floating object props built from triangle meshes.

MuJoCo collides the convex hull of every mesh geom, so a non-convex object
needs several convex parts. `MeshProp` takes the parts explicitly (the paper's
six objects are modelled from convex primitives in `objects.py`), while
`MeshProp.from_file` decomposes any user mesh with CoACD and caches the result
on disk by the file's content hash, so only the first load pays for it.
"""

import dataclasses
import hashlib
import math
import os
import pathlib
from typing import Optional, Sequence, Tuple

import numpy as np
import trimesh
from dm_control import composer, mjcf
from dm_control.composer.observation import observable

from synergy_suite import fileio, portable

CACHE_FORMAT_VERSION = 1
# Objects the ADROIT hand could plausibly pick up: anything outside this range
# is almost certainly a unit mistake (millimetres read as metres, say).
MIN_EXTENT_M = 0.005
MAX_EXTENT_M = 1.0
MIN_PART_VOLUME_M3 = 1e-9
DEFAULT_DENSITY = 500.0  # kg/m^3, a wood-like solid
_PROP_FRICTION = (1.0, 0.01, 0.001)


class MeshError(ValueError):
    """A mesh that cannot become a prop; the message names the file and problem."""


def _positive_number(value, what: str, unit: str, source: str) -> float:
    """`value` as a float if it is a finite positive number, else a MeshError."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                         np.floating)):
        raise MeshError(f"{source}: {what} must be a positive number ({unit}), got "
                        f"{value!r}")
    if not (np.isfinite(value) and value > 0):
        raise MeshError(f"{source}: {what} must be a positive number ({unit}), got {value}")
    return float(value)


@dataclasses.dataclass(frozen=True)
class VisualPart:
    mesh: trimesh.Trimesh
    rgba: Tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)


def default_cache_dir() -> pathlib.Path:
    """`$SYNERGY_SUITE_CACHE` or `~/.cache/synergy_suite`, plus `convex_parts`."""
    base = os.environ.get("SYNERGY_SUITE_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "synergy_suite")
    return pathlib.Path(base) / "convex_parts"


def transformed(mesh: trimesh.Trimesh, matrix) -> trimesh.Trimesh:
    """A copy of `mesh` moved by the 4x4 `matrix` (a rotation, scaling or translation),
    the same to the bit on every CPU (synergy_suite.portable)."""
    moved = mesh.copy()
    moved.vertices = portable.transform_points(mesh.vertices, matrix)
    return moved


def _volume(mesh: trimesh.Trimesh) -> float:
    return portable.solid_properties(mesh.vertices, mesh.faces)[0]


def _mass_properties(parts: Sequence[trimesh.Trimesh]):
    """Total volume and volume-weighted centroid of convex parts (portable sums: the
    same bits on every CPU)."""
    properties = [portable.solid_properties(p.vertices, p.faces) for p in parts]
    total = math.fsum(v for v, _ in properties)
    return total, np.array([math.fsum(v * c[k] for v, c in properties)
                            for k in range(3)]) / total


def _validate_parts(parts, source):
    for i, part in enumerate(parts):
        if (len(part.faces) < 4 or not np.isfinite(part.vertices).all()
                or not part.volume > MIN_PART_VOLUME_M3):
            raise MeshError(
                f"{source}: cannot be made into a valid collision shape: convex part "
                f"{i} has volume {part.volume:.3g} m^3 (flat or degenerate geometry; "
                "a prop needs a closed solid)."
            )


def _contains_projection(point, triangles, normals, eps=1e-9):
    """Per triangle: whether `point`, projected onto the triangle's plane, lies in it.

    Vectorized over all triangles: a scanned hull has tens of thousands.
    """
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    p = point - ((point - a) * normals).sum(1)[:, None] * normals
    v0, v1, v2 = c - a, b - a, p - a
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d02, d12 = (v0 * v2).sum(1), (v1 * v2).sum(1)
    denom = d00 * d11 - d01 * d01
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (d11 * d02 - d01 * d12) / denom
        v = (d00 * d12 - d01 * d02) / denom
    return (denom > 0) & (u >= -eps) & (v >= -eps) & (u + v <= 1 + eps)


def resting_rotation(parts: Sequence[trimesh.Trimesh], center_of_mass) -> np.ndarray:
    """4x4 rotation into the stable resting pose nearest the given orientation.

    A rigid body rests on a face of its convex hull when its centre of mass
    projects inside that face; of those faces, the one whose normal is closest
    to straight down is turned to face -z. Without this an object modelled a
    little off its rest (a flashlight's wider head) tips and sinks after release.
    """
    # Parts are convex: one part is its own hull (a second qhull run on a scan's
    # hull cost as much as the rest of a load).
    hull = parts[0] if len(parts) == 1 else trimesh.Trimesh(
        np.concatenate([p.vertices for p in parts])).convex_hull
    normals = hull.face_normals
    inside = _contains_projection(np.asarray(center_of_mass, np.float64), hull.triangles,
                                  normals)
    if not inside.any():
        return np.eye(4)
    # Coplanar triangles share a normal, so a face of the hull counts once.
    downward = np.where(inside, -normals[:, 2], -np.inf)
    best = normals[int(np.argmax(downward))]
    best_cos = float(-best[2])
    if best_cos > 1 - 1e-12:
        return np.eye(4)
    # The smallest rotation taking `best` to -z: no spurious yaw.
    axis = np.cross(best, [0.0, 0.0, -1.0])
    if np.linalg.norm(axis) < 1e-12:  # upside down: any horizontal axis will do
        axis = np.array([1.0, 0.0, 0.0])
    return trimesh.transformations.rotation_matrix(np.arccos(np.clip(best_cos, -1, 1)), axis)


class MeshProp(composer.Entity):
    """A rigid object: one or more visual meshes and convex collision parts.

    The body frame sits at the centre of mass, so the prop's position is the
    object position of the reward. The meshes are turned into the stable
    resting pose nearest their given orientation, so a random yaw keeps the
    object resting on its base.
    """

    def _build(self, name: str, collision_parts: Sequence[trimesh.Trimesh],
               visual_parts: Sequence[VisualPart], mass: float,
               source: str = "<mesh>", decomposition_source: str = "given"):
        if not collision_parts:
            raise MeshError(f"{source}: no collision parts")
        mass = _positive_number(mass, "mass", "kg", source)
        _validate_parts(collision_parts, source)
        volume, com = _mass_properties(collision_parts)
        shift = portable.compose(resting_rotation(collision_parts, com),
                                 trimesh.transformations.translation_matrix(-com))
        self._collision_parts = tuple(transformed(p, shift) for p in collision_parts)
        self._visual_parts = tuple(VisualPart(transformed(v.mesh, shift), tuple(v.rgba))
                                   for v in visual_parts)
        self._mass = float(mass)
        self._source = source
        self._decomposition_source = decomposition_source

        vertices = np.concatenate([p.vertices for p in self._collision_parts])
        self._rest_height = float(-vertices[:, 2].min())
        self._extents = vertices.max(axis=0) - vertices.min(axis=0)

        self._mjcf_root = mjcf.RootElement(model=name)
        self._collision_geoms = []
        for i, part in enumerate(self._collision_parts):
            self._mjcf_root.asset.add(
                "mesh", name=f"collision_{i}",
                vertex=part.vertices.ravel(), face=part.faces.ravel())
            self._collision_geoms.append(self._mjcf_root.worldbody.add(
                "geom", name=f"collision_{i}", type="mesh", mesh=f"collision_{i}",
                mass=self._mass * _volume(part) / volume, condim=4,
                friction=_PROP_FRICTION, group=3, rgba=(0.5, 0.5, 0.9, 0.3)))
        for i, part in enumerate(self._visual_parts):
            # Visual meshes need not be closed: "shell" inertia never fails, and
            # mass 0 keeps them out of the dynamics.
            self._mjcf_root.asset.add(
                "mesh", name=f"visual_{i}", inertia="shell",
                vertex=part.mesh.vertices.ravel(), face=part.mesh.faces.ravel())
            self._mjcf_root.worldbody.add(
                "geom", name=f"visual_{i}", type="mesh", mesh=f"visual_{i}",
                contype=0, conaffinity=0, group=1, mass=0, rgba=part.rgba)

    def _build_observables(self):
        return MeshPropObservables(self)

    @property
    def mjcf_model(self):
        return self._mjcf_root

    def set_pose(self, physics, position=None, quaternion=None):
        """composer.Entity.set_pose, with the quaternion normalized by a sum in one fixed
        order: np.linalg.norm is a BLAS dot, whose last bit varies with the CPU's
        kernel, and a start pose one bit off makes a seeded episode another one."""
        if quaternion is not None:
            quaternion = np.asarray(quaternion, np.float64)
            quaternion = quaternion / math.sqrt(sum(float(q) * float(q) for q in quaternion))
            joint = mjcf.get_frame_freejoint(self._mjcf_root)
            if joint is not None:  # as the base class does, without its normalization
                physics.bind(joint).qpos[3:] = quaternion
            else:
                frame = mjcf.get_attachment_frame(self._mjcf_root)
                if frame is None:
                    raise RuntimeError(f"{self._mjcf_root.model}: not attached")
                physics.bind(frame).quat = quaternion
        super().set_pose(physics, position, None)

    @property
    def collision_geoms(self):
        return tuple(self._collision_geoms)

    @property
    def collision_parts(self) -> Tuple[trimesh.Trimesh, ...]:
        """Convex parts in the body frame (origin at the centre of mass)."""
        return self._collision_parts

    @property
    def visual_parts(self) -> Tuple[VisualPart, ...]:
        return self._visual_parts

    @property
    def mass(self) -> float:
        return self._mass

    @property
    def rest_height(self) -> float:
        """Height of the body origin above a surface the object rests on."""
        return self._rest_height

    @property
    def extents(self) -> np.ndarray:
        """Axis-aligned size (x, y, z) in metres in the resting orientation."""
        return self._extents

    def describe_rest(self) -> str:
        """How the object lies on the table, for a person to check: a tall, narrow pose
        (a tool standing on its end) makes a much harder task than the same object lying."""
        x, y, z = (float(v) * 100 for v in self._extents)
        return f"rests {z:.1f} cm tall, {x:.1f} x {y:.1f} cm across"

    @property
    def decomposition_source(self) -> str:
        """'given', 'convex' (already convex), 'coacd' (decomposed now) or 'cache'."""
        return self._decomposition_source

    @classmethod
    def from_file(cls, path, scale: float = 1.0, mass: Optional[float] = None,
                  density: Optional[float] = None, name: Optional[str] = None,
                  rgba=(0.7, 0.7, 0.7, 1.0), cache_dir=None,
                  coacd_threshold: float = 0.08, max_parts: int = 16):
        """A prop from any mesh file trimesh reads (STL, OBJ, PLY, ...).

        Give `mass` (kg) or `density` (kg/m^3), not both; by default a density
        of 500 kg/m^3, over the mesh's own volume when it is watertight (a
        concave mesh's convex parts enclose more), else over its convex parts.
        `scale` multiplies the file's coordinates into metres.
        """
        path = pathlib.Path(path)
        if mass is not None and density is not None:
            raise ValueError(f"{path}: give mass or density, not both")
        scale = _positive_number(scale, "scale", "file units to metres", str(path))
        if mass is not None:
            mass = _positive_number(mass, "mass", "kg", str(path))
        if density is not None:
            density = _positive_number(density, "density", "kg/m^3", str(path))
        mesh, content = _read_mesh(path)
        extent = float(np.max(mesh.extents)) * scale
        if not MIN_EXTENT_M <= extent <= MAX_EXTENT_M:
            raise MeshError(
                f"{path}: the largest dimension is {extent:.4g} m after scale={scale}; "
                f"a graspable prop is {MIN_EXTENT_M}..{MAX_EXTENT_M} m. Was the mesh "
                "in millimetres (try scale=0.001)?"
            )
        parts, how = convex_parts(mesh, content, str(path), cache_dir,
                                  coacd_threshold, max_parts)
        scaling = np.diag([scale, scale, scale, 1.0])
        parts = [transformed(p, scaling) for p in parts]
        _validate_parts(parts, str(path))
        if mass is None:
            mass = (DEFAULT_DENSITY if density is None else density) * solid_volume(
                mesh, parts, scale)
        visual = VisualPart(transformed(mesh, scaling), tuple(rgba))
        return cls(name=name or _model_name(path.stem), collision_parts=parts,
                   visual_parts=[visual], mass=mass, source=str(path),
                   decomposition_source=how)


class MeshPropObservables(composer.Observables):
    """Pose of the prop (its free joint's frame)."""

    @composer.observable
    def position(self):
        return observable.Generic(lambda physics: self._entity.get_pose(physics)[0])

    @composer.observable
    def orientation(self):
        return observable.Generic(lambda physics: self._entity.get_pose(physics)[1])


def solid_volume(mesh: trimesh.Trimesh, parts, scale: float) -> float:
    """The volume (m^3) of the solid: the mesh's own if it is watertight, else
    its convex parts' (which enclose a concave mesh's hollows too)."""
    if mesh.is_watertight and mesh.volume > 0:
        return _volume(mesh) * scale ** 3
    return math.fsum(_volume(p) for p in parts)


def _model_name(stem):
    name = "".join(c if c.isalnum() or c in "_-" else "_" for c in stem)
    return name or "mesh"


def _read_mesh(path: pathlib.Path):
    """The file's bytes and one validated triangle mesh, or a MeshError."""
    try:
        content = path.read_bytes()
    except OSError as e:
        raise MeshError(f"{path}: cannot read the file ({e.strerror or e})") from e
    if not content:
        raise MeshError(f"{path}: the file is empty")
    file_type = path.suffix.lstrip(".").lower()
    try:
        # Unprocessed first: processing would silently drop NaN vertices.
        loaded = trimesh.load(trimesh.util.wrap_as_stream(content),
                              file_type=file_type, force="mesh", process=False)
    except Exception as e:  # trimesh raises many types for malformed files.
        raise MeshError(f"{path}: not a readable {file_type or 'mesh'} file ({e})") from e
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshError(f"{path}: the mesh has no triangles")
    if not np.isfinite(loaded.vertices).all():
        raise MeshError(f"{path}: the mesh has non-finite (NaN or inf) vertices")
    loaded.process(validate=True)
    if len(loaded.faces) == 0 or not np.max(loaded.extents) > 0:
        raise MeshError(f"{path}: the mesh has no non-degenerate triangles")
    return loaded, content


def convex_parts(mesh: trimesh.Trimesh, content: bytes, source: str,
                 cache_dir=None, threshold: float = 0.08, max_parts: int = 16):
    """Convex parts of `mesh` and where they came from, using the disk cache.

    The cache key is the file content plus the decomposition settings, so an
    edited file or other settings never reuse stale parts.
    """
    try:
        hull = mesh.convex_hull
    except Exception as e:  # qhull: all points on a plane or a line
        raise MeshError(f"{source}: cannot be made into a valid collision shape: the mesh "
                        f"is flat (no volume) ({str(e).splitlines()[0]})") from e
    if mesh.is_volume and mesh.volume >= 0.98 * hull.volume:
        return [hull], "convex"
    key = hashlib.sha256(
        content + f"|coacd|{threshold}|{max_parts}|v{CACHE_FORMAT_VERSION}".encode()
    ).hexdigest()
    cache_file = pathlib.Path(cache_dir or default_cache_dir()) / f"{key}.npz"
    cached = _load_cached_parts(cache_file)
    if cached is not None:
        return cached, "cache"
    parts = _decompose(mesh, source, threshold, max_parts)
    _save_parts(cache_file, parts)
    return parts, "coacd"


def _decompose(mesh, source, threshold, max_parts):
    import coacd  # Imported lazily: only user meshes need it.

    coacd.set_log_level("error")
    try:
        result = coacd.run_coacd(
            coacd.Mesh(np.asarray(mesh.vertices, np.float64),
                       np.asarray(mesh.faces, np.int64)),
            threshold=threshold, max_convex_hull=max_parts, seed=0)
    except Exception as e:
        raise MeshError(f"{source}: convex decomposition failed ({e})") from e
    parts = [trimesh.Trimesh(v, f).convex_hull for v, f in result]
    parts = [p for p in parts if p.volume > MIN_PART_VOLUME_M3 * 1e-6]
    if not parts:
        raise MeshError(f"{source}: cannot be made into a valid collision shape "
                        "(convex decomposition produced no solid part)")
    return parts


def _load_cached_parts(cache_file: pathlib.Path):
    """Parts from a cache file, or None if absent, stale or unreadable."""
    if not cache_file.exists():
        return None
    try:
        with np.load(cache_file) as data:
            if int(data["format_version"]) != CACHE_FORMAT_VERSION:
                return None
            return [trimesh.Trimesh(data[f"v{i}"], data[f"f{i}"], process=False)
                    for i in range(int(data["num_parts"]))]
    except Exception:  # A torn or foreign file: recompute and replace it.
        return None


def _save_parts(cache_file: pathlib.Path, parts):
    """Atomic write: a crash leaves either no file or a complete one."""
    arrays = {"format_version": CACHE_FORMAT_VERSION, "num_parts": len(parts)}
    for i, part in enumerate(parts):
        arrays[f"v{i}"] = np.asarray(part.vertices, np.float64)
        arrays[f"f{i}"] = np.asarray(part.faces, np.int64)
    with fileio.atomic_output(cache_file) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
