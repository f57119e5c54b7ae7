"""The synergy, synergy_grip and pca action spaces on every task (shipped bundles)."""

import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.models import decoder
from synergy_suite.tasks import action_spaces

SPACES = ("synergy", "synergy_grip", "pca")


@pytest.mark.parametrize("space", SPACES)
@pytest.mark.parametrize("name", tasks.ALL)
def test_spec_and_decoding(name, space):
    env = tasks.load(name, seed=0, action_space=space, time_limit=20)
    env.reset()
    object_name = name.split("_", 1)[1]
    numpy_decoder = decoder.load_decoder(decoder.default_bundle_dir(object_name), object_name)
    spec = env.action_spec()
    synergy_size = {"synergy": numpy_decoder.z_dim, "synergy_grip": numpy_decoder.z_dim + 1,
                    "pca": 4}[space]
    assert spec.shape == (synergy_size + 8,)
    assert np.all(spec.minimum == -1.0) and np.all(spec.maximum == 1.0)
    space_object = env.task.action_space
    ranges = env.task.hand.control_ranges(env.physics)
    action = np.random.default_rng(0).uniform(-1, 1, spec.shape)
    control = space_object.to_control(action)
    assert control.shape == (30,)
    assert np.all(control >= ranges[:, 0]) and np.all(control <= ranges[:, 1])
    if space == "synergy":  # the fingers follow R(z), z scaled from [-1, 1]
        z = numpy_decoder.z_low + (action[:4] + 1) / 2 * (numpy_decoder.z_high
                                                          - numpy_decoder.z_low)
        expected = np.clip(numpy_decoder.joint_angles(z), ranges[8:, 0], ranges[8:, 1])
        np.testing.assert_allclose(control[8:], expected)
    if space == "synergy_grip":  # grip -1: the open hand, 0: R(z), +1: squeezed past it
        def fingers(grip):
            gripped = action.copy()
            gripped[numpy_decoder.z_dim] = grip
            return space_object.to_control(gripped)[8:]
        open_hand = np.clip(0.0, ranges[8:, 0], ranges[8:, 1])
        np.testing.assert_allclose(fingers(-1.0), open_hand)
        z = numpy_decoder.z_low + (action[:4] + 1) / 2 * (numpy_decoder.z_high
                                                          - numpy_decoder.z_low)
        grasp = numpy_decoder.joint_angles(z)
        np.testing.assert_allclose(fingers(0.0), np.clip(grasp, ranges[8:, 0], ranges[8:, 1]))
        np.testing.assert_allclose(fingers(-0.5), np.clip(
            (grasp + open_hand) / 2, ranges[8:, 0], ranges[8:, 1]))
        away = grasp - open_hand
        squeezed = np.abs(away) > 0.05
        step = fingers(1.0) - fingers(0.0)
        assert np.all(step[~squeezed] == 0.0)  # joints R(z) leaves open stay
        assert np.all(step[squeezed] * np.sign(away[squeezed]) >= 0.0)  # further, or at the limit
        assert np.any(np.abs(step) > 0.1)
        np.testing.assert_allclose(fingers(1.0), np.clip(
            grasp + 1.5 * np.sign(away) * squeezed, ranges[8:, 0], ranges[8:, 1]))
    timestep = env.step(action)
    assert np.isfinite(timestep.reward)
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.full(spec.shape, np.nan))


def test_synergy_rollout_is_deterministic_for_a_seed():
    def rollout():
        env = tasks.load("relocate_banana", seed=3, action_space="synergy", time_limit=30)
        timestep = env.reset()
        rng = np.random.default_rng(3)
        rewards = []
        while not timestep.last():
            timestep = env.step(rng.uniform(-1, 1, env.action_spec().shape))
            rewards.append(timestep.reward)
        return np.array(rewards), env.physics.data.qpos.copy()
    (r1, q1), (r2, q2) = rollout(), rollout()
    np.testing.assert_array_equal(r1, r2)
    np.testing.assert_array_equal(q1, q2)


def test_missing_bundles_and_unknown_spaces_are_clear_errors(tmp_path):
    with pytest.raises(decoder.SynergyError, match="missing"):
        tasks.load("relocate_apple", action_space="synergy", synergy_dir=str(tmp_path)).reset()
    with pytest.raises(ValueError, match="unknown action space 'eigen'.*pca"):
        tasks.load("relocate_apple", action_space="eigen")
    assert set(SPACES) | {"joints"} == set(action_spaces.ACTION_SPACES)


@pytest.mark.parametrize("space", SPACES)
def test_decoding_does_not_depend_on_the_last_action(space):
    """The decoder's input vector holds the whole clipped action; what an earlier action
    left there (arm commands, a refused NaN) changes no later decoding."""
    action_space = tasks.load("relocate_apple", seed=0, action_space=space).task.action_space
    size = action_space.action_spec().shape[0] - 8
    synergy = np.random.default_rng(1).uniform(-1, 1, size)
    before = action_space.finger_targets(synergy)
    action_space.to_control(np.full(size + 8, 0.9))
    np.testing.assert_array_equal(action_space.finger_targets(synergy), before)
    np.testing.assert_array_equal(action_space.to_control(np.r_[synergy, np.zeros(8)])[8:],
                                  before)
    with pytest.raises(ValueError, match="non-finite"):
        action_space.to_control(np.full(size + 8, np.nan))
    np.testing.assert_array_equal(action_space.finger_targets(synergy), before)


@pytest.mark.parametrize("space", ["joints", *SPACES])
def test_the_controller_writes_to_controls_bits_and_refuses_what_validate_refuses(space):
    action_space = tasks.load("relocate_apple", seed=0, action_space=space).task.action_space
    size = action_space.action_spec().shape[0]
    out = np.full(30, 7.0)
    write = action_space.controller(out)
    for action in np.random.default_rng(2).uniform(-1.3, 1.3, (5, size)):  # some clipped
        write(action)
        assert out.tobytes() == action_space.to_control(action).tobytes()
    before = out.copy()
    bad = np.zeros(size)
    bad[1] = np.nan
    with pytest.raises(ValueError, match=r"non-finite .* action at indices \[1\]"):
        write(bad)
    with pytest.raises(ValueError, match=rf"shape \({size},\), got \({size + 1},\)"):
        write(np.zeros(size + 1))
    np.testing.assert_array_equal(out, before)  # nothing written
