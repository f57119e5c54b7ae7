#!/usr/bin/env bash
# The probes of results/experiment_residual_joints/README.md: each joint-space residual
# policy of this experiment (seed 0, six objects, and seed 1 of the camera, light bulb, apple
# and banana; trained at 200 steps on its teacher's plan), scored at the paper's 1000 steps
# on its plan with 6 re-grasps, beside that plan alone; 100 episodes (--seed=0), as the
# synergy policies of results/experiment_residual_retries/probes.sh.
# Usage, from the repository root, after those runs: bash probes.sh [LANE]
# LANE (0 or 1) runs every other run, so two shells can share the work.
set -euo pipefail
PY=${PY:-python}
RUNS=()
for name in hammer flashlight apple camera banana lightbulb; do
  RUNS+=(runs/experiment_residual_joints/${name}_joints_seed0)
done
for name in camera lightbulb apple banana; do
  RUNS+=(runs/experiment_residual_joints/${name}_joints_seed1)
done
source "$(dirname "$0")/../probe_lib.sh"
probe_residual_runs results/experiment_residual_joints/probes "${1:-}" "${RUNS[@]}"
