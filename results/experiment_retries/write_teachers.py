"""Writes hand-chosen teacher.json files: the seed-0 plans of results/experiment_lowstd/.

Each run's plan is the one the seed-0 `reranked` teacher of results/experiment_lowstd/
chose for its object (teachers.md there), with --retries re-grasps
(RelocatePlan.retries). `--teacher=selected` then reads these files instead of
running trials. Usage, from the repository root:

    python results/experiment_retries/write_teachers.py   # the retrying runs here
    python results/experiment_retries/write_teachers.py --retries=0 \
        --workdir=runs/experiment_horizon                  # results/experiment_horizon
"""

import argparse
import dataclasses
import json
import os

from synergy_suite.tasks import scripted_policy

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--workdir", default="runs/experiment_retries")
parser.add_argument("--retries", type=int, default=6)
args = parser.parse_args()
WORKDIR, RETRIES = args.workdir, args.retries
SEED = 0
PLANS = {  # object: (geometry as teachers.md names it, grasp synergy)
    "camera": ("grasp_aligned_wrist_up", (0, 1, 1, 0)),
    "hammer": ("grasp_aligned_wrist_up_depth2cm", (0, 0, 0, 1)),
    "flashlight": ("grasp_aligned_wrist_up", (-1, -1, 1, 1)),
    "banana": ("default", (-1, 1, 0, 0)),
    "lightbulb": ("default_wrist_up", (-1, 0, -1, 0)),
    "apple": ("default_wrist_up_depth2cm", (-1, -1, 1, 1)),
}


def plan_of(name, geometry, synergy):
    """The RelocatePlan a geometry name of teacher.candidate_plans stands for."""
    fields = dict(gravity_compensation=True, retries=RETRIES,
                  grasp_synergy=tuple(float(v) for v in synergy))
    if "wrist_up" in geometry:
        fields["approach_wrist"] = -0.5
    if geometry.endswith("depth2cm"):
        fields["grasp_depth"] = 0.02
    if geometry.startswith("grasp_aligned"):
        return scripted_policy.RelocatePlan.grasp_aligned(name, **fields)
    return scripted_policy.RelocatePlan(**fields)


for name, (geometry, synergy) in PLANS.items():
    plan = plan_of(name, geometry, synergy)
    label = f"{geometry}_retries{RETRIES}" if RETRIES else geometry
    chosen = dict(plan=dict(dataclasses.asdict(plan), geometry=label),
                  finalists=[], episodes=0, env_steps=0, selection={},
                  note=f"written by hand: lowstd seed-{SEED} {name} plan, {RETRIES} retries")
    run_dir = os.path.join(WORKDIR, f"{name}_synergy_seed{SEED}")
    os.makedirs(run_dir, exist_ok=True)
    path = os.path.join(run_dir, "teacher.json")
    if os.path.exists(path):
        print(path, "exists: kept (delete it to write it again)")
        continue
    with open(path, "w") as f:
        json.dump(chosen, f, indent=1)
    print("wrote", path)
