#!/usr/bin/env bash
# The turn probes of results/turn_probes/README.md: the distinct hammer and flashlight
# teacher plans of results/experiment_elliptic/teachers.md, each as chosen and turned to
# the object's yaw in four ways, elliptic cones, 100 episodes (--seed=0: the same
# episodes for every line of an object).
# Usage, from the repository root: bash results/turn_probes/run.sh [LANE]
# LANE (0 or 1) runs every other plan, so two shells can share the work.
set -euo pipefail
PY=${PY:-python}
OUT=results/turn_probes/reports
mkdir -p "$OUT"
# name | object | the plan as its teacher chose it (geometry, synergy)
PLANS=(
  "hammer_s0|hammer|--scripted_plan=grasp_aligned --plan_override=approach_wrist=-0.5 --plan_override=grasp_depth=0.02 --plan_override=grasp_synergy=(0,0,-1,1)"
  "hammer_s1|hammer|--scripted_plan=grasp_aligned --plan_override=grasp_depth=0.02 --plan_override=grasp_synergy=(0,0,0,1)"
  "flashlight_s0|flashlight|--plan_override=approach_wrist=-0.5 --plan_override=grasp_synergy=(-1,0,1,1)"
  "flashlight_s1|flashlight|--plan_override=approach_wrist=-0.5 --plan_override=grasp_synergy=(-1,0,-1,0)"
)
# variant | extra flags (a grasp-aligned geometry for every variant but as_chosen)
ALIGNED="--scripted_plan=grasp_aligned"
LEVEL="--plan_override=level_turn=True --plan_override=wrist_turn=True"
VARIANTS=(
  "as_chosen|"
  "aligned|$ALIGNED"
  "world_set_back|$ALIGNED --plan_override=world_set_back=True"
  "wrist_turn|$ALIGNED --plan_override=wrist_turn=True"
  "level_turn|$ALIGNED $LEVEL"
  "level_world|$ALIGNED $LEVEL --plan_override=world_set_back=True"
  "level_world_near|$ALIGNED $LEVEL --plan_override=world_set_back=True --plan_override=set_back=0.06"
)
skip_variant() {  # VARIANT PLAN_FLAGS
  [[ $1 == aligned && $2 == *grasp_aligned* ]]  # the hammer plans are aligned as chosen
}
# shellcheck source=results/probe_lib.sh
source "$(dirname "$0")/../probe_lib.sh"
run_probes "${1:-}" --contact_cone=elliptic
# summary.md: every report's success, overall and by pose, one row per (plan, variant).
$PY launch/summarize_probes.py --reports="$OUT" --out=results/turn_probes/summary.md \
  --order=as_chosen,aligned,world_set_back,wrist_turn,level_turn,level_world,level_world_near > /dev/null
