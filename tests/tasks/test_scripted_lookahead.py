"""The lookahead teacher: per-episode plan choice by exact simulation."""

import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.agents.npg import acting
from synergy_suite.tasks import experts, scripted_lookahead, scripted_policy

_GOOD = scripted_policy.RelocatePlan(gravity_compensation=True)
_NO_GRASP = scripted_policy.RelocatePlan(gravity_compensation=True, closure=0.0)


def _env(name="relocate_apple", space="joints", time_limit=200):
    return tasks.load(name, action_space=space, time_limit=time_limit)


def _play(env, policy, seed):
    acting.seed_environment(env, seed)
    timestep, total = env.reset(), 0.0
    while not timestep.last():
        timestep = env.step(policy(timestep))
        total += timestep.reward
    return total


def test_the_first_successful_plan_is_followed_and_the_episode_goes_as_simulated():
    env, simulator = _env(), _env()
    sequence = scripted_lookahead.PlanSequence((_NO_GRASP, _GOOD))
    policy = scripted_lookahead.LookaheadPolicy(env, sequence, simulator)
    successes = 0
    for seed in range(2):
        total = _play(env, policy, seed)
        prediction = policy.prediction
        assert prediction.success == env.task.episode_success
        assert prediction.episode_return == pytest.approx(total, abs=1e-9)
        if prediction.success:  # the open hand lifts nothing: the grasp had to win
            successes += 1
            assert prediction.index == 1 and prediction.simulated_steps == 2 * 200
            # The simulator ended in the state the episode ended in.
            np.testing.assert_array_equal(env.physics.data.qpos, simulator.physics.data.qpos)
    assert successes >= 1  # the compensated power grasp relocates the apple


def test_without_a_success_the_highest_return_is_followed():
    env, simulator = _env(time_limit=40), _env(time_limit=40)
    plans = (_NO_GRASP, _GOOD, scripted_policy.RelocatePlan(hover=0.2))
    policy = scripted_lookahead.LookaheadPolicy(
        env, scripted_lookahead.PlanSequence(plans), simulator)
    chosen_return = _play(env, policy, seed=7)
    returns = [_play(env, scripted_policy.ScriptedRelocatePolicy(env, p), seed=7)
               for p in plans]
    prediction = policy.prediction
    assert not prediction.success and prediction.simulated_steps == 3 * 40
    assert prediction.index == int(np.argmax(returns))
    assert chosen_return == pytest.approx(max(returns), abs=1e-9)


def test_bad_lookahead_setups_are_refused():
    env = _env(time_limit=10)
    with pytest.raises(ValueError, match="at least one plan"):
        scripted_lookahead.PlanSequence(())
    sequence = scripted_lookahead.PlanSequence((_GOOD,))
    with pytest.raises(ValueError, match="needs a simulator"):
        experts.make_expert(env, sequence)
    with pytest.raises(ValueError, match="its own simulator"):
        scripted_lookahead.LookaheadPolicy(env, sequence, env)
    policy = scripted_lookahead.LookaheadPolicy(env, sequence,
                                                _env("relocate_hammer", time_limit=10))
    with pytest.raises(ValueError, match="not an environment of the same task"):
        policy(env.reset())
