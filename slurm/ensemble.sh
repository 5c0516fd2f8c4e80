#!/usr/bin/env bash
# An ensemble on a Slurm cluster: one array task per sample (slurm/sample.sbatch), then a job that merges
# them and writes Table 2 (slurm/merge.sbatch), submitted to run only after every sample succeeded.
#
#   slurm/ensemble.sh CONFIG OUT [SBATCH_OPTION...]
#
# The number of samples is CONFIG's `sample.samples`. OUT must be on a file system every node sees.
# SBATCH_OPTION goes to both submissions (e.g. --partition=short, --time=08:00:00 for N = 5600).
# COHPACK names the binary (default: `cohpack` on the PATH), REFERENCE the reference values (default:
# validation/paper.toml). Prints the two job ids; the report is OUT/table2.md.
set -euo pipefail
config=$(realpath "${1:?usage: ensemble.sh CONFIG OUT [SBATCH_OPTION...]}")
out=${2:?usage: ensemble.sh CONFIG OUT [SBATCH_OPTION...]}
shift 2
here=$(cd "$(dirname "$0")" && pwd)
bin=${COHPACK:-cohpack}
reference=$(realpath "${REFERENCE:-$here/../validation/paper.toml}")
command -v sbatch > /dev/null || { echo "sbatch not found: this route needs a Slurm cluster"; exit 1; }
samples=$("$bin" config "$config" | awk -F' *= *' '/^\[/{section=$0} section=="[sample]" && $1=="samples"{print $2}')
[ -n "$samples" ] && [ "$samples" -ge 1 ] || { echo "$config: no sample.samples >= 1"; exit 1; }
mkdir -p "$out"
out=$(realpath "$out")
array=$(sbatch --parsable "$@" --array=0-$((samples - 1)) --output="$out/slurm-sample-%a.log" \
    "$here/sample.sbatch" "$config" "$out" "$bin")
merge=$(sbatch --parsable "$@" --dependency=afterok:"$array" --output="$out/slurm-merge.log" \
    "$here/merge.sbatch" "$out" "$reference" "$bin")
echo "samples: job $array (array 0-$((samples - 1))), merge: job $merge; report: $out/table2.md"
