"""The relocate tasks, parameterized over every registered task (tasks.ALL)."""

import unittest

import numpy as np
import pytest
from dm_env import test_utils

from synergy_suite import tasks
from tests.conftest import eq10, hold_action, place_object


def test_action_spec(task_env):
    _, env = task_env
    spec = env.action_spec()
    assert spec.shape == (30,) and spec.dtype == np.float64
    np.testing.assert_array_equal(spec.minimum, -1.0)
    np.testing.assert_array_equal(spec.maximum, 1.0)
    assert spec.name.split("\t")[0] == "adroit/A_ARTx"
    assert spec.name.split("\t")[-1] == "adroit/A_THJ0"


def test_observations_conform_to_spec(task_env):
    _, env = task_env
    spec = env.observation_spec()
    assert {k: v.shape for k, v in spec.items()} == {
        "adroit/joint_positions": (30,), "palm_to_object": (3,), "palm_to_target": (3,),
        "object_to_target": (3,), "object_orientation": (4,)}
    rng = np.random.default_rng(0)
    timestep = env.reset()
    for _ in range(5):
        for name, value in timestep.observation.items():
            spec[name].validate(value)
            assert np.isfinite(value).all(), name
        timestep = env.step(rng.uniform(-1, 1, 30))
        assert isinstance(timestep.reward, float) and np.isfinite(timestep.reward)
        assert timestep.discount == 1.0


def test_observations_match_physics(task_env):
    _, env = task_env
    timestep = env.step(np.full(30, 0.3))
    physics, task = env.physics, env.task
    palm = physics.named.data.site_xpos["adroit/S_grasp"]
    target = physics.named.data.site_xpos["target"]
    obj, quat = task.prop.get_pose(physics)
    obs = timestep.observation
    np.testing.assert_allclose(obs["palm_to_object"], obj - palm)
    np.testing.assert_allclose(obs["palm_to_target"], target - palm)
    np.testing.assert_allclose(obs["object_to_target"], target - obj)
    np.testing.assert_allclose(obs["object_orientation"], quat * np.sign(quat[0]))
    np.testing.assert_allclose(obs["adroit/joint_positions"],
                               physics.bind(task.hand.joints).qpos)


class DmEnvConformanceTest(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's own conformance checks (specs, step types, episode boundaries)."""

    def make_object_under_test(self):
        return tasks.load("relocate_apple", seed=0, time_limit=20)


@pytest.mark.parametrize("name", tasks.ALL)
def test_same_seed_same_trajectory(name):
    def rollout(seed):
        env = tasks.load(name, seed=seed, time_limit=30)
        rng = np.random.default_rng(123)
        timestep = env.reset()
        out = [np.concatenate(list(timestep.observation.values()))]
        while not timestep.last():
            timestep = env.step(rng.uniform(-1, 1, 30))
            out.append(np.concatenate(list(timestep.observation.values()) + [[timestep.reward]]))
        # A second episode must be reproducible too.
        timestep = env.reset()
        out.append(np.concatenate(list(timestep.observation.values())))
        return np.concatenate(out)

    first, second, other = rollout(5), rollout(5), rollout(6)
    np.testing.assert_array_equal(first, second)
    assert not np.allclose(first, other)


def test_reward_is_eq10_resting_and_lifted(task_env):
    _, env = task_env
    task = env.task
    env.reset()
    hold = hold_action(env)
    timestep = env.step(hold)
    physics = env.physics
    assert task.prop.get_pose(physics)[0][2] < task.lift_threshold  # resting
    expected = eq10(physics, task)
    assert timestep.reward == pytest.approx(expected, abs=1e-12)
    assert timestep.reward < 0  # only -r_po while resting

    target = physics.named.data.site_xpos["target"].copy()
    place_object(env, target + [0.03, 0.0, 0.0])
    timestep = env.step(hold)
    obj = task.prop.get_pose(physics)[0]
    assert obj[2] > task.lift_threshold  # lifted: the indicator is on
    expected = eq10(physics, task)
    assert timestep.reward == pytest.approx(expected, abs=1e-12)
    palm = physics.named.data.site_xpos["adroit/S_grasp"]
    r_po, r_pt, r_ot = (np.linalg.norm(palm - obj), np.linalg.norm(palm - target),
                        np.linalg.norm(obj - target))
    assert timestep.reward == pytest.approx(-r_po + 1 - r_pt - r_ot, abs=1e-9)


def test_lift_threshold_default_and_override():
    env = tasks.load("relocate_apple")
    assert env.task.lift_threshold == pytest.approx(env.task.prop.rest_height + 0.04)
    assert tasks.load("relocate_apple", lift_threshold=0.2).task.lift_threshold == 0.2


def _time_fractions(env):
    """time_fraction at every step of one episode of the zero action, reset included."""
    timestep, seen = env.reset(), []
    while True:
        seen.append(float(timestep.observation["time_fraction"][0]))
        if timestep.last():
            return seen
        timestep = env.step(np.zeros(30))


def test_time_fraction_is_observed_only_on_request():
    assert "time_fraction" not in tasks.load("relocate_apple").observation_spec()
    env = tasks.load("relocate_apple", seed=0, time_limit=4, observe_time=True)
    assert env.observation_spec()["time_fraction"].shape == (1,)
    assert _time_fractions(env) == [0.0, 0.25, 0.5, 0.75, 1.0]


def test_time_fraction_counts_over_clock_steps_and_then_stays_at_one():
    env = tasks.load("relocate_apple", seed=0, time_limit=6, observe_time=True, clock_steps=4)
    assert _time_fractions(env) == [0.0, 0.25, 0.5, 0.75, 1.0, 1.0, 1.0]


@pytest.mark.parametrize("clock_steps", [0, -5, 2.5])
def test_bad_clock_steps_are_rejected(clock_steps):
    with pytest.raises(ValueError, match="clock_steps must be a positive"):
        tasks.load("relocate_apple", clock_steps=clock_steps)


_TARGET = (0.1, 0.2, 0.3)


def _camera_with_target():
    """(a reset 40-step camera task with its target at _TARGET, the hold action)."""
    env = tasks.load("relocate_camera", seed=2, time_limit=40)
    env.reset()
    env.physics.bind(env.task.target_site).pos = _TARGET
    env.physics.forward()
    return env, hold_action(env)


@pytest.mark.parametrize("steps_at_target, success", [(25, False), (26, True)])
def test_success_counter(steps_at_target, success):
    env, hold = _camera_with_target()
    physics, task = env.physics, env.task
    flags = []
    for step in range(40):
        if step < steps_at_target:
            place_object(env, _TARGET)
        elif step == steps_at_target:
            place_object(env, (0.1, -0.1, 0.5))  # far from the target, falling
        timestep = env.step(hold)
        flags.append(task.goal_achieved(physics))
    assert timestep.last()
    assert flags[:steps_at_target] == [True] * steps_at_target
    assert not any(flags[steps_at_target:])
    assert task.goal_steps == steps_at_target
    assert task.episode_success is success


_AWAY = (-0.12, 0.25, 0.3)  # above the table, 0.25 m from the target


@pytest.mark.parametrize("at_target, held_away, outcome", [
    (0, 0, "no_lift"),  # never touched: it rests on the table
    (0, 1, "dropped"),  # lifted once, then falls to the table
    (0, 40, "missed_target"),  # held up all episode, never at the target
    (5, 1, "brief_at_target"),  # 5 steps at the target, then lost
    (40, 0, "success"),
])
def test_episode_outcome_names_the_stage_that_failed(at_target, held_away, outcome):
    env, hold = _camera_with_target()
    physics, task = env.physics, env.task
    for step in range(40):
        if step < at_target:
            place_object(env, _TARGET)
        elif step < at_target + held_away:
            place_object(env, _AWAY)
        timestep = env.step(hold)
    assert timestep.last()
    assert task.episode_outcome(physics) == outcome
    resting = task.prop.get_pose(physics)[0][2] < task.lift_threshold
    assert resting == (outcome in ("no_lift", "dropped", "brief_at_target"))
    env.reset()  # a new episode forgets the lift
    assert task.episode_outcome(physics) == "no_lift"


def test_initial_states_free_of_penetration(task_env):
    _, env = task_env
    task = env.task
    positions, targets = [], []
    for _ in range(10):
        env.reset()
        physics = env.physics
        prop_geoms = set(physics.bind(task.prop.collision_geoms).element_id)
        for contact in physics.data.contact[:physics.data.ncon]:
            if contact.geom1 in prop_geoms or contact.geom2 in prop_geoms:
                assert contact.dist >= 0, "object starts in penetration"
        obj, quat = task.prop.get_pose(physics)
        config = task.config
        assert config.object_x_range[0] <= obj[0] <= config.object_x_range[1]
        assert config.object_y_range[0] <= obj[1] <= config.object_y_range[1]
        assert obj[2] == pytest.approx(task.prop.rest_height + 0.001)
        np.testing.assert_allclose(quat[1:3], 0, atol=1e-12)  # yaw only
        target = physics.named.data.site_xpos["target"]
        assert np.all(target >= [-0.2, -0.2, 0.15]) and np.all(target <= [0.2, 0.2, 0.35])
        np.testing.assert_array_equal(physics.bind(task.hand.joints).qpos, 0.0)
        positions.append(obj.copy())
        targets.append(target.copy())
    assert len({tuple(p) for p in positions}) == 10 and len({tuple(t) for t in targets}) == 10


def test_object_rests_stably_for_two_seconds(task_env):
    _, env = task_env
    task = env.task
    for _ in range(2):
        env.reset()
        physics = env.physics
        hold = hold_action(env)
        start_pos, start_quat = [x.copy() for x in task.prop.get_pose(physics)]
        for _ in range(100):  # 100 x 0.01 s: drops its 1 mm clearance and settles
            env.step(hold)
        settled_pos, settled_quat = [x.copy() for x in task.prop.get_pose(physics)]
        for _ in range(100):  # the second second: at rest
            env.step(hold)
        pos, quat = task.prop.get_pose(physics)
        assert np.linalg.norm(pos - start_pos) < 0.002  # 1 mm placement clearance + contact
        assert _degrees_between(quat, start_quat) < 0.5
        assert pos[2] == pytest.approx(task.prop.rest_height, abs=0.001)
        # No creep: instantaneous velocities jitter (up to 0.03 rad/s for the apple in
        # soft contact), so the test is the pose's change over the whole second.
        assert np.linalg.norm(pos - settled_pos) < 1e-4
        assert _degrees_between(quat, settled_quat) < 0.1


def _degrees_between(quat, other) -> float:
    return 2 * np.degrees(np.arccos(min(1.0, abs(float(np.dot(quat, other))))))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises_before_physics(bad):
    env = tasks.load("relocate_flashlight", seed=0)
    env.reset()
    env.step(np.zeros(30))
    state = env.physics.get_state().copy()
    ctrl = env.physics.data.ctrl.copy()
    action = np.zeros(30)
    action[[4, 17]] = bad
    with pytest.raises(ValueError, match=r"non-finite joints action at indices \[4, 17\]"):
        env.step(action)
    np.testing.assert_array_equal(env.physics.get_state(), state)
    np.testing.assert_array_equal(env.physics.data.ctrl, ctrl)
    assert env.step(np.zeros(30)).mid()  # the episode goes on


def test_wrong_shape_action_raises():
    env = tasks.load("relocate_flashlight", seed=0)
    env.reset()
    with pytest.raises(ValueError, match=r"shape \(30,\), got \(24,\)"):
        env.step(np.zeros(24))


def test_actions_are_clipped_and_mapped_to_control_ranges():
    env = tasks.load("relocate_apple", seed=0)
    env.reset()
    ranges = env.task.hand.control_ranges(env.physics)
    env.step(np.full(30, 5.0))
    np.testing.assert_allclose(env.physics.data.ctrl, ranges[:, 1])
    env.step(-np.ones(30))
    np.testing.assert_allclose(env.physics.data.ctrl, ranges[:, 0])
    env.step(np.zeros(30))
    np.testing.assert_allclose(env.physics.data.ctrl, ranges.mean(axis=1))


@pytest.mark.parametrize("name", tasks.ALL)
def test_a_spinning_object_in_free_flight_does_not_gain_energy(name):
    """Explicit Euler inflates the spin of long thin bodies (a flung flashlight
    diverged within a second); the arena's implicitfast integrator must not."""
    env = tasks.load(name, seed=0, time_limit=100)
    env.reset()
    physics, prop = env.physics, env.task.prop
    prop.set_pose(physics, position=np.array([0.8, 0.0, 1.5]))  # beyond the table, high
    prop.set_velocity(physics, velocity=np.zeros(3),
                      angular_velocity=np.array([3.0, 90.0, 40.0]))
    physics.forward()

    def rotational_energy():
        body = physics.bind(tasks.relocate.mjcf.get_attachment_frame(prop.mjcf_model))
        omega = body.cvel[:3]  # world frame (a free joint's qvel is in the body frame)
        rotation = body.ximat.reshape(3, 3)  # principal axes in the world
        return 0.5 * float(np.sum(body.inertia * (rotation.T @ omega) ** 2))

    start = rotational_energy()
    hold = env.task.action_space.from_control(env.task.hand.home_control(physics))
    for _ in range(40):  # 0.4 s of free fall, nothing to touch
        env.step(hold)
    assert physics.data.ncon == 0 or prop.get_pose(physics)[0][2] > 0.5
    assert rotational_energy() <= start * 1.01


def test_contact_cone_reaches_the_solver():
    import mujoco
    counts = {}
    for cone, expected in (("pyramidal", mujoco.mjtCone.mjCONE_PYRAMIDAL),
                           ("elliptic", mujoco.mjtCone.mjCONE_ELLIPTIC)):
        env = tasks.load("relocate_camera", seed=0, contact_cone=cone)
        assert env.physics.model.opt.cone == expected
        env.reset()
        for _ in range(10):  # the camera drops its 1 mm clearance onto the table
            env.step(np.zeros(30))
        data = env.physics.data
        assert data.ncon > 0
        counts[cone] = (int(data.nefc), int(data.ncon))
    # Per condim-4 contact: a pyramid has 6 friction-cone rows, an ellipse 4.
    assert counts["pyramidal"][0] > counts["elliptic"][0]
    assert tasks.load("relocate_apple").task.config.contact_cone == "pyramidal"  # DAPG's


def test_unknown_contact_cone_is_rejected():
    with pytest.raises(ValueError, match="unknown contact_cone 'soft'; known: pyramidal"):
        tasks.load("relocate_apple", contact_cone="soft")
