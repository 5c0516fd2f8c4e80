#!/usr/bin/env bash
# One sample of an ensemble per array task (slurm/ensemble.sh submits it): `cohpack run CONFIG --sample K`
# into OUT/sample-K, K = SLURM_ARRAY_TASK_ID, resumed from its checkpoint when the task runs again
# (a requeue, or a second submission after a time limit).
#
# Resources (slurm/README.md, measured): one N = 1400 sample of the Fig. 3 ramp takes 0.3-2 h of one
# core and under 30 MB; larger N need a longer --time at submission (slurm/ensemble.sh passes its
# extra arguments to sbatch).
#SBATCH --job-name=cohpack-sample
#SBATCH --cpus-per-task=1
#SBATCH --mem=1G
#SBATCH --time=04:00:00
set -euo pipefail
config=${1:?usage: sample.sbatch CONFIG OUT [COHPACK]}
out=${2:?usage: sample.sbatch CONFIG OUT [COHPACK]}
bin=${3:-cohpack}
k=${SLURM_ARRAY_TASK_ID:?run as an array task (slurm/ensemble.sh)}
resume=()
[ -f "$out/sample-$k/checkpoint.json" ] && resume=(--resume)
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
exec "$bin" run "$config" --sample "$k" --out "$out" -q "${resume[@]}"
