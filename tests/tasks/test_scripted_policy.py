"""The scripted relocation reference: it acts through every action space and succeeds."""

import dataclasses

import numpy as np
import pytest

from synergy_suite import evaluation, tasks
from synergy_suite.tasks import adroit, scripted_policy


def _evaluate(space, episodes, seed=0, name="relocate_apple"):
    env = tasks.load(name, seed=seed, action_space=space)
    policy = scripted_policy.ScriptedRelocatePolicy(env)
    return evaluation.evaluate(env, policy, episodes, progress=False)


@pytest.mark.parametrize("space", ["joints", "synergy_closure"])
def test_scripted_relocation_succeeds_on_the_apple(space):
    # Measured: 7 of the first 10 seeded episodes succeed in both spaces.
    result = _evaluate(space, 5)
    assert result.successes.sum() >= 3, result.goal_steps
    assert result.mean_return > 0  # lifted and carried: the Eq. 10 bonus outweighs -r_po


@pytest.mark.parametrize("space", sorted(tasks.ACTION_SPACES))
def test_scripted_rollouts_are_deterministic_for_a_seed(space):
    first, second = _evaluate(space, 2, seed=3), _evaluate(space, 2, seed=3)
    np.testing.assert_array_equal(first.returns, second.returns)
    np.testing.assert_array_equal(first.goal_steps, second.goal_steps)


@pytest.mark.parametrize("space", ["synergy", "pca"])
def test_most_open_synergy_is_more_open_than_the_centre(space):
    env = tasks.load("relocate_banana", seed=0, action_space=space)
    action_space = env.task.action_space
    width = np.diff(action_space.finger_ranges, axis=1)[:, 0]

    def flexion(synergy):
        return np.sum(np.abs(action_space.finger_targets(synergy)
                             - action_space.open_fingers) / width)

    best = scripted_policy.most_open_synergy(action_space, grid=3)
    assert best.shape == (action_space.synergy_size,)
    assert set(np.unique(best)) <= {-1.0, 0.0, 1.0}
    assert flexion(best) < flexion(np.zeros(action_space.synergy_size))


def test_plan_rejects_phases_out_of_order():
    with pytest.raises(ValueError, match="descend_at < close_at < carry_at"):
        scripted_policy.RelocatePlan(close_at=30, descend_at=45)


@pytest.mark.parametrize("fields", [dict(retries=-1), dict(lift_check=0),
                                    dict(lift_height=0.0)])
def test_plan_rejects_bad_retry_settings(fields):
    with pytest.raises(ValueError, match="retries must be >= 0"):
        scripted_policy.RelocatePlan(**fields)


def _attempt_starts(plan, episodes=1, seed=0, time_limit=400):
    env = tasks.load("relocate_apple", seed=seed, action_space="joints",
                     time_limit=time_limit)
    policy = scripted_policy.ScriptedRelocatePolicy(env, plan)
    starts, successes = [], []
    for _ in range(episodes):
        timestep = env.reset()
        while not timestep.last():
            timestep = env.step(policy(timestep))
        starts.append(policy.attempt_starts)
        successes.append(env.task.episode_success)
    return starts, successes


def test_a_grasp_that_never_closes_is_retried_until_the_retries_run_out():
    # closure 0: the fingers stay open, so no attempt lifts the apple.
    plan = scripted_policy.RelocatePlan(closure=0.0, retries=2)
    (starts,), _ = _attempt_starts(plan)
    period = plan.carry_at + plan.lift_check
    assert starts == (0, period, 2 * period)
    (single,), _ = _attempt_starts(dataclasses.replace(plan, retries=0))
    assert single == (0,)


def test_a_lifted_object_is_not_grasped_again():
    starts, successes = _attempt_starts(scripted_policy.RelocatePlan(retries=3), episodes=4)
    assert any(successes), starts
    for episode_starts, success in zip(starts, successes):
        if success:
            assert episode_starts == (0,)


def _hover_error(plan, steps=30, name="relocate_apple"):
    """|goal - q| of the arm joints after hovering `steps` steps (before any contact)."""
    env = tasks.load(name, seed=1, action_space="joints")
    policy = scripted_policy.ScriptedRelocatePolicy(env, plan)
    timestep = env.reset()
    for _ in range(steps):
        timestep = env.step(policy(timestep))
    return np.abs(policy._goal - env.physics.bind(env.task.hand.arm_joints).qpos)


def test_gravity_compensation_removes_the_arms_sag():
    tilt = adroit.ARM_JOINTS.index("ARRx")
    sagging = _hover_error(scripted_policy.RelocatePlan())
    compensated = _hover_error(scripted_policy.RelocatePlan(gravity_compensation=True))
    # Without it the hand hangs tilted about ARRx (measured: 0.07 rad below its goal
    # at the end of the ramp); with it the tilt is gone and no joint is worse off.
    assert sagging[tilt] > 0.03, sagging
    assert compensated[tilt] < sagging[tilt] / 20, compensated
    assert compensated.max() < 0.02, compensated


def test_grasp_depth_lowers_only_the_grasp_point():
    points = []
    for depth in (0.0, 0.02):
        env = tasks.load("relocate_banana", seed=2, action_space="joints")  # same episode
        policy = scripted_policy.ScriptedRelocatePolicy(
            env, scripted_policy.RelocatePlan(grasp_depth=depth))
        policy(env.reset())
        points.append(policy._grasp_point)
    np.testing.assert_allclose(points[0] - points[1], [0.0, 0.0, 0.02], atol=1e-12)


def test_turned_set_back_moves_linearly_with_the_turn_and_needs_a_grasp_aligned_plan():
    plan = scripted_policy.RelocatePlan(set_back=0.06, align_yaw=True, turned_set_back=-0.02)
    for turn, expected in ((0.0, 0.06), (np.pi / 4, 0.02), (-np.pi / 4, 0.02),
                           (np.pi / 2, -0.02), (2.0, -0.02)):
        assert plan.set_back_at(turn) == pytest.approx(expected)
    assert scripted_policy.RelocatePlan(set_back=0.06).set_back_at(1.0) == 0.06
    with pytest.raises(ValueError, match="turned_set_back .* needs a grasp-aligned plan"):
        scripted_policy.RelocatePlan(turned_set_back=-0.02)


def test_turned_set_back_moves_the_grasp_point_along_the_hands_turn():
    def grasp_point(plan, seed):
        env = tasks.load("relocate_flashlight", seed=seed, action_space="joints")
        policy = scripted_policy.ScriptedRelocatePolicy(env, plan)
        policy(env.reset())
        turn = scripted_policy.grasp_yaw(env.task.prop.get_pose(env.physics)[1])
        return policy._grasp_point, policy._fixed["ARRy"], turn

    aligned = scripted_policy.RelocatePlan.grasp_aligned("flashlight")
    turned = scripted_policy.RelocatePlan.grasp_aligned("flashlight", turned_set_back=-0.02)
    def direction(yaw):  # from the grasp centre to the point the hand is set back to
        return np.array([np.sin(yaw), -np.cos(yaw), 0.0])

    for seed in range(4):  # the same episode under both plans
        (before, yaw, turn), (after, yaw_after, _) = grasp_point(aligned, seed), grasp_point(
            turned, seed)
        center = before - aligned.set_back * direction(yaw)
        np.testing.assert_allclose(after, center + turned.set_back_at(turn) * direction(
            yaw_after), atol=1e-9)
        assert turned.set_back_at(turn) < aligned.set_back - 0.01 * abs(turn) / (np.pi / 2)
