#!/usr/bin/env bash
# The plan probes of results/plan_probes/README.md: eight teacher plans of
# results/experiment_lowstd_long/teachers.md, each as chosen and with one change,
# 100 episodes (--seed=0: the same episodes for every line of an object).
# Usage, from the repository root: bash results/plan_probes/run.sh [LANE]
# LANE (0 or 1) runs every other plan, so two shells can share the work.
set -euo pipefail
PY=${PY:-python}
OUT=results/plan_probes/reports
mkdir -p "$OUT"
# name | object | geometry flags
PLANS=(
  "camera_s0|camera|--scripted_plan=grasp_aligned --plan_override=approach_wrist=-0.5 --plan_override=grasp_synergy=(0,1,1,0)"
  "camera_s1|camera|--plan_override=approach_wrist=-0.5 --plan_override=grasp_synergy=(-1,-1,-1,1)"
  "hammer_s0|hammer|--scripted_plan=grasp_aligned --plan_override=approach_wrist=-0.5 --plan_override=grasp_depth=0.02 --plan_override=grasp_synergy=(0,0,0,1)"
  "hammer_s1|hammer|--scripted_plan=grasp_aligned --plan_override=grasp_depth=0.02 --plan_override=grasp_synergy=(-1,0,1,0)"
  "hammer_s2|hammer|--scripted_plan=grasp_aligned --plan_override=approach_wrist=-0.5 --plan_override=grasp_depth=0.02 --plan_override=grasp_synergy=(0,0,1,1)"
  "flashlight_s0|flashlight|--scripted_plan=grasp_aligned --plan_override=approach_wrist=-0.5 --plan_override=grasp_synergy=(-1,-1,1,1)"
  "flashlight_s1|flashlight|--scripted_plan=grasp_aligned --plan_override=approach_wrist=-0.5 --plan_override=grasp_depth=0.02 --plan_override=grasp_synergy=(-1,1,1,-1)"
  "flashlight_s2|flashlight|--plan_override=approach_wrist=-0.5 --plan_override=grasp_depth=0.02 --plan_override=grasp_synergy=(1,0,1,1)"
)
# variant | extra flags
VARIANTS=(
  "as_chosen|"
  "close_later|--plan_override=close_at=80 --plan_override=carry_at=100"
  "hover_low|--plan_override=hover=0.05"
  "aim_forward|--plan_override=set_back=-0.02"
  "no_turn|--plan_override=align_yaw=False"
  "turned_set_back|--plan_override=turned_set_back=-0.02"
)
skip_variant() {  # VARIANT PLAN_FLAGS
  # no_turn and turned_set_back only mean something for a plan that turns the hand
  [[ ($1 == no_turn || $1 == turned_set_back) && $2 != *grasp_aligned* ]]
}
# shellcheck source=results/probe_lib.sh
source "$(dirname "$0")/../probe_lib.sh"
run_probes "${1:-}"
# summary.md: every report's success, overall and by pose, one row per (plan, variant).
$PY launch/summarize_probes.py --reports="$OUT" --out=results/plan_probes/summary.md \
  --order=as_chosen,close_later,hover_low,aim_forward,no_turn,turned_set_back > /dev/null
