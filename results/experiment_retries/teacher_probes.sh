#!/usr/bin/env bash
# The seed-0 teacher plans of write_teachers.py scored at the paper's horizon (1000 steps)
# with and without re-grasps, 100 episodes each (--seed=0). At DAPG's 200 steps without
# re-grasps they are results/plan_probes' camera_s0, hammer_s0 and flashlight_s0 as_chosen.
# Usage, from the repository root: bash results/experiment_retries/teacher_probes.sh
set -euo pipefail
PY=${PY:-python}
OUT=results/experiment_retries/teacher_probes
mkdir -p "$OUT"
PLANS=(
  "camera|--scripted_plan=grasp_aligned --plan_override=grasp_synergy=(0,1,1,0)"
  "hammer|--scripted_plan=grasp_aligned --plan_override=grasp_depth=0.02 --plan_override=grasp_synergy=(0,0,0,1)"
  "flashlight|--scripted_plan=grasp_aligned --plan_override=grasp_synergy=(-1,-1,1,1)"
)
for entry in "${PLANS[@]}"; do
  IFS='|' read -r object flags <<< "$entry"
  for retries in 0 6; do
    report="$OUT/${object}_T1000_retries${retries}.md"
    if [[ -f $report ]]; then continue; fi  # finished earlier: resume
    # shellcheck disable=SC2086
    $PY launch/eval.py --task="relocate_$object" --policy=scripted --action_space=synergy \
      --plan_override=gravity_compensation=True --plan_override=approach_wrist=-0.5 $flags \
      --plan_override=retries=$retries --time_limit=1000 --episodes=100 --seed=0 \
      --report="$report.tmp" 2>/dev/null | grep "episodes 100"
    mv "$report.tmp" "$report"
  done
done
