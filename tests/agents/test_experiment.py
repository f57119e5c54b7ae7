"""The synergy-vs-standard experiment runner: resumes, never repeats a finished run."""

import dataclasses
import os

from synergy_suite.agents import experiment

CONFIG = experiment.ExperimentConfig(
    objects=("apple",), action_spaces=("synergy", "joints"), seeds=(0,), iterations=2,
    episodes_per_iteration=2, time_limit=10, eval_every=1, eval_episodes=2, num_actors=1,
    executor="local")


def test_interrupted_run_resumes_to_the_same_result(tmp_path):
    whole = dataclasses.replace(CONFIG, workdir=str(tmp_path / "whole"))
    broken = dataclasses.replace(CONFIG, workdir=str(tmp_path / "broken"))
    expected = experiment.run_one(whole, "apple", "synergy", 0, progress=False)
    assert experiment.run_one(broken, "apple", "synergy", 0, progress=False,
                              stop_after=1) == {}  # interrupted: no result yet
    assert not os.path.exists(experiment.result_path(broken.run_dir("apple", "synergy", 0)))
    resumed = experiment.run_one(broken, "apple", "synergy", 0, progress=False)
    for key in ("success_rate", "eval_return", "env_steps"):
        assert resumed[key] == expected[key]
    assert expected["env_steps"] == 2 * 2 * 10


def test_finished_runs_are_not_repeated_and_the_table_is_written(tmp_path):
    config = dataclasses.replace(CONFIG, workdir=str(tmp_path))
    results = [experiment.run_one(config, *run, progress=False) for run in config.runs()]
    checkpoint = os.path.join(config.run_dir("apple", "joints", 0), "checkpoint.pkl")
    before = os.stat(checkpoint).st_mtime_ns
    again = experiment.run_one(config, "apple", "joints", 0, progress=False)
    assert os.stat(checkpoint).st_mtime_ns == before and again == results[1]
    table = experiment.table2(config, results)
    assert "| apple |" in table and "93.66 ± 2.08" in table and "85.33 ± 6.03" in table
    assert f"{100 * results[0]['success_rate']:.1f} ± 0.0 (n=1)" in table
    experiment.figure5(config, str(tmp_path / "figure5.png"))
    assert (tmp_path / "figure5.png").stat().st_size > 10_000


def test_frame_strip_rebuilds_each_run_s_observations(tmp_path):
    config = dataclasses.replace(CONFIG, workdir=str(tmp_path), action_spaces=("joints",),
                                 observe_time=True, iterations=1)
    experiment.run_one(config, "apple", "joints", 0, progress=False)
    path = tmp_path / "frames_apple.png"
    experiment.frame_strip(config, "apple", str(path), frames=2, size=48)
    from PIL import Image
    width, height = Image.open(path).size
    assert width >= 2 * 48 and height >= 48
