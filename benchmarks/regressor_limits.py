"""What limits R(z)? Its held-out error beside references that bracket it.

On one object's haptic-map data and one synergy bundle's encoder, every row the
held-out per-joint error (% of the joint's range: mean and worst) of:
- R(z) refit as the build fits it, on the first N training grasps (--train_grasps),
  to see what more grasps buy;
- the training grasps' mean pose (a z that carries nothing) and the nearest
  training clouds' mean pose (what the clouds carry: regressor.reference_errors);
- the same regressor on unsupervised codes of the clouds' occupancy grid (its first
  k principal components), to see what a k-dimensional code of the cloud keeps;
- the joint angles' own first k principal components (how well any linear
  k-dimensional code could reconstruct the pose).

    python benchmarks/regressor_limits.py --data=data --bundle=runs/synergy/lightbulb/z4/bundle \
        --object=lightbulb --out=results/synergy_rebuild/lightbulb/regressor_limits.md
"""

import time

import numpy as np
from absl import app, flags

from synergy_suite import cli

_DATA = flags.DEFINE_string("data", "data", "Output directory of build_datasets.py.")
_BUNDLE = flags.DEFINE_string("bundle", None, "A full synergy bundle (with its encoder).",
                              required=True)
_OBJECT = flags.DEFINE_string("object", None, "The object of the data and the bundle.",
                              required=True)
_TRAIN_GRASPS = flags.DEFINE_list("train_grasps", [], "Training grasp counts for R(z)'s "
                                  "refits (default: all of them).")
_CODES = flags.DEFINE_list("codes", ["4", "8", "32"], "Sizes k of the unsupervised cloud codes "
                           "and of the joint-angle PCA.")
_OUT = flags.DEFINE_string("out", None, "Also write the report to this markdown file.")


def _summary(errors) -> str:
    from synergy_suite.tasks import adroit
    errors = np.asarray(errors)
    worst = int(np.argmax(errors))
    return f"{errors.mean():.2f} | {errors[worst]:.2f} ({adroit.FINGER_JOINTS[worst]})"


def _fit_and_score(codes, labels, train, test, ranges):
    """The build's regressor on `codes` (standardized on train), scored on test."""
    from synergy_suite.models import regressor, training
    from synergy_suite.models.train_configs import RegressorTrainConfig
    mean, std = labels[train].mean(0), np.maximum(labels[train].std(0), 1e-3)
    variables, _ = training.train_regressor(codes[train], (labels[train] - mean) / std,
                                            RegressorTrainConfig(), progress=False)
    predicted = training.predict(variables, codes[test]) * std + mean
    return regressor.per_joint_error_percent(predicted, labels[test], ranges)


def main(argv):
    del argv
    from synergy_suite import versions
    from synergy_suite.data import datasets, synthesis
    from synergy_suite.models import build, pca, regressor, synergy, training
    bundle = synergy.load(_BUNDLE.value, object_name=_OBJECT.value)
    haptic = datasets.load(synthesis.dataset_path(_DATA.value, "haptic_map", _OBJECT.value),
                           kind="haptic_map", object_name=_OBJECT.value)
    labels, test, ranges = haptic.joint_angles, haptic.is_test, build.finger_joint_ranges()
    start = time.perf_counter()
    print(f"encoding {len(haptic.points)} clouds ...", flush=True)
    z = training.encode(bundle.encoder, (haptic.points - bundle.center) / bundle.scale,
                        bundle.z_dim)
    grasps = np.unique(haptic.grasp_ids[~test])
    order = np.random.default_rng(0).permutation(grasps)
    counts = [int(n) for n in _TRAIN_GRASPS.value] or [len(grasps)]
    if max(counts) > len(grasps) or min(counts) < 1:
        raise app.UsageError(f"--train_grasps must lie in 1..{len(grasps)}, got {counts}")
    rows = []
    for n in counts:
        train = np.isin(haptic.grasp_ids, order[:n]) & ~test
        rows.append((f"R(z), z = {bundle.z_dim} of the bundle's encoder, {n} training grasps",
                     _fit_and_score(z, labels, train, test, ranges)))
        print(f"| {rows[-1][0]} | {_summary(rows[-1][1])} |", flush=True)
    train = ~test
    references = regressor.reference_errors(haptic.points, labels, test, ranges)
    rows.append(("the training grasps' mean pose", references["mean_pose"]))
    rows.append(("the nearest training clouds' mean pose", references["nearest_clouds"]))
    flat = haptic.points.reshape(-1, 3)
    grid = pca.CloudPCA.histogram(haptic.points, flat.min(0) - 1e-6, flat.max(0) + 1e-6, 12)
    centred = grid - grid[train].mean(0)
    _, _, cloud_axes = np.linalg.svd(centred[train], full_matrices=False)
    joint_mean = labels[train].mean(0)
    _, _, joint_axes = np.linalg.svd(labels[train] - joint_mean, full_matrices=False)
    for k in (int(c) for c in _CODES.value):
        codes = centred @ cloud_axes[:k].T
        codes = (codes - codes[train].mean(0)) / np.maximum(codes[train].std(0), 1e-9)
        rows.append((f"the same regressor on the cloud grid's first {k} principal components",
                     _fit_and_score(codes, labels, train, test, ranges)))
        print(f"| {rows[-1][0]} | {_summary(rows[-1][1])} |", flush=True)
    for k in (int(c) for c in _CODES.value if int(c) < labels.shape[1]):
        axes = joint_axes[:k]
        rebuilt = (labels[test] - joint_mean) @ axes.T @ axes + joint_mean
        rows.append((f"the joint angles' own first {k} principal components (a linear bound)",
                     regressor.per_joint_error_percent(rebuilt, labels[test], ranges)))
    lines = [f"# What limits R(z): {_OBJECT.value}", "",
             f"Command: `python benchmarks/regressor_limits.py --data={_DATA.value} "
             f"--bundle={_BUNDLE.value} --object={_OBJECT.value}"
             + (f" --train_grasps={','.join(_TRAIN_GRASPS.value)}" if _TRAIN_GRASPS.value
                else "") + "`  ",
             f"{versions.describe()}; {len(grasps)} training and "
             f"{len(np.unique(haptic.grasp_ids[test]))} held-out grasps, "
             f"{len(haptic.points)} clouds; {time.perf_counter() - start:.0f} s", "",
             "Held-out error per joint, % of the joint's range (the paper's bar: < 5 % each).",
             "", "| predictor | mean | worst (joint) |", "|---|---|---|"]
    lines += [f"| {name} | {_summary(errors)} |" for name, errors in rows]
    report = "\n".join(lines) + "\n"
    cli.print_report(report, _OUT.value)


if __name__ == "__main__":
    cli.run(main)
