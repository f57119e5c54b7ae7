"""Plan overrides: FIELD=VALUE texts checked against RelocatePlan, applied to every kind of plan."""

import re

import numpy as np
import pytest

from synergy_suite import evaluation, tasks
from synergy_suite.tasks import experts, scripted_binned, scripted_lookahead, scripted_policy


def test_overrides_parse_to_the_plans_own_types():
    overrides = experts.parse_plan_overrides([
        "hover=0.05", "close_at = 80", "align_yaw=True", "set_back=-1",
        "grasp_synergy=(-1, 1, 0.5, 0)", "approach_wrist=None"])
    assert overrides == {"hover": 0.05, "close_at": 80, "align_yaw": True, "set_back": -1.0,
                         "grasp_synergy": (-1.0, 1.0, 0.5, 0.0), "approach_wrist": None}
    assert isinstance(overrides["set_back"], float)
    plan = experts.override_plan(scripted_policy.RelocatePlan(), overrides)
    assert (plan.hover, plan.close_at, plan.grasp_synergy) == (0.05, 80, (-1.0, 1.0, 0.5, 0.0))
    assert plan.carry_at == scripted_policy.RelocatePlan().carry_at  # the rest untouched
    text = experts.describe_overrides(overrides)
    assert experts.parse_plan_overrides(text.split(" ")) == overrides  # re-enterable
    assert experts.override_plan(plan, {}) is plan


@pytest.mark.parametrize("text,message", [
    ("hover", "is not FIELD=VALUE"),
    ("=3", "is not FIELD=VALUE"),
    ("hovr=0.1", "no plan field 'hovr'; known: set_back, hover"),
    ("hover=low", "'low' is not a Python literal"),
    ("hover=1e999", "hover takes a finite number"),
    ("hover=True", "hover takes a finite number"),
    ("close_at=80.5", "close_at takes an integer"),
    ("align_yaw=1", "align_yaw takes True or False"),
    ("grasp_synergy=()", "grasp_synergy takes a tuple of finite numbers or None"),
    ("grasp_synergy=(0, 'a')", "grasp_synergy takes a tuple"),
    ("hover=None", "hover takes a finite number"),
])
def test_bad_overrides_are_refused_with_the_field_named(text, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        experts.parse_plan_overrides([text])


def test_an_override_given_twice_or_breaking_the_plan_is_refused():
    with pytest.raises(ValueError, match="hover is given twice"):
        experts.parse_plan_overrides(["hover=0.1", "hover=0.2"])
    with pytest.raises(ValueError, match="need 0 < descend_at < close_at < carry_at"):
        experts.override_plan(scripted_policy.RelocatePlan(), {"close_at": 20})
    with pytest.raises(TypeError, match="not a scripted plan: dict"):
        experts.override_plan({"hover": 0.1}, {"hover": 0.05})


def test_overrides_reach_every_plan_of_a_binned_plan_and_a_sequence():
    first = scripted_policy.RelocatePlan(closure=0.3)
    second = scripted_policy.RelocatePlan(hover=0.12)
    binned = experts.override_plan(scripted_binned.YawBinnedPlan((first, second), (1, 0)),
                                   {"grasp_depth": 0.02})
    assert [p.grasp_depth for p in binned.plans] == [0.02, 0.02]
    assert binned.choice == (1, 0) and binned.plans[0].closure == 0.3
    sequence = experts.override_plan(scripted_lookahead.PlanSequence((first, second)),
                                     {"hover": 0.05})
    assert [p.hover for p in sequence.plans] == [0.05, 0.05]
    assert sequence.plans[0].closure == 0.3


def test_an_overridden_plan_acts_differently_on_the_same_episodes():
    def score(plan):
        env = tasks.load("relocate_apple", action_space="synergy", seed=3, time_limit=60)
        result = evaluation.evaluate(env, experts.make_expert(env, plan), episodes=2,
                                     progress=False)
        return result.returns

    plan = scripted_policy.RelocatePlan(gravity_compensation=True)
    lower = experts.override_plan(plan, experts.parse_plan_overrides(["hover=0.02"]))
    base = score(plan)
    np.testing.assert_array_equal(base, score(plan))  # same seed, same episodes
    assert not np.allclose(base, score(lower))  # the hand hovers elsewhere: other rewards
