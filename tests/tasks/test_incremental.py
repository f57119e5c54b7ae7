"""Incremental commands: a zero action keeps every command, actions add up, starts hold."""

import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.tasks import incremental, seeding, start_states


def _env(task="relocate_apple", action_space="joints", time_limit=40):
    return incremental.IncrementalEnvironment(
        tasks.load(task, seed=0, action_space=action_space, time_limit=time_limit))


@pytest.mark.parametrize("task", tasks.ALL)
def test_a_zero_action_keeps_the_controls_of_a_start_state(task):
    env = _env(task)
    plain = env.wrapped
    rng = np.random.default_rng(0)
    seeding.seed_environment(plain, 3)
    plain.reset()
    for _ in range(10):
        plain.step(rng.uniform(-1, 1, 30))
    recorded = start_states.capture(plain)
    held = np.array(plain.physics.data.ctrl)

    env.task.start_next_episode_at(recorded)
    timestep = env.reset()
    np.testing.assert_array_equal(timestep.observation[incremental.OBSERVATION],
                                  env.task.action_space.from_control(held))
    timestep = env.step(np.zeros(30))
    first = np.array(env.physics.data.ctrl)
    np.testing.assert_allclose(first, held, rtol=0, atol=1e-12)  # one normalization away
    for _ in range(4):  # and no drift from there: the same command, bit for bit
        timestep = env.step(np.zeros(30))
        np.testing.assert_array_equal(env.physics.data.ctrl, first)
    assert not timestep.last()


def test_actions_add_up_within_the_spec_and_are_observed():
    env = _env()
    first = env.reset().observation[incremental.OBSERVATION]
    step = np.zeros(30)
    step[0] = 0.3
    env.step(step)
    timestep = env.step(step)
    expected = first.copy()
    expected[0] = first[0] + 0.6
    np.testing.assert_allclose(timestep.observation[incremental.OBSERVATION], expected)
    np.testing.assert_allclose(env.command, expected)
    timestep = env.step(np.full(30, 2.0))  # past the spec: the command stops at its bound
    np.testing.assert_array_equal(timestep.observation[incremental.OBSERVATION], np.ones(30))
    spec = env.observation_spec()[incremental.OBSERVATION]
    assert spec.shape == (30,) and list(env.observation_spec())[-1] == incremental.OBSERVATION
    assert env.action_spec().minimum[0] == -2.0 and env.action_spec().maximum[0] == 2.0


def test_a_bad_action_is_refused_and_changes_nothing():
    env = _env()
    env.reset()
    before = env.command
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(29))
    bad = np.zeros(30)
    bad[4] = np.nan
    with pytest.raises(ValueError, match=r"non-finite incremental action at indices \[4\]"):
        env.step(bad)
    np.testing.assert_array_equal(env.command, before)
    assert env.task.steps == 0


def test_an_episode_ends_and_the_next_step_starts_a_new_one():
    env = _env(time_limit=3)
    env.reset()
    kinds = [env.step(np.full(30, 0.1)).step_type for _ in range(4)]
    assert [k.name for k in kinds] == ["MID", "MID", "LAST", "FIRST"]
    assert env.task.steps == 0


def test_in_a_synergy_space_the_arm_is_exact_and_the_fingers_the_nearest_grid_point():
    env = _env(action_space="synergy")
    space = env.task.action_space
    env.reset()
    control = np.array(env.physics.data.ctrl)
    command = env.command
    k = space.synergy_size
    np.testing.assert_allclose(command[k:], space.arm_action(control[:8]))
    grid = np.linspace(-1.0, 1.0, 5)
    assert all(np.isclose(grid, v).any() for v in command[:k])
    width = space.finger_ranges[:, 1] - space.finger_ranges[:, 0]
    mine = np.sum(((space.finger_targets(command[:k]) - control[8:]) / width) ** 2)
    for other in (np.zeros(k), np.ones(k), -np.ones(k)):
        assert mine <= np.sum(((space.finger_targets(other) - control[8:]) / width) ** 2)


def test_a_factory_refuses_increments_on_a_base_plan():
    from synergy_suite.agents.npg import builder
    from synergy_suite.experts import plans
    with pytest.raises(ValueError, match="incremental"):
        builder.TaskFactory("relocate_apple", 20, incremental=True,
                            base_plan=plans.RelocatePlan())
    assert builder.TaskFactory("relocate_apple", 20, incremental=True)().action_spec().shape \
        == (30,)
