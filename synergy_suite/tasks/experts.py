"""The scripted expert of a teacher's plan: one function for every kind of plan."""

from synergy_suite.tasks import scripted_binned, scripted_lookahead, scripted_policy


def make_expert(env, plan=None, simulator=None):
    """The scripted policy of `plan` on `env`: a RelocatePlan (default: its
    defaults); a YawBinnedPlan; or a PlanSequence, which needs `simulator`."""
    if isinstance(plan, scripted_lookahead.PlanSequence):
        if simulator is None:
            raise ValueError("a lookahead plan sequence needs a simulator environment")
        return scripted_lookahead.LookaheadPolicy(env, plan, simulator)
    if isinstance(plan, scripted_binned.YawBinnedPlan):
        return scripted_binned.YawBinnedPolicy(env, plan)
    if plan is not None and not isinstance(plan, scripted_policy.RelocatePlan):
        raise TypeError(f"not a scripted plan: {type(plan).__name__}")
    return scripted_policy.ScriptedRelocatePolicy(
        env, scripted_policy.RelocatePlan() if plan is None else plan)
