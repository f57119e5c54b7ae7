"""The teacher search: candidates, a deterministic choice by trial, the horizon round,
teacher.json kept and refused when broken."""

import dataclasses
import itertools
import json

import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.agents.npg import builder, demonstrations
from synergy_suite.agents.npg.config import TrainConfig
from synergy_suite.experts import plans, search
from synergy_suite.tasks import kinematics

_TINY = search.Search(levels=(0.0, 1.0), grasp_depths=(0.0,), screen_episodes=1,
                      semifinalists=0, finalists=2, final_episodes=1, confirmed=2,
                      confirm_episodes=1)


def _env(space, name="relocate_banana", time_limit=30):
    return tasks.load(name, time_limit=time_limit, action_space=space)


@pytest.mark.parametrize("space,geometries,grid", [
    ("joints", 8, 1), ("synergy", 8, 2 ** 4), ("synergy_grip", 8, 2 ** 4 * 2),
    ("pca", 8, 2 ** 4)])
def test_candidates_cover_the_geometries_and_the_synergy_grid(space, geometries, grid):
    candidates = search.candidate_plans(_env(space), _TINY)
    assert len(candidates) == geometries * grid
    names = [c["geometry"] for c in candidates]
    assert all(names.count(g) == grid for g in set(names)) and len(set(names)) == geometries
    by_name = {c["geometry"]: search.plan_from(c) for c in candidates}
    aligned = by_name["grasp_aligned"]
    assert aligned.align_yaw and aligned.set_back == pytest.approx(0.08)  # the banana's band
    assert not by_name["default"].align_yaw
    assert all(p.gravity_compensation and p.clear_placement for p in by_name.values())
    assert {c["grip"] for c in candidates} == ({0.0, 1.0} if space == "synergy_grip"
                                               else {0.0})  # R(z) and the full squeeze
    assert aligned.approach_wrist is None and by_name["default"].approach_wrist is None
    for name, set_back in (("grasp_aligned_level", aligned.set_back),
                           ("grasp_aligned_level_near", aligned.set_back - 0.02)):
        assert by_name[name] == dataclasses.replace(
            aligned, level_turn=True, wrist_turn=True, world_set_back=True,
            set_back=pytest.approx(set_back))
    for name, plan in by_name.items():  # every geometry also with the wrist raised
        if not name.endswith("_wrist_up"):
            assert by_name[f"{name}_wrist_up"] == dataclasses.replace(
                plan, approach_wrist=_TINY.approach_wrist)
    if space != "joints":
        assert {c["grasp_synergy"] for c in candidates} == set(
            itertools.product((0.0, 1.0), repeat=4))


def test_the_semifinal_spreads_over_geometries_in_rank_order():
    candidates = [dict(geometry=g) for g in "aaaabbbc"]  # a leads the screen
    ranked = [(2, 9.0 - i, i) for i in range(8)]
    # 4 semifinalists over 3 geometries: at most 2 of any one, taken best first.
    assert search._spread(ranked, candidates, 4) == [ranked[i] for i in (0, 1, 4, 5)]
    # Fewer candidates than the quota allows: all of them, as a plain cut would take.
    assert search._spread(ranked, candidates, 32) == ranked
    # One candidate per geometry (joints): the plain cut.
    singles = [dict(geometry=str(i)) for i in range(8)]
    assert search._spread(ranked, singles, 3) == ranked[:3]


def test_the_search_takes_its_semifinalists_from_distinct_geometries():
    env = _env("synergy_grip")
    spread = dataclasses.replace(_TINY, semifinalists=3, semifinal_episodes=1, finalists=3)
    chosen = search.search_plan(env, seed=3, search=spread, progress=False)
    # 3 semifinalists over 8 geometries: one each, so all finalists differ in geometry.
    assert len({f["plan"]["geometry"] for f in chosen["finalists"]}) == 3
    assert chosen["episodes"] == len(search.candidate_plans(env, spread)) + 3 + 3


def test_every_depth_is_a_geometry_of_its_own():
    deep = dataclasses.replace(_TINY, levels=(0.0,), grasp_depths=(0.0, 0.02))
    by_name = {c["geometry"]: search.plan_from(c)
               for c in search.candidate_plans(_env("joints"), deep)}
    assert sorted(by_name) == sorted(f"{g}{w}{d}" for g in (
        "default", "grasp_aligned", "grasp_aligned_level", "grasp_aligned_level_near")
        for w in ("", "_wrist_up") for d in ("", "_depth2cm"))
    assert by_name["grasp_aligned_depth2cm"].grasp_depth == 0.02
    assert by_name["default"].grasp_depth == 0.0


@pytest.mark.parametrize("field,value,message", [
    ("grasp_depths", (-0.01,), "grasp_depths"), ("level_near", 0.0, "level_near"),
    ("semifinalists", -1, "semifinalists must be >= 0"),
    ("confirmed", -1, "confirmed must be >= 0"), ("confirm_episodes", 0, "confirmation"),
    ("close_durations", (), "close_durations"), ("close_durations", (0,), "positive"),
    ("finalists", 0, "at least one")])
def test_a_bad_search_is_refused(field, value, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(search.SEARCH, **{field: value})


def test_a_scaled_search_keeps_at_least_one_of_each_and_refuses_no_budget():
    quarter = search.SEARCH.scaled(0.25)
    assert (quarter.screen_episodes, quarter.semifinalists, quarter.semifinal_episodes,
            quarter.finalists, quarter.final_episodes, quarter.horizon_episodes,
            quarter.confirmed, quarter.confirm_episodes) == (1, 8, 2, 2, 6, 6, 1, 12)
    assert quarter.levels == search.SEARCH.levels  # the same candidates
    assert search.SEARCH.scaled(1.0) == search.SEARCH
    assert search.SEARCH.scaled(0.001).finalists == 1
    with pytest.raises(ValueError, match="search budget must be positive"):
        search.SEARCH.scaled(0.0)
    with pytest.raises(ValueError, match="search budget must be positive"):
        TrainConfig(search_budget=-1.0)


def test_the_search_is_deterministic_and_counts_its_steps():
    env = _env("synergy_grip")
    semifinal = dataclasses.replace(_TINY, semifinalists=3, semifinal_episodes=2)
    first = search.search_plan(env, seed=3, search=semifinal, progress=False)
    assert first == search.search_plan(env, seed=3, search=semifinal, progress=False)
    candidates = search.candidate_plans(env, semifinal)
    assert first["plan"] in candidates
    assert first["episodes"] == len(candidates) * 1 + 3 * 2 + 2 * 1
    assert first["env_steps"] == first["episodes"] * 30
    # The finalists' counts pool the screen and semifinal episodes (up to 1 + 2).
    assert len(first["finalists"]) == 2
    assert all(0 <= f["screen_successes"] <= 3 for f in first["finalists"])
    best = max(first["finalists"], key=lambda f: (f["final_successes"], f["final_return"]))
    assert best["plan"] == first["plan"] and "horizon_trials" not in first


def test_the_horizon_round_scores_every_finalist_and_closing_at_its_horizon():
    env, long_env = _env("joints", "relocate_apple", 40), _env("joints", "relocate_apple", 60)
    horizon = dataclasses.replace(_TINY, close_durations=(20, 30), horizon_episodes=2)
    chosen = search.search_plan(env, seed=1, search=horizon, horizon_env=long_env,
                                retries=2, progress=False)
    assert (chosen["horizon"], chosen["horizon_retries"]) == (60, 2)
    trials = chosen["horizon_trials"]
    assert [t["close_duration"] for t in trials] == [20, 30, 20, 30]
    finalists = [f["plan"] for f in chosen["finalists"]]
    for trial in trials:
        plan = trial["plan"]
        assert plan["carry_at"] - plan["close_at"] == trial["close_duration"]
        assert dict(plan, carry_at=None) in [dict(f, carry_at=None) for f in finalists]
        assert plan["retries"] == 0  # the re-grasps belong to the scoring, not the plan
    # The two best at the horizon run one more episode each there, and the choice is
    # theirs, on all three.
    ranked = sorted(range(4), key=lambda i: (-trials[i]["successes"],
                                             -trials[i]["mean_return"], i))
    confirmed = chosen["confirm_trials"]
    assert [t["plan"] for t in confirmed] == [trials[i]["plan"] for i in ranked[:2]]
    confirm_seeds = search.seeding.episode_seeds(1 + search._SELECTION_SALT, 4, 1)
    for trial, i in zip(confirmed, ranked):
        extra = search._score(long_env, dataclasses.replace(
            search.plan_from(trial["plan"]), retries=2), confirm_seeds)
        assert trial["episodes"] == 3 and trial["successes"] == trials[i]["successes"] + extra[0]
        assert trial["mean_return"] == pytest.approx(
            (2 * trials[i]["mean_return"] + extra[1]) / 3)
    best = max(confirmed, key=lambda t: (t["successes"], t["mean_return"]))
    assert chosen["plan"] == best["plan"]
    rest = len(search.candidate_plans(env, horizon)) + 2
    assert chosen["episodes"] == rest + 4 * 2 + 2 * 1
    assert chosen["env_steps"] == rest * 40 + (4 * 2 + 2 * 1) * 60
    unconfirmed = search.search_plan(env, seed=1, search=dataclasses.replace(
        horizon, confirmed=0), horizon_env=long_env, retries=2, progress=False)
    assert unconfirmed["confirm_trials"] == [] and unconfirmed["plan"] == max(
        trials, key=lambda t: (t["successes"], t["mean_return"]))["plan"]
    # Each trial is the plan with the round's re-grasps, on the round's own episodes.
    plan = dataclasses.replace(search.plan_from(trials[1]["plan"]), retries=2)
    seeds = search.seeding.episode_seeds(1 + search._SELECTION_SALT, 3, 2)
    assert search._score(long_env, plan, seeds) == (trials[1]["successes"],
                                                     pytest.approx(trials[1]["mean_return"]))


def test_a_stopped_search_resumes_at_its_next_trial_and_chooses_the_same(tmp_path,
                                                                          monkeypatch):
    env = _env("joints", "relocate_apple", 30)
    tiny = dataclasses.replace(_TINY, semifinalists=3, semifinal_episodes=1)
    unbroken = search.search_plan(env, 5, tiny, progress=False)
    jobs = 8 + 3 + 2  # screen, semifinal, final
    score, calls = search._score, []

    def stopped_at_the_sixth(*args):
        calls.append(args)
        if len(calls) == 6:
            raise KeyboardInterrupt
        return score(*args)
    monkeypatch.setattr(search, "_score", stopped_at_the_sixth)
    with pytest.raises(KeyboardInterrupt):
        search.make_plan(str(tmp_path), env, "search", 5, progress=False, search=tiny)
    journal = tmp_path / search.TRIALS_NAME
    assert len(journal.read_text().splitlines()) == 5
    assert len(search.TrialJournal(str(journal))) == 5
    assert not (tmp_path / search.FILE_NAME).exists()
    with open(journal, "a") as f:
        f.write('{"key": "cut short by a cra')  # a crash mid-line: ignored, not fatal
    calls.clear()
    monkeypatch.setattr(search, "_score", lambda *args: calls.append(args) or score(*args))
    plan = search.make_plan(str(tmp_path), env, "search", 5, progress=False, search=tiny)
    assert len(calls) == jobs - 5  # only the trials not yet run
    assert plan == search.plan_from(unbroken["plan"])
    assert json.loads((tmp_path / search.FILE_NAME).read_text()) == json.loads(
        json.dumps(unbroken))
    assert not journal.exists()  # chosen: the trials are in teacher.json's counts


def test_trials_through_another_bundle_are_not_reused(tmp_path):
    path = str(tmp_path / search.TRIALS_NAME)
    candidate, seeds = {"geometry": "default"}, [1, 2]
    mine = search.TrialJournal(path, bundle="aaaa")
    mine.put(mine.key(candidate, seeds, 0, 200), (1, 2.0))
    assert search.TrialJournal(path, "aaaa").get(mine.key(candidate, seeds, 0, 200)) == (1, 2.0)
    other = search.TrialJournal(path, bundle="bbbb")
    assert other.get(other.key(candidate, seeds, 0, 200)) is None
    joints = search.TrialJournal(path)  # no bundle: the key of a joint-space search
    assert joints.key(candidate, seeds, 0, 200) not in (mine.key(candidate, seeds, 0, 200),
                                                         other.key(candidate, seeds, 0, 200))


@pytest.mark.heavy
def test_make_plan_keeps_its_choice_and_refuses_a_broken_file(tmp_path, monkeypatch):
    env = _env("synergy")
    plan = search.make_plan(str(tmp_path), env, "search", seed=0, progress=False,
                            search=_TINY)
    path = tmp_path / search.FILE_NAME
    chosen = json.loads(path.read_text())
    assert search.plan_from(chosen["plan"]) == plan and len(plan.grasp_synergy) == 4
    assert chosen["episodes"] == 8 * 2 ** 4 + 2
    assert chosen[search.BUNDLE_KEY] == env.task.action_space.bundle_fingerprint

    def never(*args, **kwargs):
        raise AssertionError("a kept choice is not made again")
    monkeypatch.setattr(search, "search_plan", never)
    assert search.make_plan(str(tmp_path), env, "search", seed=0) == plan
    assert search.make_plan(str(tmp_path), env, "default", seed=0) == plans.RelocatePlan()
    # Chosen through another bundle: its grasp synergy means another pose here.
    path.write_text(json.dumps(dict(chosen, **{search.BUNDLE_KEY: "0123456789abcdef"})))
    with pytest.raises(search.TeacherError, match="chosen through the synergy bundle "
                                                  "0123456789abcdef"):
        search.make_plan(str(tmp_path), env, "search", seed=0)
    path.write_text("{broken")
    with pytest.raises(search.TeacherError, match="not a readable teacher file"):
        search.make_plan(str(tmp_path), env, "search", seed=0)
    assert path.read_text() == "{broken"  # left as is
    with pytest.raises(ValueError, match="unknown teacher 'best'"):
        search.make_plan(str(tmp_path), env, "best", seed=0)
    with pytest.raises(ValueError, match="unknown teacher"):
        TrainConfig(teacher="best")


def test_a_run_with_the_searched_teacher_demonstrates_its_plan(tmp_path):
    from synergy_suite.agents import executors
    from synergy_suite.agents.npg import training
    config = TrainConfig(task="relocate_banana", action_space="synergy_grip", seed=2,
                         iterations=1, episodes_per_iteration=2, time_limit=30,
                         executor="local", eval_every=1, eval_episodes=1, demo_episodes=2,
                         teacher="search")
    factory = builder.make_env_factory(config)
    candidate = [c for c in search.candidate_plans(factory(), _TINY)
                 if c["geometry"] == "grasp_aligned"][-1]  # z = (1, 1, 1, 1)
    (tmp_path / search.FILE_NAME).write_text(json.dumps({"plan": candidate}))
    training.TrainingLoop(config, str(tmp_path), factory, executors.LocalExecutor(factory),
                          progress=False)
    obs_dim, action_dim = builder.environment_shapes(factory())
    demos = demonstrations.load(str(tmp_path / demonstrations.FILE_NAME), obs_dim,
                                action_dim)
    expected = demonstrations.collect(factory(), 2, seed=2, progress=False,
                                      plan=search.plan_from(candidate))
    default = demonstrations.collect(factory(), 2, seed=2, progress=False)
    np.testing.assert_array_equal(demos.actions, expected.actions)
    assert not np.allclose(demos.actions, default.actions)
    np.testing.assert_array_equal(demos.actions[:, :4], 1.0)  # closes towards z = 1


@pytest.mark.parametrize("yaw,expected", [(0.3, 0.3), (np.pi - 0.2, -0.2),
                                          (np.pi / 2 + 0.1, -np.pi / 2 + 0.1),
                                          (-2.0, np.pi - 2.0)])
def test_grasp_yaw_lays_the_object_across_the_fingers(yaw, expected):
    quaternion = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    assert kinematics.grasp_yaw(quaternion) == pytest.approx(expected)


def test_the_aligned_plan_turns_the_hand_to_the_object():
    env = _env("joints", time_limit=60)
    plan = plans.RelocatePlan.grasp_aligned(plans.grasp_data_set_back(env))
    policy = plans.ScriptedRelocatePolicy(env, plan)
    arry = list(env.task.hand.arm_joints).index(
        next(j for j in env.task.hand.arm_joints if j.name == "ARRy"))
    turned = 0
    for episode in range(4):
        timestep = env.reset()
        wanted = kinematics.grasp_yaw(env.task.prop.get_pose(env.physics)[1])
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
    plan = plans.RelocatePlan(approach_wrist=-0.5)
    policy, home = plans.ScriptedRelocatePolicy(env, plan), None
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
    env = _env("synergy_grip")
    env.reset()
    with pytest.raises(ValueError, match="closes to 4 synergy coordinates; the plan gives 2"):
        plans.ScriptedRelocatePolicy(
            env, plans.RelocatePlan(grasp_synergy=(0.0, 0.0)))


def test_worker_processes_choose_what_one_process_chooses():
    factory = builder.TaskFactory("relocate_apple", 30, "joints")
    horizon_factory = dataclasses.replace(factory, time_limit=40)
    tiny = dataclasses.replace(_TINY, semifinalists=3, semifinal_episodes=1,
                               close_durations=(20, 30), horizon_episodes=1)
    alone = search.search_plan(factory(), 5, tiny, horizon_factory(), retries=1,
                               progress=False)
    shared = search.search_plan(factory(), 5, tiny, horizon_factory(), retries=1,
                                progress=False, factory=factory,
                                horizon_factory=horizon_factory, workers=2)
    assert shared == alone and len(alone["horizon_trials"]) == 2 * 2
