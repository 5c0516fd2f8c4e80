#!/usr/bin/env bash
# The Slurm route on this machine: set up a single-node Slurm (munge, slurmctld, slurmd, a config in a
# scratch directory), submit a tiny 2-sample ensemble through slurm/ensemble.sh, wait for the merge job,
# check its Table 2 report, and tear everything down. Needs root and Debian's `slurm-wlm` and `munge`
# (`apt-get install slurm-wlm`); not part of the test suite or CI.
#
#   slurm/test.sh            (KEEP=1 keeps the scratch directory)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
for tool in sbatch squeue slurmctld slurmd munged; do
    command -v "$tool" > /dev/null || { echo "$tool not found: apt-get install slurm-wlm munge"; exit 1; }
done
[ "$(id -u)" = 0 ] || { echo "slurm/test.sh starts the Slurm daemons: run it as root"; exit 1; }
cargo build --release --quiet --manifest-path "$root/Cargo.toml"
bin=$root/target/release/cohpack
work=$(mktemp -d -t cohpack-slurm.XXXXXX)
host=$(hostname -s)
cpus=$(nproc)
memory=$(awk '/MemTotal/{print int($2 / 1024 * 0.8)}' /proc/meminfo)
mkdir -p "$work"/{state,spool,log,munge,run}
chmod 700 "$work/munge"

cleanup() {
    [ -f "$work/run/slurmd.pid" ] && kill "$(cat "$work/run/slurmd.pid")" 2> /dev/null || true
    [ -f "$work/run/slurmctld.pid" ] && kill "$(cat "$work/run/slurmctld.pid")" 2> /dev/null || true
    [ -f "$work/munge/munged.pid" ] && kill "$(cat "$work/munge/munged.pid")" 2> /dev/null || true
    sleep 1
    if [ "${KEEP:-0}" = 1 ]; then echo "scratch kept: $work"; else rm -rf "$work"; fi
}
trap cleanup EXIT

# munge: a fresh key and socket of our own, so that nothing of the machine's is touched.
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
munged --force --key-file="$work/munge/munge.key" --socket="$work/munge/socket" \
    --pid-file="$work/munge/munged.pid" --log-file="$work/munge/munged.log" \
    --seed-file="$work/munge/seed" 
export SLURM_CONF=$work/slurm.conf
cat > "$SLURM_CONF" <<CONF
ClusterName=cohpack-test
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge/socket
CredType=cred/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/run/slurmctld.pid
SlurmdPidFile=$work/run/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$cpus RealMemory=$memory State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
slurmctld
slurmd
for _ in $(seq 60); do
    sinfo -h -o %T 2> /dev/null | grep -q idle && break
    sleep 1
done
sinfo

# A tiny ensemble: two samples of 60 disks, a short ramp.
"$bin" config --set sample.n=60 --set sample.samples=2 --set sample.seed=4 \
    --set protocol.final_pressure=0.0422 --set dynamics.max_strain_rate=0.05 \
    --set dynamics.drag_delay=0 --set equilibrium.max_time=2000 > "$work/tiny.toml"
out=$work/ensemble
COHPACK=$bin "$root/slurm/ensemble.sh" "$work/tiny.toml" "$out" --time=00:30:00 --mem=500M | tee "$work/submit.txt"
merge=$(awk '{for (i = 1; i < NF; i++) if ($i == "merge:") print $(i + 2)}' "$work/submit.txt" | tr -d ';')
start=$(date +%s)
while squeue -h -j "$merge" 2> /dev/null | grep -q .; do
    [ $(($(date +%s) - start)) -lt 1800 ] || { echo "the merge job did not end within 30 min"; exit 1; }
    sleep 5
done
for k in 0 1; do
    [ -f "$out/sample-$k/states.csv" ] || { echo "sample $k did not finish: $(tail -3 "$out/slurm-sample-$k.log")"; exit 1; }
done
[ -s "$out/table2.md" ] || { echo "no Table 2: $(tail -5 "$out/slurm-merge.log")"; exit 1; }
echo "the Slurm route works: 2 samples through sbatch, merged, Table 2 in $out/table2.md"
sed -n 1,12p "$out/table2.md"
