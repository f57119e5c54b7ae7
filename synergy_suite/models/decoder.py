"""The policy-side part of a synergy bundle in NumPy: R(z) and the eigengrasps.

Actor processes import no JAX (policy steps run in NumPy), so a bundle also
holds `policy_decoder.npz`: the regressor's dense layers with batch norm folded
in, the latent range, the joint normalization and the 4 joint-angle PCA
synergies of the same haptic data. Decoding one action costs five small
matrix-vector products and four ReLUs (`UnitDecoder`).
"""

import hashlib
import pathlib
from typing import List, Tuple

import mujoco
import numpy as np

from synergy_suite import portable
from synergy_suite.tasks.adroit import FINGER_JOINTS

try:  # the clip ufunc itself: np.clip's Python dispatch costs 5x the clipping
    from numpy._core.umath import clip as _clip
except ImportError:  # numpy < 2
    from numpy.core.umath import clip as _clip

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


class UnitDecoder:
    """x -> the affine chain's output at the box point of unit coordinates u in [-1, 1]^n
    (clipped), written into a caller's array: the rollout's decoding, every step.

    Why folded: a step has about 150 us, and each NumPy or MuJoCo call costs 0.5-1.3 us
    whatever its size. The box's affine map goes into the first layer, every bias into
    its layer's matrix (the input vector ends in a constant 1), and the output's affine
    map into the last layer, so `layers` dense layers with ReLU between them cost one
    clip, `layers` matrix-vector products and `layers - 1` ReLUs. The sums differ from
    the unfolded chain's in the last bits only; all of them are MuJoCo's, so the result
    is the same on every CPU (synergy_suite.portable).

    With `width` > n the input vector holds `width` entries, u its first n and the rest
    weighted zero: an action space clips a whole action into `inputs` once and reads
    its other coordinates there too. Those entries must then be finite.
    """

    def __init__(self, layers, low, high, out_scale=None, out_shift=None, width=None):
        layers = [(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in layers]
        low, high = np.asarray(low, np.float64), np.asarray(high, np.float64)
        half = 0.5 * (high - low)
        w, b = layers[0]
        n = w.shape[0]
        width = n if width is None else int(width)
        if width < n:
            raise ValueError(f"an input of {width} entries cannot hold {n} coordinates")
        folded = np.zeros((width, w.shape[1]))
        folded[:n] = w * half[:, None]
        layers[0] = (folded, b + portable.matvec(w.T, low + half))
        w, b = layers[-1]
        scale = np.ones(w.shape[1]) if out_scale is None else np.asarray(out_scale, np.float64)
        shift = np.zeros(w.shape[1]) if out_shift is None else np.asarray(out_shift, np.float64)
        layers[-1] = (w * scale[None, :], b * scale + shift)
        # Row i of each matrix: output i's weights, then its bias.
        self._rows = [np.ascontiguousarray(np.concatenate([w.T, b[:, None]], axis=1))
                      for w, b in layers]
        self._inputs = [np.ones(w.shape[0] + 1) for w, _ in layers]  # each ends in 1.0
        self._heads = [x[:-1] for x in self._inputs]  # views: where each input is written
        self._heads[0][:] = 0.0
        self.inputs = self._heads[0]  # (width,): u, then whatever the caller keeps there
        self.input_vector = self._inputs[0]  # inputs and the constant 1 (read-only use)
        self._unit = self.inputs[:n]
        self._zeros = [np.zeros(len(head)) for head in self._heads[1:]]
        self._steps = list(zip(self._rows[:-1], self._inputs[:-1], self._heads[1:],
                               self._zeros))
        self._last, self._last_input = self._rows[-1], self._inputs[-1]

    def into(self, unit: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The output for `unit` ((n,) float64) written into `out` ((m,) contiguous
        float64); no allocation, no checks."""
        _clip(unit, -1.0, 1.0, out=self._unit)
        return self.from_inputs(out)

    def from_inputs(self, out: np.ndarray) -> np.ndarray:
        """The output for the unit coordinates already in `inputs` (inside [-1, 1])."""
        for rows, x, hidden, zero in self._steps:
            mujoco.mju_mulMatVec(hidden, rows, x)
            np.maximum(hidden, zero, out=hidden)
        mujoco.mju_mulMatVec(out, self._last, self._last_input)
        return out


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
        """R(z) for one latent (z_dim,) or a batch (B, z_dim), layer by layer as the
        regressor computes it. A rollout decodes through a `unit_joint_angles()`."""
        x = np.asarray(z, np.float64)
        for dense in self._dense[:-1]:
            x = np.maximum(dense(x), 0.0)
        return self._dense[-1](x) * self.joint_std + self.joint_mean

    def eigengrasp_angles(self, coefficients) -> np.ndarray:
        return self._eigengrasps(coefficients)

    def unit_joint_angles(self, minus=None, width=None) -> UnitDecoder:
        """A rollout's decoder (its own buffers): unit coordinates u -> R(z) at
        z = z_low + (u + 1) / 2 (z_high - z_low), less `minus` (22,) if given; inputs
        of `width` entries (UnitDecoder)."""
        shift = self.joint_mean if minus is None else self.joint_mean - np.asarray(minus)
        return UnitDecoder(self.layers, self.z_low, self.z_high, self.joint_std, shift,
                           width=width)

    def unit_eigengrasp_angles(self, width=None) -> UnitDecoder:
        """A rollout's decoder: unit coordinates -> the eigengrasps' angles at the
        coefficients' box point."""
        return UnitDecoder([(self.pca_components, self.pca_mean)], self.pca_low,
                           self.pca_high, width=width)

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

