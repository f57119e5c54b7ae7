"""Plan overrides: FIELD=VALUE texts checked against RelocatePlan, applied to a plan."""

import re

import numpy as np
import pytest

from synergy_suite import evaluation, tasks
from synergy_suite.experts import plan_overrides, plans


def test_overrides_parse_to_the_plans_own_types():
    overrides = plan_overrides.parse_plan_overrides([
        "hover=0.05", "close_at = 80", "align_yaw=True", "set_back=-1",
        "grasp_synergy=(-1, 1, 0.5, 0)", "approach_wrist=None"])
    assert overrides == {"hover": 0.05, "close_at": 80, "align_yaw": True, "set_back": -1.0,
                         "grasp_synergy": (-1.0, 1.0, 0.5, 0.0), "approach_wrist": None}
    assert isinstance(overrides["set_back"], float)
    plan = plan_overrides.override_plan(plans.RelocatePlan(), overrides)
    assert (plan.hover, plan.close_at, plan.grasp_synergy) == (0.05, 80, (-1.0, 1.0, 0.5, 0.0))
    assert plan.carry_at == plans.RelocatePlan().carry_at  # the rest untouched
    text = plan_overrides.describe_overrides(overrides)
    assert plan_overrides.parse_plan_overrides(text.split(" ")) == overrides  # re-enterable
    assert plan_overrides.override_plan(plan, {}) is plan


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
        plan_overrides.parse_plan_overrides([text])


def test_an_override_given_twice_or_breaking_the_plan_is_refused():
    with pytest.raises(ValueError, match="hover is given twice"):
        plan_overrides.parse_plan_overrides(["hover=0.1", "hover=0.2"])
    with pytest.raises(ValueError, match="need 0 < descend_at < close_at < carry_at"):
        plan_overrides.override_plan(plans.RelocatePlan(), {"close_at": 20})
    with pytest.raises(TypeError, match="not a scripted plan: dict"):
        plan_overrides.override_plan({"hover": 0.1}, {"hover": 0.05})


def test_an_overridden_plan_acts_differently_on_the_same_episodes():
    def score(plan):
        env = tasks.load("relocate_apple", action_space="synergy", seed=3, time_limit=60)
        result = evaluation.evaluate(env, plans.ScriptedRelocatePolicy(env, plan), episodes=2,
                                     progress=False)
        return result.returns

    plan = plans.RelocatePlan(gravity_compensation=True)
    lower = plan_overrides.override_plan(plan, plan_overrides.parse_plan_overrides(["hover=0.02"]))
    base = score(plan)
    np.testing.assert_array_equal(base, score(plan))  # same seed, same episodes
    assert not np.allclose(base, score(lower))  # the hand hovers elsewhere: other rewards
