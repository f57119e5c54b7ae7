"""The scripted relocation reference: it acts through every action space and succeeds."""

import dataclasses

import mujoco
import numpy as np
import pytest

from synergy_suite import evaluation, tasks
from synergy_suite.experts import plans
from synergy_suite.tasks import adroit, kinematics

HAMMER_SET_BACK = 0.07  # m, the middle of the band of the hammer's shipped grasp data


def _evaluate(space, episodes, seed=0, name="relocate_apple"):
    env = tasks.load(name, seed=seed, action_space=space)
    policy = plans.ScriptedRelocatePolicy(env)
    return evaluation.evaluate(env, policy, episodes, progress=False)


@pytest.mark.parametrize("space", ["joints", "synergy_grip"])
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

    best = plans.most_open_synergy(action_space, grid=3)
    assert best.shape == (action_space.synergy_size,)
    assert set(np.unique(best)) <= {-1.0, 0.0, 1.0}
    assert flexion(best) < flexion(np.zeros(action_space.synergy_size))


def test_plan_rejects_phases_out_of_order():
    with pytest.raises(ValueError, match="descend_at < close_at < carry_at"):
        plans.RelocatePlan(close_at=30, descend_at=45)


@pytest.mark.parametrize("grip", [-0.5, 1.5])
def test_plan_rejects_a_grip_outside_r_of_z_to_the_squeeze(grip):
    with pytest.raises(ValueError, match="grip must lie in"):
        plans.RelocatePlan(grip=grip)


@pytest.mark.parametrize("grip", [0.0, 0.5, 1.0])
def test_a_grip_plan_opens_the_hand_then_closes_to_its_grip(grip):
    env = tasks.load("relocate_apple", seed=0, action_space="synergy_grip", time_limit=120)
    plan = plans.RelocatePlan(grip=grip)
    policy = plans.ScriptedRelocatePolicy(env, plan)
    timestep, grips = env.reset(), []
    while not timestep.last():
        action = policy(timestep)
        grips.append(action[env.task.action_space.synergy_size - 1])
        timestep = env.step(action)
    assert grips[plan.close_at - 1] == -1.0  # the open hand until the fingers close
    assert grips[plan.carry_at - 1] == pytest.approx(grip)
    assert grips[-1] == pytest.approx(grip)
    assert np.all(np.diff(grips) >= -1e-12)


@pytest.mark.parametrize("fields", [dict(retries=-1), dict(lift_check=0),
                                    dict(lift_height=0.0)])
def test_plan_rejects_bad_retry_settings(fields):
    with pytest.raises(ValueError, match="retries must be >= 0"):
        plans.RelocatePlan(**fields)


def _attempt_starts(plan, episodes=1, seed=0, time_limit=400):
    env = tasks.load("relocate_apple", seed=seed, action_space="joints",
                     time_limit=time_limit)
    policy = plans.ScriptedRelocatePolicy(env, plan)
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
    plan = plans.RelocatePlan(closure=0.0, retries=2)
    (starts,), _ = _attempt_starts(plan)
    period = plan.carry_at + plan.lift_check
    assert starts == (0, period, 2 * period)
    (single,), _ = _attempt_starts(dataclasses.replace(plan, retries=0))
    assert single == (0,)


def test_a_lifted_object_is_not_grasped_again():
    starts, successes = _attempt_starts(plans.RelocatePlan(retries=3), episodes=4)
    assert any(successes), starts
    for episode_starts, success in zip(starts, successes):
        if success:
            assert episode_starts == (0,)


def _hover_error(plan, steps=30, name="relocate_apple"):
    """|goal - q| of the arm joints after hovering `steps` steps (before any contact)."""
    env = tasks.load(name, seed=1, action_space="joints")
    policy = plans.ScriptedRelocatePolicy(env, plan)
    timestep = env.reset()
    for _ in range(steps):
        timestep = env.step(policy(timestep))
    return np.abs(policy._goal - env.physics.bind(env.task.hand.arm_joints).qpos)


def test_gravity_compensation_removes_the_arms_sag():
    tilt = adroit.ARM_JOINTS.index("ARRx")
    sagging = _hover_error(plans.RelocatePlan())
    compensated = _hover_error(plans.RelocatePlan(gravity_compensation=True))
    # Without it the hand hangs tilted about ARRx (measured: 0.07 rad below its goal
    # at the end of the ramp); with it the tilt is gone and no joint is worse off.
    assert sagging[tilt] > 0.03, sagging
    assert compensated[tilt] < sagging[tilt] / 20, compensated
    assert compensated.max() < 0.02, compensated


def test_grasp_depth_lowers_only_the_grasp_point():
    points = []
    for depth in (0.0, 0.02):
        env = tasks.load("relocate_banana", seed=2, action_space="joints")  # same episode
        policy = plans.ScriptedRelocatePolicy(
            env, plans.RelocatePlan(grasp_depth=depth))
        policy(env.reset())
        points.append(policy._grasp_point)
    np.testing.assert_allclose(points[0] - points[1], [0.0, 0.0, 0.02], atol=1e-12)


def _tower_env(tmp_path):
    import trimesh
    from synergy_suite.tasks import mesh_object
    path = tmp_path / "tower.stl"  # 16 cm tall: the palm, aimed at its centre, lies in it
    trimesh.creation.box(extents=(0.05, 0.05, 0.16)).export(path)
    return tasks.load(mesh_object.MeshObject.describe(path), seed=1, time_limit=100)


@pytest.mark.parametrize("align_yaw", [False, True])
def test_a_clear_placement_raises_the_grasp_point_until_the_hand_is_out_of_the_object(
        tmp_path, align_yaw):
    env = _tower_env(tmp_path)
    task, points = env.task, {}
    for clear in (False, True):
        plan = plans.RelocatePlan(align_yaw=align_yaw, clear_placement=clear)
        policy = plans.ScriptedRelocatePolicy(env, plan)
        env.random_state.seed(1)  # the same episode for both
        policy(env.reset())
        physics = env.physics
        points[clear] = policy._grasp_point
        q = policy._solve(policy._grasp_point, policy._placing)
        wrist = {"WRJ1": policy._wrist_turn, "WRJ0": policy._home[7]}
        assert kinematics.arm_penetrates(physics, task.hand, task.prop, q, wrist) != clear
    raised = points[True] - points[False]
    np.testing.assert_allclose(raised[:2], 0.0, atol=1e-12)  # straight up, whole steps
    steps = raised[2] / kinematics.RAISE_STEP
    assert steps >= 1 and steps == pytest.approx(round(steps), abs=1e-9)
    top = task.prop.get_pose(physics)[0][2] + kinematics.top_above_centre(
        task.prop, task.prop.get_pose(physics)[1])
    assert points[True][2] <= top + 1e-12


def test_a_clear_placement_leaves_a_clear_grasp_point_where_it_is():
    env = tasks.load("relocate_banana", seed=2, action_space="joints")  # lies low: clear
    points = []
    for clear in (False, True):
        policy = plans.ScriptedRelocatePolicy(env, plans.RelocatePlan(clear_placement=clear))
        env.random_state.seed(2)
        policy(env.reset())
        points.append(policy._grasp_point)
    np.testing.assert_array_equal(points[0], points[1])


def test_raised_until_clear_stops_at_the_top():
    heights = []

    def never(point):
        heights.append(point[2])
        return False
    assert kinematics.raised_until_clear([0.0, 0.0, 0.1], 0.112, never) is None
    np.testing.assert_allclose(heights, [0.1, 0.105, 0.11, 0.112])
    np.testing.assert_array_equal(
        kinematics.raised_until_clear([0.0, 0.0, 0.1], 0.2, lambda p: True), [0.0, 0.0, 0.1])


@pytest.mark.parametrize("field", ["wrist_turn", "level_turn", "world_set_back"])
def test_turn_options_need_a_grasp_aligned_plan(field):
    with pytest.raises(ValueError, match=f"{field} .* needs a grasp-aligned plan"):
        plans.RelocatePlan(**{field: True})


def _first_plan(plan, seed, name="relocate_hammer"):
    """The policy of `plan` after planning the first attempt of episode `seed`, and the
    full turn that episode's object asks for."""
    env = tasks.load(name, seed=seed, action_space="synergy")
    policy = plans.ScriptedRelocatePolicy(env, plan)
    policy.first_action = policy(env.reset())
    return env, policy, kinematics.grasp_yaw(env.task.prop.get_pose(env.physics)[1])


def _palm_axes(env, policy):
    """The palm site's rotation matrix at the policy's arm goal and wrist turn."""
    quaternion = kinematics.palm_quaternion(env.physics, env.task.hand, policy._goal,
                                          {"WRJ1": policy._wrist_turn})
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, quaternion)
    return rotation.reshape(3, 3)


def test_wrist_turn_gives_wrj1_what_its_range_allows_and_arry_the_rest():
    plan = plans.RelocatePlan.grasp_aligned(HAMMER_SET_BACK, wrist_turn=True)
    low, high = None, None
    for seed in range(6):
        env, policy, full = _first_plan(plan, seed)
        low, high = env.task.hand.control_ranges(env.physics)[6]
        turn = policy._fixed["ARRy"] + policy._fixed["WRJ1"]
        fraction = turn / full
        assert any(np.isclose(fraction, f) for f in np.linspace(0, 1, plan.yaw_steps + 1))
        assert policy._wrist_turn == policy._fixed["WRJ1"] == pytest.approx(
            np.clip(turn, low, high))
        # The servo follows: WRJ1 reaches its turn while the hand hovers (measured:
        # within 0.041 rad at its -0.524 limit).
        timestep = env.step(policy.first_action)
        for _ in range(40):
            timestep = env.step(policy(timestep))
        wrist = env.physics.bind(env.task.hand.joints[6]).qpos[0]
        assert wrist == pytest.approx(policy._wrist_turn, abs=0.06)
    assert low < 0 < high


def test_level_turn_turns_the_palm_about_the_vertical_only_and_further_than_arry():
    plain = plans.RelocatePlan.grasp_aligned(HAMMER_SET_BACK, gravity_compensation=True)
    level = dataclasses.replace(plain, level_turn=True, wrist_turn=True, world_set_back=True)
    reached = []
    for seed in range(6):  # the same episodes under both plans
        env, policy, full = _first_plan(level, seed)
        axes = _palm_axes(env, policy)
        unturned = np.empty(9)
        mujoco.mju_quat2Mat(unturned, policy._unturned_palm(
            policy._grasp_point + [0.0, 0.0, level.hover], policy._placing))
        unturned = unturned.reshape(3, 3)
        # Turned about the vertical: each palm axis keeps its height, its heading turns.
        np.testing.assert_allclose(axes[2], unturned[2], atol=0.01)
        heading = np.arctan2(axes[1, 0], axes[0, 0]) - np.arctan2(unturned[1, 0],
                                                                   unturned[0, 0])
        assert heading == pytest.approx(policy._level_turn, abs=np.deg2rad(1.0))
        _, plain_policy, _ = _first_plan(plain, seed)
        reached.append((abs(policy._level_turn), abs(plain_policy._fixed["ARRy"])))
    # Measured on these six episodes: level turns of 34, 37, 34 and -63 degrees where
    # ARRy alone turns 17, 18, 23 and -42, the same in the other two.
    assert all(level_turn >= plain_turn - 1e-9 for level_turn, plain_turn in reached)
    assert sum(level_turn > plain_turn + 0.2 for level_turn, plain_turn in reached) >= 3


def test_world_set_back_sets_the_grasp_point_straight_behind_the_object():
    aligned = plans.RelocatePlan.grasp_aligned(HAMMER_SET_BACK, level_turn=True)
    world = dataclasses.replace(aligned, world_set_back=True)
    for seed in range(3):  # the same episode under both plans
        _, turned, _ = _first_plan(aligned, seed)
        _, straight, _ = _first_plan(world, seed)
        yaw = turned._level_turn
        center = turned._grasp_point - aligned.set_back * np.array(
            [np.sin(yaw), -np.cos(yaw), 0.0])
        np.testing.assert_allclose(straight._grasp_point,
                                   center + [0.0, -aligned.set_back, 0.0], atol=1e-9)


def test_a_level_turn_lifts_the_hammer_where_arry_alone_fails():
    # Measured with the shipped hammer bundle and the grip and grasp synergy its seed-0
    # grip-space teacher chose, the object put 5 cm ahead and turned 90 degrees, elliptic
    # cones: the level turn relocates it, the plain grasp-aligned plan does not (nor at
    # 30 degrees; at -60, -30 and 60 both plans do as well as each other).
    plain = plans.RelocatePlan.grasp_aligned(
        HAMMER_SET_BACK, gravity_compensation=True, grasp_synergy=(0.0, -1.0, -1.0, 0.0),
        grip=1.0)
    level = dataclasses.replace(plain, level_turn=True, wrist_turn=True,
                                world_set_back=True)
    outcomes = []
    for plan in (plain, level):
        env = tasks.load("relocate_hammer", seed=0, action_space="synergy_grip",
                         contact_cone="elliptic")
        policy = plans.ScriptedRelocatePolicy(env, plan)
        timestep = env.reset()
        height = env.task.prop.get_pose(env.physics)[0][2]
        yaw = np.deg2rad(90.0)
        env.task.prop.set_pose(env.physics, position=[0.0, 0.05, height],
                               quaternion=[np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
        env.physics.forward()
        while not timestep.last():
            timestep = env.step(policy(timestep))
        outcomes.append(env.task.episode_success)
    assert outcomes == [False, True]
