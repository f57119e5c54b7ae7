"""The selected teacher: candidates, a deterministic choice by trial, teacher.json."""

import dataclasses
import itertools
import json

import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.agents.npg import builder, demonstrations, teacher
from synergy_suite.agents.npg.config import TrainConfig
from synergy_suite.tasks import scripted_policy

_TINY = teacher.GraspSelection(levels=(0.0, 1.0), screen_episodes=1, finalists=2,
                               final_episodes=1)


def _env(space, name="relocate_banana", time_limit=30):
    return tasks.load(name, time_limit=time_limit, action_space=space)


@pytest.mark.parametrize("space,geometries,grid", [
    ("joints", 2, 1), ("synergy", 4, 2 ** 4), ("synergy_closure", 2, 2 ** 4),
    ("pca", 4, 2 ** 4)])
def test_candidates_cover_the_geometries_and_the_synergy_grid(space, geometries, grid):
    candidates = teacher.candidate_plans(_env(space), _TINY)
    assert len(candidates) == geometries * grid
    names = [c["geometry"] for c in candidates]
    assert all(names.count(g) == grid for g in set(names)) and len(set(names)) == geometries
    plans = {c["geometry"]: teacher.plan_from(c) for c in candidates}
    aligned = plans["grasp_aligned"]
    assert aligned.align_yaw and aligned.set_back == pytest.approx(0.08)  # the banana's band
    assert not plans["default"].align_yaw
    assert aligned.approach_wrist is None and plans["default"].approach_wrist is None
    if geometries == 4:  # no open hand in this space: the wrist comes up instead
        assert plans["grasp_aligned_wrist_up"].approach_wrist == _TINY.approach_wrist
        assert plans["grasp_aligned_wrist_up"].align_yaw
    if space != "joints":
        assert {c["grasp_synergy"] for c in candidates} == set(
            itertools.product((0.0, 1.0), repeat=4))


def test_selection_is_deterministic_and_counts_its_steps():
    env = _env("synergy_closure")
    first = teacher.select_plan(env, seed=3, selection=_TINY, progress=False)
    again = teacher.select_plan(env, seed=3, selection=_TINY, progress=False)
    assert first == again
    candidates = teacher.candidate_plans(env, _TINY)
    assert first["plan"] in candidates
    assert first["episodes"] == len(candidates) * 1 + 2 * 1
    assert first["env_steps"] == first["episodes"] * 30
    best = max(first["finalists"], key=lambda f: (f["final_successes"], f["final_return"]))
    assert best["plan"] == first["plan"]


def test_make_plan_keeps_its_choice_and_refuses_a_broken_file(tmp_path, monkeypatch):
    env = _env("synergy")
    plan = teacher.make_plan(str(tmp_path), env, "selected", seed=0, progress=False,
                             selection=_TINY)
    path = tmp_path / teacher.FILE_NAME
    chosen = json.loads(path.read_text())
    assert teacher.plan_from(chosen["plan"]) == plan and len(plan.grasp_synergy) == 4
    assert chosen["episodes"] == 4 * 2 ** 4 + 2

    def never(*args, **kwargs):
        raise AssertionError("a kept choice is not made again")
    monkeypatch.setattr(teacher, "select_plan", never)
    assert teacher.make_plan(str(tmp_path), env, "selected", seed=0) == plan
    assert teacher.make_plan(str(tmp_path), env, "default", seed=0) == (
        scripted_policy.RelocatePlan())
    path.write_text("{broken")
    with pytest.raises(teacher.TeacherError, match="not a readable teacher file"):
        teacher.make_plan(str(tmp_path), env, "selected", seed=0)
    assert path.read_text() == "{broken"  # left as is
    with pytest.raises(ValueError, match="unknown teacher 'best'"):
        teacher.make_plan(str(tmp_path), env, "best", seed=0)
    with pytest.raises(ValueError, match="unknown teacher"):
        TrainConfig(teacher="best")


def test_a_run_with_the_selected_teacher_labels_with_its_plan(tmp_path):
    from synergy_suite.agents import executors
    from synergy_suite.agents.npg import training
    config = TrainConfig(task="relocate_banana", action_space="synergy_closure", seed=2,
                         iterations=1, episodes_per_iteration=2, time_limit=30,
                         executor="local", eval_every=1, eval_episodes=1, demo_episodes=2,
                         teacher="selected")
    factory = builder.make_env_factory(config)
    candidate = teacher.candidate_plans(factory(), _TINY)[-1]  # aligned, z = (1, 1, 1, 1)
    assert candidate["geometry"] == "grasp_aligned"
    (tmp_path / teacher.FILE_NAME).write_text(json.dumps({"plan": candidate}))
    training.TrainingLoop(config, str(tmp_path), factory, executors.LocalExecutor(factory),
                          progress=False)
    obs_dim, action_dim = builder.environment_shapes(factory())
    demos = demonstrations.load(str(tmp_path / demonstrations.FILE_NAME), obs_dim,
                                action_dim)
    expected = demonstrations.collect(factory(), 2, seed=2, progress=False,
                                      plan=teacher.plan_from(candidate))
    default = demonstrations.collect(factory(), 2, seed=2, progress=False)
    np.testing.assert_array_equal(demos.actions, expected.actions)
    assert not np.allclose(demos.actions, default.actions)
    np.testing.assert_array_equal(demos.actions[:, :4], 1.0)  # closes towards z = 1


@pytest.mark.parametrize("yaw,expected", [(0.3, 0.3), (np.pi - 0.2, -0.2),
                                          (np.pi / 2 + 0.1, -np.pi / 2 + 0.1),
                                          (-2.0, np.pi - 2.0)])
def test_grasp_yaw_lays_the_object_across_the_fingers(yaw, expected):
    quaternion = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    assert scripted_policy.grasp_yaw(quaternion) == pytest.approx(expected)


def test_the_aligned_plan_turns_the_hand_to_the_object():
    env = _env("joints", time_limit=60)
    plan = scripted_policy.RelocatePlan.grasp_aligned("banana")
    policy = scripted_policy.ScriptedRelocatePolicy(env, plan)
    arry = list(env.task.hand.arm_joints).index(
        next(j for j in env.task.hand.arm_joints if j.name == "ARRy"))
    turned = 0
    for episode in range(4):
        timestep = env.reset()
        wanted = scripted_policy.grasp_yaw(env.task.prop.get_pose(env.physics)[1])
        while not timestep.last():
            timestep = env.step(policy(timestep))
        yaw = env.physics.bind(env.task.hand.arm_joints).qpos[arry]
        # The hand turns the object's way, at most as far as it must.
        assert np.sign(yaw) == np.sign(wanted) or abs(yaw) < 0.02
        assert abs(yaw) <= abs(wanted) + 0.05
        turned += abs(yaw) > 0.1
    assert turned >= 1


def test_the_wrist_is_raised_while_approaching_and_home_once_closed():
    env = _env("synergy", time_limit=100)
    plan = scripted_policy.RelocatePlan(approach_wrist=-0.5)
    policy, home = scripted_policy.ScriptedRelocatePolicy(env, plan), None
    timestep, commands = env.reset(), []
    home = env.task.hand.home_control(env.physics)[7]
    while not timestep.last():
        action = policy(timestep)
        commands.append(env.task.action_space.to_control(action)[7])  # WRJ0
        timestep = env.step(action)
    assert commands[0] == pytest.approx(-0.5) and commands[plan.close_at - 1] == (
        pytest.approx(-0.5))
    assert commands[plan.carry_at] == pytest.approx(home)
    assert np.all(np.diff(commands[plan.close_at - 1:plan.carry_at]) > 0)


def test_a_grasp_synergy_of_the_wrong_size_is_refused():
    env = _env("synergy_closure")
    env.reset()
    with pytest.raises(ValueError, match="closes to 4 synergy coordinates; the plan gives 2"):
        scripted_policy.ScriptedRelocatePolicy(
            env, scripted_policy.RelocatePlan(grasp_synergy=(0.0, 0.0)))


def test_the_compensated_teacher_tries_compensated_arms_at_every_depth(monkeypatch):
    selection = teacher.SELECTIONS["compensated"]
    assert selection.gravity_compensation and selection.grasp_depths == (0.0, 0.02)
    assert selection.semifinalists > selection.finalists
    tiny = teacher.GraspSelection(levels=(0.0,), gravity_compensation=True,
                                  grasp_depths=(0.0, 0.02))
    candidates = teacher.candidate_plans(_env("synergy"), tiny)
    plans = {c["geometry"]: teacher.plan_from(c) for c in candidates}
    assert sorted(plans) == sorted(f"{g}{d}" for g in (
        "default", "grasp_aligned", "default_wrist_up", "grasp_aligned_wrist_up")
        for d in ("", "_depth2cm"))
    assert all(p.gravity_compensation for p in plans.values())
    assert plans["grasp_aligned_wrist_up_depth2cm"].grasp_depth == 0.02
    assert plans["grasp_aligned_wrist_up_depth2cm"].align_yaw
    assert plans["default"].grasp_depth == 0.0
    # The plain selection keeps its candidates: no compensation, no depth.
    assert not any(teacher.plan_from(c).gravity_compensation or teacher.plan_from(
        c).grasp_depth for c in teacher.candidate_plans(_env("synergy"), _TINY))
    with pytest.raises(ValueError, match="grasp_depths"):
        teacher.GraspSelection(grasp_depths=(-0.01,))
    # make_plan runs the named teacher's own trials.
    seen = []
    monkeypatch.setattr(teacher, "select_plan", lambda env, seed, selection, progress: (
        seen.append(selection) or dict(plan=candidates[0])))
    assert teacher.make_plan(None, _env("synergy"), "compensated", seed=0) == (
        teacher.plan_from(candidates[0]))
    assert seen == [selection]


def test_the_turned_teacher_also_tries_the_aligned_geometry_turned_level(tmp_path):
    selection = teacher.SELECTIONS["turned"]
    assert selection == dataclasses.replace(teacher.SELECTIONS["compensated"],
                                            level_turns=True)
    assert teacher.BINNINGS["turned"] == teacher.BINNINGS["reranked"]
    tiny = dataclasses.replace(_TINY, level_turns=True, gravity_compensation=True)
    candidates = teacher.candidate_plans(_env("synergy", "relocate_hammer"), tiny)
    plans = {c["geometry"]: teacher.plan_from(c) for c in candidates}
    assert sorted(plans) == sorted(f"{g}{w}" for g in (
        "default", "grasp_aligned", "grasp_aligned_level", "grasp_aligned_level_near")
        for w in ("", "_wrist_up"))
    aligned = plans["grasp_aligned"]
    for name, set_back in (("grasp_aligned_level", aligned.set_back),
                           ("grasp_aligned_level_near", aligned.set_back - 0.02)):
        plan = plans[name]
        assert plan.level_turn and plan.wrist_turn and plan.world_set_back
        assert plan == dataclasses.replace(aligned, level_turn=True, wrist_turn=True,
                                           world_set_back=True, set_back=set_back)
    assert not any(teacher.plan_from(c).level_turn for c in teacher.candidate_plans(
        _env("synergy", "relocate_hammer"), _TINY))
    with pytest.raises(ValueError, match="level_near"):
        teacher.GraspSelection(level_near=0.0)
    # It teaches like the reranked teacher: the best finalist of its one-bin round.
    env = _env("joints", "relocate_apple", time_limit=200)
    no_grasp = scripted_policy.RelocatePlan(gravity_compensation=True, closure=0.0)
    good = scripted_policy.RelocatePlan(gravity_compensation=True)
    (tmp_path / teacher.FILE_NAME).write_text(json.dumps(_finalists(env, no_grasp, good)))
    assert teacher.make_plan(str(tmp_path), env, "turned", seed=0, progress=False,
                             binning=teacher.YawBinning(episodes=3, bins=1)) == good


def test_a_chosen_plan_is_rebuilt_from_its_geometry_and_grasp_synergy():
    tiny = dataclasses.replace(_TINY, level_turns=True, gravity_compensation=True)
    env = _env("synergy", "relocate_hammer")
    candidates = teacher.candidate_plans(env, tiny)
    for candidate in (candidates[0], candidates[-1], candidates[len(candidates) // 2]):
        rebuilt = teacher.find_candidate(env, tiny, candidate["geometry"],
                                         [int(v) for v in candidate["grasp_synergy"]])
        assert rebuilt == candidate
    near = teacher.plan_from(teacher.find_candidate(env, tiny, "grasp_aligned_level_near",
                                                    (0, 0, 0, 1)))
    assert near.level_turn and near.gravity_compensation
    assert near.set_back == pytest.approx(0.06) and near.grasp_synergy == (0.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="no candidate 'grasp_aligned_level_far'.*"
                                         "grasp_aligned_level_near"):
        teacher.find_candidate(env, tiny, "grasp_aligned_level_far", (0, 0, 0, 1))
    with pytest.raises(ValueError, match=r"grasp synergy \(0.5, 0.0, 0.0, 1.0\)"):
        teacher.find_candidate(env, tiny, "grasp_aligned", (0.5, 0, 0, 1))  # off the grid


def test_a_semifinal_ranks_the_finalists_on_all_their_episodes():
    env = _env("synergy_closure")
    selection = teacher.GraspSelection(levels=(0.0, 1.0), screen_episodes=1, finalists=2,
                                       final_episodes=1, semifinalists=3,
                                       semifinal_episodes=2)
    first = teacher.select_plan(env, seed=3, selection=selection, progress=False)
    assert first == teacher.select_plan(env, seed=3, selection=selection, progress=False)
    candidates = teacher.candidate_plans(env, selection)
    assert first["episodes"] == len(candidates) * 1 + 3 * 2 + 2 * 1
    assert first["env_steps"] == first["episodes"] * 30
    # The finalists' counts pool the screen and semifinal episodes (up to 1 + 2).
    assert len(first["finalists"]) == 2
    assert all(0 <= f["screen_successes"] <= 3 for f in first["finalists"])
    with pytest.raises(ValueError, match="semifinalists must be >= 0"):
        teacher.GraspSelection(semifinalists=-1)
    with pytest.raises(ValueError, match="a semifinal needs episodes"):
        teacher.GraspSelection(semifinalists=4, semifinal_episodes=0)


def test_the_lookahead_teacher_ranks_the_finalists_and_its_run_counts_simulations(tmp_path):
    from synergy_suite.agents import executors
    from synergy_suite.agents.npg import training
    from synergy_suite.tasks import scripted_lookahead
    assert teacher.SELECTIONS["lookahead"] == teacher.SELECTIONS["compensated"]
    config = TrainConfig(task="relocate_banana", action_space="joints", seed=2,
                         iterations=1, episodes_per_iteration=2, time_limit=30,
                         executor="local", eval_every=1, eval_episodes=1, demo_episodes=2,
                         dagger_rounds=1, dagger_episodes=2, teacher="lookahead")
    factory = builder.make_env_factory(config)
    default, aligned = teacher.candidate_plans(factory(), _TINY)
    finalists = [dict(plan=default, final_successes=1, final_return=5.0),
                 dict(plan=aligned, final_successes=2, final_return=1.0)]
    (tmp_path / teacher.FILE_NAME).write_text(json.dumps(
        {"plan": aligned, "finalists": finalists}))
    sequence = teacher.make_plan(str(tmp_path), factory(), "lookahead", seed=2)
    assert sequence == scripted_lookahead.PlanSequence(
        (teacher.plan_from(aligned), teacher.plan_from(default)))  # best first
    loop = training.TrainingLoop(config, str(tmp_path), factory,
                                 executors.LocalExecutor(factory), progress=False)
    loop.close()
    obs_dim, action_dim = builder.environment_shapes(factory())
    demos = demonstrations.load(str(tmp_path / demonstrations.FILE_NAME), obs_dim,
                                action_dim)
    # 30 steps cannot relocate anything: every episode simulates both plans.
    np.testing.assert_array_equal(demos.simulated_steps, [2 * 30, 2 * 30])
    expected = demonstrations.collect(factory(), 2, seed=2, progress=False, plan=sequence,
                                      simulator=factory())
    np.testing.assert_array_equal(demos.actions, expected.actions)
    summary = json.loads((tmp_path / "demonstrations.json").read_text())
    assert summary["teacher_simulated_steps"] == (2 + 2) * 2 * 30  # demos + one round


def test_demonstrations_saved_before_the_lookahead_load_with_no_simulations(tmp_path):
    env = _env("joints")
    demos = demonstrations.collect(env, 1, seed=0, progress=False)
    path = str(tmp_path / "old.npz")
    np.savez(path, **{k: v for k, v in dataclasses.asdict(demos).items()
                      if k != "simulated_steps"})
    obs_dim, action_dim = demos.observations.shape[1], demos.actions.shape[1]
    loaded = demonstrations.load(path, obs_dim, action_dim)
    np.testing.assert_array_equal(loaded.simulated_steps, [0])
    np.testing.assert_array_equal(loaded.actions, demos.actions)
    np.savez(path, observations=demos.observations, actions=demos.actions)
    with pytest.raises(demonstrations.DemonstrationError, match="not a readable"):
        demonstrations.load(path, obs_dim, action_dim)


def _finalists(env, *plans):
    """A teacher.json-like choice whose finalists are `plans`, ranked as given."""
    candidate = teacher.candidate_plans(env, _TINY)[0]
    finalists = [dict(plan=dict(candidate, **dataclasses.asdict(p)), final_successes=0,
                      final_return=-float(rank)) for rank, p in enumerate(plans)]
    return {"plan": finalists[0]["plan"], "finalists": finalists, "episodes": 10,
            "env_steps": 300}


def test_the_bin_round_gives_each_yaw_bin_the_plan_that_wins_there():
    env = _env("joints", "relocate_apple", time_limit=200)
    no_grasp = scripted_policy.RelocatePlan(gravity_compensation=True, closure=0.0)
    good = scripted_policy.RelocatePlan(gravity_compensation=True)
    chosen = _finalists(env, no_grasp, good)  # the worse plan ranked first
    binning = teacher.YawBinning(episodes=6, bins=16)
    bins = teacher.bin_finalists(env, 1, chosen, binning, progress=False)
    assert bins == teacher.bin_finalists(env, 1, chosen, binning, progress=False)
    counts = np.array(bins["episodes_per_bin"])
    assert counts.sum() == 6 and (counts == 0).any()  # 6 episodes cannot fill 16 bins
    successes = np.array(bins["successes"])
    assert successes[0].sum() == 0 and successes[1].sum() >= 3  # closure 0 lifts nothing
    assert bins["overall"] == 1
    # Bins with episodes go to the plan that did better there (the good one wins on
    # return where neither succeeded); empty bins to the best overall.
    assert bins["choice"] == [1] * 16
    assert bins["episodes"] == 12 and bins["env_steps"] == 12 * 200
    with pytest.raises(ValueError, match="needs episodes and bins"):
        teacher.YawBinning(episodes=0)


def test_the_binned_teacher_adds_its_round_to_kept_trials_once(tmp_path, monkeypatch):
    from synergy_suite.tasks import scripted_binned
    env = _env("joints", "relocate_camera", time_limit=20)
    plans = (scripted_policy.RelocatePlan(), scripted_policy.RelocatePlan(hover=0.12))
    path = tmp_path / teacher.FILE_NAME
    path.write_text(json.dumps(_finalists(env, *plans)))  # trials kept, no bin round yet

    def never(*args, **kwargs):
        raise AssertionError("kept work is not done again")
    monkeypatch.setattr(teacher, "select_plan", never)
    binning = teacher.YawBinning(episodes=4, bins=2)
    binned = teacher.make_plan(str(tmp_path), env, "binned", seed=0, progress=False,
                               binning=binning)
    chosen = json.loads(path.read_text())
    assert binned == scripted_binned.YawBinnedPlan(plans, tuple(chosen["yaw_bins"]["choice"]))
    assert chosen["episodes"] == 10 + 2 * 4 and chosen["env_steps"] == 300 + 2 * 4 * 20
    monkeypatch.setattr(teacher, "bin_finalists", never)
    assert teacher.make_plan(str(tmp_path), env, "binned", seed=0, binning=binning) == binned
    # The same trials also serve the single-plan teacher: its best plan.
    assert teacher.make_plan(str(tmp_path), env, "compensated", seed=0) == plans[0]
    assert teacher.SELECTIONS["binned"] == teacher.SELECTIONS["compensated"]


@pytest.mark.parametrize("content", ['{"plan": {}}', '[]', '{"yaw_bins": {"choice": [0]}}'])
def test_the_binned_teacher_refuses_a_file_it_cannot_use(tmp_path, content):
    path = tmp_path / teacher.FILE_NAME
    path.write_text(content)
    with pytest.raises(teacher.TeacherError, match="not a readable teacher file"):
        teacher.make_plan(str(tmp_path), _env("joints"), "binned", seed=0)
    assert path.read_text() == content  # left as is


def test_the_reranked_teacher_follows_the_best_finalist_of_a_one_bin_round(tmp_path):
    env = _env("joints", "relocate_apple", time_limit=200)
    no_grasp = scripted_policy.RelocatePlan(gravity_compensation=True, closure=0.0)
    good = scripted_policy.RelocatePlan(gravity_compensation=True)
    path = tmp_path / teacher.FILE_NAME
    path.write_text(json.dumps(_finalists(env, no_grasp, good)))  # the worse ranked first
    binning = teacher.YawBinning(episodes=3, bins=1)
    assert teacher.make_plan(str(tmp_path), env, "reranked", seed=0, progress=False,
                             binning=binning) == good
    bins = json.loads(path.read_text())["yaw_bins"]
    assert bins["choice"] == [1] and bins["overall"] == 1 and bins["episodes_per_bin"] == [3]
    assert teacher.BINNINGS["reranked"].bins == 1
