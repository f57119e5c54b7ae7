"""Residual runs: the policy starts as its teacher's plan, trains, resumes, evaluates."""

import collections
import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from synergy_suite import evaluation
from synergy_suite.agents import executors
from synergy_suite.agents.npg import acting, builder, training
from synergy_suite.agents.npg.config import TrainConfig
from synergy_suite.experts import plans, residual, search as teacher
from synergy_suite.tasks import relocate

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _config(**overrides):
    return TrainConfig(**{**dict(
        task="relocate_banana", action_space="synergy", seed=4, iterations=2,
        episodes_per_iteration=2, time_limit=30, executor="local", eval_every=1,
        eval_episodes=2, observe_time=True, teacher="search", residual=True,
        checkpoint_every=1), **overrides})


def _workdir_with_plan(path, index=-1):
    """A workdir whose teacher.json holds candidate `index` (default: aligned, z = 1)."""
    config = _config(residual=False)
    candidate = teacher.candidate_plans(builder.make_env_factory(config)())[index]
    os.makedirs(path, exist_ok=True)
    with open(os.path.join(path, teacher.FILE_NAME), "w") as f:
        json.dump({"plan": candidate}, f)
    return teacher.plan_from(candidate)


def test_a_residual_run_refuses_demonstrations():
    with pytest.raises(ValueError, match="takes no demonstrations"):
        _config(demo_episodes=2)


def test_the_environment_acts_on_the_plan_in_the_workdir(tmp_path):
    with pytest.raises(ValueError, match="needs the run's workdir"):
        builder.make_env_factory(_config())
    plan = _workdir_with_plan(str(tmp_path))
    factory = builder.make_env_factory(_config(), str(tmp_path))
    assert factory.base_plan == plan
    env = factory()
    assert isinstance(env, residual.ResidualEnvironment) and env.plan == plan
    assert not isinstance(builder.make_env_factory(_config(residual=False))(),
                          residual.ResidualEnvironment)


def test_the_policy_starts_at_zero_so_the_run_starts_as_its_teacher(tmp_path):
    plan = _workdir_with_plan(str(tmp_path))
    config = _config()
    factory = builder.make_env_factory(config, str(tmp_path))
    loop = training.TrainingLoop(config, str(tmp_path), factory,
                                 executors.LocalExecutor(factory), progress=False)
    with open(tmp_path / training.START_NAME) as f:
        start = json.load(f)
    # The start is the plan's own score on the evaluation episodes of iteration 0.
    plain = builder.make_env_factory(_config(residual=False))()
    expert = plans.ScriptedRelocatePolicy(plain, plan)
    returns, successes = [], []
    for seed in acting.episode_seeds(config.seed + training._EVAL_SALT, 0, 2):
        acting.seed_environment(plain, seed)
        timestep, total = plain.reset(), 0.0
        while not timestep.last():
            timestep = plain.step(expert(timestep))
            total += timestep.reward
        returns.append(total)
        successes.append(plain.task.episode_success)
    assert start["start_eval_return"] == pytest.approx(np.mean(returns), abs=1e-12)
    assert start["start_eval_success_rate"] == np.mean(successes)
    snapshot = loop.learner.get_variables(["policy"])[0]
    np.testing.assert_array_equal(snapshot["weights"][-1][0], 0.0)
    obs_dim = builder.environment_shapes(factory())[0]
    np.testing.assert_array_equal(acting.NumpyPolicy(snapshot).mean(np.ones(obs_dim)), 0.0)
    loop.run()
    loop.close()
    moved = loop.learner.get_variables(["policy"])[0]["weights"][-1][0]
    assert np.abs(moved).max() > 0  # NPG changed the residual
    assert len(loop.history) == 2


def test_a_negative_choice_budget_is_refused():
    with pytest.raises(ValueError, match="select_episodes must be >= 0"):
        _config(select_episodes=-1, final_time_limit=30)


@pytest.mark.parametrize("policy_rate, plan_rate, kept", [(0.5, 1.0, "plan"),
                                                          (0.5, 0.5, "policy")])
def test_the_plan_replaces_the_policy_only_where_it_relocates_more_often(
        tmp_path, policy_rate, plan_rate, kept):
    """The choice's scores are stubbed (an episode here relocates nothing); what it
    keeps reaches the checkpoint, selection.json, final.json, and a resumed run."""
    _workdir_with_plan(str(tmp_path))
    config = _config(iterations=1, final_time_limit=30, final_episodes=2, final_retries=0,
                     select_episodes=2)
    factory = builder.make_env_factory(config, str(tmp_path))
    choices = []

    def loop_with_stubbed_choice():
        loop = training.TrainingLoop(config, str(tmp_path), factory,
                                     executors.LocalExecutor(factory), progress=False)
        real = loop._score_at_final_horizon

        def score(snapshots, seeds, stage):
            if stage != "choice":
                return real(snapshots, seeds, stage)
            choices.append(([name for name, _ in snapshots], seeds))
            rates = dict(policy=policy_rate, plan=plan_rate)
            return {name: dict(successes=[], success_rate=rates[name], mean_return=0.0,
                               env_steps=60) for name, _ in snapshots}
        loop._score_at_final_horizon = score
        return loop

    loop = loop_with_stubbed_choice()
    loop.run()
    trained = loop.learner.get_variables(["policy"])[0]
    final = loop.final_evaluation()
    loop.close()
    seeds = training.select_seeds(config)
    assert choices == [(["policy", "plan"], seeds)]
    # Tuning episodes of their own: neither the final evaluation's nor training's.
    evaluation_seeds = acting.episode_seeds(config.seed + training._EVAL_SALT, 1, 2)
    assert not set(seeds) & (set(training.final_seeds(config)) | set(evaluation_seeds))
    with open(tmp_path / training.SELECTION_NAME) as f:
        selection = json.load(f)
    assert selection["kept"] == kept and selection["iteration"] == 1
    assert (selection["policy_success_rate"], selection["plan_success_rate"]) == (
        policy_rate, plan_rate)
    state = training.load_checkpoint(str(tmp_path / training.CHECKPOINT_NAME))
    assert state["selection"] == selection
    last_layer = state["policy"]["weights"][-1]
    if kept == "plan":
        assert all(np.all(w == 0) for w in last_layer)
        np.testing.assert_array_equal(state["policy"]["weights"][0][0],
                                      trained["weights"][0][0])  # only the output zeroed
        assert final["plan_successes"] == final["successes"]
        assert final["plan_mean_return"] == final["mean_return"]
    else:
        np.testing.assert_array_equal(last_layer[0], trained["weights"][-1][0])
        assert np.abs(last_layer[0]).max() > 0
    assert final["kept"] == kept
    # The policy kept is the policy scored: eval.py would read the same checkpoint.
    direct = executors.LocalExecutor(training.final_env_factory(factory, config)).collect(
        state["policy"], training.final_seeds(config), deterministic=True)
    assert final["successes"] == [bool(e.success) for e in direct]
    assert final["mean_return"] == pytest.approx(
        np.mean([e.episode_return for e in direct]), abs=1e-12)
    # Where each scored episode failed, in the task's words, counted.
    assert all(e.outcome in relocate.OUTCOMES for e in direct)
    assert final["outcomes"] == dict(collections.Counter(e.outcome for e in direct)
                                     .most_common())
    assert sum(final["outcomes"].values()) == len(direct)
    assert final["outcomes"].get("success", 0) == sum(final["successes"])
    # Resumed: neither the choice nor the final evaluation is repeated.
    again = loop_with_stubbed_choice()
    assert again.final_evaluation() == final
    again.close()
    assert len(choices) == 1


@pytest.mark.heavy
def test_an_interrupted_residual_run_resumes_to_the_same_numbers(tmp_path):
    def run(workdir, stop_after=None):
        _workdir_with_plan(workdir)
        config = _config()
        factory = builder.make_env_factory(config, workdir)
        loop = training.TrainingLoop(config, workdir, factory,
                                     executors.LocalExecutor(factory), progress=False)
        history = loop.run(stop_after=stop_after)
        loop.close()
        return history

    whole = run(str(tmp_path / "whole"))
    run(str(tmp_path / "cut"), stop_after=1)
    start = os.path.getmtime(tmp_path / "cut" / training.START_NAME)
    resumed = run(str(tmp_path / "cut"))
    assert os.path.getmtime(tmp_path / "cut" / training.START_NAME) == start  # not redone
    assert [r["mean_return"] for r in resumed] == [r["mean_return"] for r in whole]
    assert [r["eval_return"] for r in resumed] == [r["eval_return"] for r in whole]


def _eval(*args):
    return subprocess.run([sys.executable, os.path.join(ROOT, "launch", "eval.py"), *args],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)


@pytest.mark.slow  # 30 s; eval.py --pretrained scores a residual policy on its plan in test_shipped
def test_eval_scores_a_residual_policy_on_its_plan_and_the_plan_alone(tmp_path):
    run = str(tmp_path / "run")
    plan = _workdir_with_plan(run)
    config = _config(iterations=1)
    factory = builder.make_env_factory(config, run)
    loop = training.TrainingLoop(config, run, factory, executors.LocalExecutor(factory),
                                 progress=False)
    loop.run()
    loop.close()
    result = _eval(f"--checkpoint={run}", f"--teacher_of={run}", "--episodes=2")
    assert result.returncode == 0, result.stderr
    policy_line, teacher_line = [l for l in result.stdout.splitlines() if "episodes 2" in l]
    # The policy line: the trained residual on the plan, in the residual environment.
    env = factory(seed=0)
    state = training.load_checkpoint(os.path.join(run, training.CHECKPOINT_NAME))
    policy = acting.NumpyPolicy(state["policy"])
    expected = evaluation.evaluate(
        env, lambda t: policy.mean(acting.flatten_observation(t.observation)), episodes=2,
        progress=False)
    assert policy_line.endswith(expected.summary())
    # The teacher line: the plan alone, in the plain environment.
    plain = builder.make_env_factory(_config(residual=False))(seed=0)
    alone = evaluation.evaluate(plain, plans.ScriptedRelocatePolicy(plain, plan),
                                episodes=2, progress=False)
    assert teacher_line.endswith(alone.summary())
    # --plan_override changes the plan the policy acts on (e.g. re-grasps at a longer
    # horizon), labelled; the same change on the teacher line.
    changed = _eval(f"--checkpoint={run}", f"--teacher_of={run}", "--episodes=2",
                    "--plan_override=hover=0.02")
    assert changed.returncode == 0, changed.stderr
    policy_line, teacher_line = [l for l in changed.stdout.splitlines() if "episodes 2" in l]
    assert f"policy={run}  plan hover=0.02  episodes 2" in policy_line
    lower = dataclasses.replace(plan, hover=0.02)
    on_lower = evaluation.evaluate(
        residual.ResidualEnvironment(builder.make_env_factory(_config(residual=False))(
            seed=0), lower),
        lambda t: policy.mean(acting.flatten_observation(t.observation)), episodes=2,
        progress=False)
    assert policy_line.endswith(on_lower.summary())
    assert on_lower.summary() != expected.summary()
    plain = builder.make_env_factory(_config(residual=False))(seed=0)
    alone_lower = evaluation.evaluate(
        plain, plans.ScriptedRelocatePolicy(plain, lower), episodes=2,
        progress=False)
    assert teacher_line.endswith(alone_lower.summary())
    broken = _eval(f"--checkpoint={run}", "--episodes=1", "--plan_override=close_at=1")
    assert broken.returncode != 0 and "need 0 < descend_at < close_at" in broken.stderr
    assert "Traceback" not in broken.stderr
    os.unlink(os.path.join(run, teacher.FILE_NAME))
    lost = _eval(f"--checkpoint={run}", "--episodes=1")
    assert lost.returncode != 0 and "the plan its policy corrects is lost" in lost.stderr
    assert "Traceback" not in lost.stderr


def test_the_run_searches_with_its_budget(tmp_path, monkeypatch):
    asked = {}

    def make_plan(workdir, env, name, seed, **kwargs):
        asked.update(kwargs)
        return plans.RelocatePlan()
    monkeypatch.setattr(teacher, "make_plan", make_plan)
    config = _config(search_budget=0.5, residual=False)
    builder.teacher_plan(config, builder.make_env_factory(config), str(tmp_path))
    assert asked["search"] == teacher.SEARCH.scaled(0.5) != teacher.SEARCH


def test_a_checkpoint_saved_while_the_spread_was_a_flag_still_loads():
    config = _config(residual=False)
    saved = dict(dataclasses.asdict(config), search_spread=True)
    assert training.config_from_dict(saved) == config
