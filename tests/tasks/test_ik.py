"""The IK in MuJoCo's arithmetic gives dm_control's answer where that one is defined
(full-rank Jacobians: the plans' five placing joints, with and without the palm's
orientation) and refuses a call without a target."""

import numpy as np
import pytest
from dm_control.utils import inverse_kinematics

from synergy_suite import tasks
from synergy_suite.tasks import ik, kinematics


@pytest.mark.parametrize("aim_orientation", [False, True], ids=["position", "pose"])
def test_the_ik_gives_dm_controls_answer_on_the_placing_joints(aim_orientation):
    env = tasks.load("relocate_flashlight", seed=0)
    env.reset()
    physics, hand = env.physics, env.task.hand
    names = [f"{hand.mjcf_model.model}/{j}" for j in kinematics.PLACING_JOINTS]
    rng = np.random.default_rng(0)
    converged = 0
    for _ in range(12):
        target = rng.uniform([-0.25, -0.3, 0.05], [0.25, 0.1, 0.3])
        quat = rng.normal(size=4) if aim_orientation else None
        kwargs = dict(target_pos=target, joint_names=names, tol=1e-4, max_steps=200,
                      target_quat=None if quat is None else quat / np.sqrt(quat @ quat))
        theirs = inverse_kinematics.qpos_from_site_pose(
            physics, hand.palm_site.full_identifier, **kwargs)
        ours = ik.qpos_from_site_pose(physics, hand.palm_site.full_identifier, **kwargs)
        np.testing.assert_allclose(ours.qpos, theirs.qpos, atol=1e-12)
        assert (ours.steps, ours.success) == (theirs.steps, theirs.success)
        assert ours.err_norm == pytest.approx(theirs.err_norm, abs=1e-12)
        converged += ours.success
    if not aim_orientation:  # random orientations are out of reach: those all stop
        assert converged >= 3  # some targets are reached, not only given up on


def test_the_ik_needs_a_target():
    env = tasks.load("relocate_apple", seed=0)
    with pytest.raises(ValueError, match="target position or a target quaternion"):
        ik.qpos_from_site_pose(env.physics, env.task.hand.palm_site.full_identifier)
