"""PointNet encoder: a contact point cloud -> a low-dimensional latent z.

As in PointNet (and the paper, section 2.2.3): an input T-Net predicts a 3x3
alignment of the points, per-point 1-D convolutions 128-128-256-512 with batch
norm (a feature T-Net aligns the 128-d features after the first), a max-pool
over points (so the order of points does not matter), then fully connected
256-64-z_dim. The feature transform's orthogonality penalty is returned for
the training loss.
"""

from typing import Sequence, Tuple

import flax.linen as nn
import jax.numpy as jnp


class TNet(nn.Module):
    """Predicts a k x k transform from a set of k-d points (identity at init)."""
    k: int
    widths: Sequence[int] = (64, 128, 256)
    head: Sequence[int] = (128, 64)

    @nn.compact
    def __call__(self, x, train: bool):
        for width in self.widths:
            x = nn.relu(nn.BatchNorm(use_running_average=not train)(nn.Dense(width)(x)))
        x = jnp.max(x, axis=-2)
        for width in self.head:
            x = nn.relu(nn.BatchNorm(use_running_average=not train)(nn.Dense(width)(x)))
        delta = nn.Dense(self.k * self.k, kernel_init=nn.initializers.zeros)(x)
        return jnp.eye(self.k) + delta.reshape(x.shape[:-1] + (self.k, self.k))


class PointNetEncoder(nn.Module):
    z_dim: int = 4
    conv_widths: Sequence[int] = (128, 128, 256, 512)
    fc_widths: Sequence[int] = (256, 64)

    @nn.compact
    def __call__(self, points, train: bool = False) -> Tuple[jnp.ndarray, jnp.ndarray]:
        """points (B, N, 3) -> (z (B, z_dim), feature-transform penalty scalar)."""
        if points.ndim != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must have shape (batch, N, 3), got {points.shape}")
        x = points @ TNet(3, name="input_tnet")(points, train)
        x = nn.relu(nn.BatchNorm(use_running_average=not train)(
            nn.Dense(self.conv_widths[0])(x)))
        transform = TNet(self.conv_widths[0], name="feature_tnet")(x, train)
        x = x @ transform
        for width in self.conv_widths[1:]:
            x = nn.relu(nn.BatchNorm(use_running_average=not train)(nn.Dense(width)(x)))
        x = jnp.max(x, axis=1)  # symmetric: invariant to the order of the points
        for width in self.fc_widths:
            x = nn.relu(nn.BatchNorm(use_running_average=not train)(nn.Dense(width)(x)))
        z = nn.Dense(self.z_dim)(x)
        identity = jnp.eye(transform.shape[-1])
        penalty = jnp.mean(jnp.sum((identity - transform @ jnp.swapaxes(transform, -1, -2))
                                   ** 2, axis=(-2, -1)))
        return z, penalty
