#!/usr/bin/env bash
# The whole consolidation ramp with the default barostat on the N = 1400 gases of the barostat study
# (validation/barostat-study.sh made STUDY_DIR/base/{norr,rr}/sample-K: gas and aggregation), one job per
# sample and setting, paired with the study: every ramp starts from the base aggregate of its sample.
#
#   validation/ensemble-ramps.sh STUDY_DIR [JOBS] [JOB...]
#
# JOB is "SETTING K" (default: every sample 0-4 of both settings whose aggregate is there, longest first).
# Each job writes STUDY_DIR/ramps/SETTING/sample-K and resumes from its checkpoint when run again, so an
# interrupted ensemble continues where it stopped (a finished one returns at once). Then
#
#   cohpack analyze STUDY_DIR/ramps/SETTING
#   cohpack table2 ...            (validation/table2-barostat.md says which)
set -euo pipefail
study=${1:?usage: ensemble-ramps.sh STUDY_DIR [JOBS] [JOB...]}
jobs=${2:-$(nproc)}
shift $(($# >= 2 ? 2 : 1))
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${COHPACK:-$root/target/release/cohpack}
export study bin root

ramp() { # SETTING K
  local s=$1 k=$2 out=$study/ramps/$1 dir=$study/ramps/$1/sample-$2
  local aggregate=$study/base/$s/sample-$k/aggregated.json
  [ -f "$aggregate" ] || { echo "ramp $s $k: no aggregate at $aggregate yet"; return 0; }
  local start=(--from-aggregate "$aggregate")
  [ -f "$dir/aggregate-source.txt" ] && start=(--resume)
  echo "ramp $s $k: start $(date -u +%FT%TZ)"
  RAYON_NUM_THREADS=1 "$bin" run "$root/configs/paper-fig3-$s.toml" --sample "$k" --out "$out" \
    "${start[@]}" >> "$study/ramps/$s-$k.log" 2>&1
  echo "ramp $s $k: end $(date -u +%FT%TZ)"
}
export -f ramp
mkdir -p "$study/ramps"

if [ $# -gt 0 ]; then printf '%s\n' "$@"; else
  for k in 0 1 2 3 4; do echo "rr $k"; done
  for k in 0 1 2 3 4; do echo "norr $k"; done
fi | xargs -P "$jobs" -L 1 bash -c 'ramp "$@"' _
