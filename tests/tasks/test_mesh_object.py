"""A user's mesh as a picklable description: every process builds its own prop from it."""

import dataclasses
import os
import pickle
import subprocess
import sys

import pytest
import trimesh

from synergy_suite import tasks
from synergy_suite.agents import executors
from synergy_suite.agents.npg import builder, training
from synergy_suite.agents.npg.config import TrainConfig
from synergy_suite.tasks import MeshError, MeshObject

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture
def cup(tmp_path, monkeypatch):
    monkeypatch.setenv("SYNERGY_SUITE_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "My Cup.stl"
    trimesh.creation.annulus(r_min=0.03, r_max=0.045, height=0.09).export(path)
    return path


def test_a_description_round_trips_and_builds_a_task(cup):
    described = MeshObject.describe(cup, mass=0.2)
    assert described.label == "my_cup" and described.task_name == "relocate_my_cup"
    assert len(described.content_hash) == 64
    assert pickle.loads(pickle.dumps(described)) == described
    env = tasks.load(described, seed=0, time_limit=5)
    timestep = env.reset()
    for _ in range(5):
        timestep = env.step(env.action_spec().generate_value())
    assert timestep.last() and env.task.prop.mjcf_model.model == "my_cup"
    from dm_control import mjcf
    body = mjcf.get_attachment_frame(env.task.prop.mjcf_model)
    assert env.physics.bind(body).subtreemass == pytest.approx(0.2)


def test_a_changed_file_a_bad_file_and_a_built_in_name_are_refused(cup, tmp_path):
    described = MeshObject.describe(cup)
    trimesh.creation.box(extents=(0.05, 0.05, 0.05)).export(cup)
    with pytest.raises(MeshError, match="the file changed since"):
        described.make_prop()
    with pytest.raises(MeshError, match="cannot read the file"):
        MeshObject.describe(tmp_path / "missing.stl")
    with pytest.raises(MeshError, match="mass must be a positive number"):
        MeshObject.describe(cup, mass=-1.0)
    with pytest.raises(ValueError, match="is a built-in object's"):
        MeshObject.describe(cup, name="Hammer")


@pytest.mark.heavy
def test_actors_and_checkpoints_carry_the_description(cup, tmp_path):
    described = MeshObject.describe(cup)
    config = TrainConfig(task=described.task_name, mesh=described, action_space="joints",
                         iterations=1, episodes_per_iteration=2, time_limit=5,
                         num_actors=2, eval_every=1, eval_episodes=1)
    factory = builder.make_env_factory(config)
    assert pickle.loads(pickle.dumps(factory)).mesh == described
    executor = executors.ProcessExecutor(factory, 2)  # spawned: the prop is rebuilt there
    loop = training.TrainingLoop(config, str(tmp_path / "run"), factory, executor,
                                 progress=False)
    try:
        assert loop.run()[-1]["env_steps"] == 2 * 5
    finally:
        loop.close()
    state = training.load_checkpoint(str(tmp_path / "run" / training.CHECKPOINT_NAME))
    assert training.config_from_dict(state["config"]) == config
    with pytest.raises(ValueError, match="a mesh run's task is its mesh's"):
        dataclasses.replace(config, task="relocate_apple")


@pytest.mark.slow  # the flags over the API the other tests here cover: 36 s
def test_train_and_eval_take_a_mesh(cup, tmp_path):
    def run(script, *args):
        return subprocess.run([sys.executable, os.path.join(ROOT, "launch", script),
                               f"--mesh={cup}", "--scale=1.0", *args], cwd=ROOT,
                              capture_output=True, text=True, timeout=600)
    trained = run("train.py", "--action_space=joints", "--recipe=scratch", "--iterations=1",
                  "--episodes_per_iteration=2", "--time_limit=5", "--eval_episodes=1",
                  f"--workdir={tmp_path / 'run'}")
    assert trained.returncode == 0, trained.stderr
    assert "relocate_my_cup: iteration 1" in trained.stdout
    assert "my_cup: rests 9.0 cm tall, 9.0 x 9.0 cm across (the stable pose nearest" in \
        trained.stderr
    evaluated = run("eval.py", "--policy=random", "--episodes=1", "--time_limit=5")
    assert evaluated.returncode == 0, evaluated.stderr
    assert evaluated.stdout.startswith("relocate_my_cup  policy=random  action_space=joints")
    synergy = run("train.py", "--action_space=synergy", "--object_budget=0")
    assert synergy.returncode == 2 and "budget must be positive, got 0" in synergy.stderr
    orphan = subprocess.run([sys.executable, os.path.join(ROOT, "launch", "eval.py"),
                             "--density=300"], cwd=ROOT, capture_output=True, text=True)
    assert orphan.returncode == 2 and "--density describes a --mesh" in orphan.stderr


def test_a_mesh_without_grasp_data_gets_the_set_back_its_grasp_data_would_choose(cup, tmp_path):
    """The teacher's fallback pilot runs as grasp synthesis runs it (its scene, its
    cone, its seeds), whatever cone the task trains in."""
    from synergy_suite.data import set_back, synthesis
    from synergy_suite.experts import plans
    described = MeshObject.describe(cup)
    pilot = set_back.Pilot(bands=((0.01, 0.03), (0.03, 0.05), (0.05, 0.07)), attempts=2)
    chosen = synthesis.choose_bands(tmp_path / "data", synthesis.GenerationConfig(
        objects=(described,), pilot=pilot, workers=0), progress=False)[described]
    expected = sum(chosen["band"]) / 2
    for cone in ("elliptic", "pyramidal"):
        env = tasks.load(described, seed=0, time_limit=5, contact_cone=cone)
        env.reset()
        assert env.task.source == described
        assert plans.grasp_data_set_back(env, pilot=pilot) == pytest.approx(expected)
