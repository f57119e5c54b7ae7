"""Point-cloud distances: Chamfer (the paper's Eq. 5) and exact EMD (Eq. 6).

EMD here is always the exact one: an optimal bijection between equal-size
clouds by linear assignment (scipy), with Euclidean ground distances, averaged
over points. Approximate EMDs (auction, Sinkhorn) differ from it by up to 10x
between published codes, so every report names which one it used.
"""

import numpy as np
from scipy import optimize, spatial

EMD_NAME = "exact EMD (linear assignment, mean Euclidean distance)"


def _check(a, b, equal_size=False):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    for name, x in (("first", a), ("second", b)):
        if x.ndim != 2 or x.shape[1] != 3 or len(x) == 0:
            raise ValueError(f"{name} cloud must have shape (N, 3) with N > 0, got {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError(f"{name} cloud has non-finite points")
    if equal_size and len(a) != len(b):
        raise ValueError(f"EMD needs clouds of equal size, got {len(a)} and {len(b)}")
    return a, b


def chamfer_distance(a, b) -> float:
    """Eq. 5: mean squared distance to the nearest neighbour, summed both ways."""
    a, b = _check(a, b)
    d_ab, _ = spatial.cKDTree(b).query(a)
    d_ba, _ = spatial.cKDTree(a).query(b)
    return float(np.mean(d_ab ** 2) + np.mean(d_ba ** 2))


def earth_movers_distance(a, b) -> float:
    """Eq. 6, exact: min over bijections of the mean Euclidean distance."""
    a, b = _check(a, b, equal_size=True)
    cost = spatial.distance.cdist(a, b)
    rows, cols = optimize.linear_sum_assignment(cost)
    return float(cost[rows, cols].mean())
