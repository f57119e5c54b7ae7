"""Writes the teacher.json files of results/experiment_residual_retries/.

Each run's plan is the seed-0 plan of an earlier run (the `turned` teacher for the hammer and
flashlight, `reranked` with elliptic cones for the other four; the plan its teacher.json
chose), with --retries re-grasps (RelocatePlan.retries) and any --plan_override
(FIELD=VALUE, as launch/eval.py takes it). `--teacher=selected` then reads these files instead
of running trials. Usage, from the repository root, after those runs:

    python results/experiment_residual_retries/write_teachers.py [--seed=S]
    python results/experiment_residual_retries/write_teachers.py --workdir=runs/experiment_slow_close \
        --retries=0 --plan_override=close_at=75 --plan_override=carry_at=115 --objects=hammer
"""

import argparse
import json
import os

from synergy_suite.agents.npg import teacher
from synergy_suite.tasks import experts

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--workdir", default="runs/experiment_residual_retries")
parser.add_argument("--retries", type=int, default=6)
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--plan_override", action="append", default=[],
                    help="FIELD=VALUE replacing a field of every plan written (repeatable)")
parser.add_argument("--objects", default=None, help="comma-separated objects (default: all six)")
args = parser.parse_args()
try:  # a bad override fails before any write
    overrides = experts.parse_plan_overrides(args.plan_override)
except ValueError as e:
    parser.error(str(e))
SOURCES = {  # object: (workdir of the run whose plan it takes, its teacher)
    "hammer": ("runs/experiment_turned", "turned"),
    "flashlight": ("runs/experiment_turned", "turned"),
    "camera": ("runs/experiment_elliptic", "reranked"),
    "lightbulb": ("runs/experiment_elliptic", "reranked"),
    "banana": ("runs/experiment_elliptic", "reranked"),
    "apple": ("runs/experiment_elliptic", "reranked"),
}

for name, (source, kind) in SOURCES.items():
    if args.objects is not None and name not in args.objects.split(","):
        continue
    run = f"{name}_synergy_seed{args.seed}"
    if not os.path.exists(os.path.join(source, run, teacher.FILE_NAME)):
        print(os.path.join(source, run), "has no teacher.json: skipped")
        continue
    with open(os.path.join(source, run, teacher.FILE_NAME)) as f:
        chosen = json.load(f)
    if kind in teacher.RERANKING:
        plan = teacher.ranked_finalists(chosen)[int(chosen["yaw_bins"]["overall"])]
    else:
        plan = chosen["plan"]
    changes = "".join(f"_{k}{v}" for k, v in overrides.items())
    plan = dict(plan, retries=args.retries, **overrides,
                geometry=f"{plan['geometry']}_retries{args.retries}{changes}")
    teacher.plan_from(plan)  # a readable plan, or fail here
    described = f" and {experts.describe_overrides(overrides)}" if overrides else ""
    written = dict(plan=plan, finalists=[], episodes=0, env_steps=0, selection={},
                   note=f"{source}/{run}'s {kind} plan with {args.retries} retries{described}")
    run_dir = os.path.join(args.workdir, run)
    os.makedirs(run_dir, exist_ok=True)
    path = os.path.join(run_dir, teacher.FILE_NAME)
    if os.path.exists(path):
        print(path, "exists: kept (delete it to write it again)")
        continue
    with open(path, "w") as f:
        json.dump(written, f, indent=1)
    print("wrote", path, "from", source, kind, plan["geometry"], plan["grasp_synergy"])
