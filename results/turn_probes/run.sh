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
lane=${1:-}
for i in "${!PLANS[@]}"; do
  if [[ -n "$lane" && $((i % 2)) -ne $lane ]]; then continue; fi
  IFS='|' read -r name object flags <<< "${PLANS[$i]}"
  for variant in "${VARIANTS[@]}"; do
    IFS='|' read -r vname vflags <<< "$variant"
    # the hammer plans are grasp-aligned as chosen
    if [[ $vname == aligned && $flags == *grasp_aligned* ]]; then continue; fi
    report="$OUT/${name}_${vname}.md"
    if [[ -f $report ]]; then continue; fi  # finished earlier: resume
    # shellcheck disable=SC2086
    $PY launch/eval.py --task="relocate_$object" --policy=scripted --action_space=synergy \
      --contact_cone=elliptic --plan_override=gravity_compensation=True $flags $vflags \
      --episodes=100 --seed=0 --report="$report.tmp" 2>/dev/null | grep "episodes 100"
    mv "$report.tmp" "$report"
  done
done
# summary.md: every report's success, overall and by pose, one row per (plan, variant).
$PY launch/summarize_probes.py --reports="$OUT" --out=results/turn_probes/summary.md \
  --order=as_chosen,aligned,world_set_back,wrist_turn,level_turn,level_world,level_world_near > /dev/null
