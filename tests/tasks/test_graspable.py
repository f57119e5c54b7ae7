"""Every paper object can be picked up by the hand: a scripted top grasp lifts it.

The object lies with its long axis across the fingers (yaw 0: the meshes are
built along x). Set-backs were found by a small search (0.02-0.065 m); the
point is that a grasp exists, the synthesizer will find many.
"""

import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.tasks import kinematics

SET_BACK = {"apple": 0.02, "banana": 0.035, "flashlight": 0.05, "camera": 0.065,
            "lightbulb": 0.02, "hammer": 0.065}


@pytest.mark.parametrize("name", tasks.ALL)
def test_scripted_top_grasp_lifts_the_object(name):
    env = tasks.load(name, seed=0, time_limit=1000)
    env.reset()
    prop = env.task.prop
    prop.set_pose(env.physics, position=np.array([0.0, 0.05, prop.rest_height + 0.001]),
                  quaternion=np.array([1.0, 0.0, 0.0, 0.0]))
    env.physics.forward()
    object_name = name.split("_", 1)[1]
    lifted = kinematics.top_grasp_and_lift(env, kinematics.TopGrasp(
        set_back=SET_BACK[object_name], closure=1.0 if object_name in (
            "flashlight", "camera", "hammer") else 0.9))
    assert lifted > 0.12, f"{name}: rose {lifted:.3f} m"  # held for 1 s after the lift
    palm = env.physics.bind(env.task.hand.palm_site).xpos
    assert np.linalg.norm(palm - prop.get_pose(env.physics)[0]) < 0.05  # still in hand


def test_without_fingers_closing_nothing_is_lifted():
    env = tasks.load("relocate_apple", seed=0, time_limit=1000)
    env.reset()
    assert kinematics.top_grasp_and_lift(env, kinematics.TopGrasp(closure=0.0)) < 0.01


def test_the_arm_solver_poses_the_wrist_it_is_given_and_refuses_other_joints():
    env = tasks.load("relocate_hammer", seed=0)
    env.reset()
    hand = env.task.hand
    before = env.physics.data.qpos.copy()
    target = env.task.prop.get_pose(env.physics)[0] + [0.0, -0.08, 0.08]
    joints = ("ARTx", "ARTz", "ARRx", "ARRz")
    for wrist in (0.0, -0.4):
        q = kinematics.solve_arm(env.physics, hand, target, joints,
                               {"ARRy": 0.0, "WRJ1": wrist})
        # The reach is measured with the same wrist: a turned wrist moves the palm.
        assert kinematics.reach_error(env.physics, hand, q, target, {"WRJ1": wrist}) < 1e-3
        if wrist:
            assert kinematics.reach_error(env.physics, hand, q, target) > 0.02
    np.testing.assert_array_equal(env.physics.data.qpos, before)  # physics untouched
    with pytest.raises(ValueError, match=r"\['FFJ0'\] are neither arm nor wrist joints"):
        kinematics.solve_arm(env.physics, hand, target, joints, {"FFJ0": 0.1})
