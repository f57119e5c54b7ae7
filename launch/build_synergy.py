"""Build the synergy space of each object: encoder + CNF, PCA row, regressor, bundles.

    python launch/build_datasets.py --objects=all --out=data        # first
    python launch/build_synergy.py --data=data --workdir=runs/synergy
    python launch/build_synergy.py --data=data --workdir=runs/synergy --mesh=mug.stl --scale=0.001

Writes under --workdir: per object and z the CNF checkpoint (resumed by a
rerun), its Table 1 row and, for --regressor_z_dims, the regressor errors and a
synergy bundle; then table1.md, regressor_errors.md, figure3.png, figure4.png
and build.json (the settings and times). --export_pretrained copies the z=4
bundles into the package (float16 encoder and field) as the shipped defaults.
"""

import dataclasses
import json
import pathlib
import shutil
import time

import synergy_suite  # noqa: F401  first: picks MUJOCO_GL before dm_control loads
import numpy as np
from absl import app, flags

from synergy_suite import cli, fileio
from synergy_suite.data import datasets, synthesis
from synergy_suite.models import build, reports, synergy, training
from synergy_suite import tasks
from synergy_suite.tasks import objects

_DATA = flags.DEFINE_string("data", "data", "Output directory of build_datasets.py.")
_WORKDIR = flags.DEFINE_string("workdir", "runs/synergy", "Checkpoints, tables and figures.")
_OBJECTS = flags.DEFINE_string("objects", "all", "'all' or a comma list of objects.")
_MESH_OBJECT = cli.define_mesh_flags()
_Z_DIMS = flags.DEFINE_list("z_dims", ["4", "16", "32"], "Latent sizes for Table 1.")
_REGRESSOR_Z = flags.DEFINE_list("regressor_z_dims", ["4"], "Latent sizes given a regressor "
                                 "and a bundle.")
_OBJECTIVE = flags.DEFINE_enum("objective", "flow_matching", list(training.OBJECTIVES),
                               "CNF training objective.")
_ITERATIONS = flags.DEFINE_integer("iterations", 3500, "CNF iterations (the paper's 3,500).")
_CURVE_EVERY = flags.DEFINE_integer("curve_every", 500, "Test CD and EMD every N CNF "
                                    "iterations (0: only at 50 and the end).")
_BATCH = flags.DEFINE_integer("batch_clouds", 8, "Clouds per CNF iteration.")
_FIELD_POINTS = flags.DEFINE_integer("field_points", 512, "Points per cloud in the objective.")
_LR = flags.DEFINE_float("learning_rate", 1e-3, "Peak CNF learning rate.")
_REG_ITERATIONS = flags.DEFINE_integer("regressor_iterations", 3000, "Regressor steps.")
_REG_HIDDEN = flags.DEFINE_list("regressor_hidden", ["64", "64", "64", "64"], "R(z)'s hidden "
                                "layer widths (the paper's: 256,256,256,256).")
_EVAL_CLOUDS = flags.DEFINE_integer("eval_clouds", 8, "Test clouds per evaluation.")
_EVAL_POINTS = flags.DEFINE_integer("eval_points", 1024, "Points per cloud for CD/EMD.")
_REG_TARGET = flags.DEFINE_enum(
    "regressor_target", "joint_angles", list(datasets.HAPTIC_TARGETS),
    "What R(z) and the eigengrasps learn: the grasps' held joint angles (the paper) or "
    "the finger commands that held them (the servo targets, nearly a fist: they broke the "
    "teachers' grasps, docs/findings.md).")
_SEED = flags.DEFINE_integer("seed", 0, "Seed.")
_EXPORT = flags.DEFINE_bool("export_pretrained", False, "Copy the z=4 bundles into "
                            "synergy_suite/models/pretrained/.")


def _widths(values) -> tuple:
    try:
        return tuple(int(w) for w in values)
    except ValueError:
        raise ValueError(f"--regressor_hidden must be integers, got {','.join(values)}") from None


def config_from_flags() -> build.BuildConfig:
    try:
        mesh = _MESH_OBJECT()
        names = (objects.parse_names(_OBJECTS.value)
                 if mesh is None or flags.FLAGS["objects"].present else ())
    except (ValueError, tasks.MeshError) as e:
        raise app.UsageError(str(e)) from e
    if mesh is not None:
        if _EXPORT.value:
            raise app.UsageError("--export_pretrained ships built-in objects only; a --mesh "
                                 "bundle stays in --workdir (give it as --synergy_dir)")
        names = tuple(names) + (mesh.label,)
    try:
        cnf_config = training.CNFTrainConfig(
            objective=_OBJECTIVE.value, iterations=_ITERATIONS.value,
            batch_clouds=_BATCH.value, field_points=_FIELD_POINTS.value,
            learning_rate=_LR.value, seed=_SEED.value)
        z_dims = tuple(int(z) for z in _Z_DIMS.value)
        regressor_z = tuple(int(z) for z in _REGRESSOR_Z.value)
        regressor_config = training.RegressorTrainConfig(
            iterations=_REG_ITERATIONS.value, seed=_SEED.value,
            hidden=_widths(_REG_HIDDEN.value))
    except ValueError as e:
        raise app.UsageError(str(e))
    if not set(regressor_z) <= set(z_dims):
        raise app.UsageError("--regressor_z_dims must be a subset of --z_dims")
    for name in names:
        for kind in ("contact_map", "haptic_map"):
            path = synthesis.dataset_path(_DATA.value, kind, name)
            if not path.exists():
                raise app.UsageError(f"{path} is missing: run launch/build_datasets.py "
                                     f"--out={_DATA.value} first")
    return build.BuildConfig(
        data_dir=_DATA.value, workdir=_WORKDIR.value, objects=names, z_dims=z_dims,
        cnf=cnf_config, regressor=regressor_config,
        regressor_z_dims=regressor_z, eval_clouds=_EVAL_CLOUDS.value,
        eval_points=_EVAL_POINTS.value, regressor_target=_REG_TARGET.value,
        curve_every=_CURVE_EVERY.value)


def main(argv):
    del argv
    config = config_from_flags()
    workdir = pathlib.Path(config.workdir)
    start = time.time()
    results = {}
    for name in config.objects:
        t0 = time.time()
        try:
            results[name] = build.build_object(config, name)
        except (build.WorkdirMismatch, build.DatasetTooSmall) as e:
            raise app.UsageError(str(e)) from e
        results[name]["seconds"] = time.time() - t0
    wall = time.time() - start

    cnf_rows = [r for v in results.values() for r in v["cnf"]]
    pca_rows = [r for v in results.values() for r in v["pca"]]
    reg_rows = [r for v in results.values() for r in v["regressor"]]
    fileio.atomic_write(workdir / "table1.md", reports.table1_markdown(cnf_rows, pca_rows).encode())
    if reg_rows:
        fileio.atomic_write(workdir / "regressor_errors.md",
                            reports.regressor_markdown(reg_rows).encode())
        reports.figure4(workdir / "figure4.png", reg_rows)
    truth, recon = {}, {}
    for name in config.objects:
        contact = datasets.load(synthesis.dataset_path(config.data_dir, "contact_map", name))
        truth[name] = contact.split(test=True).points[0]
        recon[name] = {z: np.load(workdir / name / f"z{z}" / "reconstructions.npy")[0]
                       for z in config.z_dims}
    reports.figure3(workdir / "figure3.png", truth, recon)
    settings = dataclasses.asdict(config)
    fileio.atomic_write(workdir / "build.json", json.dumps(dict(
        settings=settings, wall_seconds_this_run=wall,
        seconds_per_object={n: r["seconds"] for n, r in results.items()}), indent=1,
        default=str).encode())
    print((workdir / "table1.md").read_text())
    if reg_rows:
        print((workdir / "regressor_errors.md").read_text())
    if _EXPORT.value:
        for name in config.objects:
            source = workdir / name / "z4" / "bundle"
            bundle = synergy.load(source, object_name=name)
            target = synergy.bundle_dir(name, 4)
            staging = target.with_name(target.name + ".new")
            shutil.rmtree(staging, ignore_errors=True)
            synergy.save(staging, bundle, compact=True)
            shutil.rmtree(target, ignore_errors=True)
            staging.rename(target)
            print(f"exported {target}")
    if flags.FLAGS.mesh is not None:  # the mesh's label is the last object
        label = config.objects[-1]
        print(f"the bundle of {label}: {workdir / label / 'z4' / 'bundle'} (train with "
              f"--synergy_dir={workdir / label / 'z4' / 'bundle'})")
    print(f"wall time this run: {wall:.0f} s")


if __name__ == "__main__":
    cli.run(main)
