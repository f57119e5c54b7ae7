"""Success of a run's plan alone under sets of plan overrides, on the same episodes.

The tuning probes of results/experiment_slow_close/README.md: a run's teacher.json plan
(as launch/eval.py --teacher_of scores it), once per override set, on one seed's episodes;
each line also counts the episodes that end with the object tipped over (its z axis more
than 60 degrees from the vertical). Usage, from the repository root:

    python results/experiment_slow_close/sweep.py RUN EPISODES SEED TIME_LIMIT \\
        "retries=6" "retries=6,close_at=70,carry_at=110" ...

An empty override set ("") is the plan as chosen. --last_step counts an episode a success
when the object is at the target on its last step, not by DAPG's criterion (more than 25
steps at the target), as the first probes did.
"""

import argparse
import dataclasses
import os

import mujoco
import numpy as np

from synergy_suite.agents.npg import builder, teacher, training
from synergy_suite.tasks import experts

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("run")
parser.add_argument("episodes", type=int)
parser.add_argument("seed", type=int)
parser.add_argument("time_limit", type=int)
parser.add_argument("variants", nargs="+", help="comma-separated FIELD=VALUE sets")
parser.add_argument("--last_step", action="store_true")
args = parser.parse_args()
try:  # every override set is checked before any episode runs
    variants = [experts.parse_plan_overrides(v.split(",") if v else []) for v in args.variants]
except ValueError as e:
    parser.error(str(e))

state = training.load_checkpoint(os.path.join(args.run, training.CHECKPOINT_NAME))
config = training.config_from_dict(state["config"])
config = dataclasses.replace(config, residual=False, time_limit=args.time_limit,
                             clock_steps=config.clock_steps or config.time_limit)
factory = builder.make_env_factory(config, args.run)
for overrides in variants:
    env = factory(seed=args.seed)
    plan = teacher.make_plan(args.run, env, config.teacher, config.seed, progress=False)
    expert = experts.make_expert(env, experts.override_plan(plan, overrides))
    marks = []
    for _ in range(args.episodes):
        timestep = env.reset()
        while not timestep.last():
            timestep = env.step(expert(timestep))
        rotation = np.empty(9)
        mujoco.mju_quat2Mat(rotation, np.asarray(env.task.prop.get_pose(env.physics)[1],
                                                 np.float64))
        success = (env.task.goal_achieved(env.physics) if args.last_step
                   else env.task.episode_success)
        marks.append("S" if success else "F" if rotation[8] < 0.5 else ".")
    print(f"{experts.describe_overrides(overrides) or 'as chosen':50s} success "
          f"{100 * marks.count('S') / len(marks):5.1f} %  tipped {marks.count('F'):3d}  "
          f"{''.join(marks)}", flush=True)
