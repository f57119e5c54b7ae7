"""Writes the hand-chosen teacher.json files of results/experiment_turned_set_back/.

The flashlight plans that the seed-0 and seed-1 `reranked` teachers of
results/experiment_lowstd/ chose, with RelocatePlan.turned_set_back = -0.02 added
(runs/tsb), and seed 0's plan as chosen (runs/tsb_control). `--teacher=selected` then
reads them instead of running trials. Usage, from the repository root:

    python results/experiment_turned_set_back/write_teachers.py
"""

import dataclasses
import json
import os

from synergy_suite.tasks import scripted_policy

SEED_PLANS = {  # results/experiment_lowstd/teachers.md
    0: ("grasp_aligned_wrist_up", dict(grasp_synergy=(-1.0, -1.0, 1.0, 1.0))),
    1: ("grasp_aligned_wrist_up_depth2cm",
        dict(grasp_synergy=(-1.0, 1.0, 1.0, -1.0), grasp_depth=0.02)),
}
RUNS = [("runs/tsb", 0, True), ("runs/tsb", 1, True), ("runs/tsb_control", 0, False)]

for workdir, seed, turned in RUNS:
    geometry, fields = SEED_PLANS[seed]
    if turned:
        fields = dict(fields, turned_set_back=-0.02)
        geometry += "_turned_set_back"
    plan = scripted_policy.RelocatePlan.grasp_aligned(
        "flashlight", gravity_compensation=True, approach_wrist=-0.5, **fields)
    chosen = dict(plan=dict(dataclasses.asdict(plan), geometry=geometry), finalists=[],
                  episodes=0, env_steps=0, selection={})
    run_dir = os.path.join(workdir, f"flashlight_synergy_seed{seed}")
    os.makedirs(run_dir, exist_ok=True)
    path = os.path.join(run_dir, "teacher.json")
    if os.path.exists(path):
        raise SystemExit(f"{path} exists: delete it to write it again")
    with open(path, "w") as f:
        json.dump(chosen, f, indent=1)
    print("wrote", path)
