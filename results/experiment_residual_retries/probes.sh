#!/usr/bin/env bash
# The probes of results/experiment_residual_retries/README.md: each residual policy of
# results/experiment_residual/ (seed 0, six objects) and results/experiment_residual_turned/
# (hammer seeds 0-2 at 800k NPG steps, flashlight seeds 0-2 at 800k) and the first's
# command's runs with seed 1 (camera, light bulb, apple, banana) and seed 2 (camera,
# light bulb, apple, banana), all
# trained at 200 steps, scored at the paper's 1000 steps on its plan with 6 re-grasps
# (RelocatePlan.retries), beside that plan alone; 100 episodes (--seed=0: the same episodes
# for both lines of a run).
# Usage, from the repository root, after those runs: bash probes.sh [LANE]
# LANE (0 or 1) runs every other run, so two shells can share the work.
set -euo pipefail
PY=${PY:-python}
OUT=results/experiment_residual_retries/probes
RUNS=(
  runs/experiment_residual/camera_synergy_seed0
  runs/experiment_residual_turned/flashlight_synergy_seed0
  runs/experiment_residual/lightbulb_synergy_seed0
  runs/experiment_residual_turned/hammer_synergy_seed0
  runs/experiment_residual/apple_synergy_seed0
  runs/experiment_residual/banana_synergy_seed0
  runs/experiment_residual_turned/hammer_synergy_seed1
  runs/experiment_residual_turned/hammer_synergy_seed2
  runs/experiment_residual/camera_synergy_seed1
  runs/experiment_residual/lightbulb_synergy_seed1
  runs/experiment_residual/apple_synergy_seed1
  runs/experiment_residual/banana_synergy_seed1
  runs/experiment_residual/camera_synergy_seed2
  runs/experiment_residual/lightbulb_synergy_seed2
  runs/experiment_residual/apple_synergy_seed2
  runs/experiment_residual/banana_synergy_seed2
  runs/experiment_residual_turned/flashlight_synergy_seed1
  runs/experiment_residual_turned/flashlight_synergy_seed2
)
source "$(dirname "$0")/../probe_lib.sh"
probe_residual_runs "$OUT" "${1:-}" "${RUNS[@]}"
