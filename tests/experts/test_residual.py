"""The residual environment: a zero residual is its plan, others add to the plan's action."""

import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.agents.npg import acting
from synergy_suite.experts import plans, residual

_STEPS = 60  # past the plan's descent (45), into the closing fingers


def _pair(name, space="synergy", plan=plans.RelocatePlan()):
    """A plain environment and a residual one on `plan`, seeded alike."""
    plain = tasks.load(name, time_limit=_STEPS, action_space=space)
    wrapped = residual.ResidualEnvironment(
        tasks.load(name, time_limit=_STEPS, action_space=space), plan)
    for env in (plain, wrapped):
        acting.seed_environment(env, 11)
    return plain, wrapped


@pytest.mark.parametrize("name", tasks.ALL)
def test_a_zero_residual_is_the_plan_step_for_step(name):
    plain, wrapped = _pair(name)
    expert = plans.ScriptedRelocatePolicy(plain, plans.RelocatePlan())
    a, b = plain.reset(), wrapped.reset()
    steps = 0
    spec = plain.action_spec()
    while not a.last():
        label = np.clip(expert(a), spec.minimum, spec.maximum)
        np.testing.assert_array_equal(wrapped.base_action, label)
        a, b = plain.step(label), wrapped.step(np.zeros(wrapped.action_spec().shape))
        steps += 1
        assert a.reward == b.reward and a.last() == b.last()
        for key in a.observation:
            np.testing.assert_array_equal(a.observation[key], b.observation[key])
    assert steps == _STEPS
    np.testing.assert_array_equal(plain.physics.data.qpos, wrapped.physics.data.qpos)


@pytest.mark.parametrize("space", ["joints", "synergy_grip", "pca"])
def test_the_residual_adds_to_the_plan_and_the_sum_is_clipped(space):
    plain, wrapped = _pair("relocate_apple", space)
    spec = plain.action_spec()
    assert wrapped.action_spec().shape == spec.shape
    np.testing.assert_array_equal(wrapped.action_spec().minimum, -2.0)
    np.testing.assert_array_equal(wrapped.action_spec().maximum, 2.0)
    plain.reset(), wrapped.reset()
    rng = np.random.default_rng(0)
    for _ in range(20):
        delta = rng.uniform(-1.5, 1.5, spec.shape)
        summed = np.clip(wrapped.base_action + delta, spec.minimum, spec.maximum)
        assert np.any(np.abs(wrapped.base_action + delta) > 1.0)  # the clip matters
        a, b = plain.step(summed), wrapped.step(delta)
        np.testing.assert_array_equal(plain.physics.data.ctrl, wrapped.physics.data.ctrl)
        assert a.reward == b.reward


def test_bad_residuals_are_refused_and_change_nothing():
    plain, wrapped = _pair("relocate_banana")
    plain.reset(), wrapped.reset()
    zero = np.zeros(wrapped.action_spec().shape)
    with pytest.raises(ValueError, match="shape"):
        wrapped.step(np.zeros(3))
    bad = zero.copy()
    bad[2] = np.nan
    with pytest.raises(ValueError, match=r"non-finite residual action at indices \[2\]"):
        wrapped.step(bad)
    base = wrapped.base_action
    for _ in range(5):  # the refused steps neither stepped physics nor the plan
        a, b = plain.step(base), wrapped.step(zero)
        base = wrapped.base_action
        np.testing.assert_array_equal(a.observation["palm_to_object"],
                                      b.observation["palm_to_object"])
    assert plain.physics.data.time == wrapped.physics.data.time


def test_the_plan_restarts_with_every_episode_and_needs_a_reset():
    env = residual.ResidualEnvironment(
        tasks.load("relocate_apple", time_limit=5, action_space="synergy"),
        plans.RelocatePlan())
    with pytest.raises(RuntimeError, match="reset"):
        env.base_action
    acting.seed_environment(env, 3)
    first = env.reset()
    start = env.base_action
    zero = np.zeros(env.action_spec().shape)
    timestep = first
    while not timestep.last():
        timestep = env.step(zero)
    with pytest.raises(RuntimeError, match="reset"):
        env.base_action  # the episode is over
    acting.seed_environment(env, 3)
    assert env.step(zero).first()  # stepping past the end resets, as composer does
    np.testing.assert_array_equal(env.base_action, start)
    assert env.task is env._env.task and env.physics is env._env.physics
