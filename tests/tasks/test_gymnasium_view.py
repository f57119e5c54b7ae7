"""The Gymnasium view of every task and of a user's mesh task (through shimmy)."""

import numpy as np
import pytest
import trimesh

from synergy_suite import tasks
from synergy_suite.tasks import environment, gymnasium_view, props


def _check(env, dm_env_env, steps=5):
    spec = dm_env_env.observation_spec()
    assert set(env.observation_space.spaces) == set(spec)
    for name, array in spec.items():
        assert env.observation_space[name].shape == array.shape
    action = dm_env_env.action_spec()
    assert env.action_space.shape == action.shape
    np.testing.assert_array_equal(env.action_space.low, np.broadcast_to(action.minimum,
                                                                        action.shape))
    np.testing.assert_array_equal(env.action_space.high, np.broadcast_to(action.maximum,
                                                                         action.shape))
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    env.action_space.seed(0)
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and np.isfinite(reward)
        assert not terminated and not truncated
    return obs


@pytest.mark.parametrize("name", tasks.ALL)
def test_every_task_steps_in_gymnasium_with_its_own_spaces(name):
    dm_env_env = tasks.load(name, time_limit=8)
    env = gymnasium_view.wrap(dm_env_env)
    last = _check(env, dm_env_env)
    # The same seed gives the same episode; the time limit truncates, never terminates.
    again = gymnasium_view.make(name, time_limit=8)
    again.reset(seed=3)
    again.action_space.seed(0)
    for _ in range(5):
        obs, *_ = again.step(again.action_space.sample())
    for key in obs:
        np.testing.assert_array_equal(obs[key], last[key])
    for _ in range(2):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
    _, _, terminated, truncated, _ = env.step(env.action_space.sample())
    assert truncated and not terminated


def test_a_mesh_task_of_ones_own_steps_in_gymnasium(tmp_path):
    path = tmp_path / "block.stl"
    trimesh.creation.box(extents=(0.05, 0.04, 0.06)).export(path)
    prop = props.MeshProp.from_file(path, mass=0.1, cache_dir=tmp_path / "cache")
    dm_env_env = environment.make(tasks.Relocate(prop=prop), seed=0)
    _check(gymnasium_view.wrap(dm_env_env), dm_env_env)


def test_rgb_array_rendering_shows_the_scene():
    env = gymnasium_view.make("relocate_apple", render_mode="rgb_array", time_limit=3)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.std() > 5
