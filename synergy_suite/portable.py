"""Dense layers whose bits do not depend on the CPU, for everything a rollout computes.

Why: NumPy's `@` calls OpenBLAS, which picks a kernel for the CPU it finds (Haswell,
SkylakeX, Zen, ...), and the kernels sum in different orders. A seeded rollout of a
policy then drifts apart between two x86-64 machines after a few hundred contact-rich
steps, so a shipped policy's recorded episodes would not replay elsewhere. MuJoCo's
`mju_mulMatVec` is compiled once for every x86-64 CPU, as is the physics it feeds: a
policy or R(z) computed with it replays wherever the physics does.
"""

import math

import mujoco
import numpy as np


class Dense:
    """x -> x W + b for one input (n,) or a batch (..., n), in float64."""

    def __init__(self, w, b):
        w = np.asarray(w, np.float64)
        if w.ndim != 2 or np.shape(b) != (w.shape[1],):
            raise ValueError(f"a dense layer needs W (n, m) and b (m,); got {w.shape} "
                             f"and {np.shape(b)}")
        self._rows = np.ascontiguousarray(w.T)  # (m, n): one output per row
        self._b = np.asarray(b, np.float64)

    @property
    def shape(self):
        return self._rows.shape[::-1]

    def __call__(self, x) -> np.ndarray:
        x = np.asarray(x, np.float64)
        rows = self._rows
        if x.ndim == 1 and x.shape[0] == rows.shape[1]:  # the rollout's case: kept lean
            out = np.empty(rows.shape[0])
            mujoco.mju_mulMatVec(out, rows, x)
            out += self._b
            return out
        if x.ndim == 0 or x.shape[-1] != rows.shape[1]:
            raise ValueError(f"a dense layer of {rows.shape[1]} inputs got an input of "
                             f"shape {x.shape}")
        flat = np.ascontiguousarray(x.reshape(-1, x.shape[-1]))
        out = np.empty((flat.shape[0], rows.shape[0]))
        for row, result in zip(flat, out):
            mujoco.mju_mulMatVec(result, rows, row)
        out += self._b
        return out.reshape(x.shape[:-1] + (rows.shape[0],))


def norm(vector) -> float:
    """The Euclidean norm, as MuJoCo sums it (np.linalg.norm is a BLAS dot)."""
    return float(mujoco.mju_norm(np.ascontiguousarray(vector, np.float64)))


def matvec(matrix, vector) -> np.ndarray:
    """matrix @ vector for one (m, n) matrix and one (n,) vector, as MuJoCo sums it."""
    matrix = np.ascontiguousarray(matrix, np.float64)
    out = np.empty(matrix.shape[0])
    mujoco.mju_mulMatVec(out, matrix, np.ascontiguousarray(vector, np.float64))
    return out


def solid_properties(vertices, faces):
    """(volume, centroid) of a closed triangle mesh, from its signed tetrahedra about
    the origin, each sum exactly rounded (math.fsum): trimesh's own mass properties
    sum with BLAS, and a geom mass one bit off is another body inertia."""
    v = np.asarray(vertices, np.float64)[np.asarray(faces)]
    a, b, c = v[:, 0], v[:, 1], v[:, 2]
    six_volumes = (a[:, 0] * (b[:, 1] * c[:, 2] - b[:, 2] * c[:, 1])
                   + a[:, 1] * (b[:, 2] * c[:, 0] - b[:, 0] * c[:, 2])
                   + a[:, 2] * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0]))
    six_volume = math.fsum(six_volumes.tolist())
    if six_volume == 0.0:
        return 0.0, np.zeros(3)
    moments = six_volumes[:, None] * (a + b + c)
    centroid = np.array([math.fsum(moments[:, k].tolist()) for k in range(3)])
    return six_volume / 6.0, centroid / (4.0 * six_volume)


def transform_points(points, matrix) -> np.ndarray:
    """points (n, 3) through the 4x4 affine `matrix`: each coordinate summed in one fixed
    order (trimesh's apply_transform is a BLAS product)."""
    points, matrix = np.asarray(points, np.float64), np.asarray(matrix, np.float64)
    return (points[:, 0:1] * matrix[:3, 0] + points[:, 1:2] * matrix[:3, 1]
            + points[:, 2:3] * matrix[:3, 2] + matrix[:3, 3])


def compose(first, second) -> np.ndarray:
    """The 4x4 product first @ second, summed in one fixed order."""
    first, second = np.asarray(first, np.float64), np.asarray(second, np.float64)
    product = first[:, 0:1] * second[0]
    for k in range(1, first.shape[1]):
        product = product + first[:, k:k + 1] * second[k]
    return product
