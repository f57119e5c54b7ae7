"""Synergy bundles: save/load round trip, the NumPy decoder, the shipped defaults."""

import json

import jax
import numpy as np
import pytest

from synergy_suite.models import decoder, pca, synergy
from synergy_suite.tasks import objects


def _bundle(z_dim=4, seed=0, hidden=(256, 256, 256, 256)):
    rng = np.random.default_rng(seed)
    templates = synergy._templates(z_dim, hidden)
    # Random (not initial) parameters and batch statistics, so folding is exercised.
    perturb = lambda tree: jax.tree_util.tree_map(
        lambda x: np.asarray(x) + rng.normal(0, 0.1, np.shape(x)).astype(np.float32), tree)
    regressor = perturb(templates["regressor"])
    regressor["batch_stats"] = jax.tree_util.tree_map(np.abs, regressor["batch_stats"])
    joints = rng.normal(0, 0.3, (50, 22))
    eigengrasps = pca.JointPCA.fit(joints, 4)
    return synergy.SynergyBundle(
        object_name="apple", z_dim=z_dim, encoder=perturb(templates["encoder"]),
        field=perturb(templates["field"]), regressor=regressor,
        center=np.array([0.01, 0.0, 0.02], np.float32), scale=0.03,
        z_low=-np.ones(z_dim, np.float32), z_high=2 * np.ones(z_dim, np.float32),
        joint_mean=np.full(22, 0.4, np.float32), joint_std=np.full(22, 0.2, np.float32),
        eigengrasps=eigengrasps, eigengrasp_low=-np.ones(4), eigengrasp_high=np.ones(4))


def test_round_trip_gives_identical_outputs(tmp_path):
    bundle = _bundle()
    synergy.save(tmp_path / "b", bundle)
    loaded = synergy.load(tmp_path / "b", object_name="apple")
    clouds = np.random.default_rng(1).normal(0.0, 0.03, (2, 64, 3)).astype(np.float32)
    z = np.random.default_rng(2).normal(size=(3, 4))
    np.testing.assert_array_equal(bundle.encode(clouds), loaded.encode(clouds))
    np.testing.assert_array_equal(bundle.joint_angles(z), loaded.joint_angles(z))
    key = jax.random.PRNGKey(0)
    np.testing.assert_array_equal(bundle.reconstruct(z[0], 32, key),
                                  loaded.reconstruct(z[0], 32, key))


def test_a_bundle_keeps_its_regressor_widths(tmp_path):
    bundle = _bundle(hidden=(64, 32))
    synergy.save(tmp_path / "b", bundle)
    meta = json.loads((tmp_path / "b" / "synergy.json").read_text())
    assert meta["regressor_hidden"] == [64, 32]
    loaded = synergy.load(tmp_path / "b")
    z = np.random.default_rng(2).normal(size=(3, 4))
    np.testing.assert_array_equal(bundle.joint_angles(z), loaded.joint_angles(z))
    np.testing.assert_allclose(decoder.load_decoder(tmp_path / "b").joint_angles(z),
                               bundle.joint_angles(z), atol=2e-5)
    # A bundle that does not say was built with the paper's widths: these do not fit.
    del meta["regressor_hidden"]
    (tmp_path / "b" / "synergy.json").write_text(json.dumps(meta))
    with pytest.raises(synergy.SynergyError, match="regressor.msgpack"):
        synergy.load(tmp_path / "b")
    meta["regressor_hidden"] = [64, 0]
    (tmp_path / "b" / "synergy.json").write_text(json.dumps(meta))
    with pytest.raises(synergy.SynergyError, match="regressor_hidden must be"):
        synergy.load(tmp_path / "b")


def test_numpy_decoder_reproduces_the_regressor(tmp_path):
    bundle = _bundle()
    synergy.save(tmp_path / "b", bundle)
    numpy_decoder = decoder.load_decoder(tmp_path / "b", "apple")
    z = np.random.default_rng(3).uniform(-1, 2, (16, 4))
    np.testing.assert_allclose(numpy_decoder.joint_angles(z), bundle.joint_angles(z),
                               atol=2e-5)
    # One latent at a time gives the batch's bits.
    np.testing.assert_array_equal(np.array([numpy_decoder.joint_angles(zi) for zi in z]),
                                  numpy_decoder.joint_angles(z))
    c = np.random.default_rng(4).uniform(-1, 1, 4)
    np.testing.assert_allclose(numpy_decoder.eigengrasp_angles(c),
                               bundle.eigengrasps.decode(c))
    # The rollout's folded decoders, from unit coordinates (clipped) to the box point's
    # angles: the same maps up to rounding, written into the caller's array.
    unit = np.random.default_rng(5).uniform(-1.3, 1.3, (16, 4))
    inside = (np.clip(unit, -1, 1) + 1) / 2
    out = np.empty((16, 22))
    joints = numpy_decoder.unit_joint_angles()
    for u, row in zip(unit, out):
        assert joints.into(u, row) is row
    z_box = numpy_decoder.z_low + inside * (numpy_decoder.z_high - numpy_decoder.z_low)
    np.testing.assert_allclose(out, numpy_decoder.joint_angles(z_box), rtol=0, atol=1e-12)
    wide = numpy_decoder.unit_joint_angles(width=9)  # an action's other coordinates after z
    wide.inputs[4:] = 0.7
    np.testing.assert_allclose(wide.into(unit[0], np.empty(22)), out[0], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="an input of 3 entries cannot hold 4"):
        numpy_decoder.unit_joint_angles(width=3)
    offset = np.linspace(-1, 1, 22)
    np.testing.assert_allclose(numpy_decoder.unit_joint_angles(minus=offset).into(
        unit[0], np.empty(22)), out[0] - offset, rtol=0, atol=1e-12)
    eigengrasps = numpy_decoder.unit_eigengrasp_angles()
    for u, row in zip(unit, out):
        eigengrasps.into(u, row)
    c_box = numpy_decoder.pca_low + inside * (numpy_decoder.pca_high - numpy_decoder.pca_low)
    np.testing.assert_allclose(out, numpy_decoder.eigengrasp_angles(c_box), rtol=0,
                               atol=1e-12)


@pytest.mark.heavy
def test_compact_bundles_are_smaller_and_close(tmp_path):
    bundle = _bundle()
    synergy.save(tmp_path / "full", bundle)
    synergy.save(tmp_path / "compact", bundle, compact=True)
    full = (tmp_path / "full" / "encoder.msgpack").stat().st_size
    assert (tmp_path / "compact" / "encoder.msgpack").stat().st_size < 0.6 * full
    z = np.zeros((1, 4))
    np.testing.assert_array_equal(synergy.load(tmp_path / "compact").joint_angles(z),
                                  bundle.joint_angles(z))  # the regressor stays float32


def test_bad_bundles_are_refused_clearly(tmp_path):
    with pytest.raises(synergy.SynergyError, match="missing synergy.json"):
        synergy.load(tmp_path / "nothing")
    synergy.save(tmp_path / "b", _bundle())
    with pytest.raises(synergy.SynergyError, match="not 'banana'"):
        synergy.load(tmp_path / "b", object_name="banana")
    meta = json.loads((tmp_path / "b" / "synergy.json").read_text())
    meta["joint_names"] = meta["joint_names"][::-1]
    (tmp_path / "b" / "synergy.json").write_text(json.dumps(meta))
    with pytest.raises(synergy.SynergyError, match="joint order"):
        synergy.load(tmp_path / "b")
    synergy.save(tmp_path / "c", _bundle())
    (tmp_path / "c" / "field.msgpack").unlink()
    with pytest.raises(synergy.SynergyError, match="field.msgpack"):
        synergy.load(tmp_path / "c")
    synergy.save(tmp_path / "d", _bundle(z_dim=4))
    (tmp_path / "d" / "encoder.msgpack").write_bytes(
        (lambda b: __import__("flax").serialization.to_bytes(b.encoder))(_bundle(z_dim=16)))
    with pytest.raises(synergy.SynergyError, match="encoder"):
        synergy.load(tmp_path / "d")


@pytest.mark.parametrize("name", objects.NAMES)
def test_shipped_defaults_load_and_decode_inside_the_joint_ranges(name):
    bundle = synergy.load_default(name)
    numpy_decoder = decoder.load_decoder(synergy.bundle_dir(name), name)
    z = np.linspace(bundle.z_low, bundle.z_high, 5)
    angles = numpy_decoder.joint_angles(z)
    assert angles.shape == (5, 22) and np.isfinite(angles).all()
    np.testing.assert_allclose(angles, bundle.joint_angles(z), atol=1e-4)
    assert bundle.info["objective"] in ("flow_matching", "likelihood")
