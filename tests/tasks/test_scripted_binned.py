"""The yaw-binned teacher: one scripted plan per sector of the object's initial yaw."""

import math

import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.agents.npg import acting
from synergy_suite.tasks import experts, scripted_binned, scripted_lookahead, scripted_policy

_GOOD = scripted_policy.RelocatePlan(gravity_compensation=True)
_OTHER = scripted_policy.RelocatePlan(gravity_compensation=True, closure=0.3, hover=0.12)


@pytest.mark.parametrize("yaw,bins,expected", [
    (-math.pi, 8, 0), (-math.pi + 1e-9, 8, 0), (-3 * math.pi / 4 - 1e-9, 8, 0),
    (-3 * math.pi / 4 + 1e-9, 8, 1), (0.0, 8, 4), (math.pi - 1e-9, 8, 7),
    (math.pi, 8, 0), (0.3, 1, 0), (-0.1, 2, 0), (0.1, 2, 1)])
def test_yaw_bins_cut_the_full_turn_into_equal_sectors_from_minus_pi(yaw, bins, expected):
    assert scripted_binned.yaw_bin(yaw, bins) == expected


def test_a_binned_plan_needs_plans_and_choices_among_them():
    with pytest.raises(ValueError, match="needs plans"):
        scripted_binned.YawBinnedPlan((), (0,))
    with pytest.raises(ValueError, match="needs plans"):
        scripted_binned.YawBinnedPlan((_GOOD,), ())
    with pytest.raises(ValueError, match=r"choose plans \[2\]; there are 2"):
        scripted_binned.YawBinnedPlan((_GOOD, _OTHER), (0, 2))
    assert scripted_binned.YawBinnedPlan((_GOOD, _OTHER), (1, 0, 0)).bins == 3


def test_each_episode_follows_the_plan_of_its_initial_yaw_bin():
    env = tasks.load("relocate_camera", action_space="joints", time_limit=12)
    binned = scripted_binned.YawBinnedPlan((_GOOD, _OTHER), (0, 1, 1, 0))
    policy = experts.make_expert(env, binned)
    assert isinstance(policy, scripted_binned.YawBinnedPolicy)
    used = set()
    for seed in range(8):
        acting.seed_environment(env, seed)
        timestep = env.reset()
        yaw = scripted_policy.object_yaw(env.task.prop.get_pose(env.physics)[1])
        expected_index = binned.choice[scripted_binned.yaw_bin(yaw, 4)]
        reference = scripted_policy.ScriptedRelocatePolicy(env, binned.plans[expected_index])
        first = True
        while not timestep.last():
            action = policy(timestep)
            np.testing.assert_allclose(action, reference(timestep), atol=1e-12)
            assert not first or policy.plan_index == expected_index
            first = False
            timestep = env.step(action)
        used.add(expected_index)
    assert used == {0, 1}  # both plans ran: the check compared different actions


def test_experts_are_made_for_every_kind_of_plan():
    env = tasks.load("relocate_apple", action_space="joints", time_limit=10)
    assert isinstance(experts.make_expert(env), scripted_policy.ScriptedRelocatePolicy)
    assert isinstance(experts.make_expert(env, _GOOD), scripted_policy.ScriptedRelocatePolicy)
    simulator = tasks.load("relocate_apple", action_space="joints", time_limit=10)
    assert isinstance(experts.make_expert(
        env, scripted_lookahead.PlanSequence((_GOOD,)), simulator),
        scripted_lookahead.LookaheadPolicy)
    with pytest.raises(TypeError, match="not a scripted plan: dict"):
        experts.make_expert(env, {"closure": 0.9})
