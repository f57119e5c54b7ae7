"""The contact-map and haptic-map dataset files: schema, atomic save, checked load.

Contact-map dataset (paper 2.2.2): contact point clouds of one object, split
train/test. Haptic-map dataset (2.3.1): pairs of (contact cloud h', 22 finger
joint angles u') with the id of the grasp each pair came from, the 22
finger commands that held that grasp and the 22 of its pre-shape (the
regressor may learn any of them). Both are .npz
files without pickles, carrying a format version, their kind, the object name
and (haptic) the joint order; `load` checks all of it and never writes.
"""

import dataclasses
import os
from typing import Optional

import numpy as np

from synergy_suite import fileio
from synergy_suite.tasks.adroit import FINGER_JOINTS

FORMAT_VERSION = 3  # 2: haptic finger_commands; 3: haptic pre_shapes
KINDS = ("contact_map", "haptic_map")
HAPTIC_TARGETS = ("joint_angles", "finger_commands", "pre_shapes")  # per pair, (22,) each


class DatasetError(ValueError):
    """A dataset file that does not match the schema; names the file and field."""


@dataclasses.dataclass
class Dataset:
    kind: str
    object_name: str
    points: np.ndarray  # (n, N, 3) float32, object frame, metres
    is_test: np.ndarray  # (n,) bool
    joint_angles: Optional[np.ndarray] = None  # (n, 22) float32, haptic only
    grasp_ids: Optional[np.ndarray] = None  # (n,) int64, haptic only
    finger_commands: Optional[np.ndarray] = None  # (n, 22) float32, haptic only
    pre_shapes: Optional[np.ndarray] = None  # (n, 22) float32, haptic only
    joint_names: tuple = FINGER_JOINTS

    def split(self, test: bool):
        """The train (test=False) or test part as a new Dataset."""
        mask = self.is_test == test
        pick = lambda x: None if x is None else x[mask]
        return dataclasses.replace(self, points=self.points[mask], is_test=self.is_test[mask],
                                   joint_angles=pick(self.joint_angles),
                                   grasp_ids=pick(self.grasp_ids),
                                   finger_commands=pick(self.finger_commands),
                                   pre_shapes=pick(self.pre_shapes))

    def validate(self, source: str = "<dataset>"):
        def fail(message):
            raise DatasetError(f"{source}: {message}")
        if self.kind not in KINDS:
            fail(f"kind must be one of {KINDS}, got {self.kind!r}")
        p = self.points
        if p.ndim != 3 or p.shape[2] != 3 or p.shape[0] == 0:
            fail(f"points must have shape (n > 0, N, 3), got {p.shape}")
        if p.dtype != np.float32 or not np.isfinite(p).all():
            fail(f"points must be finite float32, got {p.dtype}"
                 + ("" if np.isfinite(p).all() else " with non-finite values"))
        if self.is_test.shape != (p.shape[0],) or self.is_test.dtype != np.bool_:
            fail(f"is_test must be bool of shape ({p.shape[0]},)")
        if self.kind == "haptic_map":
            g = self.grasp_ids
            for field in HAPTIC_TARGETS:
                u = getattr(self, field)
                if (u is None or u.shape != (p.shape[0], len(FINGER_JOINTS))
                        or u.dtype != np.float32):
                    fail(f"{field} must be float32 of shape ({p.shape[0]}, "
                         f"{len(FINGER_JOINTS)})")
                if not np.isfinite(u).all():
                    fail(f"{field} has non-finite values")
            if g is None or g.shape != (p.shape[0],) or g.dtype != np.int64:
                fail(f"grasp_ids must be int64 of shape ({p.shape[0]},)")
            if tuple(self.joint_names) != FINGER_JOINTS:
                fail(f"joint order {tuple(self.joint_names)} differs from this release's "
                     f"{FINGER_JOINTS}")
        return self


def save(path, dataset: Dataset):
    dataset.validate(str(path))
    arrays = dict(format_version=np.int64(FORMAT_VERSION), kind=np.str_(dataset.kind),
                  object_name=np.str_(dataset.object_name), points=dataset.points,
                  is_test=dataset.is_test)
    if dataset.kind == "haptic_map":
        arrays.update(joint_angles=dataset.joint_angles, grasp_ids=dataset.grasp_ids,
                      finger_commands=dataset.finger_commands,
                      pre_shapes=dataset.pre_shapes, joint_names=np.array(dataset.joint_names))
    with fileio.atomic_output(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)  # float clouds barely compress; zlib only costs time


def load(path, kind: Optional[str] = None, object_name: Optional[str] = None) -> Dataset:
    """A checked Dataset; `kind` and `object_name`, if given, must match."""
    path = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            contents = {key: data[key] for key in data.files}
    except FileNotFoundError:
        raise
    except Exception as e:
        raise DatasetError(f"{path}: not a readable dataset file ({e})") from e
    version = contents.get("format_version")
    if version is None or int(version) != FORMAT_VERSION:
        raise DatasetError(f"{path}: dataset format {version!r}; this release reads "
                           f"{FORMAT_VERSION}")
    missing = {"kind", "object_name", "points", "is_test"} - set(contents)
    if missing:
        raise DatasetError(f"{path}: missing fields {sorted(missing)}")
    dataset = Dataset(
        kind=str(contents["kind"]), object_name=str(contents["object_name"]),
        points=contents["points"], is_test=contents["is_test"],
        joint_angles=contents.get("joint_angles"), grasp_ids=contents.get("grasp_ids"),
        finger_commands=contents.get("finger_commands"),
        pre_shapes=contents.get("pre_shapes"),
        joint_names=tuple(str(n) for n in contents.get("joint_names", FINGER_JOINTS)))
    dataset.validate(path)
    if kind is not None and dataset.kind != kind:
        raise DatasetError(f"{path}: a {dataset.kind} dataset, expected {kind}")
    if object_name is not None and dataset.object_name != object_name:
        raise DatasetError(f"{path}: holds {dataset.object_name!r}, expected {object_name!r}")
    return dataset


def split_mask(n: int, test_fraction: float, rng: np.random.Generator) -> np.ndarray:
    """A seeded random train/test assignment with round(n * test_fraction) test items,
    but at least one of each where n >= 2 and test_fraction > 0 (a toy build of two
    grasps still has a test grasp to score R(z) on)."""
    count = int(round(n * test_fraction))
    if n >= 2 and test_fraction > 0:
        count = min(max(count, 1), n - 1)
    is_test = np.zeros(n, bool)
    is_test[rng.permutation(n)[:count]] = True
    return is_test
