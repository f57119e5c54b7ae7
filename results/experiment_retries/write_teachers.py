"""Writes the hand-chosen teacher.json files of results/experiment_retries/.

Each run's plan is the one the seed-0 `reranked` teacher of results/experiment_lowstd/
chose for its object (teachers.md there), with re-grasps added
(RelocatePlan.retries=6). `--teacher=selected` then reads these files instead of
running trials. Usage, from the repository root:

    python results/experiment_retries/write_teachers.py
"""

import dataclasses
import json
import os

from synergy_suite.tasks import scripted_policy

WORKDIR = "runs/experiment_retries"
RETRIES = 6
SEED = 0
PLANS = {  # object: (geometry as teachers.md names it, RelocatePlan fields)
    "camera": ("grasp_aligned_wrist_up", dict(grasp_synergy=(0.0, 1.0, 1.0, 0.0))),
    "hammer": ("grasp_aligned_wrist_up_depth2cm",
               dict(grasp_synergy=(0.0, 0.0, 0.0, 1.0), grasp_depth=0.02)),
    "flashlight": ("grasp_aligned_wrist_up", dict(grasp_synergy=(-1.0, -1.0, 1.0, 1.0))),
}

for name, (geometry, fields) in PLANS.items():
    make = (scripted_policy.RelocatePlan.grasp_aligned if geometry.startswith("grasp_aligned")
            else lambda _, **kw: scripted_policy.RelocatePlan(**kw))
    plan = make(name, gravity_compensation=True, approach_wrist=-0.5, retries=RETRIES,
                **fields)
    chosen = dict(plan=dict(dataclasses.asdict(plan), geometry=f"{geometry}_retries{RETRIES}"),
                  finalists=[], episodes=0, env_steps=0, selection={},
                  note=f"written by hand: lowstd seed-{SEED} {name} plan with retries")
    run_dir = os.path.join(WORKDIR, f"{name}_synergy_seed{SEED}")
    os.makedirs(run_dir, exist_ok=True)
    path = os.path.join(run_dir, "teacher.json")
    if os.path.exists(path):
        raise SystemExit(f"{path} exists: delete it to write it again")
    with open(path, "w") as f:
        json.dump(chosen, f, indent=1)
    print("wrote", path)
