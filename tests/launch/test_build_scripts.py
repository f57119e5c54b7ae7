"""launch/build_datasets.py and launch/build_synergy.py end to end, at toy sizes."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from synergy_suite.data import datasets, set_back, synthesis
from synergy_suite.models import synergy

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _run(script, *args):
    return subprocess.run([sys.executable, os.path.join(ROOT, "launch", script), *args],
                          capture_output=True, text=True, timeout=900, cwd=ROOT)


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("data")
    result = _run("build_datasets.py", "--objects=apple", f"--out={out}", "--target_grasps=4",
                  "--chunk_size=4", "--workers=0", "--contact_clouds=10", "--haptic_pairs=12",
                  "--num_points=128", "--pilot_attempts=1", "--nofigures")
    assert result.returncode == 0, result.stderr
    assert "| apple |" in result.stdout
    return out


def test_build_datasets_writes_checked_datasets_and_stats(data_dir):
    assert datasets.load(synthesis.dataset_path(data_dir, "haptic_map", "apple")).points.shape \
        == (12, 128, 3)
    stats = json.loads((data_dir / "stats.json").read_text())
    assert stats["objects"][0]["kept"] == 4 and stats["wall_seconds"] > 0


def test_build_datasets_tells_how_attempts_end_and_writes_no_chunk(tmp_path):
    table = tmp_path / "outcomes.md"
    result = _run("build_datasets.py", "--objects=apple", f"--out={tmp_path}", "--outcomes=3",
                  "--workers=0", "--pilot_attempts=1", f"--out_table={table}")
    assert result.returncode == 0, result.stderr
    row = next(line for line in result.stdout.splitlines() if line.startswith("| apple |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == "3" and sum(int(c.split()[0]) for c in cells[3:]) == 3
    assert (tmp_path / "grasps" / "apple" / set_back.FILE_NAME).exists()  # its pilot ran
    assert not list((tmp_path / "grasps" / "apple").glob("chunk_*.npz"))
    assert "--outcomes=3" in table.read_text() and row in table.read_text()


def test_build_datasets_rejects_unknown_objects(tmp_path):
    result = _run("build_datasets.py", "--objects=apple,teapot", f"--out={tmp_path}")
    assert result.returncode != 0 and "unknown objects ['teapot']" in result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.slow  # minutes of JAX compilation: `pytest -m slow tests` runs it
def test_build_synergy_writes_tables_figures_and_a_bundle_and_resumes(data_dir, tmp_path):
    args = [f"--data={data_dir}", f"--workdir={tmp_path}", "--objects=apple", "--z_dims=4",
            "--iterations=52", "--batch_clouds=2", "--field_points=32", "--eval_clouds=1",
            "--eval_points=64", "--regressor_iterations=20", "--curve_every=26"]
    first = _run("build_synergy.py", *args)
    assert first.returncode == 0, first.stderr
    assert "CNF z=4" in first.stdout and "cloud PCA k=4" in first.stdout
    assert "| **worst** |" in first.stdout
    assert "| worst, the training grasps' mean pose" in first.stdout  # R(z)'s references
    for name in ("table1.md", "regressor_errors.md", "figure3.png", "figure4.png",
                 "build.json"):
        assert (tmp_path / name).exists(), name
    row = json.loads((tmp_path / "apple" / "z4" / "cnf.json").read_text())
    assert row["early"] is not None and row["iterations"] == 52
    # The test error along training, every 26 iterations; its last point is the end's.
    assert [p["iteration"] for p in row["curve"]] == [26, 52]
    assert row["curve"][-1]["chamfer"] == pytest.approx(row["final"]["chamfer"])
    assert "Test CD along training" in first.stdout and "@26" in first.stdout
    bundle = synergy.load(tmp_path / "apple" / "z4" / "bundle", object_name="apple")
    assert bundle.z_dim == 4
    # benchmarks/regressor_limits.py on the same data and bundle: R(z) and its references.
    limits = subprocess.run(
        [sys.executable, os.path.join(ROOT, "benchmarks", "regressor_limits.py"),
         f"--data={data_dir}", f"--bundle={tmp_path / 'apple' / 'z4' / 'bundle'}",
         "--object=apple", "--codes=2", f"--out={tmp_path / 'limits.md'}"],
        capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert limits.returncode == 0, limits.stderr
    report = (tmp_path / "limits.md").read_text()
    for row in ("| R(z), z = 4", "| the training grasps' mean pose |",
                "| the nearest training clouds' mean pose |", "first 2 principal components"):
        assert row in report, row
    stamp = (tmp_path / "apple" / "z4" / "cnf.json").stat().st_mtime_ns
    second = _run("build_synergy.py", *args)
    assert second.returncode == 0, second.stderr
    assert (tmp_path / "apple" / "z4" / "cnf.json").stat().st_mtime_ns == stamp  # not redone


@pytest.mark.slow  # minutes of JAX compilation: `pytest -m slow tests` runs it
def test_build_synergy_can_regress_the_finger_commands(data_dir, tmp_path):
    args = [f"--data={data_dir}", "--objects=apple", "--z_dims=4", "--iterations=52",
            "--batch_clouds=2", "--field_points=32", "--eval_clouds=1", "--eval_points=64",
            "--regressor_iterations=20"]
    result = _run("build_synergy.py", f"--workdir={tmp_path}", *args,
                  "--regressor_target=finger_commands")
    assert result.returncode == 0, result.stderr
    assert "R(z) learned the grasps' finger commands" in result.stdout
    bundle = synergy.load(tmp_path / "apple" / "z4" / "bundle", object_name="apple")
    assert bundle.info["regressor_target"] == "finger_commands"
    haptic = datasets.load(synthesis.dataset_path(data_dir, "haptic_map", "apple"))
    train = ~haptic.is_test
    np.testing.assert_allclose(bundle.joint_mean, haptic.finger_commands[train].mean(axis=0),
                               rtol=1e-5, atol=1e-6)
    # The same workdir cannot switch what its regressor learned.
    again = _run("build_synergy.py", f"--workdir={tmp_path}", *args)
    assert again.returncode != 0 and "learned finger_commands" in again.stderr
    assert "Traceback" not in again.stderr
    # Nor its regressor's widths (the default's are in the bundle).
    meta = json.loads((tmp_path / "apple" / "z4" / "bundle" / "synergy.json").read_text())
    assert meta["regressor_hidden"] == [64, 64, 64, 64]
    wider = _run("build_synergy.py", f"--workdir={tmp_path}", *args,
                 "--regressor_target=finger_commands", "--regressor_hidden=256,256,256,256")
    assert wider.returncode != 0 and "hidden widths [64, 64, 64, 64]" in wider.stderr


def test_build_synergy_needs_the_datasets(tmp_path):
    result = _run("build_synergy.py", f"--data={tmp_path}", "--objects=apple")
    assert result.returncode != 0 and "run launch/build_datasets.py" in result.stderr


def test_build_synergy_refuses_a_dataset_too_small_before_training(tmp_path):
    rng = np.random.default_rng(0)
    points = rng.normal(size=(6, 32, 3)).astype(np.float32)
    contact = datasets.Dataset("contact_map", "apple", points, datasets.split_mask(6, 0.1, rng))
    haptic = datasets.Dataset(
        "haptic_map", "apple", points, np.array([True, True, True, False, False, False]),
        joint_angles=rng.uniform(size=(6, 22)).astype(np.float32),
        finger_commands=rng.uniform(size=(6, 22)).astype(np.float32),
        pre_shapes=rng.uniform(size=(6, 22)).astype(np.float32),
        grasp_ids=np.array([0, 0, 0, 1, 1, 1], np.int64))
    datasets.save(synthesis.dataset_path(tmp_path, "contact_map", "apple"), contact)
    datasets.save(synthesis.dataset_path(tmp_path, "haptic_map", "apple"), haptic)
    result = _run("build_synergy.py", f"--data={tmp_path}", "--objects=apple",
                  f"--workdir={tmp_path / 'syn'}")
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert "haptic_map/apple.npz: 3 training and 3 test pairs" in result.stderr
    assert not (tmp_path / "syn" / "apple").exists()  # refused before any training


@pytest.fixture(scope="module")
def can(tmp_path_factory):
    """A user's mesh: a 7 cm can, written as an STL file."""
    import trimesh
    path = tmp_path_factory.mktemp("mesh") / "can.stl"
    trimesh.creation.cylinder(radius=0.035, height=0.09, sections=32).export(path)
    return path


def _mesh_datasets(can, out):
    return _run("build_datasets.py", f"--mesh={can}", f"--out={out}", "--target_grasps=3",
                "--chunk_size=8", "--workers=0", "--contact_clouds=10", "--haptic_pairs=10",
                "--num_points=128", "--pilot_attempts=2", "--nofigures")


def test_build_datasets_takes_a_mesh_and_chooses_its_set_back(can, tmp_path):
    result = _mesh_datasets(can, tmp_path)
    assert result.returncode == 0, result.stderr
    assert "| can |" in result.stdout and "| apple |" not in result.stdout  # the mesh alone
    assert "can: rests 9.0 cm tall, 7.0 x 7.0 cm across" in result.stderr  # before any build
    haptic = datasets.load(synthesis.dataset_path(tmp_path, "haptic_map", "can"))
    assert haptic.object_name == "can" and haptic.points.shape == (10, 128, 3)
    chosen = json.loads((tmp_path / "grasps" / "can" / "set_back.json").read_text())
    assert len(chosen["kept"]) == 7  # every candidate band tried
    assert tuple(chosen["band"]) == set_back.choose(set_back.Pilot(attempts=2), chosen["kept"])
    # A changed file is not mixed with the chunks of the old one.
    import trimesh
    trimesh.creation.cylinder(radius=0.03, height=0.09, sections=32).export(can.parent / "b.stl")
    again = _run("build_datasets.py", f"--mesh={can.parent / 'b.stl'}", "--name=can",
                 f"--out={tmp_path}", "--target_grasps=2", "--chunk_size=8", "--workers=0",
                 "--pilot_attempts=2", "--nofigures")
    assert again.returncode != 0 and "Traceback" not in again.stderr
    assert "set_back.json: chosen by another pilot (object" in again.stderr
    missing = _run("build_datasets.py", "--mesh=/no/such/mug.stl", f"--out={tmp_path}")
    assert missing.returncode != 0 and "/no/such/mug.stl" in missing.stderr
    assert "Traceback" not in missing.stderr


@pytest.mark.slow  # minutes of JAX compilation: `pytest -m slow tests` runs it
def test_a_mesh_goes_from_its_file_to_a_synergy_space_and_an_evaluation(can, tmp_path):
    data = tmp_path / "data"
    assert _mesh_datasets(can, data).returncode == 0
    built = _run("build_synergy.py", f"--data={data}", f"--workdir={tmp_path / 'syn'}",
                 f"--mesh={can}", "--z_dims=4", "--iterations=52", "--batch_clouds=2",
                 "--field_points=32", "--eval_clouds=1", "--eval_points=64",
                 "--regressor_iterations=20")
    assert built.returncode == 0, built.stderr
    bundle_dir = tmp_path / "syn" / "can" / "z4" / "bundle"
    assert f"--synergy_dir={bundle_dir}" in built.stdout
    bundle = synergy.load(bundle_dir, object_name="can")
    band = json.loads((data / "grasps" / "can" / "set_back.json").read_text())["band"]
    assert bundle.info["grasp_set_back"] == band  # the plans present the hand as the data did
    refused = _run("build_synergy.py", f"--data={data}", f"--mesh={can}", "--export_pretrained")
    assert refused.returncode != 0 and "ships built-in objects only" in refused.stderr
    evaluated = subprocess.run(
        [sys.executable, os.path.join(ROOT, "launch", "eval.py"), f"--mesh={can}",
         f"--synergy_dir={bundle_dir}", "--policy=scripted", "--scripted_plan=grasp_aligned",
         "--episodes=1", "--time_limit=20"], capture_output=True, text=True, timeout=600,
        cwd=ROOT)
    assert evaluated.returncode == 0, evaluated.stderr
    assert "relocate_can  policy=scripted  action_space=synergy" in evaluated.stdout
