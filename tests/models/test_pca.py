import numpy as np
import pytest

from synergy_suite.models import metrics, pca


def test_joint_pca_recovers_a_two_synergy_hand():
    rng = np.random.default_rng(0)
    basis = rng.normal(size=(2, 22))
    z = rng.normal(size=(300, 2))
    angles = 0.5 + z @ basis + 1e-3 * rng.normal(size=(300, 22))
    model = pca.JointPCA.fit(angles, components=4)
    assert model.explained_variance_ratio[:2].sum() > 0.999
    np.testing.assert_allclose(model.decode(model.encode(angles)), angles, atol=1e-2)
    # Two components suffice; a single one does not.
    one = pca.JointPCA.fit(angles, components=1)
    assert np.abs(one.decode(one.encode(angles)) - angles).max() > 0.1


def test_joint_pca_bad_input():
    with pytest.raises(ValueError, match="components must be in 1..3"):
        pca.JointPCA.fit(np.zeros((3, 22)), components=4)
    with pytest.raises(ValueError, match="non-finite"):
        pca.JointPCA.fit(np.full((5, 22), np.nan))


def _blobs(rng, n, shift):
    centers = np.array([[0.0, 0, 0], [0.05, 0, 0]])
    which = rng.integers(0, 2, size=(n, 512))
    return centers[which] + 0.005 * rng.normal(size=(n, 512, 3)) + shift[:, None, :]


def test_cloud_pca_reconstruction_is_close_to_its_own_cloud():
    rng = np.random.default_rng(1)
    shift = np.zeros((40, 3))
    shift[:, 2] = rng.choice([0.0, 0.03], size=40)  # two families of clouds
    clouds = _blobs(rng, 40, shift)
    model = pca.CloudPCA.fit(clouds, components=4, bins=12)
    recon = model.decode(model.encode(clouds[:5]), num_points=512)
    assert recon.shape == (5, 512, 3)
    good = np.mean([metrics.chamfer_distance(a, b) for a, b in zip(clouds[:5], recon)])
    # A random cloud from the other family is much farther than the reconstruction.
    other = [metrics.chamfer_distance(clouds[i], clouds[j]) for i in range(5)
             for j in range(5, 40) if shift[i, 2] != shift[j, 2]][:5]
    assert good < 0.2 * np.mean(other)
    ratio = model.explained_variance_ratio
    assert np.all(np.diff(ratio) <= 0) and 0 < ratio.sum() <= 1
