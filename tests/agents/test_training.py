"""Training runs for real: on the point-mass task (seconds) and one relocate task."""

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from synergy_suite.agents import executors, point_mass, testing
from synergy_suite.agents.npg import acting, builder, training
from synergy_suite.agents.npg.config import TrainConfig

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TIMING = {"steps_per_second", "time_sampling", "time_policy_update", "time_value_fit"}


def _config(**kwargs):
    base = dict(task="point_mass", seed=3, iterations=6, episodes_per_iteration=16,
                time_limit=30, executor="local", eval_every=3, eval_episodes=4,
                checkpoint_every=2)
    base.update(kwargs)
    return TrainConfig(**base)


def _loop(config, workdir, executor=None):
    factory = point_mass.PointMassFactory(config.time_limit)
    return training.TrainingLoop(config, str(workdir), factory,
                                 executor or executors.LocalExecutor(factory), progress=False)


def _strip(history):
    """Rows without wall-clock timings, as (key, value) tuples; NaN compares equal."""
    return [tuple((k, "nan" if v != v else v) for k, v in row.items() if k not in TIMING)
            for row in history]


def _policy_leaves(loop):
    import jax
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(loop.learner.policy_params)]


def test_npg_raises_the_return_within_a_few_iterations(tmp_path):
    loop = _loop(_config(iterations=12, episodes_per_iteration=32), tmp_path)
    history = loop.run()
    returns = [row["mean_return"] for row in history]
    assert np.mean(returns[-3:]) > np.mean(returns[:2]) + 5, returns
    assert all(0.0 < row["kl"] < 0.05 for row in history)  # delta = 0.05 trust region


def test_a_wider_policy_trains_and_its_checkpoint_acts_with_those_layers(tmp_path):
    from synergy_suite.agents.npg.config import NPGConfig
    config = _config(iterations=2, npg=NPGConfig(policy_hidden=(16, 8, 4)))
    loop = _loop(config, tmp_path)
    loop.run()
    state = training.load_checkpoint(os.path.join(tmp_path, training.CHECKPOINT_NAME))
    widths = [np.shape(w)[1] for w, _ in state["policy"]["weights"]]
    assert widths[:3] == [16, 8, 4] and len(widths) == 4
    observation = np.zeros(np.shape(state["policy"]["weights"][0][0])[0])
    assert np.all(np.isfinite(acting.NumpyPolicy(state["policy"]).mean(observation)))
    with pytest.raises(ValueError, match="positive layer widths"):
        NPGConfig(policy_hidden=(16, 0))


def test_interrupted_and_resumed_equals_uninterrupted(tmp_path):
    straight = _loop(_config(), tmp_path / "straight")
    expected = straight.run()

    crashed = _loop(_config(), tmp_path / "resumed")
    crashed.run(stop_after=3)  # dies after iteration 3: the checkpoint is at 2
    assert crashed.iteration == 3
    resumed = _loop(_config(), tmp_path / "resumed")
    assert resumed.iteration == 2  # iteration 3 is redone
    result = resumed.run()
    assert _strip(result) == _strip(expected)
    for a, b in zip(_policy_leaves(resumed), _policy_leaves(straight)):
        np.testing.assert_array_equal(a, b)
    with open(resumed.csv_path) as f:
        assert len(f.read().strip().splitlines()) == 1 + 6  # header + one row per iteration


def test_more_iterations_extend_a_finished_run(tmp_path):
    _loop(_config(iterations=2), tmp_path).run()
    extended = _loop(_config(iterations=4), tmp_path)
    assert extended.iteration == 2
    assert [row["iteration"] for row in extended.run()] == [1, 2, 3, 4]


def test_a_run_from_an_older_release_with_fewer_columns_resumes_with_a_readable_csv(tmp_path):
    from synergy_suite.agents import experiment
    _loop(_config(iterations=2), tmp_path).run()
    path = tmp_path / training.CHECKPOINT_NAME
    state = training.load_checkpoint(str(path))
    for row in state["history"]:  # as written before the demo_weight metric existed
        del row["demo_weight"]
    training.save_checkpoint(str(path), state)
    old_loop = _loop(_config(iterations=2), tmp_path)  # rewrites progress.csv from history
    assert "demo_weight" not in (tmp_path / "progress.csv").read_text()
    old_loop.run()
    _loop(_config(iterations=4), tmp_path).run()
    rows = experiment.load_history(str(tmp_path))
    assert [row["iteration"] for row in rows] == [1, 2, 3, 4]
    assert all(len(row) == len(rows[-1]) for row in rows)
    assert np.isnan(rows[0]["demo_weight"]) and rows[-1]["demo_weight"] == 0.0


@pytest.mark.heavy
def test_same_numbers_whatever_the_number_of_actors(tmp_path):
    config = _config(iterations=2, eval_every=2)
    factory = point_mass.PointMassFactory(config.time_limit)
    local = _loop(config, tmp_path / "local").run()
    with executors.ProcessExecutor(factory, num_actors=2) as pool:
        parallel = _loop(config, tmp_path / "process", pool).run()
    assert _strip(parallel) == _strip(local)


def test_a_dead_actor_process_is_replaced_and_its_episodes_collected_again(tmp_path):
    factory = testing.CrashOnceFactory(str(tmp_path / "crashed"), horizon=20)
    reference = executors.LocalExecutor(point_mass.PointMassFactory(20))
    learner = builder.make_learner(_config(time_limit=20), 6, 2)
    snapshot = learner.get_variables(["policy"])[0]
    seeds = acting.episode_seeds(0, 0, 8)
    with executors.ProcessExecutor(factory, num_actors=2) as pool:
        episodes = pool.collect(snapshot, seeds)
        assert pool.restarts == 1
    assert os.path.exists(tmp_path / "crashed")
    expected = reference.collect(snapshot, seeds)
    assert [e.seed for e in episodes] == seeds
    for got, want in zip(episodes, expected):
        np.testing.assert_array_equal(got.observations, want.observations)
        np.testing.assert_array_equal(got.rewards, want.rewards)


@pytest.mark.heavy
def test_ray_executor_on_a_local_cluster():
    ray = pytest.importorskip("ray")
    factory = point_mass.PointMassFactory(20)
    learner = builder.make_learner(_config(time_limit=20), 6, 2)
    snapshot = learner.get_variables(["policy"])[0]
    seeds = acting.episode_seeds(1, 0, 6)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        with executors.RayExecutor(factory, num_actors=2) as remote:
            episodes = remote.collect(snapshot, seeds)
    finally:
        ray.shutdown()
    expected = executors.LocalExecutor(factory).collect(snapshot, seeds)
    for got, want in zip(episodes, expected):
        np.testing.assert_array_equal(got.actions, want.actions)


def test_corrupted_checkpoint_is_reported_and_left_alone(tmp_path):
    _loop(_config(iterations=2), tmp_path).run()
    path = tmp_path / training.CHECKPOINT_NAME
    content = path.read_bytes()
    path.write_bytes(content[: len(content) // 2])
    with pytest.raises(training.CheckpointError, match="not a readable checkpoint"):
        _loop(_config(iterations=4), tmp_path)
    assert path.read_bytes() == content[: len(content) // 2]


def test_mismatched_checkpoint_is_refused(tmp_path):
    _loop(_config(iterations=2), tmp_path).run()
    path = tmp_path / training.CHECKPOINT_NAME
    before = path.read_bytes()
    with pytest.raises(training.CheckpointError, match=r"seed: checkpoint 3 vs now 4"):
        _loop(_config(iterations=4, seed=4), tmp_path)
    with pytest.raises(training.CheckpointError, match="step_size"):
        config = _config(iterations=4)
        _loop(dataclasses.replace(config, npg=dataclasses.replace(config.npg, step_size=0.1)),
              tmp_path)
    assert path.read_bytes() == before


def test_logs_and_plot_are_written(tmp_path):
    loop = _loop(_config(iterations=3, eval_every=3), tmp_path)
    history = loop.run()
    assert np.isnan(history[0]["eval_return"]) and np.isfinite(history[2]["eval_return"])
    assert (tmp_path / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert any(f.startswith("events") for f in os.listdir(tmp_path / "tensorboard"))
    with open(tmp_path / "progress.csv") as f:
        header = f.readline().strip().split(",")
    assert header[:4] == ["iteration", "env_steps", "mean_return", "success_rate"]


@pytest.mark.heavy
def test_train_and_eval_scripts_on_a_relocate_task(tmp_path):
    """The default recipe end to end on a tiny budget: teacher search, residual NPG,
    final evaluation; then eval.py on the checkpoint (resuming by the same command:
    test_train_signals.py; extending a finished run: above). In joint
    space, whose teacher search has no grasp-synergy grid: seconds, not minutes."""
    workdir = tmp_path / "run"
    base = [sys.executable, os.path.join(ROOT, "launch", "train.py"), "--task=relocate_apple",
            "--action_space=joints",
            "--episodes_per_iteration=4", "--time_limit=15", "--eval_every=2",
            "--eval_episodes=2", "--checkpoint_every=1", "--num_actors=2",
            "--final_time_limit=40", "--final_episodes=3", "--search_budget=0.1",
            "--select_episodes=2", f"--workdir={workdir}"]
    first = subprocess.run(base + ["--iterations=2"], capture_output=True, text=True,
                           timeout=600, cwd=ROOT)
    assert first.returncode == 0, first.stderr
    assert "iteration 2, 120 NPG env steps" in first.stdout
    assert "teacher search: 40 steps" in first.stderr  # its horizon round: the final one's
    assert "final evaluation, the policy, at 40 steps" in first.stderr
    with open(workdir / training.SELECTION_NAME) as f:
        selection = json.load(f)  # the choice between the policy and its plan alone
    assert (selection["episodes"], selection["time_limit"]) == (2, 40)
    assert f"on 2 episodes: policy {100 * selection['policy_success_rate']:.0f} %" in first.stderr
    assert f"kept the {selection['kept']} (policy against plan alone" in first.stdout
    with open(workdir / "teacher.json") as f:
        chosen = json.load(f)
    assert chosen["env_steps"] > 0  # the teacher search ran, on a tenth of its budget
    assert (chosen["search"]["finalists"], chosen["search"]["horizon_episodes"]) == (1, 2)
    with open(workdir / training.FINAL_NAME) as f:
        final = json.load(f)
    assert (final["iteration"], final["episodes"], final["time_limit"], final["retries"],
            final["kept"]) == (2, 3, 40, 6, selection["kept"])
    assert f"final evaluation: {100 * final['success_rate']:.1f} % success" in first.stdout
    assert sum(final["outcomes"].values()) == 3  # each scored episode's stage, printed
    assert "outcomes: " + ", ".join(f"{k} {n}" for k, n in final["outcomes"].items()) \
        in first.stdout
    evaluated = subprocess.run(
        [sys.executable, os.path.join(ROOT, "launch", "eval.py"), f"--checkpoint={workdir}",
         "--episodes=2"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert evaluated.returncode == 0, evaluated.stderr
    assert "relocate_apple" in evaluated.stdout and "episodes 2" in evaluated.stdout


def _other_bundle(tmp_path, object_name="banana"):
    """A copy of the shipped bundle's decoder with one bias moved: another R(z)."""
    from synergy_suite.models import decoder
    folder = tmp_path / "other_bundle"
    folder.mkdir()
    source = decoder.default_bundle_dir(object_name) / decoder.DECODER_FILE
    with np.load(source) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["b0"] = arrays["b0"] + np.float32(0.01)
    np.savez(folder / decoder.DECODER_FILE, **arrays)
    return folder


def test_a_checkpoint_refuses_another_synergy_bundle(tmp_path):
    config = TrainConfig(task="relocate_banana", action_space="synergy", seed=0,
                         iterations=1, episodes_per_iteration=2, time_limit=20,
                         executor="local", eval_every=1, eval_episodes=1)
    factory = builder.make_env_factory(config)
    training.TrainingLoop(config, str(tmp_path / "run"), factory,
                          executors.LocalExecutor(factory), progress=False).run()
    path = tmp_path / "run" / training.CHECKPOINT_NAME
    state = training.load_checkpoint(str(path))
    shipped = factory().task.action_space.bundle_fingerprint
    assert state[training.BUNDLE_KEY] == shipped and len(shipped) == 16
    # The same config on a machine whose bundle was replaced: resuming is refused,
    # and so is scoring the policy there.
    other = dataclasses.replace(factory, synergy_dir=str(_other_bundle(tmp_path)))
    assert other().task.action_space.bundle_fingerprint != shipped
    before = path.read_bytes()
    with pytest.raises(training.CheckpointError, match=f"trained with the synergy bundle "
                                                       f"{shipped}"):
        training.TrainingLoop(dataclasses.replace(config, iterations=2),
                              str(tmp_path / "run"), other, executors.LocalExecutor(other),
                              progress=False)
    assert path.read_bytes() == before
    with pytest.raises(training.CheckpointError, match="--synergy_dir"):
        training.check_bundle(state, other(), str(path))
    training.check_bundle(state, factory(), str(path))  # its own bundle: fine
