#!/usr/bin/env bash
# Protocol v1 (docs/validation.md): run the figure sweeps seed-major and resumably.
#
# Seed s of every arm runs before seed s + 1 of any, so that each finished seed adds a
# complete pair to every comparison, and the script can stop at any moment: a rerun
# skips the finished runs and resumes the interrupted ones from their checkpoints.
#
#   bash validation/run_protocol_v1.sh [JOBS] [SPECS...]
#
# JOBS defaults to the number of cores; SPECS to every v1 sweep (each by its name under
# validation/sweeps/), in one seed-major loop: round s runs seed s of each sweep that has
# one, so a sweep of 10 seeds (Fig. 7, the buffer claims) is complete after round 10
# instead of waiting for Fig. 6's 30. The order changes no run and no result. A round
# whose runs have all finished is skipped without touching the folder (a rerun of a
# sweep with fewer seeds would rewrite its spec.json and summary.csv to those seeds).
#
# REFCLA_RESULTS (default validation/results) is where the sweep folders go, and
# REFCLA_SWEEP_ARGS adds options to every sweep, e.g. for a dry run of the pipeline:
#   REFCLA_RESULTS=/tmp/r REFCLA_SWEEP_ARGS="--set steps=6000 \
#     --run validation.synthetic_run:synthetic_run" bash validation/run_protocol_v1.sh
# REFCLA_COMMIT=1 commits each sweep's folder after each round (only that folder, so other
# work in the tree is left alone): a round returns when all its runs have ended, so only
# finished runs (and the error.txt of a run that failed twice) are committed; run it in a
# clone of its own, since the commits go to that clone's current branch.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs="${1:-$(python -c 'import os; print(os.cpu_count())')}"
shift || true
results="${REFCLA_RESULTS:-validation/results}"
read -r -a extra <<< "${REFCLA_SWEEP_ARGS:-}"
specs=("$@")
if [ ${#specs[@]} -eq 0 ]; then
  specs=(v1_fig6_ip v1_fig6_idp v1_fig7_ip v1_fig7_idp v1_buffer_idp v1_ip_sensitivity)
fi
seed_count() {  # the spec's seeds (its top-level "seeds")
  python -c 'import sys, tomllib; print(tomllib.load(open(sys.argv[1], "rb"))["seeds"])' \
    "validation/sweeps/$1.toml"
}
round_done() {  # every run of seeds 0 .. $2-1 of sweep $1 has finished (a dry run: reads only)
  local line
  line=$(python -m refcla.run.sweep "validation/sweeps/$1.toml" --out "$results/$1" \
    --seeds "$2" "${extra[@]}" --dry-run 2>/dev/null | tail -n 1)
  [[ $line =~ ^([0-9]+)\ runs,\ ([0-9]+)\ complete ]] && [ "${BASH_REMATCH[1]}" = "${BASH_REMATCH[2]}" ]
}
commit_round() {  # commit sweep $1's folder after round $2, if anything changed
  local seeds="seeds 0-$(($2 - 1))"
  if [ "$2" -eq 1 ]; then seeds="seed 0"; fi
  git add -- "$results/$1"
  git diff --cached --quiet -- "$results/$1" ||
    git commit -q -m "validation: protocol v1 $1, finished runs ($seeds)" -- "$results/$1"
}
run_seed_major() {
  local max=0 n s
  for s in "$@"; do n=$(seed_count "$s"); [ "$n" -gt "$max" ] && max=$n; done
  for n in $(seq 1 "$max"); do
    for s in "$@"; do
      [ "$n" -le "$(seed_count "$s")" ] || continue
      round_done "$s" "$n" && continue
      python -m refcla.run.sweep "validation/sweeps/$s.toml" --out "$results/$s" \
        --seeds "$n" --jobs "$jobs" --no-progress "${extra[@]}"
      if [ "${REFCLA_COMMIT:-0}" = 1 ]; then commit_round "$s" "$n"; fi
    done
  done
}
run_seed_major "${specs[@]}"
