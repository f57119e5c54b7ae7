#!/usr/bin/env bash
# The tuning sweep of results/experiment_bulb_plan/README.md: the two light bulb plans its
# three teachers chose (results/experiment_elliptic/teachers.md: seed 0's, and seeds 1-2's),
# with the slow close of results/experiment_slow_close/, each alone at the paper's 1000
# steps with 6 re-grasps, elliptic cones, on 80 tuning episodes (--seed=100; the scored
# episodes are --seed=0's).
# Usage, from the repository root: bash results/experiment_bulb_plan/sweep.sh [LANE]
# LANE (0 or 1) runs every other plan, so two shells can share the work.
set -euo pipefail
PY=${PY:-python}
OUT=results/experiment_bulb_plan/sweep
mkdir -p "$OUT"
PLANS=(
  "default_wrist_up_z-10-10|lightbulb|--plan_override=approach_wrist=-0.5 --plan_override=grasp_synergy=(-1,0,-1,0)"
  "default_wrist_up_depth2cm_z-1001|lightbulb|--plan_override=approach_wrist=-0.5 --plan_override=grasp_depth=0.02 --plan_override=grasp_synergy=(-1,0,0,1)"
)
VARIANTS=("slow_close_retries6|--plan_override=close_at=70 --plan_override=carry_at=110 --plan_override=retries=6")
skip_variant() { false; }
# shellcheck source=results/probe_lib.sh
source "$(dirname "$0")/../probe_lib.sh"
EPISODES=80 SEED=100 run_probes "${1:-}" --contact_cone=elliptic --time_limit=1000
