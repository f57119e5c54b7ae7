#!/usr/bin/env bash
# The tuning sweep of results/experiment_hammer_geometry/README.md: the twelve grasp-aligned
# geometries the `turned` teacher tries on the hammer (aligned, turned level, turned level
# 2 cm nearer; each with and without the wrist raised while approaching, at grasp depth 0
# and 2 cm), with the grasp synergy all three hammer teachers chose, (0, 0, 0, 1), and
# the slow close of results/experiment_slow_close/, each plan alone at the paper's 1000
# steps with 6 re-grasps, elliptic cones, on 80 tuning episodes (--seed=100; the scored
# episodes are --seed=0's).
# Usage, from the repository root: bash results/experiment_hammer_geometry/sweep.sh [LANE]
# LANE (0 or 1) runs every other geometry, so two shells can share the work.
set -euo pipefail
PY=${PY:-python}
OUT=results/experiment_hammer_geometry/sweep
mkdir -p "$OUT"
BASE="--scripted_plan=grasp_aligned --plan_override=grasp_synergy=(0,0,0,1)"
LEVEL="--plan_override=level_turn=True --plan_override=wrist_turn=True --plan_override=world_set_back=True"
NEAR="--plan_override=set_back=0.06"  # the aligned hammer's 0.08 m, 2 cm nearer
PLANS=()
for wrist in "" "_wrist_up"; do
  for depth in "" "_depth2cm"; do
    extra=""
    [[ -n $wrist ]] && extra+=" --plan_override=approach_wrist=-0.5"
    [[ -n $depth ]] && extra+=" --plan_override=grasp_depth=0.02"
    PLANS+=("grasp_aligned$wrist$depth|hammer|$BASE$extra"
            "grasp_aligned_level$wrist$depth|hammer|$BASE $LEVEL$extra"
            "grasp_aligned_level_near$wrist$depth|hammer|$BASE $LEVEL $NEAR$extra")
  done
done
VARIANTS=("slow_close_retries6|--plan_override=close_at=75 --plan_override=carry_at=115 --plan_override=retries=6")
skip_variant() { false; }
# shellcheck source=results/probe_lib.sh
source "$(dirname "$0")/../probe_lib.sh"
EPISODES=80 SEED=100 run_probes "${1:-}" --contact_cone=elliptic --time_limit=1000
