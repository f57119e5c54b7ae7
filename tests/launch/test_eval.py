"""launch/eval.py and the evaluation library, run for real."""

import os
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest

from synergy_suite import evaluation, tasks
from synergy_suite.experts import plans
from synergy_suite.tasks import kinematics

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _run(*args):
    return subprocess.run([sys.executable, os.path.join(ROOT, "launch", "eval.py"), *args],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)


def test_eval_prints_success_rate_and_return_for_every_task():
    result = _run("--task=all", "--policy=random", "--episodes=2", "--time_limit=15")
    assert result.returncode == 0, result.stderr
    lines = [l for l in result.stdout.splitlines() if "success" in l]
    assert [l.split()[0] for l in lines] == list(tasks.ALL)
    for line in lines:
        assert "episodes 2" in line and "policy=random" in line and "return -" in line
        assert "action_space=synergy" in line  # train.py's default space


def test_the_home_policy_defaults_to_joint_space():
    result = _run("--task=relocate_apple", "--policy=home", "--episodes=1", "--time_limit=5")
    assert result.returncode == 0, result.stderr
    assert "action_space=joints" in result.stdout


def test_eval_writes_a_video(tmp_path):
    video = tmp_path / "clip.mp4"
    result = _run("--task=relocate_apple", "--policy=home", "--episodes=1",
                  "--time_limit=12", f"--video={video}")
    assert result.returncode == 0, result.stderr
    with imageio.get_reader(str(video)) as reader:
        frames = [frame for frame in reader]
    assert len(frames) == 4  # steps 0, 4 and 8 at 25 frames/s, and the end (12)
    assert frames[0].shape == (480, 640, 3) and frames[0].std() > 10  # not blank
    assert sorted(os.listdir(tmp_path)) == ["clip.mp4", "clip.png"]  # no temp left
    strip = imageio.imread(str(tmp_path / "clip.png"))
    assert strip.shape[:2] == (240, 6 * 320)  # one episode: one row of 6 key frames
    assert f"key frames: {tmp_path / 'clip.png'}" in result.stdout


def test_eval_films_several_episodes_each_labelled(tmp_path):
    video = tmp_path / "three.mp4"
    result = _run("--task=relocate_apple", "--policy=random", "--episodes=4",
                  "--time_limit=5", "--video_episodes=3", "--video_fps=100",
                  f"--video={video}")
    assert result.returncode == 0, result.stderr
    with imageio.get_reader(str(video)) as reader:
        assert sum(1 for _ in reader) == 3 * 6  # every step of 5, and the end
    strip = imageio.imread(str(tmp_path / "three.png"))
    assert strip.shape[0] == 3 * 240  # one row per filmed episode
    bad = _run("--task=relocate_apple", "--episodes=1", "--video_episodes=0",
               f"--video={video}")
    assert bad.returncode == 2 and "--video_episodes must be at least 1" in bad.stderr
    slow = _run("--task=relocate_apple", "--episodes=1", "--video_fps=0", f"--video={video}")
    assert slow.returncode == 2 and "flag --video_fps=0" in slow.stderr, slow.stderr


def test_eval_rejects_an_unknown_task_cleanly():
    result = _run("--task=relocate_pear", "--episodes=1")
    assert result.returncode != 0
    assert "unknown task 'relocate_pear'" in result.stderr
    assert "Traceback" not in result.stderr


def test_home_policy_keeps_the_object_and_scores_minus_distance():
    env = tasks.load("relocate_lightbulb", seed=4, time_limit=20)
    env.reset()
    hold = env.task.action_space.from_control(env.task.hand.home_control(env.physics))
    result = evaluation.evaluate(env, evaluation.constant_policy(hold), episodes=3,
                                 progress=False)
    assert result.success_rate == 0.0 and not result.goal_steps.any()
    # Resting object: every step's reward is -|palm - object|, between -1 m and 0.
    assert np.all(result.returns < 0) and np.all(result.returns > -20)
    assert "success 0.0 %" in result.summary()
    # Each episode's initial pose is where the seeded reset put the object (the
    # evaluation's first episode is the environment's second reset).
    assert result.initial_poses.shape == (3, 3)
    replay = tasks.load("relocate_lightbulb", seed=4, time_limit=20)
    replay.reset()
    replay.reset()
    position, quaternion = replay.task.prop.get_pose(replay.physics)
    np.testing.assert_allclose(result.initial_poses[0, :2], position[:2])
    assert np.isclose(result.initial_poses[0, 2], kinematics.object_yaw(quaternion))
    assert np.all((result.initial_poses[:, 1] >= -0.15) & (result.initial_poses[:, 1] <= 0.3))


def test_success_by_pose_bins_forward_distance_and_hand_turn():
    n = 6
    poses = np.array([[0.0, -0.1, 0.0],  # near, no turn
                      [0.0, 0.3, np.pi],  # far edge (closes the last bin); turned by pi: none
                      [0.0, 0.2, np.radians(-100.0)],  # folds to 80 degrees
                      [0.0, 0.05, np.radians(45.0)],
                      [0.0, 0.0, np.radians(40.0)],  # lower edges belong to the upper bin
                      [0.0, 0.5, np.radians(-45.0)]])  # beyond the forward edges: nowhere there
    result = evaluation.EvalResult(
        returns=np.zeros(n), successes=np.array([1, 1, 0, 1, 0, 0], bool),
        goal_steps=np.zeros(n), outcomes=np.array(["x"] * n), initial_poses=poses)
    table = evaluation.success_by_pose(result)
    assert [(n, s) for _, n, s in table["forward"]] == [(1, 1), (2, 1), (2, 1)]
    # Signed turns: -45 lies apart from +45 and +40.
    assert [(n, s) for _, n, s in table["turn"]] == [(0, 0), (1, 0), (0, 0), (2, 2), (2, 1),
                                                     (1, 0)]
    assert table["turn"][3][0] == "turn 0..30 deg"
    assert table["turn"][0][0] == "turn -90..-60 deg"
    assert ("| 100 (1) | 50 (2) | 50 (2) | - (0) | 0 (1) | - (0) | 100 (2) | 50 (2) | 0 (1) |"
            in evaluation.pose_table([("relocate_apple", "p", result)]))
    np.testing.assert_allclose(evaluation.hand_turn_degrees(np.radians([-170.0, 95.0, 90.0])),
                               [10.0, -85.0, -90.0])
    with pytest.raises(ValueError, match="forward_edges must be at least 2 increasing"):
        evaluation.PoseBins(forward_edges=(0.1, 0.0))
    with pytest.raises(ValueError, match="no results"):
        evaluation.pose_table([])


@pytest.mark.parametrize("count", [1, 10, 12, 20, 36])
def test_every_plotted_line_gets_its_own_colour(count):
    colors = evaluation.line_colors(count)
    assert colors.shape == (count, 4)
    assert len({tuple(np.round(c, 6)) for c in colors}) == count


def test_random_policy_is_seeded_and_in_bounds():
    spec = tasks.load("relocate_apple").action_spec()
    a = evaluation.random_policy(spec, seed=1)
    b = evaluation.random_policy(spec, seed=1)
    first = [a(None) for _ in range(3)]
    np.testing.assert_array_equal(first, [b(None) for _ in range(3)])
    assert np.all(np.abs(first) <= 1)
    with pytest.raises(ValueError, match="episodes must be at least 1"):
        evaluation.evaluate(tasks.load("relocate_apple"), a, episodes=0)


def test_eval_runs_the_scripted_policy_in_a_synergy_space():
    result = _run("--task=relocate_apple", "--policy=scripted",
                  "--action_space=synergy_grip", "--episodes=2")
    assert result.returncode == 0, result.stderr
    line = [l for l in result.stdout.splitlines() if "success" in l][0]
    assert "policy=scripted" in line and "action_space=synergy_grip" in line
    assert "episodes 2" in line


def test_eval_runs_the_grasp_aligned_scripted_plan_with_overrides():
    result = _run("--task=relocate_hammer", "--policy=scripted", "--action_space=synergy",
                  "--scripted_plan=grasp_aligned", "--plan_override=gravity_compensation=True",
                  "--plan_override=grasp_synergy=(-1, 0, 1, 0)", "--episodes=2",
                  "--time_limit=60", "--seed=4")
    assert result.returncode == 0, result.stderr
    line = next(l for l in result.stdout.splitlines() if "episodes 2" in l)
    assert ("scripted_plan=grasp_aligned  plan gravity_compensation=True "
            "grasp_synergy=(-1.0,0.0,1.0,0.0)  episodes 2") in line
    env = tasks.load("relocate_hammer", action_space="synergy", seed=4, time_limit=60)
    plan = plans.RelocatePlan.grasp_aligned(
        plans.grasp_data_set_back(env), gravity_compensation=True, grasp_synergy=(-1.0, 0.0, 1.0, 0.0))
    expected = evaluation.evaluate(env, plans.ScriptedRelocatePolicy(env, plan),
                                   episodes=2, progress=False)
    assert line.endswith(expected.summary())


@pytest.mark.parametrize("args,message", [
    (["--policy=random", "--plan_override=hover=0.1"],
     "--plan_override changes a scripted plan: give --policy=scripted, --teacher_of or a "
     "residual --checkpoint"),
    (["--policy=random", "--scripted_plan=grasp_aligned"],
     "--scripted_plan chooses the geometry of --policy=scripted"),
    (["--policy=scripted", "--plan_override=hovr=0.1"], "no plan field 'hovr'"),
    (["--policy=scripted", "--action_space=synergy", "--plan_override=grasp_synergy=(1, 1)"],
     "closes to 4 synergy coordinates; the plan gives 2"),
])
def test_eval_refuses_bad_plan_overrides_before_any_episode(args, message):
    result = _run("--task=relocate_apple", "--episodes=1", *args)
    assert result.returncode != 0 and message in result.stderr, result.stderr
    assert "Traceback" not in result.stderr and "episodes 1" not in result.stdout


def test_eval_refuses_the_home_policy_outside_joint_space():
    result = _run("--task=relocate_apple", "--policy=home", "--action_space=pca",
                  "--episodes=1")
    assert result.returncode != 0
    assert "--policy=home needs --action_space=joints" in result.stderr
    assert "Traceback" not in result.stderr


def test_scripted_reference_writes_its_table_and_chart(tmp_path):
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "launch", "scripted_reference.py"),
         f"--out={tmp_path}", "--objects=apple", "--action_spaces=joints,pca", "--episodes=1"],
        capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    table = (tmp_path / "table.md").read_text()
    assert "| apple |" in table and "| object | joints | pca |" in table
    assert imageio.imread(tmp_path / "success.png").shape[2] in (3, 4)
    bad = subprocess.run(
        [sys.executable, os.path.join(ROOT, "launch", "scripted_reference.py"),
         f"--out={tmp_path}", "--objects=pear"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode != 0 and "unknown objects ['pear']" in bad.stderr


@pytest.mark.heavy
def test_eval_reports_a_runs_policy_and_its_teachers_plan(tmp_path):
    import dataclasses
    import json

    from synergy_suite.agents import executors
    from synergy_suite.agents.npg import builder, config as config_lib, training
    from synergy_suite.experts import search as teacher
    config = config_lib.TrainConfig(
        task="relocate_banana", action_space="synergy", seed=2, iterations=1,
        episodes_per_iteration=2, time_limit=30, executor="local", eval_every=1,
        eval_episodes=1, demo_episodes=2, teacher="search")
    factory = builder.make_env_factory(config)
    candidate = teacher.candidate_plans(factory())[-1]
    run = tmp_path / "run"
    run.mkdir()
    (run / teacher.FILE_NAME).write_text(json.dumps({"plan": candidate}))
    training.TrainingLoop(config, str(run), factory, executors.LocalExecutor(factory),
                          progress=False)  # demonstrations, the clone, its checkpoint
    report, plot = tmp_path / "outcomes.md", tmp_path / "poses.png"
    result = _run(f"--teacher_of={run}", f"--checkpoint={run}", "--episodes=2",
                  f"--report={report}", f"--pose_plot={plot}")
    assert result.returncode == 0, result.stderr
    lines = [l for l in result.stdout.splitlines() if "episodes 2" in l]
    assert len(lines) == 2 and f"policy={run}" in lines[0]
    assert f"teacher=search  run={run}" in lines[1]
    # The teacher line is the chosen plan's own score, on the run's environment.
    env = factory(seed=0)
    expected = evaluation.evaluate(env, plans.ScriptedRelocatePolicy(
        env, teacher.plan_from(candidate)), episodes=2, progress=False)
    assert lines[1].endswith(expected.summary())
    outcomes, heading, poses = report.read_text().strip().split("\n\n")
    rows = outcomes.splitlines()
    assert rows[0].startswith("| task | policy | episodes | success % | return | no_lift |")
    assert len(rows) == 4 and rows[3].startswith(f"| relocate_banana | teacher=search")
    counts = [int(c) for c in rows[3].strip("| ").split(" | ")[5:]]
    assert sum(counts) == 2 - expected.successes.sum()
    # By pose: both episodes in one forward bin and one turn bin, on each line.
    assert heading.startswith("Success % (episodes) by the object's initial pose")
    pose_rows = poses.splitlines()
    assert pose_rows[0].startswith("| task | policy | y -0.15..+0.00 m |") and len(pose_rows) == 4
    for row in pose_rows[2:]:
        cells = row.strip("| ").split(" | ")[2:]
        episodes = [int(c.split("(")[1].rstrip(")")) for c in cells]
        assert sum(episodes[:3]) == 2 and sum(episodes[3:]) == 2, row
    assert imageio.imread(str(plot)).shape[:2] == (490, 1200)  # 4.5 + 0.2 in per line

    # One change to the teacher's plan, on the same episodes: its own score, labelled.
    lower = _run(f"--teacher_of={run}", "--episodes=2", "--plan_override=hover=0.02")
    assert lower.returncode == 0, lower.stderr
    line = next(l for l in lower.stdout.splitlines() if "episodes 2" in l)
    assert f"teacher=search  run={run}  plan hover=0.02  episodes 2" in line
    env = factory(seed=0)
    changed = evaluation.evaluate(env, plans.ScriptedRelocatePolicy(
        env, dataclasses.replace(teacher.plan_from(candidate), hover=0.02)), episodes=2,
        progress=False)
    assert line.endswith(changed.summary()) and changed.summary() != expected.summary()
    broken = _run(f"--teacher_of={run}", "--episodes=1", "--plan_override=close_at=1")
    assert broken.returncode != 0 and "need 0 < descend_at < close_at" in broken.stderr
    assert "Traceback" not in broken.stderr
    # A cloned policy has no plan to change: alone, the override is refused.
    alone = _run(f"--checkpoint={run}", "--episodes=1", "--plan_override=hover=0.02")
    assert alone.returncode != 0 and "is not a residual run" in alone.stderr
    assert "Traceback" not in alone.stderr

    # Sampled: a vanishing log-std acts as the mean does, a wide one does not.
    mean_line = lines[0].split(f"policy={run}")[1]
    for log_std, same in ((-30.0, True), (1.0, False)):
        sampled = _run(f"--checkpoint={run}", "--episodes=2", f"--sample_log_std={log_std}")
        assert sampled.returncode == 0, sampled.stderr
        line = next(l for l in sampled.stdout.splitlines() if "episodes 2" in l)
        assert f"sampled at log-std {log_std:g}" in line
        assert (line.split(f"log-std {log_std:g}")[1] == mean_line) == same, (line, mean_line)
    no_checkpoint = _run("--task=relocate_apple", "--sample_log_std=-2", "--episodes=1")
    assert no_checkpoint.returncode != 0 and "give --checkpoint" in no_checkpoint.stderr

    # At another horizon: the run's teacher scores as on a 60-step environment, and the
    # policy keeps its 30-step clock.
    longer = _run(f"--teacher_of={run}", f"--checkpoint={run}", "--episodes=2",
                  "--run_time_limit=60")
    assert longer.returncode == 0, longer.stderr
    policy_line, teacher_line = [l for l in longer.stdout.splitlines() if "episodes 2" in l]
    assert "time_limit=60 (clock 30)  episodes 2" in policy_line
    assert policy_line.split("episodes 2")[1] != lines[0].split("episodes 2")[1]
    env = tasks.load("relocate_banana", seed=0, action_space="synergy", time_limit=60,
                     clock_steps=30)
    at_60 = evaluation.evaluate(env, plans.ScriptedRelocatePolicy(
        env, teacher.plan_from(candidate)), episodes=2, progress=False)
    assert teacher_line.endswith(at_60.summary()) and at_60.summary() != expected.summary()
    bad = _run(f"--checkpoint={run}", "--episodes=1", "--run_time_limit=0")
    assert bad.returncode == 2 and "flag --run_time_limit=0: 0 is not a positive" in bad.stderr
    assert "Traceback" not in bad.stderr

    # In another scene: the teacher scores as in an elliptic-cone environment.
    elliptic = _run(f"--teacher_of={run}", "--episodes=2", "--contact_cone=elliptic")
    assert elliptic.returncode == 0, elliptic.stderr
    line = next(l for l in elliptic.stdout.splitlines() if "episodes 2" in l)
    assert "contact_cone=elliptic  episodes 2" in line
    env = tasks.load("relocate_banana", seed=0, action_space="synergy", time_limit=30,
                     contact_cone="elliptic")
    in_elliptic = evaluation.evaluate(env, plans.ScriptedRelocatePolicy(
        env, teacher.plan_from(candidate)), episodes=2, progress=False)
    assert line.endswith(in_elliptic.summary())
    same = _run(f"--teacher_of={run}", "--episodes=2", "--contact_cone=pyramidal")
    assert same.returncode == 0 and "contact_cone" not in same.stdout  # the run's own
    assert lines[1].split("episodes 2")[1] in same.stdout

    (run / teacher.FILE_NAME).unlink()
    missing = _run(f"--teacher_of={run}", "--episodes=1")
    assert missing.returncode != 0 and "holds no teacher.json" in missing.stderr
    assert "Traceback" not in missing.stderr


def test_outcome_counts_cover_every_episode():
    env = tasks.load("relocate_apple", seed=1, time_limit=10)
    result = evaluation.evaluate(env, evaluation.random_policy(env.action_spec(), seed=1),
                                 episodes=3, progress=False)
    counts = result.outcome_counts()
    assert list(counts) == ["success", "no_lift", "dropped", "missed_target",
                            "brief_at_target"]
    assert sum(counts.values()) == 3 and counts["no_lift"] == 3  # 10 random steps lift nothing
    assert "outcomes success 0 no_lift 3" in result.summary()
