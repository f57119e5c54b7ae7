#!/usr/bin/env bash
# The probes of results/experiment_bulb_plan/README.md: each light bulb residual policy of
# this experiment (seeds 0-2; trained at 200 steps on the plan the sweep chose, with the
# slow close), scored at the paper's 1000 steps on its plan with 6 re-grasps, beside that
# plan alone; 100 episodes (--seed=0).
# Usage, from the repository root, after those runs: bash probes.sh [LANE]
# LANE (0 or 1) runs every other run, so two shells can share the work.
set -euo pipefail
PY=${PY:-python}
RUNS=()
for seed in 0 1 2; do
  RUNS+=(runs/experiment_bulb_plan/lightbulb_synergy_seed$seed)
done
source "$(dirname "$0")/../probe_lib.sh"
probe_residual_runs results/experiment_bulb_plan/probes "${1:-}" "${RUNS[@]}"
