#!/usr/bin/env bash
# The regimes of the aggregation: d_F of the aggregate (before any pressure) against the bath friction,
# from the ballistic gas to the diffusion-limited one, on several samples of the same gases (the gas of
# sample K does not depend on the bath: every friction starts from the same disks and velocities).
#
#   validation/dla-regimes.sh WORK [JOBS] [JOB...]
#
# JOB is "FRICTION K" (FRICTION a number in 1/T0, or "ballistic"); default: every friction of
# $DLA_FRICTIONS and "ballistic", samples 0 to $DLA_SAMPLES - 1, ballistic first, then from the lowest
# friction up (the fastest to aggregate). Settings, from the environment:
#   DLA_CONFIG      the config of the gas and the law (default configs/paper-fig3-rr.toml)
#   DLA_N           disks per sample (default 5600)
#   DLA_SAMPLES     samples per friction (default 3)
#   DLA_FRICTIONS   the frictions (default "0.001 0.01 0.1 1")
#   DLA_TEMPERATURE the bath temperature in units of F0 D0 / 2 (default 0.5)
#   DLA_FRACTION    aggregation.largest_cluster_fraction (default 0.9)
#   DLA_NOISE       aggregation.bath_noise (default gaussian)
#   DLA_CHECKPOINT  aggregation.checkpoint_interval in T0, the spacing of aggregation.csv's records
#                   (default 10)
#   DLA_GAS_FRACTION gas.solid_fraction, the gas's Phi_I (default: the config's)
# Each job runs `cohpack run --aggregate-only --sample K` into WORK/g<FRICTION> (or WORK/ballistic) and
# resumes from its checkpoint when run again, so an interrupted map continues where it stopped; a
# finished job returns at once. Each friction's aggregates are then measured together:
#   WORK/df-g<FRICTION>.csv (each sample's d_F; `cohpack fractal`) and WORK/regimes.csv (per friction:
#   the samples aggregated, those with a fractal range, the mean d_F of I(k) and its standard error over
#   them; then the mass-radius d_F of the clusters: each sample's median over the records of its growth
#   stage in aggregation.csv (at least 10 clusters fitted, radii spanning a factor 4), its mean over the
#   samples that have such records and the standard error (none with one sample); the ballistic row has
#   friction 0).
set -euo pipefail
work=${1:?usage: dla-regimes.sh WORK [JOBS] [JOB...]}
jobs=${2:-$(nproc)}
shift $(($# >= 2 ? 2 : 1))
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${COHPACK:-$root/target/release/cohpack}
config=${DLA_CONFIG:-$root/configs/paper-fig3-rr.toml}
n=${DLA_N:-5600}
samples=${DLA_SAMPLES:-3}
frictions=${DLA_FRICTIONS:-0.001 0.01 0.1 1}
temperature=${DLA_TEMPERATURE:-0.5}
fraction=${DLA_FRACTION:-0.9}
noise=${DLA_NOISE:-gaussian}
checkpoint=${DLA_CHECKPOINT:-10}
gas_fraction=${DLA_GAS_FRACTION:-}
export work bin config n samples temperature fraction noise checkpoint gas_fraction

# The run directory of sample K of a run into OUT (a single sample is written into OUT itself).
sample_dir() { if [ "$samples" -gt 1 ]; then echo "$1/sample-$2"; else echo "$1"; fi; }
export -f sample_dir

aggregate() { # FRICTION K
  local f=$1 k=$2 name out
  local keys=(--set "sample.n=$n" --set "sample.samples=$samples"
    --set "aggregation.largest_cluster_fraction=$fraction"
    --set "aggregation.checkpoint_interval=$checkpoint")
  [ -z "$gas_fraction" ] || keys+=(--set "gas.solid_fraction=$gas_fraction")
  if [ "$f" = ballistic ]; then
    name=ballistic
  else
    name=g$f
    keys+=(--set aggregation.kind=brownian --set "aggregation.friction=$f"
      --set "aggregation.bath_temperature=$temperature")
    [ "$noise" = gaussian ] || keys+=(--set "aggregation.bath_noise=$noise")
  fi
  out=$work/$name
  local resume=()
  [ -f "$(sample_dir "$out" "$k")/checkpoint.json" ] && resume=(--resume)
  echo "$name sample $k: start $(date -u +%FT%TZ)"
  RAYON_NUM_THREADS=1 "$bin" run "$config" "${keys[@]}" --aggregate-only --sample "$k" \
    --out "$out" "${resume[@]}" >> "$work/$name-$k.log" 2>&1
  echo "$name sample $k: end $(date -u +%FT%TZ)"
}
export -f aggregate
mkdir -p "$work"

if [ $# -gt 0 ]; then printf '%s\n' "$@"; else
  for k in $(seq 0 $((samples - 1))); do echo "ballistic $k"; done
  for f in $frictions; do
    for k in $(seq 0 $((samples - 1))); do echo "$f $k"; done
  done
fi | xargs -P "$jobs" -L 1 bash -c 'aggregate "$@"' _

# d_F of every friction whose aggregates are all there.
echo "friction,temperature,samples,fitted,d_f,d_f_err,mass_radius_fitted,d_f_mass_radius,d_f_mass_radius_err" \
  > "$work/regimes.csv.tmp"
for name in ballistic $(for f in $frictions; do echo "g$f"; done); do
  dirs=()
  for k in $(seq 0 $((samples - 1))); do
    dir=$(sample_dir "$work/$name" "$k")
    [ -f "$dir/aggregated.json" ] && dirs+=("$dir")
  done
  [ ${#dirs[@]} -gt 0 ] || continue
  line=$("$bin" fractal "${dirs[@]}" --out "$work/df-$name" | tail -n 1)
  echo "$line"
  # "mean d_F over M of S files: D ± E (...)": M samples had a fractal range.
  read -r m d e <<< "$(sed -E 's/mean d_F over ([0-9]+) of [0-9]+ files: ([0-9.NaN-]+) ± ([0-9.NaN-]+).*/\1 \2 \3/' <<< "$line")"
  case $name in ballistic) f=0 t=0 ;; *) f=${name#g} t=$temperature ;; esac
  # The mass-radius d_F of each sample (the median over its growth stage), then the mean over them.
  mr=$("$root/validation/growth-stage-df.sh" "${dirs[@]}" | sed -n 's/^mean //p')
  echo "$f,$t,${#dirs[@]},$m,$d,$e,$mr" >> "$work/regimes.csv.tmp"
done
mv "$work/regimes.csv.tmp" "$work/regimes.csv"
echo "wrote $work/regimes.csv"
