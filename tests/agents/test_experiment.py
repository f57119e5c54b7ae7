"""The synergy-vs-standard experiment runner: one recipe for every run, resumes, never
repeats a finished run."""

import dataclasses
import json
import os

import pytest

from synergy_suite.agents import experiment

CONFIG = experiment.ExperimentConfig(
    recipe="scratch", objects=("apple",), action_spaces=("synergy", "joints"), seeds=(0,),
    iterations=2, episodes_per_iteration=2, time_limit=10, eval_every=1, eval_episodes=2,
    num_actors=1, executor="local")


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
    assert "recipe `scratch`: 40 NPG env steps per policy" in table
    teachers = experiment.teacher_table(config).splitlines()
    assert len(teachers) == 2 + len(config.runs())  # from scratch: no teacher
    assert teachers[2] == (f"| apple | synergy | 0 | — | — | — | 0 | — | "
                           f"{100 * results[0]['success_rate']:.0f} | — |")  # no choice
    experiment.figure5(config, str(tmp_path / "figure5.png"))
    assert (tmp_path / "figure5.png").stat().st_size > 10_000


@pytest.mark.heavy
def test_a_finished_run_continues_when_more_iterations_are_asked_for(tmp_path):
    fresh = dataclasses.replace(CONFIG, workdir=str(tmp_path / "fresh"))
    short = dataclasses.replace(CONFIG, workdir=str(tmp_path / "grown"), iterations=1)
    expected = experiment.run_one(fresh, "apple", "joints", 0, progress=False)
    first = experiment.run_one(short, "apple", "joints", 0, progress=False)
    assert first["iterations"] == 1 and first["env_steps"] == 2 * 10
    grown = dataclasses.replace(short, iterations=2)
    continued = experiment.run_one(grown, "apple", "joints", 0, progress=False)
    assert continued["iterations"] == 2
    for key in ("success_rate", "eval_return", "env_steps"):
        assert continued[key] == expected[key]
    run_dir = grown.run_dir("apple", "joints", 0)
    assert len(experiment.load_history(run_dir)) == 2
    # A result from more iterations than asked is refused, not reported as fewer.
    with pytest.raises(ValueError, match="finished 2 iterations, more than the 1"):
        experiment.run_one(short, "apple", "joints", 0, progress=False)
    # Results written before `iterations` was recorded count their progress rows.
    path = experiment.result_path(run_dir)
    with open(path) as f:
        legacy = {k: v for k, v in json.load(f).items() if k != "iterations"}
    with open(path, "w") as f:
        json.dump(legacy, f)
    assert experiment.run_one(grown, "apple", "joints", 0, progress=False) == legacy


def test_every_run_shares_the_recipe_and_a_bad_setting_fails_before_any_run():
    config = experiment.ExperimentConfig()
    assert config.recipe == "residual" and config.seeds == (0, 1, 2)
    assert len(config.runs()) == 6 * 2 * 3
    runs = [config.run_config(o, a, s) for o, a, s in config.runs()]
    shared = {k: v for k, v in vars(runs[0]).items() if k not in ("task", "action_space",
                                                                   "seed")}
    assert all({k: v for k, v in vars(r).items() if k in shared} == shared for r in runs)
    assert runs[0].residual and runs[0].teacher == "search" and runs[0].final_time_limit == 1000
    with pytest.raises(ValueError, match="iterations must be at least 1"):
        experiment.ExperimentConfig(iterations=0)
    with pytest.raises(ValueError, match="unknown recipe 'best'"):
        experiment.ExperimentConfig(recipe="best")


def test_residual_runs_are_scored_at_the_final_horizon_beside_their_plan(tmp_path):
    from synergy_suite.agents.npg import builder, training
    from synergy_suite.experts import search
    config = dataclasses.replace(CONFIG, recipe="residual", workdir=str(tmp_path),
                                 action_spaces=("synergy",), final_time_limit=20,
                                 final_episodes=2)
    run_config = config.run_config("apple", "synergy", 0)
    assert run_config.residual and run_config.final_retries == 6
    run_dir = config.run_dir("apple", "synergy", 0)
    plain = builder.make_env_factory(dataclasses.replace(run_config, residual=False))()
    candidate = search.candidate_plans(plain)[-1]  # a kept search: none is run here
    os.makedirs(run_dir)
    with open(os.path.join(run_dir, search.FILE_NAME), "w") as f:
        json.dump(dict(plan=candidate, env_steps=1234), f)
    result = experiment.run_one(config, "apple", "synergy", 0, progress=False)
    with open(os.path.join(run_dir, training.FINAL_NAME)) as f:
        final = json.load(f)
    assert result["success_rate"] == final["success_rate"] and result["scored_time_limit"] == 20
    assert result["plan_success_rate"] == final["plan_success_rate"]
    assert final["episodes"] == 2 and final["env_steps"] == final["plan_env_steps"] == 40
    assert final["versions"]["mujoco"] and final["versions"]["jax"]
    table = experiment.table2(config, [result])
    assert "at 20 steps with up to 6 re-grasps of the plan on 2 episodes" in table
    row = experiment.teacher_table(config).splitlines()[2]
    assert row == (f"| apple | synergy | 0 | {candidate['geometry']} | (1, 1, 1, 1) | 20 "
                   f"| 1,234 | {100 * final['plan_success_rate']:.0f} "
                   f"| {100 * final['success_rate']:.0f} | {final['kept']} |")
    experiment.figure5(config, str(tmp_path / "figure5.png"))  # its curve starts at 0 steps
    assert (tmp_path / "figure5.png").stat().st_size > 10_000
    path = tmp_path / "frames_apple.png"  # the policy on its plan, its observations
    experiment.frame_strip(config, "apple", str(path), frames=2, size=48)
    from PIL import Image
    width, height = Image.open(path).size
    assert width >= 2 * 48 and height >= 48


def test_a_users_mesh_runs_in_an_experiment_beside_a_built_in(tmp_path):
    import trimesh

    from synergy_suite import tasks
    path = tmp_path / "juice box.stl"
    trimesh.creation.box(extents=(0.06, 0.04, 0.1)).export(path)
    box = tasks.MeshObject.describe(path)
    config = dataclasses.replace(CONFIG, workdir=str(tmp_path / "runs"), objects=("apple", box),
                                 action_spaces=("joints",))
    assert config.run_dir(box, "joints", 0).endswith("juice_box_joints_seed0")
    assert config.run_config(box, "joints", 0).mesh == box
    built = dataclasses.replace(config, object_bundles=(("juice_box", "/cache/box/bundle"),))
    assert built.run_config(box, "synergy", 0).synergy_dir == "/cache/box/bundle"
    assert built.run_config("apple", "synergy", 0).synergy_dir == ""  # the shipped bundle
    results = [experiment.run_one(config, *run, progress=False) for run in config.runs()]
    assert [r["object"] for r in results] == ["apple", "juice_box"]
    rows = {line.split(" | ")[0]: line for line in experiment.table2(config, results).splitlines()
            if line.startswith("| ")}
    assert rows["| juice_box"].endswith(
        f"{100 * results[1]['success_rate']:.1f} ± 0.0 (n=1) | — |")  # no paper figure
    assert "85.33 ± 6.03" in rows["| apple"]


def test_the_paper_column_stands_beside_the_grip_space_unless_its_own_is_run():
    results = [dict(object="apple", action_space=space, success_rate=rate)
               for space, rate in (("synergy_grip", 0.5), ("synergy", 0.25), ("joints", 1.0))]
    alone = dataclasses.replace(CONFIG, action_spaces=("synergy_grip", "joints"))
    header, _, row, mean = experiment.table2(alone, results).splitlines()[2:6]
    assert header == ("| object | synergy_grip (ours) | synergy (paper) | joints (ours) "
                      "| joints (paper) |")
    assert row == "| apple | 50.0 ± 0.0 (n=1) | 93.66 ± 2.08 | 100.0 ± 0.0 (n=1) | 85.33 ± 6.03 |"
    assert mean == "| **mean** | 50.0 | 88.39 | 100.0 | 50.67 |"
    beside = dataclasses.replace(CONFIG, action_spaces=("synergy_grip", "synergy", "pca"))
    header, _, row = experiment.table2(beside, results).splitlines()[2:5]
    assert header == ("| object | synergy_grip (ours) | synergy (ours) | synergy (paper) "
                      "| pca (ours) |")
    assert row == "| apple | 50.0 ± 0.0 (n=1) | 25.0 ± 0.0 (n=1) | 93.66 ± 2.08 | not run |"
    assert experiment.ExperimentConfig().action_spaces == ("synergy_grip", "joints")
