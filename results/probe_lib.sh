# Sourced by the probe scripts (results/*_probes/run.sh, results/experiment_*/probes.sh).
# run_probes LANE [FLAG...]: one `launch/eval.py --report` per (plan, variant) of the
# caller's PLANS ("name|object|flags") and VARIANTS ("name|flags") into $OUT, $EPISODES
# episodes (default 100) of --seed=$SEED (default 0: the scored episodes; tuning sweeps
# use others), with FLAG... and a compensated arm. It skips reports that are
# already there (resume) and variants the caller's `skip_variant VARIANT PLAN_FLAGS`
# refuses. LANE (0 or 1, or empty for all) runs every other plan, so two shells can
# share the work.
run_probes() {
  local lane=$1
  shift
  local i name object flags variant vname vflags report
  for i in "${!PLANS[@]}"; do
    if [[ -n "$lane" && $((i % 2)) -ne $lane ]]; then continue; fi
    IFS='|' read -r name object flags <<< "${PLANS[$i]}"
    for variant in "${VARIANTS[@]}"; do
      IFS='|' read -r vname vflags <<< "$variant"
      if skip_variant "$vname" "$flags"; then continue; fi
      report="$OUT/${name}_${vname}.md"
      if [[ -f $report ]]; then continue; fi  # finished earlier: resume
      # shellcheck disable=SC2086
      $PY launch/eval.py --task="relocate_$object" --policy=scripted --action_space=synergy \
        "$@" --plan_override=gravity_compensation=True $flags $vflags --episodes="${EPISODES:-100}" \
        --seed="${SEED:-0}" --report="$report.tmp" 2>/dev/null | grep "episodes ${EPISODES:-100}"
      mv "$report.tmp" "$report"
    done
  done
}

# probe_residual_runs OUT LANE RUN...: each residual RUN's policy beside its plan alone, at
# the paper's 1000 steps with 6 re-grasps (RelocatePlan.retries), 100 episodes (--seed=0:
# the same episodes for both lines), into OUT/EXPERIMENT_RUN.md. It skips reports that are
# already there (resume). LANE (0 or 1, or empty for all) runs every other run, so two
# shells can share the work.
probe_residual_runs() {
  local out=$1 lane=$2
  shift 2
  local runs=("$@") i run name
  mkdir -p "$out"
  for i in "${!runs[@]}"; do
    if [[ -n "$lane" && $((i % 2)) -ne $lane ]]; then continue; fi
    run=${runs[$i]}
    name=$(basename "$(dirname "$run")")_$(basename "$run")
    if [[ -f $out/$name.md ]]; then continue; fi  # probed earlier: resume
    "$PY" launch/eval.py --checkpoint="$run" --teacher_of="$run" --run_time_limit=1000 \
      --plan_override=retries=6 --episodes=100 --seed=0 --report="$out/$name.md.tmp"
    mv "$out/$name.md.tmp" "$out/$name.md"  # both lines written: done
  done
}
