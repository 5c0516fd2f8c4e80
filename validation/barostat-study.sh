#!/usr/bin/env bash
# The barostat study (validation/barostat.md): the assembled state under P* = 0.01 of the ten N = 1400
# gases of configs/paper-fig3-{norr,rr}.toml against the cell's strain rate, the drag and the normal
# damping, paired: every variant starts from the same aggregate (`cohpack run --from-aggregate`), so the
# differences are those of the assembly alone.
#
#   validation/barostat-study.sh STUDY_DIR [JOBS]
#
# STUDY_DIR/base/{norr,rr}/sample-K: the gas, its aggregation and the assembly with the former barostat
# (a heavy damped cell: cell_mass 14, cell_damping 1, drag 0.2); STUDY_DIR/map/SETTING-VARIANT/sample-K:
# each variant's assembly. Every job skips what is already there, so an interrupted study resumes where
# it stopped. JOBS jobs run at a time (default: the cores). Then
#
#   python3 validation/barostat_table.py STUDY_DIR validation/barostat r3e-3
#   cohpack plot validation/barostat.csv --x max_strain_rate --y solid_fraction --series setting \
#     --title "Phi(0.01) against the largest strain rate of the assembly" -o validation/barostat-phi
set -euo pipefail
study=${1:?usage: barostat-study.sh STUDY_DIR [JOBS]}
jobs=${2:-$(nproc)}
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${COHPACK:-$root/target/release/cohpack}
export study bin root

base() { # SETTING K: gas, aggregation and the former barostat's assembly
  local s=$1 k=$2 dir=$study/base/$1/sample-$2
  [ -f "$dir/states.csv" ] && return 0
  local resume=; [ -f "$dir/checkpoint.json" ] && resume=--resume
  RAYON_NUM_THREADS=1 "$bin" run "$root/configs/paper-fig3-$s.toml" --sample "$k" --out "$study/base/$s" $resume -q \
    --set protocol.final_pressure=0.01 --set dynamics.cell_mass=14 --set dynamics.cell_damping=1 \
    --set dynamics.drag=0.2 --set dynamics.max_strain_rate=0.05 > "$study/base/$s-$k.log" 2>&1
}

variant() { # SETTING K NAME --set ...: one assembly from the base aggregate, a light undamped cell, the
  # drag (if any) from the start unless the variant sets dynamics.drag_delay
  local s=$1 k=$2 name=$3; shift 3
  local out=$study/map/$s-$name
  [ -f "$out/sample-$k/states.csv" ] && return 0
  rm -rf "$out/sample-$k"
  RAYON_NUM_THREADS=1 "$bin" run "$root/configs/paper-fig3-$s.toml" --sample "$k" --out "$out" -q \
    --from-aggregate "$study/base/$s/sample-$k/aggregated.json" --set protocol.final_pressure=0.01 \
    --set dynamics.cell_mass=1 --set dynamics.cell_damping=0 --set dynamics.drag_delay=0 "$@" \
    > "$study/map/$s-$name-$k.log" 2>&1
}
export -f base variant
mkdir -p "$study/base" "$study/map"

for k in 0 1 2 3 4; do for s in norr rr; do echo "base $s $k"; done; done |
  xargs -P "$jobs" -L 1 bash -c '"$@"' _

{
  for k in 0 1 2 3 4; do for s in norr rr; do
    echo "variant $s $k r1e-2 --set dynamics.drag=0.05 --set dynamics.max_strain_rate=0.01"
    echo "variant $s $k r3e-3 --set dynamics.drag=0.05 --set dynamics.max_strain_rate=0.003"
    echo "variant $s $k r1e-3 --set dynamics.drag=0.05 --set dynamics.max_strain_rate=0.001"
  done; done
  for k in 0 1 2 3 4; do for s in norr rr; do
    # Without any drag the tangential and rolling springs ring for thousands of T0: the assembly is
    # measured after 300 T0 (its residual is in the table).
    echo "variant $s $k r1e-2-d0 --set dynamics.drag=0 --set dynamics.max_strain_rate=0.01 --set equilibrium.max_time=300"
    echo "variant $s $k r1e-2-d0.2 --set dynamics.drag=0.2 --set dynamics.max_strain_rate=0.01"
  done; done
  for k in 0 1 2; do for s in norr rr; do
    echo "variant $s $k r1e-2-z0.98 --set dynamics.drag=0.05 --set dynamics.max_strain_rate=0.01 --set law.zeta=0.98"
  done; done
  for k in 0 1; do for s in norr rr; do
    echo "variant $s $k r5e-2 --set dynamics.drag=0.05 --set dynamics.max_strain_rate=0.05"
  done; done
  echo "variant norr 0 r5e-2-m0.3 --set dynamics.drag=0.05 --set dynamics.max_strain_rate=0.05 --set dynamics.cell_mass=0.3"
  echo "variant norr 0 r5e-2-m3 --set dynamics.drag=0.05 --set dynamics.max_strain_rate=0.05 --set dynamics.cell_mass=3"
  for k in 0 1; do
    echo "variant norr $k r1e-4 --set dynamics.drag=0.05 --set dynamics.max_strain_rate=0.0001"
  done
  # The defaults (drag 0.05 after 200 T0, cap 1e-3), at 3e-3, and the defaults with zeta = 0.98.
  for k in 0 1 2; do for s in norr rr; do
    echo "variant $s $k r1e-3-q200 --set dynamics.drag=0.05 --set dynamics.drag_delay=200 --set dynamics.max_strain_rate=0.001"
    echo "variant $s $k r3e-3-q200 --set dynamics.drag=0.05 --set dynamics.drag_delay=200 --set dynamics.max_strain_rate=0.003"
  done; done
  for k in 0 1; do for s in norr rr; do
    echo "variant $s $k r1e-3-q200-z0.98 --set dynamics.drag=0.05 --set dynamics.drag_delay=200 --set dynamics.max_strain_rate=0.001 --set law.zeta=0.98"
  done; done
} | xargs -P "$jobs" -L 1 bash -c '"$@"' _
