#!/usr/bin/env bash
# The six seed-0 policies of runs/experiment_horizon (trained at DAPG's 200 steps) and
# their teachers, scored on the same 100 episodes (--seed=0) at 200 steps and at the
# paper's horizon of 1000 (launch/eval.py --run_time_limit; the policies keep their
# 200-step clock). Usage, from the repository root, after the experiment command of
# README.md: bash results/experiment_horizon/horizon.sh
set -euo pipefail
PY=${PY:-python}
OUT=results/experiment_horizon
RUNS=""
for object in apple banana flashlight camera lightbulb hammer; do
  RUNS="$RUNS,runs/experiment_horizon/${object}_synergy_seed0"
done
RUNS=${RUNS#,}
for horizon in 200 1000; do
  report="$OUT/horizon_${horizon}.md"
  if [[ -f $report ]]; then continue; fi  # finished earlier: resume
  $PY launch/eval.py --checkpoint="$RUNS" --teacher_of="$RUNS" --run_time_limit=$horizon \
    --episodes=100 --seed=0 --report="$report.tmp" --pose_plot="$OUT/horizon_${horizon}.png" \
    2>/dev/null | grep "episodes 100"
  mv "$report.tmp" "$report"
done
