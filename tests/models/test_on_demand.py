"""A mesh's grasp data and synergy space, built once on demand and found again."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from synergy_suite.models import on_demand, synergy
from synergy_suite.tasks.mesh_object import MeshObject

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="module")
def can(tmp_path_factory):
    import trimesh
    folder = tmp_path_factory.mktemp("mesh")
    trimesh.creation.cylinder(radius=0.035, height=0.09, sections=32).export(folder / "can.stl")
    trimesh.creation.cylinder(radius=0.03, height=0.09, sections=32).export(folder / "thin.stl")
    return folder / "can.stl"


def test_the_cache_folder_depends_on_content_and_settings_not_path_or_workers(can, tmp_path):
    mesh = MeshObject.describe(can)
    config = on_demand.OnDemandConfig()
    folder = on_demand.object_folder(tmp_path, mesh, config)
    assert folder.parent == tmp_path and folder.name.startswith("can_")
    copy = tmp_path / "elsewhere" / "can.stl"
    copy.parent.mkdir()
    copy.write_bytes(can.read_bytes())
    assert on_demand.object_folder(tmp_path, MeshObject.describe(copy), config) == folder
    assert on_demand.object_folder(
        tmp_path, mesh, dataclasses.replace(config, workers=7)) == folder
    thin = MeshObject.describe(can.parent / "thin.stl", name="can")  # same label, new shape
    assert on_demand.object_folder(tmp_path, thin, config) != folder
    assert on_demand.object_folder(tmp_path, MeshObject.describe(can, scale=1.1),
                                   config) != folder
    assert on_demand.object_folder(tmp_path, mesh, config.scaled(0.5)) != folder
    with pytest.raises(ValueError, match="describe the mesh first"):
        on_demand.cache_key(MeshObject(str(can)), config)


def test_a_scaled_build_shrinks_every_stage_but_keeps_each_runnable():
    config = on_demand.OnDemandConfig()
    assert config.scaled(1.0) == config
    half = config.scaled(0.5)
    assert (half.target_grasps, half.contact_clouds, half.cnf.iterations,
            half.regressor.iterations) == (150, 81, 300, 1500)
    tiny = config.scaled(1e-6)
    assert (tiny.target_grasps, tiny.max_attempts, tiny.pilot_attempts, tiny.contact_clouds,
            tiny.haptic_pairs, tiny.cnf.iterations, tiny.regressor.iterations) == (
                4, 200, 1, 10, 20, 2, 10)
    for bad in (0, -1, float("nan")):
        with pytest.raises(ValueError, match="budget must be positive"):
            config.scaled(bad)


def _train(mesh, cache, workdir):
    return [sys.executable, os.path.join(ROOT, "launch", "train.py"), f"--mesh={mesh}",
            "--action_space=synergy", "--object_budget=0.000001", f"--objects_cache={cache}",
            "--recipe=scratch", "--iterations=1", "--episodes_per_iteration=2",
            "--time_limit=5", "--eval_episodes=1", f"--workdir={workdir}"]


def _eval(mesh, cache, *args):
    return subprocess.run(
        [sys.executable, os.path.join(ROOT, "launch", "eval.py"), f"--mesh={mesh}",
         "--object_budget=0.000001", f"--objects_cache={cache}", "--episodes=1",
         "--time_limit=5", *args], cwd=ROOT, text=True, capture_output=True, timeout=600)


@pytest.mark.slow  # two JAX builds of a CNF and R(z), and NPG: about 3 min
def test_train_builds_a_meshs_synergy_space_resumes_it_and_finds_it_again(can, tmp_path):
    cache = tmp_path / "objects"
    unbuilt = _eval(can, cache, "--action_space=synergy")
    assert unbuilt.returncode == 2 and "can has no synergy space in" in unbuilt.stderr
    # Stopped by SIGTERM in the synergy stage: the grasp data stay, one line says so.
    process = subprocess.Popen(_train(can, cache, tmp_path / "a"), cwd=ROOT, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 400
    while time.time() < deadline and process.poll() is None:
        if list(cache.glob("can_*/data/stats.json")):
            break
        time.sleep(0.2)
    assert process.poll() is None, process.communicate()[1]
    time.sleep(1.0)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "stopped while building the object" in stderr and "Traceback" not in stderr
    (folder,) = cache.glob("can_*")
    assert not (folder / on_demand.READY_NAME).exists()
    # The same command goes on at the synergy stage and trains.
    resumed = subprocess.run(_train(can, cache, tmp_path / "a"), cwd=ROOT, text=True,
                             capture_output=True, timeout=900)
    assert resumed.returncode == 0, resumed.stderr
    assert "object stage 1 of 2" not in resumed.stderr
    assert "object stage 2 of 2" in resumed.stderr
    assert "relocate_can: iteration 1" in resumed.stdout
    ready = json.loads((folder / on_demand.READY_NAME).read_text())
    bundle = synergy.load(ready["bundle"], object_name="can")
    assert bundle.z_dim == 4 and list(bundle.info["grasp_set_back"]) == ready["set_back"]
    # Another run of the same mesh finds the space and builds nothing.
    again = subprocess.run(_train(can, cache, tmp_path / "b"), cwd=ROOT, text=True,
                           capture_output=True, timeout=900)
    assert again.returncode == 0, again.stderr
    assert "found in" in again.stderr and "object stage" not in again.stderr
    assert sorted(p.name for p in cache.iterdir()) == [folder.name]
    # eval.py finds it too: a mesh's default space is then synergy.
    evaluated = _eval(can, cache, "--policy=scripted")
    assert evaluated.returncode == 0, evaluated.stderr
    assert evaluated.stdout.startswith("relocate_can  policy=scripted  action_space=synergy")
