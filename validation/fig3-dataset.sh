#!/usr/bin/env bash
# The paper's whole Fig. 3 data set from one command: both rolling settings (mu_R/a = 0.005 and 0), each the
# paper's ensemble of 5 samples of N = 1400, 4 of N = 5600 and 1 of N = 10976 (configs/paper-fig3-{rr,norr}.toml
# and the commands written in them), merged into one 10-sample ensemble each, analysed, and set beside the
# paper's Table 2.
#
# Usage: validation/fig3-dataset.sh WORK_DIR [RUN_OPTIONS...]
#   RUN_OPTIONS go to every `cohpack run`, e.g. `--solver static` for the static equilibrator or
#   `--set sample.seed=2` for another ensemble. An interrupted data set continues where it stopped when run
#   again with the same WORK_DIR and options (each sample resumes from its checkpoint; finished ones are kept).
# Writes WORK_DIR/paper-{rr,norr}-{1400,5600,10976} (the parts), WORK_DIR/paper-{rr,norr} (the merged
# ensembles; table2 analyses each into its analysis/), WORK_DIR/table2.md, WORK_DIR/timing.csv (the wall
# time of every job and step) and WORK_DIR/logs/ (the progress lines of every sample).
#
# Scheduling: every sample of both ensembles is one job (`cohpack run --sample K`, the same bits as in the
# whole part's run), one thread each (FIG3_THREADS below), FIG3_JOBS at a time (default: the number of cores),
# largest N first.
# Longest-first keeps every core busy to the end: running the parts one after another would leave all but
# one core idle during each N = 10976 sample, the longest job of the set. Each job's progress lines go to
# its log, and a line here says when each job starts and ends.
# Cost: hours on 2 cores (validation/README.md); the aggregation is about half of it, and
# `--set aggregation.time_step_factor=0.4` halves that (Phi(0.01) unchanged within +-0.003 over 5 paired
# samples with rolling resistance, +-0.007 without; validation/README.md). `--set
# aggregation.largest_cluster_fraction=0.99` ends each aggregation once 99 % of the disks are one cluster: 24-55 %
# less aggregation at N = 1400, Phi(0.01) moved by -0.0003 +- 0.0008 (rr) and +0.0010 +- 0.0015 (norr), paired
# over 5 samples each; the default is MODEL.md's one cluster.
# FIG3_PARTS="N:SAMPLES ..." replaces the parts (default "1400:5 5600:4 10976:1"), for a quick try of the chain.
# FIG3_THREADS="N:THREADS ..." runs each sample of N disks on that many threads instead of one, for a machine
# with more cores than the samples fill: the critical path is the N = 10976 sample, whose four blocks can use
# four threads (same bits on any number; validation/cost.md). Keep the threads of the jobs that run together
# within the cores: FIG3_JOBS counts jobs, not threads.
# COHPACK=BINARY runs that binary instead of building target/release/cohpack (a long data set keeps its build
# while the tree changes).
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:?usage: validation/fig3-dataset.sh WORK_DIR [RUN_OPTIONS...]}
shift
for pair in ${FIG3_THREADS:-}; do
  if ! [[ $pair =~ ^[0-9]+:[1-9][0-9]*$ ]]; then
    echo "FIG3_THREADS: expected N:THREADS pairs like \"10976:4 5600:2\", got \"$pair\"" >&2
    exit 2
  fi
done
mkdir -p "$work/logs"
if [ -n "${COHPACK:-}" ]; then
  bin=$COHPACK
else
  cargo build --release --quiet
  bin=target/release/cohpack
fi
timing="$work/timing.csv"
[ -f "$timing" ] || echo "step,wall_s" >"$timing"
start=$(date +%s)
elapsed() { echo $(($(date +%s) - start)); }
parts=${FIG3_PARTS:-1400:5 5600:4 10976:1}

# The jobs, one line each "rr n samples k", largest n first.
jobs_list=$(for rr in rr norr; do
  for part in $parts; do
    n=${part%:*}
    for ((k = 0; k < ${part#*:}; k++)); do echo "$rr ${n} ${part#*:} $k"; done
  done
done | sort -k2,2nr -k1,1 -k4,4n)

# One sample: run (or resume) it, its output to its log; a line when it starts and when it ends.
# Arguments: RUN_OPTIONS... rr n samples k (xargs puts the job's line last).
job() {
  local rr=${*: -4:1} n=${*: -3:1} samples=${*: -2:1} k=${*: -1:1}
  set -- "${@:1:$#-4}"
  local name="paper-$rr-$n sample $k" log="$work/logs/paper-$rr-$n-$k.log" t0=$SECONDS threads=1 pair
  for pair in ${FIG3_THREADS:-}; do [ "${pair%%:*}" = "$n" ] && threads=${pair#*:}; done
  echo "[fig3-dataset] $name: started on $threads thread(s) ($log)"
  if RAYON_NUM_THREADS=$threads "$bin" run "configs/paper-fig3-$rr.toml" --out "$work/paper-$rr-$n" \
    --set "sample.n=$n" --set "sample.samples=$samples" --sample "$k" --resume "$@" >>"$log" 2>&1; then
    echo "run $name,$((SECONDS - t0))" >>"$timing"
    echo "[fig3-dataset] $name: done in $((SECONDS - t0)) s ($(elapsed) s in all)"
  else
    echo "[fig3-dataset] $name: FAILED after $((SECONDS - t0)) s; the end of $log:" >&2
    tail -n 5 "$log" >&2
    return 1
  fi
}
export -f job elapsed
export work bin timing start FIG3_THREADS
jobs=${FIG3_JOBS:-$(nproc)}
echo "[fig3-dataset] $(echo "$jobs_list" | wc -l) samples, $jobs at a time, largest first"
if ! echo "$jobs_list" | xargs -P "$jobs" -L 1 bash -c 'job "$@"' job "$@"; then
  echo "[fig3-dataset] some samples failed (above); run the same command again to retry them" >&2
  exit 1
fi

timed() {
  local step=$1
  shift
  local t0=$SECONDS
  "$@"
  echo "$step,$((SECONDS - t0))" >>"$timing"
  echo "[fig3-dataset] $step done in $((SECONDS - t0)) s ($(elapsed) s in all)"
}
for rr in rr norr; do
  dirs=()
  for part in $parts; do dirs+=("$work/paper-$rr-${part%:*}"); done
  rm -rf "$work/paper-$rr"
  timed "merge paper-$rr" "$bin" merge "${dirs[@]}" --out "$work/paper-$rr"
done
timed table2 "$bin" table2 "$work/paper-rr" "$work/paper-norr" \
  --label "paper-rr (mu_R/a = 0.005)" --label "paper-norr (mu_R = 0)" \
  --reference validation/paper.toml --out "$work/table2.md"
echo "whole data set,$(elapsed)" >>"$timing"
echo "[fig3-dataset] the whole data set in $(elapsed) s; $work/table2.md, $timing"
