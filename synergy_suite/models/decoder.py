"""The policy-side part of a synergy bundle in NumPy: R(z) and the eigengrasps.

Actor processes import no JAX (policy steps run in NumPy), so a bundle also
holds `policy_decoder.npz`: the regressor's dense layers with batch norm folded
in, the latent range, the joint normalization and the 4 joint-angle PCA
synergies of the same haptic data. Decoding one action costs five small
matrix-vector products.
"""

import hashlib
import pathlib
from typing import List, Tuple

import numpy as np

from synergy_suite import portable
from synergy_suite.tasks.adroit import FINGER_JOINTS

DECODER_FILE = "policy_decoder.npz"
BATCH_NORM_EPSILON = 1e-5  # flax.linen.BatchNorm's default


class SynergyError(ValueError):
    """A synergy bundle that is missing, malformed or built for another hand."""


def fold_regressor(variables) -> List[Tuple[np.ndarray, np.ndarray]]:
    """Flax JointRegressor variables -> [(W, b)], batch norm folded into each W, b."""
    params, stats = variables["params"], variables["batch_stats"]
    dense = sorted((k for k in params if k.startswith("Dense_")), key=lambda k: int(k[6:]))
    layers = []
    for i, name in enumerate(dense):
        w = np.asarray(params[name]["kernel"], np.float64)
        b = np.asarray(params[name]["bias"], np.float64)
        bn = f"BatchNorm_{i}"
        if bn in params:
            factor = np.asarray(params[bn]["scale"], np.float64) / np.sqrt(
                np.asarray(stats[bn]["var"], np.float64) + BATCH_NORM_EPSILON)
            w = w * factor
            b = (b - np.asarray(stats[bn]["mean"], np.float64)) * factor + np.asarray(
                params[bn]["bias"], np.float64)
        layers.append((w, b))
    return layers


class SynergyDecoder:
    """z -> 22 finger joint angles, and PCA coefficients -> joint angles."""

    def __init__(self, object_name, layers, z_low, z_high, joint_mean, joint_std,
                 pca_mean, pca_components, pca_low, pca_high):
        self.object_name = object_name
        # Stored as float32 (half the file); decoded in float64 with CPU-independent
        # sums (synergy_suite.portable), so a rollout's actions replay on any machine.
        self.layers = [(np.asarray(w, np.float32), np.asarray(b, np.float32))
                       for w, b in layers]
        self._dense = [portable.Dense(w, b) for w, b in self.layers]
        # One buffer per hidden layer for the rollout's one latent per step.
        self._hidden = [np.empty(d.shape[1]) for d in self._dense[:-1]]
        self._eigengrasps = portable.Dense(pca_components, pca_mean)
        self.z_low, self.z_high = np.asarray(z_low, np.float64), np.asarray(z_high, np.float64)
        self.joint_mean = np.asarray(joint_mean, np.float64)
        self.joint_std = np.asarray(joint_std, np.float64)
        self.pca_mean = np.asarray(pca_mean, np.float64)
        self.pca_components = np.asarray(pca_components, np.float64)
        self.pca_low, self.pca_high = np.asarray(pca_low, np.float64), np.asarray(pca_high,
                                                                                  np.float64)
        self._fingerprint = None

    @property
    def z_dim(self) -> int:
        return len(self.z_low)

    @property
    def fingerprint(self) -> str:
        """SHA-256 (16 hex digits) of every number the decoding uses. A policy, a
        teacher's grasp synergy or a search's trial means something only with the
        bundle it was made with: runs record this and refuse another."""
        if self._fingerprint is None:
            digest = hashlib.sha256(self.object_name.encode())
            for array in [a for layer in self.layers for a in layer] + [
                    self.z_low, self.z_high, self.joint_mean, self.joint_std, self.pca_mean,
                    self.pca_components, self.pca_low, self.pca_high]:
                digest.update(str(array.shape).encode())
                digest.update(np.ascontiguousarray(array).tobytes())
            self._fingerprint = digest.hexdigest()[:16]
        return self._fingerprint

    def joint_angles(self, z) -> np.ndarray:
        """R(z) for one latent (z_dim,) or a batch (B, z_dim)."""
        x = np.asarray(z, np.float64)
        if x.shape == (self.z_dim,):
            return self.joint_angles_of_one(np.ascontiguousarray(x))
        for dense in self._dense[:-1]:
            x = np.maximum(dense(x), 0.0)
        return self._dense[-1](x) * self.joint_std + self.joint_mean

    def joint_angles_of_one(self, z: np.ndarray) -> np.ndarray:
        """R(z) for one contiguous float64 latent (z_dim,), unchecked: the rollout's
        case, every step, with no allocation but the result."""
        x = z
        for dense, buffer in zip(self._dense, self._hidden):
            x = np.maximum(dense.into(buffer, x), 0.0, out=buffer)
        out = self._dense[-1].into(np.empty(len(self.joint_mean)), x)
        out *= self.joint_std
        out += self.joint_mean
        return out

    def eigengrasp_angles(self, coefficients) -> np.ndarray:
        return self._eigengrasps(coefficients)

    def save(self, path):
        from synergy_suite import fileio
        arrays = dict(object_name=np.str_(self.object_name),
                      joint_names=np.array(FINGER_JOINTS), num_layers=np.int64(len(self.layers)),
                      z_low=self.z_low, z_high=self.z_high, joint_mean=self.joint_mean,
                      joint_std=self.joint_std, pca_mean=self.pca_mean,
                      pca_components=self.pca_components, pca_low=self.pca_low,
                      pca_high=self.pca_high)
        for i, (w, b) in enumerate(self.layers):
            arrays[f"w{i}"], arrays[f"b{i}"] = w, b
        with fileio.atomic_output(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)


def load_decoder(directory, object_name=None) -> SynergyDecoder:
    """The NumPy decoder of the bundle in `directory`, checked (no JAX needed)."""
    directory = pathlib.Path(directory)
    path = directory / DECODER_FILE
    if not path.exists():
        raise SynergyError(f"{path}: missing; no synergy bundle in {directory} (build one "
                           "with launch/build_synergy.py, or pass another --synergy_dir)")
    try:
        with np.load(path, allow_pickle=False) as data:
            d = {k: data[k] for k in data.files}
        layers = [(d[f"w{i}"], d[f"b{i}"]) for i in range(int(d["num_layers"]))]
    except Exception as e:
        raise SynergyError(f"{path}: unreadable synergy decoder ({e})") from e
    if tuple(str(n) for n in d["joint_names"]) != FINGER_JOINTS:
        raise SynergyError(f"{path}: built for the joint order {d['joint_names'].tolist()}, "
                           f"this hand has {list(FINGER_JOINTS)}")
    if object_name is not None and str(d["object_name"]) != object_name:
        raise SynergyError(f"{path}: built for {str(d['object_name'])!r}, not {object_name!r}")
    if layers[-1][0].shape[1] != len(FINGER_JOINTS) or layers[0][0].shape[0] != len(d["z_low"]):
        raise SynergyError(f"{path}: layer shapes do not map z_dim={len(d['z_low'])} to "
                           f"{len(FINGER_JOINTS)} joints")
    values = [d[k] for k in ("z_low", "z_high", "joint_mean", "joint_std", "pca_mean",
                             "pca_components", "pca_low", "pca_high")]
    if not all(np.isfinite(v).all() for v in values) or not all(
            np.isfinite(w).all() and np.isfinite(b).all() for w, b in layers):
        raise SynergyError(f"{path}: non-finite values")
    return SynergyDecoder(str(d["object_name"]), layers, *values)


def pretrained_dir() -> pathlib.Path:
    return pathlib.Path(__file__).parent / "pretrained"


def default_bundle_dir(object_name: str, z_dim: int = 4, root=None) -> pathlib.Path:
    return pathlib.Path(root or pretrained_dir()) / f"{object_name}_z{z_dim}"

