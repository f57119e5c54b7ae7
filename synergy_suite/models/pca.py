"""PCA baselines: joint-angle synergies (eigengrasps) and point-cloud PCA.

`JointPCA` is the classic synergy space (Santello et al.; GraspIt!'s
eigengrasps): principal components of the 22 finger joint angles.

`CloudPCA` gives Table 1 its PCA row. A point cloud has no fixed order, so it is
first turned into a fixed-size vector: its normalized occupancy histogram on a
regular grid (16^3 cells by default) over a box fitted to the training clouds.
PCA runs on those vectors; decoding clips the reconstructed density at zero
and samples points from it (uniformly inside each chosen cell).
"""

import dataclasses
from typing import Optional

import numpy as np


def _fit(data: np.ndarray, components: int):
    if data.ndim != 2 or len(data) < 2:
        raise ValueError(f"PCA needs an (n >= 2, d) array, got shape {data.shape}")
    if not np.isfinite(data).all():
        raise ValueError("PCA data has non-finite values")
    if not 1 <= components <= min(data.shape):
        raise ValueError(f"components must be in 1..{min(data.shape)}, got {components}")
    mean = data.mean(axis=0)
    _, singular, vt = np.linalg.svd(data - mean, full_matrices=False)
    variance = singular ** 2 / (len(data) - 1)
    return mean, vt[:components], variance[:components] / variance.sum()


@dataclasses.dataclass
class JointPCA:
    """Eigengrasps: z = (u - mean) V^T, u = mean + z V."""
    mean: np.ndarray
    components: np.ndarray  # (k, 22)
    explained_variance_ratio: np.ndarray  # (k,)

    @classmethod
    def fit(cls, joint_angles: np.ndarray, components: int = 4) -> "JointPCA":
        return cls(*_fit(np.asarray(joint_angles, np.float64), components))

    def encode(self, joint_angles):
        return (np.asarray(joint_angles) - self.mean) @ self.components.T

    def decode(self, z):
        return self.mean + np.asarray(z) @ self.components


@dataclasses.dataclass
class CloudPCA:
    """PCA of clouds as occupancy histograms on a fixed grid."""
    low: np.ndarray
    high: np.ndarray
    bins: int
    mean: np.ndarray
    components: np.ndarray
    explained_variance_ratio: np.ndarray

    @staticmethod
    def histogram(clouds, low, high, bins) -> np.ndarray:
        """(n, bins^3) normalized occupancy of each cloud (points outside are clipped in)."""
        clouds = np.asarray(clouds, np.float64)
        cells = np.clip(((clouds - low) / (high - low) * bins).astype(int), 0, bins - 1)
        flat = (cells[..., 0] * bins + cells[..., 1]) * bins + cells[..., 2]
        out = np.zeros((len(clouds), bins ** 3))
        for i, index in enumerate(flat):
            out[i] = np.bincount(index, minlength=bins ** 3) / len(index)
        return out

    @classmethod
    def fit(cls, clouds, components: int = 4, bins: int = 16) -> "CloudPCA":
        clouds = np.asarray(clouds, np.float64)
        if clouds.ndim != 3 or clouds.shape[2] != 3:
            raise ValueError(f"clouds must have shape (n, N, 3), got {clouds.shape}")
        low, high = clouds.reshape(-1, 3).min(0), clouds.reshape(-1, 3).max(0)
        pad = 1e-6 + 1e-3 * (high - low)
        low, high = low - pad, high + pad
        mean, vt, ratio = _fit(cls.histogram(clouds, low, high, bins), components)
        return cls(low, high, bins, mean, vt, ratio)

    def encode(self, clouds):
        return (self.histogram(clouds, self.low, self.high, self.bins) - self.mean) @ \
            self.components.T

    def decode(self, z, num_points: int, rng: Optional[np.random.Generator] = None):
        """(n, num_points, 3) clouds sampled from the reconstructed densities."""
        rng = rng or np.random.default_rng(0)
        z = np.atleast_2d(z)
        density = np.maximum(self.mean + z @ self.components, 0.0)
        size = (self.high - self.low) / self.bins
        clouds = []
        for d in density:
            d = d / d.sum() if d.sum() > 0 else np.full_like(d, 1 / d.size)
            cell = rng.choice(d.size, size=num_points, p=d)
            index = np.stack(np.unravel_index(cell, (self.bins,) * 3), axis=1)
            clouds.append(self.low + (index + rng.uniform(size=(num_points, 3))) * size)
        return np.array(clouds)
