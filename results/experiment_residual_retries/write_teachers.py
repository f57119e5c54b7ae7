"""Writes the teacher.json files of results/experiment_residual_retries/.

Each run's plan is the seed-0 plan of an earlier run (the `turned` teacher for the hammer and
flashlight, `reranked` with elliptic cones for the other four; the plan its teacher.json
chose), with --retries re-grasps (RelocatePlan.retries) and any --plan_override
(FIELD=VALUE, as launch/eval.py takes it). `--teacher=selected` then reads these files instead
of running trials. Where those runs' workdirs are gone, --plans_from rebuilds each seed's plan
from the committed teachers.md of that experiment (its geometry and grasp synergy columns name
one candidate of the teacher's trials). --geometry replaces the plan's geometry by another
candidate of the same teacher with the same grasp synergy. Usage, from the repository root,
after those runs:

    python results/experiment_residual_retries/write_teachers.py [--seed=S]
    python results/experiment_residual_retries/write_teachers.py --workdir=runs/experiment_slow_close \
        --retries=0 --plan_override=close_at=75 --plan_override=carry_at=115 --objects=hammer
    python results/experiment_residual_retries/write_teachers.py --workdir=runs/experiment_hammer_geometry \
        --plans_from=results/experiment_turned/teachers.md --geometry=grasp_aligned_level_near \
        --retries=0 --plan_override=close_at=75 --plan_override=carry_at=115 --objects=hammer --seed=S
"""

import argparse
import ast
import json
import os

from synergy_suite import tasks
from synergy_suite.agents.npg import teacher
from synergy_suite.tasks import experts

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--workdir", default="runs/experiment_residual_retries")
parser.add_argument("--retries", type=int, default=6)
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--plan_override", action="append", default=[],
                    help="FIELD=VALUE replacing a field of every plan written (repeatable)")
parser.add_argument("--objects", default=None, help="comma-separated objects (default: all six)")
parser.add_argument("--plans_from", default=None,
                    help="a teachers.md table: rebuild each plan from its row (object, seed)")
parser.add_argument("--geometry", default=None,
                    help="another candidate geometry of the same teacher (same grasp synergy)")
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


def table_plan(path, name, seed):
    """(geometry, grasp synergy) of the synergy row (name, seed) of a teachers.md table."""
    with open(path) as f:
        for line in f:
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if cells[:3] == [name, "synergy", str(seed)]:
                return cells[3].split(" (")[0], ast.literal_eval(cells[4])
    raise SystemExit(f"{path} has no synergy row for {name}, seed {seed}")


def find(env, kind, geometry, synergy):
    """The named candidate of the teacher's trials, or a usage error naming the known ones."""
    try:
        return teacher.find_candidate(env, teacher.SELECTIONS[kind], geometry, synergy)
    except ValueError as e:
        parser.error(str(e))


for name, (source, kind) in SOURCES.items():
    if args.objects is not None and name not in args.objects.split(","):
        continue
    run = f"{name}_synergy_seed{args.seed}"
    env = None
    if args.plans_from is not None or args.geometry is not None:
        env = tasks.load(f"relocate_{name}", action_space="synergy")
    if args.plans_from is not None:
        geometry, synergy = table_plan(args.plans_from, name, args.seed)
        plan = find(env, kind, geometry, synergy)
        origin = f"{run} of {args.plans_from}"
    elif not os.path.exists(os.path.join(source, run, teacher.FILE_NAME)):
        print(os.path.join(source, run), "has no teacher.json: skipped")
        continue
    else:
        origin = f"{source}/{run}"
        with open(os.path.join(source, run, teacher.FILE_NAME)) as f:
            chosen = json.load(f)
        if kind in teacher.RERANKING:
            plan = teacher.ranked_finalists(chosen)[int(chosen["yaw_bins"]["overall"])]
        else:
            plan = chosen["plan"]
    if args.geometry is not None:
        plan = find(env, kind, args.geometry, plan["grasp_synergy"])
    changes = "".join(f"_{k}{v}" for k, v in overrides.items())
    plan = dict(plan, retries=args.retries, **overrides,
                geometry=f"{plan['geometry']}_retries{args.retries}{changes}")
    teacher.plan_from(plan)  # a readable plan, or fail here
    described = f" and {experts.describe_overrides(overrides)}" if overrides else ""
    described += f", geometry {args.geometry}" if args.geometry else ""
    written = dict(plan=plan, finalists=[], episodes=0, env_steps=0, selection={},
                   note=f"{origin}'s {kind} plan with {args.retries} retries{described}")
    run_dir = os.path.join(args.workdir, run)
    os.makedirs(run_dir, exist_ok=True)
    path = os.path.join(run_dir, teacher.FILE_NAME)
    if os.path.exists(path):
        print(path, "exists: kept (delete it to write it again)")
        continue
    with open(path, "w") as f:
        json.dump(written, f, indent=1)
    print("wrote", path, "from", origin, kind, plan["geometry"], plan["grasp_synergy"])
