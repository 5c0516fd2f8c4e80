#!/usr/bin/env bash
# How much do the choices the paper leaves open move Phi after P* = 0.01?
# Runs the assembly (gas -> aggregation -> P* = 0.01) of N disks, with and without rolling resistance, for the
# default choices with three seeds (the sample-to-sample scatter) and for each choice moved with seed 1, then writes
# validation/parameter-study.md (a table made by `cohpack summary`) and its figure.
#
# Usage: validation/parameter-study.sh [N] [WORK_DIR]     (defaults: N = 400, WORK_DIR = target/parameter-study)
# About 15 minutes on one core at N = 400.
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-400}
work=${2:-target/parameter-study}
mkdir -p "$work"
cargo build --release --quiet
bin=target/release/cohpack
common=(--set "sample.n=$n" --set protocol.final_pressure=0.01 --quiet)
runs=()
labels=()
variant() {
  local label=$1
  shift
  if [ ! -f "$work/$label/checkpoint.json" ]; then
    "$bin" run --out "$work/$label" "${common[@]}" "$@" >/dev/null
  else
    "$bin" run --out "$work/$label" "${common[@]}" "$@" --resume >/dev/null
  fi
  runs+=("$work/$label")
  labels+=("$label")
}
for seed in 1 2 3; do variant "rr-seed$seed" --set "sample.seed=$seed"; done
variant rr-zeta0.2 --set law.zeta=0.2
variant rr-zeta0.9 --set law.zeta=0.9
variant rr-v0-0.3 --set gas.v0_over_vstar=0.3
variant rr-v0-3 --set gas.v0_over_vstar=3
variant rr-cellmass0.4 --set dynamics.cell_mass=0.4
variant rr-cellmass40 --set dynamics.cell_mass=40
variant rr-drag0.05 --set dynamics.drag=0.05
variant rr-drag1 --set dynamics.drag=1
for seed in 1 2 3; do variant "norr-seed$seed" --set law.mu_r=0 --set "sample.seed=$seed"; done
variant norr-zeta0.9 --set law.mu_r=0 --set law.zeta=0.9
variant norr-v0-0.3 --set law.mu_r=0 --set gas.v0_over_vstar=0.3
args=()
for k in "${!runs[@]}"; do args+=("${runs[$k]}" --label "${labels[$k]}"); done
"$bin" summary "${args[@]}" --reference validation/paper.toml --out validation/parameter-study.md >/dev/null
echo "wrote validation/parameter-study.md"
