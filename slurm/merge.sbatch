#!/usr/bin/env bash
# After every sample of the array (slurm/ensemble.sh makes it depend on them): join OUT/sample-* into
# OUT/ensemble, analyse it and write Table 2 beside the reference values into OUT/table2.md.
# Minutes of one core for ten N = 1400 samples.
#SBATCH --job-name=cohpack-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=01:00:00
set -euo pipefail
out=${1:?usage: merge.sbatch OUT REFERENCE [COHPACK]}
reference=${2:?usage: merge.sbatch OUT REFERENCE [COHPACK]}
bin=${3:-cohpack}
rm -rf "$out/ensemble"
"$bin" merge "$out"/sample-* --out "$out/ensemble"
"$bin" table2 "$out/ensemble" --reference "$reference" --out "$out/table2.md" \
    --label "$(basename "$out"), $(ls -d "$out"/sample-* | wc -l) samples"
