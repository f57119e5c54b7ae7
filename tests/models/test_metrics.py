import numpy as np
import pytest

from synergy_suite.models import metrics


def test_identical_clouds_are_at_zero():
    cloud = np.random.default_rng(0).normal(size=(100, 3))
    assert metrics.chamfer_distance(cloud, cloud) == 0.0
    assert metrics.earth_movers_distance(cloud, cloud[::-1]) == pytest.approx(0.0, abs=1e-12)


def test_translated_cloud_has_known_distances():
    cloud = np.random.default_rng(1).uniform(size=(200, 3)) * 0.01  # spread 1 cm
    shift = np.array([0.3, 0.0, 0.4])  # 0.5 m, far larger than the spread
    moved = cloud + shift
    # EMD of a rigid translation much larger than the cloud: exactly |shift|.
    assert metrics.earth_movers_distance(cloud, moved) == pytest.approx(0.5, rel=1e-3)
    # Chamfer: both directions ~ |shift|^2.
    assert metrics.chamfer_distance(cloud, moved) == pytest.approx(2 * 0.25, rel=0.05)


def test_two_point_hand_case():
    a = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    b = np.array([[0.0, 1, 0], [1.0, 2, 0]])
    # Nearest neighbours: a0->b0 (1), a1->b0 (sqrt 2); b0->a0 (1), b1->a1 (2).
    assert metrics.chamfer_distance(a, b) == pytest.approx((1 + 2) / 2 + (1 + 4) / 2)
    # Best bijection a0-b0, a1-b1: (1 + 2) / 2.
    assert metrics.earth_movers_distance(a, b) == pytest.approx(1.5)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match=r"first cloud must have shape \(N, 3\)"):
        metrics.chamfer_distance(np.zeros((5, 2)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        metrics.chamfer_distance(np.zeros((5, 3)), np.full((5, 3), np.nan))
    with pytest.raises(ValueError, match="equal size, got 5 and 4"):
        metrics.earth_movers_distance(np.zeros((5, 3)), np.zeros((4, 3)))
