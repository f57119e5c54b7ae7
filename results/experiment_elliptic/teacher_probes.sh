#!/usr/bin/env bash
# The six seed-0 teachers of runs/experiment_horizon (the lowstd seed-0 plans, trained with
# pyramidal cones), each scored on the same 100 episodes (--seed=0) with MuJoCo's pyramidal
# and elliptic friction cones (launch/eval.py --contact_cone). Usage, from the repository
# root, after results/experiment_horizon's commands: bash results/experiment_elliptic/teacher_probes.sh
set -euo pipefail
PY=${PY:-python}
OUT=results/experiment_elliptic/teacher_probes
mkdir -p "$OUT"
for object in apple banana flashlight camera lightbulb hammer; do
  run="runs/experiment_horizon/${object}_synergy_seed0"
  report="$OUT/${object}.md"
  if [[ -f $report ]]; then continue; fi  # finished earlier: resume
  for cone in pyramidal elliptic; do
    $PY launch/eval.py --teacher_of="$run" --contact_cone=$cone --episodes=100 --seed=0 \
      2>/dev/null | grep "episodes 100"
  done > "$report.tmp"
  mv "$report.tmp" "$report"
done
