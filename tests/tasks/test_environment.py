"""The fast environment returns exactly what composer's own loop returns."""

import math

import numpy as np
import pytest
from dm_control import composer

from synergy_suite import tasks
from synergy_suite.tasks import environment


def _composer_env(name, seed, **kwargs):
    return composer.Environment(
        tasks.build_task(name, **kwargs), time_limit=math.inf, random_state=seed,
        recompile_mjcf_every_episode=False, strip_singleton_obs_buffer_dim=True,
        raise_exception_on_physics_error=False)


def _rollout(env, steps=60, seed=0):
    rng = np.random.default_rng(seed)
    records = []
    for _ in range(2):  # two episodes: resets must agree too
        timestep = env.reset()
        records.append(dict(timestep.observation))
        size = env.action_spec().shape
        for _ in range(steps):
            timestep = env.step(rng.uniform(-1.2, 1.2, size))  # some clipped
            records.append((timestep.step_type, timestep.reward, timestep.discount,
                            dict(timestep.observation), env.physics.get_state().copy()))
            if timestep.last():
                break
    return records


def _assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        if isinstance(x, dict):
            x, y = (None, None, None, x, None), (None, None, None, y, None)
        assert x[:3] == y[:3]
        assert list(x[3]) == list(y[3])  # same keys, same order
        for key in x[3]:
            assert x[3][key].dtype == y[3][key].dtype
            np.testing.assert_array_equal(x[3][key], y[3][key], err_msg=key)
            assert x[3][key].tobytes() == y[3][key].tobytes(), key  # signed zeros too
        if x[4] is not None:
            np.testing.assert_array_equal(x[4], y[4])


@pytest.mark.parametrize("name", tasks.ALL)
def test_bit_identical_to_composer(name):
    fast = tasks.load(name, seed=3, time_limit=40)
    reference = _composer_env(name, 3, time_limit=40)
    _assert_same(_rollout(fast), _rollout(reference))
    assert fast.substeps_batchable() and fast._batch_substeps
    assert fast._fused is not None  # the task's one-pass observation


@pytest.mark.parametrize("space", ["synergy", "synergy_grip", "pca"])
def test_bit_identical_to_composer_in_every_action_space(space):
    fast = tasks.load("relocate_camera", seed=1, time_limit=30, action_space=space)
    reference = _composer_env("relocate_camera", 1, time_limit=30, action_space=space)
    _assert_same(_rollout(fast), _rollout(reference))
    assert fast._fused is not None


def test_a_task_overriding_a_fused_method_falls_back_and_keeps_its_own():
    class Penalized(tasks.Relocate):
        def get_reward(self, physics):
            return super().get_reward(physics) - 7.0

    def env_of(make):
        return make(Penalized(tasks.objects.make("apple"),
                              config=tasks.RelocateConfig(time_limit=20)))

    fast = env_of(lambda task: environment.make(task, seed=4))
    reference = env_of(lambda task: composer.Environment(
        task, time_limit=math.inf, random_state=4, recompile_mjcf_every_episode=False,
        strip_singleton_obs_buffer_dim=True, raise_exception_on_physics_error=False))
    records = _rollout(fast, steps=20)
    _assert_same(records, _rollout(reference, steps=20))
    assert fast._fused is None and fast._batch_substeps  # substeps still batched
    assert all(r[1] < -6.0 for r in records if not isinstance(r, dict))  # its reward


def test_a_step_hook_added_mid_episode_turns_the_fused_hooks_off():
    env = tasks.load("relocate_apple", seed=0, time_limit=10)
    env.reset()
    assert env._fused is not None
    seen = []
    env.add_extra_hook("after_step", lambda physics, random_state: seen.append(1))
    env.step(np.zeros(30))
    assert seen == [1] and env._fused is None


def test_a_substep_hook_added_mid_episode_sees_every_substep_from_the_next_step():
    env = tasks.load("relocate_apple", seed=0, time_limit=10)
    env.reset()
    env.step(np.zeros(30))
    seen = []
    env.add_extra_hook("after_substep", lambda physics, random_state: seen.append(1))
    env.step(np.zeros(30))
    substeps = round(env.task.control_timestep / env.task.physics_timestep)
    assert substeps > 1 and len(seen) == substeps  # composer's loop, not the batched one


@pytest.mark.parametrize("enable", ["time_fraction", "goal_achieved"])
def test_fused_hooks_only_where_their_observation_equals_composers(enable):
    def enabled(env):
        env.task.task_observables[enable].enabled = True
        return env

    fast = enabled(tasks.load("relocate_banana", seed=2, time_limit=30))
    reference = enabled(_composer_env("relocate_banana", 2, time_limit=30))
    _assert_same(_rollout(fast), _rollout(reference))
    # The fused pass knows the time fraction, not the goal flag: that falls back.
    assert (fast._fused is not None) == (enable == "time_fraction")
    assert enable in fast.reset().observation


def test_fused_hooks_observations_are_fresh_arrays():
    env = tasks.load("relocate_apple", seed=0, time_limit=30)
    env.reset()
    first = env.step(np.full(30, 0.5)).observation
    kept = {k: v.copy() for k, v in first.items()}
    state = env.physics.get_state().copy()
    for value in env.step(np.full(30, -0.5)).observation.values():
        value[...] = np.nan  # a caller writing into its observation
    assert np.isfinite(env.physics.get_state()).all()  # ... writes nothing of physics
    assert not np.array_equal(env.physics.get_state(), state)
    for key, value in first.items():  # and stepping on changes no observation kept
        assert value.tobytes() == kept[key].tobytes(), key


def test_falls_back_for_buffered_observables_and_stays_identical():
    def with_touch_history(env):
        touch = env.task.hand.observables.touch
        touch.enabled, touch.buffer_size, touch.update_interval = True, 5, 1
        return env

    fast = with_touch_history(tasks.load("relocate_apple", seed=1, time_limit=30))
    reference = with_touch_history(_composer_env("relocate_apple", 1, time_limit=30))
    _assert_same(_rollout(fast), _rollout(reference))
    assert not fast.substeps_batchable()
    assert fast.reset().observation["adroit/touch"].shape == (5, 21)


def test_falls_back_for_substep_hooks():
    calls = []
    env = tasks.load("relocate_apple", seed=0, time_limit=5)
    env.add_extra_hook("after_substep", lambda physics, random_state: calls.append(1))
    env.reset()
    assert not env.substeps_batchable()
    env.step(np.zeros(30))
    assert len(calls) == env.task.physics_steps_per_control_step  # every substep seen
    assert len(calls) > 1


def test_falls_back_for_a_task_with_substep_hooks():
    class Pushed(tasks.Relocate):
        def before_substep(self, physics, action, random_state):
            self.substeps = getattr(self, "substeps", 0) + 1

    task = Pushed(tasks.objects.make("apple"), config=tasks.RelocateConfig(time_limit=5))
    env = environment.make(task, seed=0)
    env.reset()
    env.step(np.zeros(30))
    assert not env.substeps_batchable()
    assert task.substeps == task.physics_steps_per_control_step > 1


def test_task_observable_with_delay_falls_back():
    env = tasks.load("relocate_apple", seed=0, time_limit=5)
    env.task.task_observables["palm_to_object"].delay = 2
    env.reset()
    assert not env.substeps_batchable()


def test_divergent_physics_ends_the_episode_like_composer():
    results = []
    for env in (tasks.load("relocate_apple", seed=0), _composer_env("relocate_apple", 0)):
        env.reset()
        env.step(np.zeros(30))
        env.physics.data.qvel[0] = np.nan  # MuJoCo warns (bad qvel) and resets itself
        timestep = env.step(np.zeros(30))
        results.append((timestep.step_type, timestep.reward, timestep.discount))
        assert env.step(np.zeros(30)).first()  # a fresh episode follows
    assert results[0] == results[1]
    assert results[0][0].last() and results[0][1:] == (0.0, 0.0)


def test_step_hooks_added_after_a_reset_are_called():
    env = tasks.load("relocate_apple", seed=0, time_limit=5)
    env.reset()
    calls = []
    env.add_extra_hook("before_step", lambda physics, action, random_state: calls.append("b"))
    env.add_extra_hook("after_step", lambda physics, random_state: calls.append("a"))
    env.step(np.zeros(30))
    env.reset()
    env.step(np.zeros(30))
    assert calls == ["b", "a", "b", "a"]
    assert env.substeps_batchable()  # step hooks do not see substeps
