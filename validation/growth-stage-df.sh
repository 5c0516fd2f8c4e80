#!/usr/bin/env bash
# The mass-radius d_F of aggregations (docs/MODEL.md section 8): for each run directory, the median of
# d_F over the records of its growth stage in RUN/aggregation.csv (at least 10 clusters fitted, radii of
# gyration spanning a factor 4), then the mean of those medians and its standard error.
#
#   validation/growth-stage-df.sh RUN...
#
# Prints a line "RUN MEDIAN RECORDS" per run with such records, then "mean N,MEAN,ERR" over them
# ("mean 0,," for none; ERR empty for one run).
set -euo pipefail
for dir in "$@"; do
  [ -f "$dir/aggregation.csv" ] || continue
  awk -F, 'NR > 1 && $4 >= 10 && $8 >= 4 * $7 { print $5 }' "$dir/aggregation.csv" | sort -g |
    awk -v dir="$dir" '{ v[NR] = $1 }
      END { if (NR > 0) print dir, (NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2), NR }'
done | awk '{ print; n++; s += $2; q += $2 * $2 }
  END { if (n == 0) { print "mean 0,," } else if (n == 1) { printf "mean 1,%.4f,\n", s }
        else { m = s / n; v = (q - n * m * m) / (n - 1); if (v < 0) v = 0
               printf "mean %d,%.4f,%.4f\n", n, m, sqrt(v / n) } }'
