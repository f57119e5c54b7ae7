"""The deep regressor R(z) -> 22 finger joint angles (paper, section 2.3.2).

Fully connected layers with batch norm and ReLU (the paper: four of 256; the
widths are the training config's), a linear output, trained with MSE (Adam 3e-4
in the paper) on encoder codes of the haptic-map dataset with the encoder frozen.
"""

from typing import Sequence

import flax.linen as nn
import numpy as np

NUM_FINGER_JOINTS = 22
PAPER_HIDDEN = (256, 256, 256, 256)  # also what a bundle that does not say was built with


class JointRegressor(nn.Module):
    hidden: Sequence[int] = PAPER_HIDDEN
    num_joints: int = NUM_FINGER_JOINTS

    @nn.compact
    def __call__(self, z, train: bool = False):
        x = z
        for width in self.hidden:
            x = nn.relu(nn.BatchNorm(use_running_average=not train)(nn.Dense(width)(x)))
        return nn.Dense(self.num_joints)(x)


def hidden_of(variables) -> tuple:
    """The hidden widths of trained JointRegressor variables (all but the output layer)."""
    params = variables["params"]
    dense = sorted((k for k in params if k.startswith("Dense_")), key=lambda k: int(k[6:]))
    return tuple(int(params[k]["kernel"].shape[1]) for k in dense[:-1])


def per_joint_error_percent(predicted, actual, joint_ranges) -> np.ndarray:
    """Mean absolute error of each joint as a percentage of its range (low, high)."""
    predicted, actual = np.asarray(predicted), np.asarray(actual)
    ranges = np.asarray(joint_ranges, np.float64)
    if predicted.shape != actual.shape or predicted.shape[-1] != len(ranges):
        raise ValueError(f"shapes differ: predicted {predicted.shape}, actual {actual.shape}, "
                         f"{len(ranges)} joint ranges")
    span = ranges[:, 1] - ranges[:, 0]
    if not np.all(span > 0):
        raise ValueError("every joint range must have high > low")
    return 100.0 * np.mean(np.abs(predicted - actual), axis=0) / span


def reference_errors(clouds, labels, is_test, joint_ranges, neighbours: int = 9,
                     bins: int = 12) -> dict:
    """Held-out per-joint errors (% of range) of two references that bracket R(z):
    `mean_pose`, the training grasps' mean pose (what a z that carries nothing
    gives), and `nearest_clouds`, the mean pose of the `neighbours` training clouds
    nearest to each test cloud in occupancy on a bins^3 grid (what the clouds
    themselves carry about the pose). Why: R(z) far above the second says the latent,
    not the data, loses the pose."""
    from synergy_suite.models import pca
    clouds, labels = np.asarray(clouds, np.float64), np.asarray(labels, np.float64)
    test = np.asarray(is_test, bool)
    train = ~test
    if clouds.ndim != 3 or clouds.shape[2] != 3 or labels.shape[:1] != clouds.shape[:1]:
        raise ValueError(f"need clouds (n, N, 3) and labels (n, joints), got {clouds.shape} "
                         f"and {labels.shape}")
    if not train.any() or not test.any():
        raise ValueError(f"need at least one training and one test cloud, got "
                         f"{int(train.sum())} and {int(test.sum())}")
    neighbours = min(neighbours, int(train.sum()))  # toy builds have fewer
    flat = clouds.reshape(-1, 3)
    grid = pca.CloudPCA.histogram(clouds, flat.min(0) - 1e-6, flat.max(0) + 1e-6, bins)
    a, b = grid[train], grid[test]
    distance = (b ** 2).sum(1)[:, None] - 2 * b @ a.T + (a ** 2).sum(1)[None]
    nearest = np.argsort(distance, axis=1, kind="stable")[:, :neighbours]
    mean_pose = np.broadcast_to(labels[train].mean(0), labels[test].shape)
    return dict(
        mean_pose=per_joint_error_percent(mean_pose, labels[test], joint_ranges).tolist(),
        nearest_clouds=per_joint_error_percent(labels[train][nearest].mean(1), labels[test],
                                               joint_ranges).tolist())
