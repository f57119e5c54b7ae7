"""Writes the teacher.json files of results/experiment_residual_retries/.

Each run's plan is the seed-0 plan of an earlier run (the `turned` teacher for the hammer and
flashlight, `reranked` with elliptic cones for the other four; the plan its teacher.json
chose), with --retries re-grasps (RelocatePlan.retries). `--teacher=selected` then reads these
files instead of running trials. Usage, from the repository root, after those runs:

    python results/experiment_residual_retries/write_teachers.py [--seed=S]
"""

import argparse
import json
import os

from synergy_suite.agents.npg import teacher

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--workdir", default="runs/experiment_residual_retries")
parser.add_argument("--retries", type=int, default=6)
parser.add_argument("--seed", type=int, default=0)
args = parser.parse_args()
SOURCES = {  # object: (workdir of the run whose plan it takes, its teacher)
    "hammer": ("runs/experiment_turned", "turned"),
    "flashlight": ("runs/experiment_turned", "turned"),
    "camera": ("runs/experiment_elliptic", "reranked"),
    "lightbulb": ("runs/experiment_elliptic", "reranked"),
    "banana": ("runs/experiment_elliptic", "reranked"),
    "apple": ("runs/experiment_elliptic", "reranked"),
}

for name, (source, kind) in SOURCES.items():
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
    plan = dict(plan, retries=args.retries,
                geometry=f"{plan['geometry']}_retries{args.retries}")
    teacher.plan_from(plan)  # a readable plan, or fail here
    written = dict(plan=plan, finalists=[], episodes=0, env_steps=0, selection={},
                   note=f"{source}/{run}'s {kind} plan with {args.retries} retries")
    run_dir = os.path.join(args.workdir, run)
    os.makedirs(run_dir, exist_ok=True)
    path = os.path.join(run_dir, teacher.FILE_NAME)
    if os.path.exists(path):
        print(path, "exists: kept (delete it to write it again)")
        continue
    with open(path, "w") as f:
        json.dump(written, f, indent=1)
    print("wrote", path, "from", source, kind, plan["geometry"], plan["grasp_synergy"])
