#!/usr/bin/env bash
# The paper's whole Fig. 3 data set from one command: both rolling settings (mu_R/a = 0.005 and 0), each the
# paper's ensemble of 5 samples of N = 1400, 4 of N = 5600 and 1 of N = 10976 (configs/paper-fig3-{rr,norr}.toml
# and the commands written in them), merged into one 10-sample ensemble each, analysed, and set beside the
# paper's Table 2.
#
# Usage: validation/fig3-dataset.sh WORK_DIR [RUN_OPTIONS...]
#   RUN_OPTIONS go to every `cohpack run`, e.g. `--solver static` for the static equilibrator or
#   `--set sample.seed=2` for another ensemble. An interrupted data set continues where it stopped when run
#   again with the same WORK_DIR and options (each part resumes from its checkpoint; finished parts are kept).
# Writes WORK_DIR/paper-{rr,norr}-{1400,5600,10976} (the parts), WORK_DIR/paper-{rr,norr} (the merged
# ensembles; table2 analyses each into its analysis/), WORK_DIR/table2.md and WORK_DIR/timing.csv (the
# wall time of every step).
# Samples of a part run in parallel where cores allow. Cost: hours on 2 cores (validation/README.md).
# FIG3_PARTS="N:SAMPLES ..." replaces the parts (default "1400:5 5600:4 10976:1"), for a quick try of the chain.
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:?usage: validation/fig3-dataset.sh WORK_DIR [RUN_OPTIONS...]}
shift
mkdir -p "$work"
cargo build --release --quiet
bin=target/release/cohpack
timing="$work/timing.csv"
[ -f "$timing" ] || echo "step,wall_s" >"$timing"
start=$SECONDS
timed() {
  local step=$1
  shift
  local t0=$SECONDS
  "$@"
  echo "$step,$((SECONDS - t0))" >>"$timing"
  echo "[fig3-dataset] $step done in $((SECONDS - t0)) s ($((SECONDS - start)) s in all)"
}
for rr in rr norr; do
  parts=()
  for part in ${FIG3_PARTS:-1400:5 5600:4 10976:1}; do
    n=${part%:*}
    samples=${part#*:}
    dir="$work/paper-$rr-$n"
    resume=()
    [ -d "$dir" ] && resume=(--resume)
    timed "run paper-$rr-$n" "$bin" run "configs/paper-fig3-$rr.toml" --out "$dir" \
      --set "sample.n=$n" --set "sample.samples=$samples" "${resume[@]}" "$@"
    parts+=("$dir")
  done
  rm -rf "$work/paper-$rr"
  timed "merge paper-$rr" "$bin" merge "${parts[@]}" --out "$work/paper-$rr"
done
timed table2 "$bin" table2 "$work/paper-rr" "$work/paper-norr" \
  --label "paper-rr (mu_R/a = 0.005)" --label "paper-norr (mu_R = 0)" \
  --reference validation/paper.toml --out "$work/table2.md"
echo "[fig3-dataset] the whole data set in $((SECONDS - start)) s; $work/table2.md, $timing"
