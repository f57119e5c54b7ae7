"""The synergy-vs-standard experiment runner: resumes, never repeats a finished run."""

import dataclasses
import json
import os

import pytest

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
    teachers = experiment.teacher_table(config).splitlines()
    assert len(teachers) == 2 + len(config.runs())  # from scratch: no teacher
    assert teachers[2] == (f"| apple | synergy | 0 | — | — | 0 | 0 | — | — | — | "
                           f"{100 * results[0]['success_rate']:.0f} |")
    experiment.figure5(config, str(tmp_path / "figure5.png"))
    assert (tmp_path / "figure5.png").stat().st_size > 10_000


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


def test_frame_strip_rebuilds_each_run_s_observations(tmp_path):
    config = dataclasses.replace(CONFIG, workdir=str(tmp_path), action_spaces=("joints",),
                                 observe_time=True, iterations=1)
    experiment.run_one(config, "apple", "joints", 0, progress=False)
    path = tmp_path / "frames_apple.png"
    experiment.frame_strip(config, "apple", str(path), frames=2, size=48)
    from PIL import Image
    width, height = Image.open(path).size
    assert width >= 2 * 48 and height >= 48


def test_the_teacher_table_reads_each_run_s_teacher_and_imitation_files(tmp_path):
    import json
    config = dataclasses.replace(CONFIG, workdir=str(tmp_path), demo_episodes=2,
                                 dagger_rounds=2, teacher="selected")
    run_dir = config.run_dir("apple", "synergy", 0)
    os.makedirs(run_dir)
    files = {"teacher.json": dict(plan=dict(geometry="grasp_aligned_wrist_up",
                                            grasp_synergy=[0.0, -1.0, 1.0, 0.0]),
                                  env_steps=141_600),
             "demonstrations.json": dict(demo_success_rate=0.46,
                                         dagger_clone_success_rates=[0.1, 0.633],
                                         clone_eval_success_rate=0.42),
             "result.json": dict(success_rate=0.5)}
    for name, content in files.items():
        with open(os.path.join(run_dir, name), "w") as f:
            json.dump(content, f)
    rows = experiment.teacher_table(config).splitlines()
    assert rows[2] == ("| apple | synergy | 0 | grasp_aligned_wrist_up | (0, -1, 1, 0) "
                       "| 141,600 | 0 | 46 | 63 | 42 | 50 |")
    assert rows[3] == "| apple | joints | 0 | selected | — | 0 | 0 | — | — | — | — |"  # not run
    # A lookahead teacher: its finalists, and the steps its simulations cost.
    config = dataclasses.replace(config, teacher="lookahead")
    files["teacher.json"]["finalists"] = [{}, {}, {}]
    files["demonstrations.json"]["teacher_simulated_steps"] = 123_400
    for name, content in files.items():
        with open(os.path.join(run_dir, name), "w") as f:
            json.dump(content, f)
    assert experiment.teacher_table(config).splitlines()[2] == (
        "| apple | synergy | 0 | per episode among 3; best: grasp_aligned_wrist_up "
        "| (0, -1, 1, 0) | 141,600 | 123,400 | 46 | 63 | 42 | 50 |")


def test_a_binned_teacher_s_runs_get_their_bin_table_row_and_figure(tmp_path):
    config = dataclasses.replace(CONFIG, workdir=str(tmp_path), demo_episodes=2,
                                 teacher="binned")
    assert not experiment.yaw_bin_figure(config, str(tmp_path / "none.png"))
    assert not (tmp_path / "none.png").exists()  # no run has a bin round yet
    run_dir = config.run_dir("apple", "synergy", 0)
    os.makedirs(run_dir)
    finalists = [dict(plan=dict(geometry=g, grasp_synergy=z), final_successes=s,
                      final_return=0.0)
                 for g, z, s in (("default", [1, 0, 0, 0], 5), ("grasp_aligned", None, 4))]
    bins = dict(choice=[1, 0, 1, 1], overall=1, episodes_per_bin=[2, 3, 0, 1],
                successes=[[0, 3, 0, 0], [2, 1, 0, 1]], episodes=12, env_steps=120)
    with open(os.path.join(run_dir, "teacher.json"), "w") as f:
        json.dump(dict(plan=finalists[0]["plan"], finalists=finalists, env_steps=500,
                       yaw_bins=bins), f)
    # The row names the bin round's best (the second finalist), not the trials' best.
    assert experiment.teacher_table(config).splitlines()[2] == (
        "| apple | synergy | 0 | per yaw bin (4), 2 of 2 finalists; best: grasp_aligned "
        "| — | 500 | 0 | — | — | — | — |")
    assert experiment.yaw_bin_figure(config, str(tmp_path / "yaw_bins.png"))
    assert (tmp_path / "yaw_bins.png").stat().st_size > 5_000


def test_a_reranked_run_s_row_names_the_bin_round_s_best_and_its_trial_rank(tmp_path):
    config = dataclasses.replace(CONFIG, workdir=str(tmp_path), demo_episodes=2,
                                 teacher="reranked")
    run_dir = config.run_dir("apple", "synergy", 0)
    os.makedirs(run_dir)
    finalists = [dict(plan=dict(geometry=g, grasp_synergy=z), final_successes=s,
                      final_return=0.0)
                 for g, z, s in (("default", [1, 0, 0, 0], 5), ("grasp_aligned", [0, 1, 0, 0], 4))]
    with open(os.path.join(run_dir, "teacher.json"), "w") as f:
        json.dump(dict(plan=finalists[0]["plan"], finalists=finalists, env_steps=500,
                       yaw_bins=dict(choice=[1], overall=1, episodes_per_bin=[6],
                                     successes=[[2], [3]])), f)
    assert experiment.teacher_table(config).splitlines()[2] == (
        "| apple | synergy | 0 | grasp_aligned (rank 2 of the trials) | (0, 1, 0, 0) "
        "| 500 | 0 | — | — | — | — |")


def test_the_log_std_floor_reaches_every_run_and_a_bad_one_fails_before_any_run():
    with pytest.raises(ValueError, match="min_log_std"):
        experiment.ExperimentConfig(init_log_std=-3.5)
    config = experiment.ExperimentConfig(init_log_std=-3.5, min_log_std=-4.0, demo_episodes=2)
    npg = config.run_config("apple", "synergy", 0).npg
    assert (npg.init_log_std, npg.min_log_std) == (-3.5, -4.0)
    assert "log-std floor -4.0" in experiment.table2(config, [])


def test_the_policy_width_and_cloning_epochs_reach_every_run_and_bad_widths_fail_early():
    from synergy_suite.agents.npg import config as config_lib
    config = experiment.ExperimentConfig(policy_hidden=(32, 16), bc_epochs=7, demo_episodes=2)
    npg = config.run_config("camera", "synergy", 1).npg
    assert (npg.policy_hidden, npg.bc_epochs) == ((32, 16), 7)
    assert "policy 32x16, 7 cloning epochs" in experiment.table2(config, [])
    assert "policy 64x64" not in experiment.table2(experiment.ExperimentConfig(
        demo_episodes=2), [])  # the paper's width goes unsaid
    with pytest.raises(ValueError, match="positive layer widths"):
        experiment.ExperimentConfig(policy_hidden=(0,))
    assert config_lib.layer_widths(["256", "128"]) == (256, 128)
    with pytest.raises(ValueError, match="layer widths must be integers"):
        config_lib.layer_widths(["64", "wide"])


def test_the_clock_reaches_every_run_s_environment_and_a_bad_one_fails_before_any_run():
    from synergy_suite.agents.npg import builder
    with pytest.raises(ValueError, match="clock_steps must be >= 0"):
        experiment.ExperimentConfig(clock_steps=-1)
    config = experiment.ExperimentConfig(time_limit=1000, observe_time=True, clock_steps=200,
                                         demo_episodes=2)
    run = config.run_config("apple", "synergy", 0)
    assert run.clock_steps == 200
    env = builder.make_env_factory(run)(seed=0)
    assert env.task.config.clock_steps == 200
    assert "time observed (clock 200 steps)" in experiment.table2(config, [])
    default = builder.make_env_factory(CONFIG.run_config("apple", "joints", 0))(seed=0)
    assert default.task.config.clock_steps is None  # 0: the time limit


def test_the_contact_cone_reaches_every_run_s_environment_and_a_bad_one_fails_early():
    from synergy_suite.agents.npg import builder, config as config_lib
    with pytest.raises(ValueError, match="unknown contact_cone"):
        experiment.ExperimentConfig(contact_cone="soft")
    with pytest.raises(ValueError, match="unknown contact_cone"):
        config_lib.TrainConfig(contact_cone="soft")
    config = experiment.ExperimentConfig(contact_cone="elliptic")
    run = config.run_config("camera", "synergy", 0)
    assert run.contact_cone == "elliptic"
    env = builder.make_env_factory(run)(seed=0)
    assert env.task.config.contact_cone == "elliptic"
    assert "MuJoCo's elliptic friction cones" in experiment.table2(config, [])
    assert "friction cones" not in experiment.table2(CONFIG, [])
    default = builder.make_env_factory(CONFIG.run_config("apple", "joints", 0))(seed=0)
    assert default.task.config.contact_cone == "pyramidal"


def test_residual_runs_record_their_start_and_draw_their_frames(tmp_path):
    from synergy_suite.agents.npg import training
    with pytest.raises(ValueError, match="no demonstrations"):
        dataclasses.replace(CONFIG, residual=True, demo_episodes=2)
    config = dataclasses.replace(CONFIG, workdir=str(tmp_path), action_spaces=("synergy",),
                                 residual=True, observe_time=True)
    assert config.run_config("apple", "synergy", 0).residual
    result = experiment.run_one(config, "apple", "synergy", 0, progress=False)
    run_dir = config.run_dir("apple", "synergy", 0)
    with open(os.path.join(run_dir, training.START_NAME)) as f:
        start = json.load(f)["start_eval_success_rate"]
    assert experiment.start_success_rate(run_dir) == start
    assert experiment.start_success_rate(str(tmp_path / "nowhere")) is None
    experiment.figure5(config, str(tmp_path / "figure5.png"))  # its curve starts at 0 steps
    assert (tmp_path / "figure5.png").stat().st_size > 10_000
    table = experiment.table2(config, [result])
    assert "each policy a residual on its teacher's plan (teacher default;" in table
    row = experiment.teacher_table(config).splitlines()[2]
    assert row == (f"| apple | synergy | 0 | default | — | 0 | 0 | — | — | {100 * start:.0f} "
                   f"| {100 * result['success_rate']:.0f} |")
    # The strip shows the policy on its plan: the same policy alone moves otherwise.
    on_plan, alone = tmp_path / "on_plan.png", tmp_path / "alone.png"
    experiment.frame_strip(config, "apple", str(on_plan), frames=2, size=32)
    experiment.frame_strip(dataclasses.replace(config, residual=False), "apple", str(alone),
                           frames=2, size=32)
    from PIL import Image
    import numpy as np
    assert not np.array_equal(np.asarray(Image.open(on_plan)), np.asarray(Image.open(alone)))
