"""A trained synergy bundle: encoder, CNF decoder, regressor and their normalization.

On disk a bundle is a directory of flax-serialized variables (`encoder.msgpack`,
`field.msgpack`, `regressor.msgpack`) and `synergy.json` with the format
version, object, latent size, joint order, point normalization, the latent
range seen on the training data (the synergy action space scales the policy's
[-1, 1] to it), the joint-angle normalization of the regressor's output and its
hidden widths (a bundle without them has the paper's four of 256).
`load` checks all of it and fails with a `SynergyError` that names the file.
The shipped defaults store encoder and field as float16 to keep them small;
everything loads as float32.
"""

import dataclasses
import json
import pathlib
from typing import Any, Dict, Optional

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from synergy_suite import fileio
from synergy_suite.models import cnf, decoder, pca, pointnet, regressor
from synergy_suite.models.decoder import SynergyError, default_bundle_dir as bundle_dir
from synergy_suite.tasks.adroit import FINGER_JOINTS

FORMAT_VERSION = 1
_PARTS = ("encoder", "field", "regressor")


@dataclasses.dataclass
class SynergyBundle:
    object_name: str
    z_dim: int
    encoder: Any  # flax variables {'params', 'batch_stats'}
    field: Any  # flax params of cnf.VectorField
    regressor: Any  # flax variables of regressor.JointRegressor
    center: np.ndarray  # (3,) points are (p - center) / scale for the models
    scale: float
    z_low: np.ndarray  # (z_dim,) latent range on the training data
    z_high: np.ndarray
    joint_mean: np.ndarray  # (22,) the regressor predicts (u - mean) / std
    joint_std: np.ndarray
    eigengrasps: Optional[pca.JointPCA] = None  # joint-angle PCA of the same haptic data
    eigengrasp_low: Optional[np.ndarray] = None  # its coefficient range on that data
    eigengrasp_high: Optional[np.ndarray] = None
    joint_names: tuple = FINGER_JOINTS
    info: Dict[str, Any] = dataclasses.field(default_factory=dict)  # training summary

    def encode(self, clouds) -> np.ndarray:
        """(B, N, 3) contact clouds in metres -> (B, z_dim) latents."""
        normalized = (jnp.asarray(clouds, jnp.float32) - self.center) / self.scale
        z, _ = pointnet.PointNetEncoder(self.z_dim).apply(self.encoder, normalized)
        return np.asarray(z)

    def joint_angles(self, z) -> np.ndarray:
        """(B, z_dim) latents -> (B, 22) finger joint angles (rad), R(z)."""
        model = regressor.JointRegressor(hidden=regressor.hidden_of(self.regressor))
        out = model.apply(self.regressor, jnp.asarray(z, jnp.float32))
        return np.asarray(out) * self.joint_std + self.joint_mean

    def reconstruct(self, z, num_points: int, key,
                    solver: cnf.SolverConfig = cnf.SolverConfig(rtol=1e-4, atol=1e-4)):
        """(num_points, 3) cloud in metres decoded from one latent z (z_dim,)."""
        noise = jax.random.normal(key, (num_points, 3))
        points = cnf.sample(cnf.VectorField(), self.field, jnp.asarray(z, jnp.float32),
                            noise, solver)
        return np.asarray(points) * self.scale + self.center


def _cast(tree, dtype):
    return jax.tree_util.tree_map(lambda x: np.asarray(x, dtype), tree)


def save(directory, bundle: SynergyBundle, compact: bool = False) -> pathlib.Path:
    """Writes the bundle (each file atomically).

    `compact` stores the encoder and field as float16 (half the size, for the
    shipped defaults); the regressor, which the policy's actions run through,
    always stays float32.
    """
    directory = pathlib.Path(directory)
    dtypes = dict(encoder=np.float16 if compact else np.float32,
                  field=np.float16 if compact else np.float32, regressor=np.float32)
    for part in _PARTS:
        fileio.atomic_write(directory / f"{part}.msgpack",
                            serialization.to_bytes(_cast(getattr(bundle, part), dtypes[part])))
    policy_decoder(bundle).save(directory / decoder.DECODER_FILE)
    meta = dict(format_version=FORMAT_VERSION, object_name=bundle.object_name,
                z_dim=bundle.z_dim, joint_names=list(bundle.joint_names),
                center=np.asarray(bundle.center).tolist(), scale=float(bundle.scale),
                z_low=np.asarray(bundle.z_low).tolist(), z_high=np.asarray(bundle.z_high).tolist(),
                joint_mean=np.asarray(bundle.joint_mean).tolist(),
                joint_std=np.asarray(bundle.joint_std).tolist(),
                regressor_hidden=list(regressor.hidden_of(bundle.regressor)),
                compact=compact, info=bundle.info)
    fileio.atomic_write(directory / "synergy.json", json.dumps(meta, indent=1).encode())
    return directory


def policy_decoder(bundle: SynergyBundle) -> decoder.SynergyDecoder:
    """The NumPy decoder the synergy action spaces run (regressor with folded batch norm)."""
    if bundle.eigengrasps is None:
        raise SynergyError(f"{bundle.object_name}: the bundle has no eigengrasps")
    return decoder.SynergyDecoder(
        bundle.object_name, decoder.fold_regressor(bundle.regressor), bundle.z_low,
        bundle.z_high, bundle.joint_mean, bundle.joint_std, bundle.eigengrasps.mean,
        bundle.eigengrasps.components, bundle.eigengrasp_low, bundle.eigengrasp_high)


def _templates(z_dim: int, hidden=regressor.PAPER_HIDDEN):
    """Variable trees of the right structure, to deserialize into."""
    key = jax.random.PRNGKey(0)
    encoder = pointnet.PointNetEncoder(z_dim).init(key, jnp.zeros((1, 8, 3)))
    field = cnf.VectorField().init(key, jnp.zeros((8, 3)), 0.0, jnp.zeros(z_dim))
    reg = regressor.JointRegressor(hidden=tuple(hidden)).init(key, jnp.zeros((1, z_dim)))
    return dict(encoder=encoder, field=field, regressor=reg)


def load(directory, object_name: Optional[str] = None) -> SynergyBundle:
    """A checked bundle; `object_name`, if given, must match the one it was built for."""
    directory = pathlib.Path(directory)
    meta_path = directory / "synergy.json"
    if not meta_path.exists():
        raise SynergyError(f"{meta_path}: no synergy bundle here (missing synergy.json); "
                           "build one with launch/build_synergy.py")
    try:
        meta = json.loads(meta_path.read_text())
    except ValueError as e:
        raise SynergyError(f"{meta_path}: not valid JSON ({e})") from e
    if meta.get("format_version") != FORMAT_VERSION:
        raise SynergyError(f"{meta_path}: bundle format {meta.get('format_version')!r}; "
                           f"this release reads {FORMAT_VERSION}")
    if tuple(meta.get("joint_names", ())) != FINGER_JOINTS:
        raise SynergyError(f"{meta_path}: built for the joint order "
                           f"{meta.get('joint_names')}, this hand has {list(FINGER_JOINTS)}")
    if object_name is not None and meta["object_name"] != object_name:
        raise SynergyError(f"{meta_path}: built for {meta['object_name']!r}, "
                           f"not {object_name!r}")
    z_dim = int(meta["z_dim"])
    hidden = meta.get("regressor_hidden", list(regressor.PAPER_HIDDEN))
    if not (isinstance(hidden, list) and hidden
            and all(isinstance(w, int) and w > 0 for w in hidden)):
        raise SynergyError(f"{meta_path}: regressor_hidden must be a list of positive "
                           f"widths, got {hidden!r}")
    templates = _templates(z_dim, hidden)
    parts = {}
    for part in _PARTS:
        path = directory / f"{part}.msgpack"
        if not path.exists():
            raise SynergyError(f"{path}: missing from the synergy bundle")
        try:
            tree = serialization.from_bytes(templates[part], path.read_bytes())
        except Exception as e:
            raise SynergyError(f"{path}: does not hold a z_dim={z_dim} {part} ({e})") from e
        mismatched = [
            jax.tree_util.keystr(p) for (p, a), b in zip(
                jax.tree_util.tree_flatten_with_path(tree)[0],
                jax.tree_util.tree_leaves(templates[part]))
            if np.shape(a) != np.shape(b)]
        if mismatched:
            raise SynergyError(f"{path}: wrong shapes at {mismatched[:3]}")
        parts[part] = _cast(tree, np.float32)
    vector = lambda key, n: _checked_vector(meta, key, n, meta_path)
    numpy_part = decoder.load_decoder(directory, meta["object_name"])
    eigengrasps = pca.JointPCA(numpy_part.pca_mean, numpy_part.pca_components,
                               np.full(len(numpy_part.pca_components), np.nan))
    return SynergyBundle(
        eigengrasps=eigengrasps, eigengrasp_low=numpy_part.pca_low,
        eigengrasp_high=numpy_part.pca_high,
        object_name=meta["object_name"], z_dim=z_dim, center=vector("center", 3),
        scale=float(meta["scale"]), z_low=vector("z_low", z_dim), z_high=vector("z_high", z_dim),
        joint_mean=vector("joint_mean", len(FINGER_JOINTS)),
        joint_std=vector("joint_std", len(FINGER_JOINTS)), info=meta.get("info", {}), **parts)


def _checked_vector(meta, key, size, path):
    value = np.asarray(meta.get(key, []), np.float32)
    if value.shape != (size,) or not np.isfinite(value).all():
        raise SynergyError(f"{path}: {key} must be {size} finite numbers")
    return value


def load_default(object_name: str, z_dim: int = 4, root=None) -> SynergyBundle:
    """The shipped bundle of one of the six objects (or one under `root`)."""
    return load(bundle_dir(object_name, z_dim, root), object_name=object_name)


