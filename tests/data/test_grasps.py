"""The grasp synthesizer, for real on the apple (a few attempts)."""

import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.data import grasps, set_back
from synergy_suite.tasks import adroit

APPLE_BAND = (0.03, 0.05)  # m, the set-back band of the apple's shipped grasp data


@pytest.fixture(scope="module")
def apple():
    env = tasks.load("relocate_apple", seed=0, time_limit=100000)
    env.reset()
    return env, grasps.densified_mesh(env.task.prop)


@pytest.fixture(scope="module")
def kept(apple):
    env, mesh = apple
    sampler = set_back.sampler(APPLE_BAND)
    records = [grasps.attempt(env, seed, sampler, mesh=mesh) for seed in range(12)]
    return [r for r in records if r is not None]


def test_some_attempts_hold_and_records_are_well_formed(apple, kept):
    env, mesh = apple
    assert len(kept) >= 2  # 40 % of attempts hold on the apple (measured over 20)
    ranges = env.physics.bind(env.task.hand.joints[8:]).range
    # Joint limits are soft constraints: pressed by the grasp, a finger can sit a
    # little past one (measured: LFJ4 0.022 rad below its limit, seed 5, MuJoCo 4.1.0).
    slack = 0.05
    for record in kept:
        assert record.joint_angles.shape == (len(adroit.FINGER_JOINTS),)
        assert np.all(record.joint_angles >= ranges[:, 0] - slack)
        assert np.all(record.joint_angles <= ranges[:, 1] + slack)
        assert record.contact_map.shape == (len(mesh.vertices),)
        assert 0.0 <= record.contact_map.min() and record.contact_map.max() <= 1.0
        assert len(record.contact_points) >= 2


def test_an_attempts_outcome_names_the_stage_that_lost_it(apple, kept):
    env, mesh = apple
    sampler = set_back.sampler(APPLE_BAND)
    results = [grasps.attempt_outcome(env, seed, sampler, mesh=mesh) for seed in range(12)]
    assert all(outcome in grasps.OUTCOMES for _, outcome in results)
    # Kept exactly where attempt() keeps, with the same record.
    assert [r.seed for r, outcome in results if outcome == "kept"] == [r.seed for r in kept]
    assert all((record is None) == (outcome != "kept") for record, outcome in results)
    np.testing.assert_array_equal(next(r for r, _ in results if r is not None).contact_map,
                                  kept[0].contact_map)
    assert {o for _, o in results} - {"kept"}  # some of the apple's attempts fail (60 %)


def test_records_keep_the_commands_that_held_the_grasp(apple, kept):
    env, _ = apple
    ranges = env.task.hand.control_ranges(env.physics)[8:]
    for record in kept:
        assert record.finger_commands.shape == (len(adroit.FINGER_JOINTS),)
        assert np.all(record.finger_commands >= ranges[:, 0])
        assert np.all(record.finger_commands <= ranges[:, 1])
        # The squeeze: the servos of the closing fingers aim past where they stopped.
        flexion = [adroit.FINGER_JOINTS.index(f"{f}J2") for f in ("FF", "MF")]
        assert np.all(record.finger_commands[flexion] > record.joint_angles[flexion] + 0.1)


def test_records_keep_the_pre_shape_the_closing_passed_before_contact(apple, kept):
    env, _ = apple
    ranges = env.task.hand.control_ranges(env.physics)[8:]
    open_hand = env.task.hand.home_control(env.physics)[8:]
    flexion = [adroit.FINGER_JOINTS.index(f"{f}J2") for f in ("FF", "MF")]
    for record in kept:
        assert record.pre_shape.shape == (len(adroit.FINGER_JOINTS),)
        assert np.all(record.pre_shape >= ranges[:, 0]) and np.all(record.pre_shape <= ranges[:, 1])
        # On the way from the open hand to the grasp: no further than the commands held.
        assert np.all(record.pre_shape[flexion] >= open_hand[flexion])
        assert np.all(record.pre_shape[flexion] < record.finger_commands[flexion])


def test_the_closing_holds_nothing_random(apple):
    # Two attempts that meet the object alike close alike: only the placement is drawn.
    sampler = grasps.GraspSampler()
    drawn = sampler.sample(np.random.default_rng(0))
    assert set(drawn) == {"yaw", "set_back", "height", "wrist", "precision"}


def test_holding_with_the_angles_replays_the_same_grasp(apple, kept):
    env, mesh = apple
    sampler = set_back.sampler(APPLE_BAND)
    with pytest.raises(ValueError, match="hold_with must be one of"):
        grasps.attempt(env, kept[0].seed, sampler, mesh=mesh, hold_with="squeeze")
    # Up to the lift the attempt is the same, so a grasp that still holds records
    # the same angles and commands (21 of 25 apple grasps still hold, results/hold_check.md).
    held = 0
    for record in kept:
        again = grasps.attempt(env, record.seed, sampler, mesh=mesh, hold_with="angles")
        if again is not None:
            held += 1
            np.testing.assert_array_equal(again.joint_angles, record.joint_angles)
            np.testing.assert_array_equal(again.finger_commands, record.finger_commands)
    assert held >= 1


def test_contact_map_is_high_where_the_hand_touches(kept, apple):
    _, mesh = apple
    record = kept[0]
    tree_distance = np.array([np.min(np.linalg.norm(mesh.vertices - p, axis=1))
                              for p in record.contact_points])
    assert np.all(tree_distance < 0.01)  # contact points lie on the object surface
    near = [np.argmin(np.linalg.norm(mesh.vertices - p, axis=1)) for p in record.contact_points]
    assert np.median(record.contact_map[near]) > 0.75
    assert np.mean(record.contact_map > 0.75) < 0.5  # only part of the surface is touched


def test_an_attempt_is_deterministic_for_its_seed(apple, kept):
    env, mesh = apple
    sampler = set_back.sampler(APPLE_BAND)
    again = grasps.attempt(env, kept[0].seed, sampler, mesh=mesh)
    np.testing.assert_array_equal(again.joint_angles, kept[0].joint_angles)
    np.testing.assert_array_equal(again.finger_commands, kept[0].finger_commands)
    np.testing.assert_array_equal(again.pre_shape, kept[0].pre_shape)
    np.testing.assert_array_equal(again.contact_map, kept[0].contact_map)


def test_contact_values_fade_within_centimetres():
    values = grasps.contact_values(np.array([-0.001, 0.0, 0.005, 0.01, 0.03]))
    assert values[0] == values[1] == 1.0
    assert 0.5 < values[2] < 0.8 and values[4] < 0.03


def test_a_hand_placed_in_a_tall_object_is_raised_just_clear_of_it(tmp_path):
    import trimesh
    from synergy_suite.tasks import kinematics, mesh_object
    path = tmp_path / "tower.stl"
    trimesh.creation.box(extents=(0.05, 0.05, 0.16)).export(path)
    env = tasks.load(mesh_object.MeshObject.describe(path), seed=0, time_limit=100)
    env.reset()
    physics, hand, prop = env.physics, env.task.hand, env.task.prop
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    prop.set_pose(physics, position=np.array([0.0, 0.05, prop.rest_height + 0.001]),
                  quaternion=quat)
    physics.forward()
    centre = prop.get_pose(physics)[0].copy()
    top = centre[2] + kinematics.top_above_centre(prop, quat)
    assert top == pytest.approx(centre[2] + 0.08, abs=1e-6)
    target = centre + np.array([0.0, -0.02, 0.0])
    kinematics.place_grasp_point(physics, hand, target)
    assert kinematics.object_penetrated(physics, prop)  # the palm starts in the tower
    q = grasps._clear_placement(physics, hand, prop, target, top)
    assert q is not None and not kinematics.object_penetrated(physics, prop)
    raised = np.array(physics.bind(hand.palm_site).xpos)
    assert raised[2] > target[2] + kinematics.RAISE_STEP
    np.testing.assert_allclose(raised[:2], target[:2], atol=0.005)  # straight up
    kinematics.place_grasp_point(physics, hand, raised - [0.0, 0.0, kinematics.RAISE_STEP])
    assert kinematics.object_penetrated(physics, prop)  # one step lower is not clear
    # Never above the object's top: where that does not clear, no placement.
    assert grasps._clear_placement(physics, hand, prop, target, top=target[2]) is None
