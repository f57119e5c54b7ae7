#!/usr/bin/env bash
# Synergy policies trained at DAPG's 200 steps (and, by default, their teachers), scored
# on the same 100 episodes (--seed=0) at 200 steps and at the paper's horizon of 1000
# (launch/eval.py --run_time_limit; the policies keep their 200-step clock). Usage, from
# the repository root, after the experiment command of README.md:
#   bash results/experiment_horizon/horizon.sh
# Other runs: RUNS_DIR (their --workdir), OUT (where the reports go), SEEDS (a space
# list), OBJECTS (a space list; default all six), TAG (appended to the report names) and
# TEACHERS=0 (policies only), e.g.
#   RUNS_DIR=runs/experiment_elliptic OUT=results/experiment_elliptic/horizon SEEDS=1 \
#     TAG=_seed1 TEACHERS=0 bash results/experiment_horizon/horizon.sh
set -euo pipefail
PY=${PY:-python}
OUT=${OUT:-results/experiment_horizon}
RUNS_DIR=${RUNS_DIR:-runs/experiment_horizon}
SEEDS=${SEEDS:-0}
TAG=${TAG:-}
TEACHERS=${TEACHERS:-1}
OBJECTS=${OBJECTS:-apple banana flashlight camera lightbulb hammer}
RUNS=""
for seed in $SEEDS; do
  for object in $OBJECTS; do
    RUNS="$RUNS,$RUNS_DIR/${object}_synergy_seed${seed}"
  done
done
RUNS=${RUNS#,}
teachers=()
if [[ $TEACHERS == 1 ]]; then teachers=(--teacher_of="$RUNS"); fi
mkdir -p "$OUT"
for horizon in 200 1000; do
  report="$OUT/horizon_${horizon}${TAG}.md"
  if [[ -f $report ]]; then continue; fi  # finished earlier: resume
  $PY launch/eval.py --checkpoint="$RUNS" ${teachers[@]+"${teachers[@]}"} \
    --run_time_limit=$horizon --episodes=100 --seed=0 --report="$report.tmp" \
    --pose_plot="$OUT/horizon_${horizon}${TAG}.png" 2>/dev/null | grep "episodes 100"
  mv "$report.tmp" "$report"
done
