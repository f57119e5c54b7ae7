import numpy as np
import pytest

from synergy_suite.data import datasets
from synergy_suite.tasks.adroit import FINGER_JOINTS


def _haptic(n=10, points=16, seed=0):
    rng = np.random.default_rng(seed)
    return datasets.Dataset(
        kind="haptic_map", object_name="apple",
        points=rng.normal(size=(n, points, 3)).astype(np.float32),
        is_test=datasets.split_mask(n, 0.2, rng),
        joint_angles=rng.uniform(0, 1.5, size=(n, 22)).astype(np.float32),
        finger_commands=rng.uniform(0, 1.5, size=(n, 22)).astype(np.float32),
        pre_shapes=rng.uniform(0, 0.5, size=(n, 22)).astype(np.float32),
        grasp_ids=np.arange(n, dtype=np.int64) // 3)


def test_round_trip_and_split(tmp_path):
    path = tmp_path / "apple_haptic.npz"
    original = _haptic()
    datasets.save(path, original)
    loaded = datasets.load(path, kind="haptic_map", object_name="apple")
    np.testing.assert_array_equal(loaded.points, original.points)
    np.testing.assert_array_equal(loaded.joint_angles, original.joint_angles)
    np.testing.assert_array_equal(loaded.finger_commands, original.finger_commands)
    np.testing.assert_array_equal(loaded.pre_shapes, original.pre_shapes)
    np.testing.assert_array_equal(loaded.split(test=True).pre_shapes,
                                  original.pre_shapes[original.is_test])
    np.testing.assert_array_equal(loaded.grasp_ids, original.grasp_ids)
    np.testing.assert_array_equal(loaded.split(test=True).finger_commands,
                                  original.finger_commands[original.is_test])
    assert loaded.joint_names == FINGER_JOINTS
    assert loaded.is_test.sum() == 2 and len(loaded.split(test=False).points) == 8
    contact = datasets.Dataset("contact_map", "apple", original.points, original.is_test)
    datasets.save(tmp_path / "apple_contact.npz", contact)
    assert datasets.load(tmp_path / "apple_contact.npz").joint_angles is None


def test_load_checks_kind_object_and_never_writes(tmp_path):
    path = tmp_path / "d.npz"
    datasets.save(path, _haptic())
    before = path.read_bytes()
    with pytest.raises(datasets.DatasetError, match="a haptic_map dataset, expected contact_map"):
        datasets.load(path, kind="contact_map")
    with pytest.raises(datasets.DatasetError, match="holds 'apple', expected 'banana'"):
        datasets.load(path, object_name="banana")
    assert path.read_bytes() == before


@pytest.mark.parametrize("field, value, message", [
    ("points", np.zeros((10, 16, 2), np.float32), r"points must have shape"),
    ("points", np.full((10, 16, 3), np.nan, np.float32), "non-finite"),
    ("joint_angles", np.zeros((10, 21), np.float32), r"joint_angles must be float32 of shape"),
    ("joint_angles", np.zeros((10, 22), np.float64), r"joint_angles must be float32"),
    ("finger_commands", None, r"finger_commands must be float32 of shape"),
    ("finger_commands", np.full((10, 22), np.inf, np.float32), "finger_commands has non-finite"),
    ("pre_shapes", None, r"pre_shapes must be float32 of shape"),
    ("pre_shapes", np.zeros((10, 22), np.float16), r"pre_shapes must be float32"),
    ("joint_names", tuple(reversed(FINGER_JOINTS)), "joint order"),
    ("grasp_ids", np.zeros(10, np.int32), "grasp_ids must be int64"),
])
def test_schema_violations_are_named(tmp_path, field, value, message):
    import dataclasses
    bad = dataclasses.replace(_haptic(), **{field: value})
    with pytest.raises(datasets.DatasetError, match=message):
        datasets.save(tmp_path / "bad.npz", bad)
    assert not list(tmp_path.iterdir())  # nothing written


def test_broken_and_foreign_files(tmp_path):
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(datasets.DatasetError, match="broken.npz: not a readable dataset"):
        datasets.load(broken)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, points=np.zeros((1, 2, 3)))
    with pytest.raises(datasets.DatasetError, match="dataset format None"):
        datasets.load(foreign)


@pytest.mark.parametrize("n, fraction, tests", [(300, 0.2, 60), (162, 0.1, 16), (2, 0.2, 1),
                                                (5, 0.1, 1), (2, 0.9, 1), (1, 0.2, 0),
                                                (10, 0.0, 0)])
def test_a_split_holds_a_test_and_a_training_item_wherever_it_can(n, fraction, tests):
    # round(2 * 0.2) and round(5 * 0.1) are 0: a toy build would have no test grasp.
    mask = datasets.split_mask(n, fraction, np.random.default_rng(0))
    assert mask.shape == (n,) and int(mask.sum()) == tests
    # The same draw as before wherever the rounded count already had both.
    if tests == int(round(n * fraction)):
        expected = np.zeros(n, bool)
        expected[np.random.default_rng(0).permutation(n)[:tests]] = True
        np.testing.assert_array_equal(mask, expected)
