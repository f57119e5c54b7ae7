"""Builds the synergy space of each object from its datasets: the paper's 2.2-2.3.

Per object and latent size: the encoder + CNF on the contact-map dataset (test
Chamfer and exact EMD after `early_iteration` iterations and at the end: the
Table 1 analogue; every `curve_every` iterations too, to show whether the test
error still falls), the cloud-PCA baseline on the same clouds, and for the
latent sizes in `regressor_z_dims` the regressor on frozen encoder codes of the
haptic-map dataset (per-joint test error in % of each joint's range) and a
saved synergy bundle. Every finished piece is written to `workdir` as JSON
and skipped by a rerun; CNF training itself checkpoints and resumes.

Distances are in normalized units: each object's points are centred on the
mean of its training clouds and divided by their standard deviation (one
scalar), the form the models see.
"""

import dataclasses
import json
import pathlib
import time
from typing import Dict, Optional, Sequence

import numpy as np

from synergy_suite import fileio
from synergy_suite.data import datasets, set_back, synthesis
from synergy_suite.models import metrics, pca, regressor, synergy, training
from synergy_suite.tasks import adroit

EIGENGRASPS = 4  # components of the joint-space PCA each bundle carries (the pca space)


@dataclasses.dataclass(frozen=True)
class BuildConfig:
    data_dir: str
    workdir: str
    objects: Sequence[str]
    z_dims: Sequence[int] = (4, 16, 32)
    cnf: training.CNFTrainConfig = training.CNFTrainConfig()
    regressor: training.RegressorTrainConfig = training.RegressorTrainConfig()
    regressor_z_dims: Sequence[int] = (4,)
    early_iteration: int = 50  # the paper's first Table 1 column
    curve_every: int = 500  # test CD and EMD along training (0: none)
    eval_clouds: int = 8  # test clouds per evaluation
    eval_points: int = 1024  # points per cloud for CD and exact EMD
    # What R(z) and the eigengrasps learn per grasp: the held joint angles (the
    # paper's natural pose) or the finger commands that held the grasp (the
    # position servos' targets, which lead the angles by the squeeze).
    regressor_target: str = "joint_angles"

    def __post_init__(self):
        if self.regressor_target not in datasets.HAPTIC_TARGETS:
            raise ValueError(f"unknown regressor target {self.regressor_target!r}; known: "
                             f"{', '.join(datasets.HAPTIC_TARGETS)}")


def normalization(train_points: np.ndarray):
    center = train_points.reshape(-1, 3).mean(axis=0)
    scale = float(train_points.reshape(-1, 3).std())
    return center.astype(np.float32), scale


def _write_json(path, value):
    fileio.atomic_write(path, json.dumps(value, indent=1).encode())


def _read_json(path) -> Optional[dict]:
    path = pathlib.Path(path)
    return json.loads(path.read_text()) if path.exists() else None


def build_cnf(config: BuildConfig, object_name: str, z_dim: int, contact, progress=True):
    """Trains and evaluates one encoder + CNF; returns its Table 1 row and state."""
    folder = pathlib.Path(config.workdir) / object_name / f"z{z_dim}"
    center, scale = normalization(contact.split(test=False).points)
    train = (contact.split(test=False).points - center) / scale
    test = ((contact.split(test=True).points - center) / scale)[: config.eval_clouds]
    cnf_config = dataclasses.replace(config.cnf, z_dim=z_dim)
    row_path = folder / "cnf.json"
    early_path, curve_path = folder / "early.json", folder / "curve.json"
    early = _read_json(early_path)
    curve = _read_json(curve_path) or []  # [{iteration, chamfer, emd}], resumed as it was

    def on_iteration(i, state):
        nonlocal early
        if i == config.early_iteration and early is None:
            cd, emd, _ = training.reconstruction_errors(state, test, z_dim, config.eval_points)
            early = dict(chamfer=cd, emd=emd)
            _write_json(early_path, early)
        if (config.curve_every and i % config.curve_every == 0
                and all(p["iteration"] != i for p in curve)):
            cd, emd, _ = training.reconstruction_errors(state, test, z_dim, config.eval_points)
            curve.append(dict(iteration=i, chamfer=cd, emd=emd))
            _write_json(curve_path, curve)

    state, history = training.train_cnf(
        train, cnf_config, checkpoint_path=str(folder / "cnf_checkpoint.msgpack"),
        on_iteration=on_iteration, progress=progress, description=f"{object_name} z={z_dim}")
    row = _read_json(row_path)
    if row is None:
        cd, emd, recon = training.reconstruction_errors(state, test, z_dim, config.eval_points)
        row = dict(object=object_name, z_dim=z_dim, objective=cnf_config.objective,
                   iterations=cnf_config.iterations, early=early, curve=curve,
                   final=dict(chamfer=cd, emd=emd), train_seconds=history["seconds"][-1],
                   clouds_per_second=cnf_config.batch_clouds * len(history["seconds"])
                   / max(history["seconds"][-1], 1e-9),
                   final_loss=float(np.mean(history["loss"][-20:])))
        np.save(folder / "reconstructions.npy", recon * scale + center)
        _write_json(row_path, row)
    return row, state, (center, scale)


def build_pca(config: BuildConfig, object_name: str, contact, components: int = 4):
    """The cloud-PCA row of Table 1 (16^3 occupancy grid, `components` components)."""
    center, scale = normalization(contact.split(test=False).points)
    train = (contact.split(test=False).points - center) / scale
    test = ((contact.split(test=True).points - center) / scale)[: config.eval_clouds]
    model = pca.CloudPCA.fit(train, components=components)
    recon = model.decode(model.encode(test), config.eval_points, np.random.default_rng(0))
    rng = np.random.default_rng(0)
    cds, emds = [], []
    for cloud, points in zip(test, recon):
        target = cloud[rng.choice(len(cloud), config.eval_points, replace=False)]
        cds.append(metrics.chamfer_distance(target, points))
        emds.append(metrics.earth_movers_distance(target, points))
    return dict(object=object_name, components=components, chamfer=float(np.mean(cds)),
                emd=float(np.mean(emds)))


def finger_joint_ranges() -> np.ndarray:
    """(22, 2) ranges of the finger joints, FINGER_JOINTS order."""
    from dm_control import mjcf
    hand = adroit.AdroitHand()
    physics = mjcf.Physics.from_mjcf_model(hand.mjcf_model)
    return np.array(physics.bind(hand.joints[8:]).range)


def build_regressor(config: BuildConfig, object_name: str, z_dim: int, state, norm,
                    haptic, progress=True):
    """Encodes the haptic clouds, fits R(z), saves the bundle; returns the error row."""
    folder = pathlib.Path(config.workdir) / object_name / f"z{z_dim}"
    row = _read_json(folder / "regressor.json")
    if row is not None:
        _check_target(row, config, folder)
        return row
    center, scale = norm
    start = time.perf_counter()
    encoder_vars = training.encoder_variables(state)
    z = training.encode(encoder_vars, (haptic.points - center) / scale, z_dim)
    train, test = ~haptic.is_test, haptic.is_test
    labels = getattr(haptic, config.regressor_target)
    joint_mean = labels[train].mean(axis=0)
    joint_std = np.maximum(labels[train].std(axis=0), 1e-3)
    targets = (labels - joint_mean) / joint_std
    variables, losses = training.train_regressor(
        z[train], targets[train], config.regressor, progress=progress,
        description=f"{object_name} R(z) z={z_dim}")
    predicted = training.predict(variables, z[test]) * joint_std + joint_mean
    ranges = finger_joint_ranges()
    errors = regressor.per_joint_error_percent(predicted, labels[test], ranges)
    references = regressor.reference_errors(haptic.points, labels, test, ranges)
    mse = float(np.mean((predicted - labels[test]) ** 2))
    eigengrasps = pca.JointPCA.fit(labels[train], components=EIGENGRASPS)
    coefficients = eigengrasps.encode(labels[train])
    bundle = synergy.SynergyBundle(
        eigengrasps=eigengrasps, eigengrasp_low=coefficients.min(axis=0),
        eigengrasp_high=coefficients.max(axis=0),
        object_name=object_name, z_dim=z_dim, encoder=encoder_vars,
        field=state["params"]["field"], regressor=variables, center=center, scale=scale,
        z_low=z[train].min(axis=0), z_high=z[train].max(axis=0), joint_mean=joint_mean,
        joint_std=joint_std, info=dict(objective=config.cnf.objective,
                                       cnf_iterations=config.cnf.iterations,
                                       regressor_iterations=config.regressor.iterations,
                                       regressor_target=config.regressor_target,
                                       grasp_set_back=_grasp_band(config, object_name),
                                       grasp_set_back_chosen_by="pilot"))
    synergy.save(folder / "bundle", bundle)
    row = dict(object=object_name, z_dim=z_dim, target=config.regressor_target,
               hidden=list(config.regressor.hidden),
               per_joint_error_percent=errors.tolist(),
               worst_joint=adroit.FINGER_JOINTS[int(np.argmax(errors))],
               worst_error_percent=float(errors.max()), mse=mse, references=references,
               train_mse_normalized=float(np.mean(losses[-50:])),
               eigengrasp_variance_explained=float(eigengrasps.explained_variance_ratio.sum()),
               test_pairs=int(test.sum()), train_pairs=int(train.sum()),
               seconds=time.perf_counter() - start)
    _write_json(folder / "regressor.json", row)
    return row


class WorkdirMismatch(ValueError):
    """A workdir whose finished pieces were built with other settings."""


class DatasetTooSmall(ValueError):
    """A haptic-map dataset too small to fit R(z) and the eigengrasps on; names the file."""


def _check_haptic_size(haptic, path) -> None:
    """Refuses, before any training, a dataset whose split cannot fit the
    EIGENGRASPS-component PCA or score R(z) (a toy build of two grasps)."""
    train, test = int((~haptic.is_test).sum()), int(haptic.is_test.sum())
    if train < EIGENGRASPS or test < 1:
        raise DatasetTooSmall(f"{path}: {train} training and {test} test pairs; R(z) and its "
                              f"{EIGENGRASPS} eigengrasps need at least {EIGENGRASPS} and 1: "
                              "rebuild it with more --target_grasps or --haptic_pairs")


def _grasp_band(config: BuildConfig, object_name: str):
    """The set-back band the object's grasp data were made in (None: not recorded), kept
    in the bundle so that scripted plans present the hand as the data did."""
    band = set_back.stored_band(synthesis.band_path(config.data_dir, object_name))
    return None if band is None else list(band)


def _check_target(row, config: BuildConfig, folder):
    found = row.get("target", "joint_angles")  # rows before the choice learned angles
    if found != config.regressor_target:
        raise WorkdirMismatch(f"{folder}: its regressor learned {found}, this build asks for "
                         f"{config.regressor_target}; use another workdir")
    widths = tuple(row.get("hidden", regressor.PAPER_HIDDEN))  # rows before the choice
    if widths != tuple(config.regressor.hidden):
        raise WorkdirMismatch(f"{folder}: its regressor has hidden widths {list(widths)}, "
                              f"this build asks for {list(config.regressor.hidden)}; use "
                              "another workdir or delete its regressor.json")


def build_object(config: BuildConfig, object_name: str, progress=True) -> Dict[str, list]:
    contact = datasets.load(synthesis.dataset_path(config.data_dir, "contact_map", object_name),
                            kind="contact_map", object_name=object_name)
    haptic = None
    if set(config.regressor_z_dims) & set(config.z_dims):
        path = synthesis.dataset_path(config.data_dir, "haptic_map", object_name)
        haptic = datasets.load(path, kind="haptic_map", object_name=object_name)
        _check_haptic_size(haptic, path)
    out = dict(cnf=[], pca=[], regressor=[])
    for z_dim in config.z_dims:
        folder = pathlib.Path(config.workdir) / object_name / f"z{z_dim}"
        finished = _read_json(folder / "cnf.json")
        regressed = _read_json(folder / "regressor.json")
        if regressed:
            _check_target(regressed, config, folder)
        if finished and (regressed or z_dim not in config.regressor_z_dims):
            out["cnf"].append(finished)  # all done by an earlier run: nothing to load
            if regressed:
                out["regressor"].append(regressed)
            continue
        row, state, norm = build_cnf(config, object_name, z_dim, contact, progress)
        out["cnf"].append(row)
        if z_dim in config.regressor_z_dims:
            out["regressor"].append(build_regressor(config, object_name, z_dim, state, norm,
                                                    haptic, progress))
    out["pca"].append(build_pca(config, object_name, contact))
    return out
