"""Start states: a snapshot restored after a reset is the recorded state, bit for bit."""

import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.tasks import seeding, start_states


def _random_actions(env, count, seed=0):
    spec, rng = env.action_spec(), np.random.default_rng(seed)
    return [rng.uniform(spec.minimum, spec.maximum, size=spec.shape) for _ in range(count)]


@pytest.mark.parametrize("task", tasks.ALL)
def test_a_restored_start_state_is_the_recorded_one_and_continues_it(task):
    env = tasks.load(task, seed=0, action_space="joints", time_limit=60)
    actions = _random_actions(env, 30)
    seeding.seed_environment(env, 5)
    env.reset()
    for action in actions[:15]:
        env.step(action)
    recorded = start_states.capture(env)
    expected = [env.step(action) for action in actions[15:]]

    seeding.seed_environment(env, 99)  # another seed's episode, started from the snapshot
    env.task.start_next_episode_at(recorded)
    env.reset()
    assert start_states.capture(env).equals(recorded)
    for a, b in zip(expected, (env.step(action) for action in actions[15:])):
        assert a.reward == b.reward
        for key in ("palm_to_object", "object_to_target", "adroit/joint_positions"):
            np.testing.assert_array_equal(a.observation[key], b.observation[key])
    assert env.task.steps == 15  # the restored episode counts its own steps
    env.reset()  # the snapshot was for one episode only: this one is the seed's own
    assert not start_states.capture(env).equals(recorded)


def test_files_round_trip_and_bad_ones_are_refused_and_left_as_is(tmp_path):
    env = tasks.load("relocate_apple", seed=0, action_space="joints", time_limit=20)
    env.reset()
    first = [start_states.capture(env)]
    for action in _random_actions(env, 3):
        env.step(action)
        first.append(start_states.capture(env))
    trajectories = start_states.Trajectories([first, first[:2]], every=1,
                                             info=dict(episodes=3, successful=2))
    path = tmp_path / "starts.npz"
    start_states.save(path, trajectories)
    size = start_states.state_size(env.physics)
    loaded = start_states.load(path, size)
    assert [len(t) for t in loaded.states] == [4, 2] and loaded.info["successful"] == 2
    assert all(a.equals(b) for a, b in zip(loaded.states[0], first))
    assert loaded.at(0, 1.0).equals(first[-1]) and loaded.at(1, 0.0).equals(first[0])
    with pytest.raises(start_states.StartStateError, match=r"model needs \(N, %d\)" % (size + 1)):
        start_states.load(path, size + 1)  # another model's states
    with pytest.raises(start_states.StartStateError, match="does not fit this model"):
        start_states.restore(env.physics, env.task.target_site, start_states.StartState(
            np.zeros(size - 1), np.zeros(3), False))
    with pytest.raises(start_states.StartStateError, match="no snapshots to save"):
        start_states.save(tmp_path / "empty.npz", start_states.Trajectories([], 1, {}))
    with pytest.raises(FileNotFoundError):
        start_states.load(tmp_path / "missing.npz", size)
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"not a start-state file")
    with pytest.raises(start_states.StartStateError, match="not a readable start-state file"):
        start_states.load(broken, size)
    assert broken.read_bytes() == b"not a start-state file"
    nan = [start_states.StartState(np.full(size, np.nan), np.zeros(3), False)]
    start_states.save(tmp_path / "nan.npz", start_states.Trajectories([nan], 1, {}))
    with pytest.raises(start_states.StartStateError, match="non-finite"):
        start_states.load(tmp_path / "nan.npz", size)
