"""ContactDB contact maps -> contact point clouds (paper, section 2.2.2).

A ContactDB map is a mesh (PLY, metres) with per-vertex colours whose red
channel is the thermal contact value (R = G = B; 0..255 -> 0..1, 0 meaning
"not observed"). One map's observed values are normalized to [0, 1], and points
are sampled uniformly by area from the surface where the (barycentrically
interpolated) value is at least a threshold, 0.75 by default, optionally under
a random rotation (the paper's augmentation).
"""

import pathlib
from typing import Optional, Tuple

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

DEFAULT_POINTS = 2048
DEFAULT_THRESHOLD = 0.75


class ContactMapError(ValueError):
    """A contact map that cannot be used; the message names the file and why."""


def load_contact_map(path) -> Tuple[trimesh.Trimesh, np.ndarray]:
    """The mesh and raw per-vertex contact values (red / 255) of a ContactDB PLY."""
    path = pathlib.Path(path)
    try:
        mesh = trimesh.load(path, process=False, force="mesh")
    except Exception as e:
        raise ContactMapError(f"{path}: not a readable mesh ({e})") from e
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ContactMapError(f"{path}: the mesh has no triangles")
    if not np.isfinite(np.asarray(mesh.vertices, np.float64)).all():
        raise ContactMapError(f"{path}: the mesh has non-finite (NaN or inf) vertices")
    if mesh.visual.kind != "vertex":
        raise ContactMapError(f"{path}: no per-vertex colours, so no contact values")
    values = mesh.visual.vertex_colors[:, 0].astype(np.float64) / 255.0
    if not (values > 0).any():
        raise ContactMapError(f"{path}: the contact map is all zero (no vertex has any "
                              "red, so nothing was observed)")
    return mesh, values


def normalize_contact(values: np.ndarray, source: str = "<map>") -> np.ndarray:
    """Observed values (> 0) rescaled to [0, 1]; unobserved stay 0."""
    values = np.asarray(values, np.float64)
    if not np.isfinite(values).all():
        raise ContactMapError(f"{source}: non-finite contact values")
    observed = values > 0
    if not observed.any():
        raise ContactMapError(f"{source}: the contact map is all zero (nothing observed)")
    low, high = values[observed].min(), values[observed].max()
    out = np.zeros_like(values)
    out[observed] = (values[observed] - low) / (high - low) if high > low else 1.0
    return out


def sample_contact_points(mesh: trimesh.Trimesh, values: np.ndarray,
                          num_points: int = DEFAULT_POINTS,
                          threshold: float = DEFAULT_THRESHOLD,
                          rng: Optional[np.random.Generator] = None,
                          rotate: bool = False, source: str = "<map>"):
    """(points (num_points, 3), rotation (3, 3)) from the high-contact region.

    `values` are per-vertex, raw or normalized (they are normalized here).
    """
    rng = rng or np.random.default_rng(0)
    vertices = np.asarray(mesh.vertices, np.float64)
    if not np.isfinite(vertices).all():
        raise ContactMapError(f"{source}: the mesh has non-finite vertices")
    if len(values) != len(vertices):
        raise ContactMapError(f"{source}: {len(values)} contact values for "
                              f"{len(vertices)} vertices")
    normalized = normalize_contact(values, source)
    faces = np.asarray(mesh.faces)
    face_values = normalized[faces]  # (F, 3)
    # Only faces with some vertex at the threshold can contain qualifying points.
    candidates = np.flatnonzero(face_values.max(axis=1) >= threshold)
    areas = mesh.area_faces[candidates]
    if len(candidates) == 0 or areas.sum() <= 0:
        raise ContactMapError(f"{source}: no surface has contact >= {threshold}")
    probabilities = areas / areas.sum()
    points, attempts = [], 0
    while sum(len(p) for p in points) < num_points:
        attempts += 1
        if attempts > 200:
            raise ContactMapError(f"{source}: the region with contact >= {threshold} "
                                  "is too small to sample")
        batch = 4 * num_points
        face = candidates[rng.choice(len(candidates), size=batch, p=probabilities)]
        u, v = rng.uniform(size=(2, batch))
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        weights = np.stack([1 - u - v, u, v], axis=1)
        value = np.sum(weights * normalized[faces[face]], axis=1)
        keep = value >= threshold
        corners = vertices[faces[face[keep]]]  # (k, 3, 3)
        points.append(np.einsum("kc,kcd->kd", weights[keep], corners))
    points = np.concatenate(points)[:num_points]
    rotation = (Rotation.random(random_state=rng.integers(2 ** 32)).as_matrix() if rotate
                else np.eye(3))
    return points @ rotation.T, rotation


def contact_points_from_file(path, num_points: int = DEFAULT_POINTS,
                             threshold: float = DEFAULT_THRESHOLD, rng=None,
                             rotate: bool = False):
    mesh, values = load_contact_map(path)
    return sample_contact_points(mesh, values, num_points, threshold, rng, rotate,
                                 source=str(path))
