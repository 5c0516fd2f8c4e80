#!/usr/bin/env bash
# The clusters' mass-radius d_F (docs/MODEL.md section 8) at equal mean cluster mass: for each run
# directory, the first record of RUN/aggregation.csv whose mean cluster mass (disks / clusters) reaches
# each M of $DF_MASSES (default "5 10 20 40") and which has at least 10 clusters fitted; then, per M,
# the mean over the runs and its standard error. Aggregations of different gases (solid fraction,
# friction, N) are compared at the same cluster size this way, where the growth-stage median
# (growth-stage-df.sh) compares them at their own stopping points.
#
#   validation/df-at-equal-size.sh RUN...
#
# Prints "RUN M TIME D_F" per run and mass reached, then "mean M,RUNS,MEAN,ERR" per mass (ERR empty for
# one run; no line for a mass no run reached). With DF_CSV=FILE it also writes every such record of every
# run to FILE (run,time,mean_mass,d_f,d_f_err), for `cohpack plot FILE --x mean_mass --y d_f --series run`.
set -euo pipefail
masses=${DF_MASSES:-5 10 20 40}
for dir in "$@"; do
  case $dir in *[[:space:],]*) echo "df-at-equal-size.sh: $dir: a run path without spaces or commas expected" >&2; exit 2 ;; esac
done
# Every record with at least 10 clusters fitted, as RUN,TIME,MEAN_MASS,D_F,D_F_ERR.
all=$(for dir in "$@"; do
  [ -f "$dir/aggregation.csv" ] || continue
  n=$(sed -n 's/^n = \([0-9]*\)$/\1/p' "$dir/config.toml" | head -n 1)
  awk -F, -v n="$n" -v dir="$dir" 'NR > 1 && $4 >= 10 && $5 != "" {
    printf "%s,%s,%.4f,%s,%s\n", dir, $1, n / $2, $5, $6 }' "$dir/aggregation.csv"
done)
if [ -n "${DF_CSV:-}" ]; then
  { echo run,time,mean_mass,d_f,d_f_err; [ -z "$all" ] || echo "$all"; } > "$DF_CSV.tmp"
  mv "$DF_CSV.tmp" "$DF_CSV"
fi
[ -n "$all" ] || exit 0
# The first record of each run at each mass.
records=$(echo "$all" | awk -F, -v masses="$masses" 'BEGIN { k = split(masses, m, " ") }
  { for (i = 1; i <= k; i++) if (!(($1, i) in seen) && $3 >= m[i]) { seen[$1, i] = 1; print $1, m[i], $2, $4 } }')
[ -n "$records" ] || exit 0
echo "$records"
echo "$records" | awk '{ c[$2]++; s[$2] += $4; q[$2] += $4 * $4 }
  END { for (mass in c) {
          r = c[mass]; mu = s[mass] / r
          if (r == 1) printf "mean %s,1,%.4f,\n", mass, mu
          else { v = (q[mass] - r * mu * mu) / (r - 1); if (v < 0) v = 0
                 printf "mean %s,%d,%.4f,%.4f\n", mass, r, mu, sqrt(v / r) } } }' | sort -t' ' -k2 -g
