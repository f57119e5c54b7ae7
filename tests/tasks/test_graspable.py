"""Every paper object can be picked up by the hand: a scripted top grasp lifts it.

The object lies with its long axis across the fingers (yaw 0: the meshes are
built along x). Set-backs were found by a small search (0.02-0.065 m); the
point is that a grasp exists, the synthesizer will find many.
"""

import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.tasks import scripted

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
    lifted = scripted.top_grasp_and_lift(env, scripted.TopGrasp(
        set_back=SET_BACK[object_name], closure=1.0 if object_name in (
            "flashlight", "camera", "hammer") else 0.9))
    assert lifted > 0.12, f"{name}: rose {lifted:.3f} m"  # held for 1 s after the lift
    palm = env.physics.bind(env.task.hand.palm_site).xpos
    assert np.linalg.norm(palm - prop.get_pose(env.physics)[0]) < 0.05  # still in hand


def test_without_fingers_closing_nothing_is_lifted():
    env = tasks.load("relocate_apple", seed=0, time_limit=1000)
    env.reset()
    assert scripted.top_grasp_and_lift(env, scripted.TopGrasp(closure=0.0)) < 0.01
