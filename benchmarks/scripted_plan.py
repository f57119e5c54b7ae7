"""What a scripted plan costs beside the environment step it drives.

For every task, scripted grasp-and-carry episodes (the benchmarks' teacher plan
and a grasp-aligned one that turns and levels the palm, so both IK paths run):
control steps/s of whole episodes, and the share of their time spent in the
plan (its IK solves, re-plans and servo arithmetic) against `env.step`.
Teacher searches, residual policies and their evaluations all run such plans.

    python benchmarks/scripted_plan.py
"""

import time

import numpy as np
from absl import app, flags

import recorded_states as rs
from synergy_suite import cli, tasks
from synergy_suite.experts import plans

_TASKS = flags.DEFINE_list("tasks", list(tasks.ALL), "Tasks to measure.")
_EPISODES = flags.DEFINE_integer("episodes", 2, "Episodes per task and plan.")

PLANS = {
    "default": rs.TEACHER_PLAN,
    "aligned": plans.RelocatePlan(gravity_compensation=True, align_yaw=True, wrist_turn=True,
                                  level_turn=True, world_set_back=True, clear_placement=True),
}


def measure(name, plan, episodes):
    """(steps/s of whole episodes, share of their time in the plan)."""
    env = tasks.load(name, seed=0)
    env.random_state.seed(0)
    in_plan = in_env = 0.0
    steps = 0
    for _ in range(episodes):
        timestep = env.reset()
        start = time.perf_counter()
        policy = plans.ScriptedRelocatePolicy(env, plan)
        in_plan += time.perf_counter() - start
        while not timestep.last():
            start = time.perf_counter()
            action = policy(timestep)
            middle = time.perf_counter()
            timestep = env.step(action)
            in_plan += middle - start
            in_env += time.perf_counter() - middle
            steps += 1
    return steps / (in_plan + in_env), in_plan / (in_plan + in_env)


def main(argv):
    del argv
    print(f"{rs.machine()}\n{'task':22s} {'plan':8s} {'steps/s':>8s} {'in plan':>8s}")
    shares = []
    for name in _TASKS.value:
        for label, plan in PLANS.items():
            rate, share = measure(name, plan, _EPISODES.value)
            shares.append(share)
            print(f"{name:22s} {label:8s} {rate:8.0f} {100 * share:7.1f} %", flush=True)
    print(f"time in the plan: mean {100 * np.mean(shares):.1f} %, max {100 * max(shares):.1f} %")


if __name__ == "__main__":
    cli.run(main)
