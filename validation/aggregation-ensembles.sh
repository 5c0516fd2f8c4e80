#!/usr/bin/env bash
# The paper's open question on the N = 1400 ensembles: the same gases aggregated ballistically
# (configs/paper-fig3-SETTING.toml) and in a Langevin bath (configs/dla-SETTING.toml), each then through
# the same assembly and consolidation ramp, and the tensile strength of their states.
#
#   validation/aggregation-ensembles.sh WORK [JOBS] [JOB...]
#
# JOB is "KIND SETTING K": KIND ballistic, dla or records, SETTING rr or norr, K the sample (default:
# every sample 0-4 of every kind, rr first). A ballistic or dla job runs `cohpack run --sample K` into
# WORK/KIND-SETTING, then `cohpack tension` (static stepwise test and LP) on its states into
# WORK/tension/KIND-SETTING/sample-K. A records job aggregates the ballistic gas again with cluster
# records every 10 T0 (the bath's config has them; the defaults' 50 T0 leave two or three records in a
# ballistic growth stage) into WORK/records-SETTING: the spacing of the chunks moves the trajectory at the
# level of rounding, so the ballistic states come from the run with the defaults. Every job resumes when
# run again, so an interrupted ensemble continues where it stopped. Then, for each setting whose
# ensembles are complete:
#   WORK/table2-SETTING.md       Table 2 of both ensembles (`cohpack table2`, Eq. 3 and Eq. 1 fits)
#   WORK/strength-SETTING.{csv,svg,png}  P_T* against P_c*, mean ± standard error (`tension-figure --ensemble`)
#   WORK/structure-SETTING.csv   the mean Phi and z of both ensembles at every P* (their analysis/structure.csv),
#   WORK/structure-SETTING-{phi,z}.{svg,png}  drawn against P*
#   WORK/df-SETTING.txt          the clusters' mass-radius d_F per sample and the mean
#                                (validation/growth-stage-df.sh)
# COHPACK_SET="KEY=VALUE ..." passes each pair to every run as --set KEY=VALUE: an ensemble that joins
# one made by an older build takes that build's stored keys (`resume` refuses a differing one).
set -euo pipefail
work=${1:?usage: aggregation-ensembles.sh WORK [JOBS] [JOB...]}
jobs=${2:-$(nproc)}
shift $(($# >= 2 ? 2 : 1))
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${COHPACK:-$root/target/release/cohpack}
export work bin root COHPACK_SET

sample() { # KIND SETTING K
  local kind=$1 s=$2 k=$3 config=$root/configs/paper-fig3-$2.toml keys=() pair
  for pair in ${COHPACK_SET:-}; do keys+=(--set "$pair"); done
  case $kind in
    dla) config=$root/configs/dla-$s.toml ;;
    records) keys+=(--aggregate-only --set aggregation.checkpoint_interval=10) ;;
  esac
  local dir=$work/$kind-$s/sample-$k tension=$work/tension/$kind-$s/sample-$k
  echo "$kind $s $k: start $(date -u +%FT%TZ)"
  if ! RAYON_NUM_THREADS=1 "$bin" run "$config" "${keys[@]}" --sample "$k" --out "$work/$kind-$s" \
    --resume >> "$work/$kind-$s-$k.log" 2>&1; then
    echo "$kind $s $k: the run failed (its state is kept; see $work/$kind-$s-$k.log)"
    return 0
  fi
  if [ "$kind" != records ] && [ ! -f "$tension/tension.csv" ]; then
    mkdir -p "$work/tension/$kind-$s"
    RAYON_NUM_THREADS=1 "$bin" tension "$dir" --no-stepwise-dynamic --no-smooth --out "$tension" -q \
      > "$tension.log" 2>&1
  fi
  echo "$kind $s $k: end $(date -u +%FT%TZ)"
}
export -f sample
mkdir -p "$work"

if [ $# -gt 0 ]; then printf '%s\n' "$@"; else
  for s in rr norr; do for k in 0 1 2 3 4; do
    echo "dla $s $k"; echo "ballistic $s $k"; echo "records $s $k"
  done; done
fi | xargs -P "$jobs" -L 1 bash -c 'sample "$@"' _

for s in rr norr; do
  complete=1
  for k in 0 1 2 3 4; do
    for kind in ballistic dla; do
      [ -f "$work/tension/$kind-$s/sample-$k/tension.csv" ] || complete=0
    done
    [ -f "$work/records-$s/sample-$k/aggregated.json" ] || complete=0
  done
  [ $complete = 1 ] || { echo "$s: the ensembles are not complete yet"; continue; }
  mu=$(grep -m1 '^mu_r' "$root/configs/dla-$s.toml" | sed 's/.*= *//')
  "$bin" table2 "$work/ballistic-$s" "$work/dla-$s" --reference "$root/validation/paper.toml" \
    --label "$s, ballistic, 5 x 1400" --label "$s, Langevin bath, 5 x 1400" --out "$work/table2-$s.md"
  "$bin" tension-figure --ensemble "$work/tension/ballistic-$s" "$work/tension/dla-$s" \
    --label "ballistic, mu_R/a = $mu" --label "Langevin bath, mu_R/a = $mu" --out "$work/strength-$s"
  for kind in ballistic dla; do
    awk -F, -v kind="$kind" 'NR == 1 { for (i = 1; i <= NF; i++) c[$i] = i; next }
      { print kind "," $c["stage"] "," $c["p_star"] "," $c["solid_fraction"] "," $c["solid_fraction_err"] \
          "," $c["z"] "," $c["z_err"] "," $c["samples"] }' "$work/$kind-$s/analysis/structure.csv"
  done | { echo aggregation,stage,p_star,solid_fraction,solid_fraction_err,z,z_err,samples; cat; } \
    > "$work/structure-$s.csv"
  "$bin" plot "$work/structure-$s.csv" --x p_star --y solid_fraction --series aggregation \
    --title "$s: solid fraction against P*" --out "$work/structure-$s-phi"
  "$bin" plot "$work/structure-$s.csv" --x p_star --y z --series aggregation \
    --title "$s: contacts per disk against P*" --out "$work/structure-$s-z"
  for kind in records dla; do
    echo "$kind"
    "$root/validation/growth-stage-df.sh" "$work/$kind-$s"/sample-{0,1,2,3,4}
  done > "$work/df-$s.txt"
  cat "$work/df-$s.txt"
done
