#!/usr/bin/env bash
# The peers, side by side: LAMMPS and cohpack on the same 2D scene, on this machine, in one run, each on
# one core (serial `lmp`, OMP_NUM_THREADS=1, RAYON_NUM_THREADS=1).
#
# The scene (src/commands/peers.rs): benches/data/rr-p1.json.gz (N = 1400, P* = 1, mu_R = 0.005 a) tiled
# TILES x TILES (default 2: N = 5600), fixed periodic cell, at rest, no contact history, no adhesion
# (LAMMPS' granular styles lack the linear adhesion of MODEL.md), no drag; linear normal spring, Tsuji
# normal dashpot equal to cohpack's, linear history friction, SDS rolling resistance, disk masses and
# inertia, cohpack's time step and skin. `cohpack peers` writes the LAMMPS data file and input and
# times cohpack's step loop on the same scene, and on the full model (adhesion, stored history) beside it.
#
# Usage: validation/peers/run.sh            (STEPS=20000 TILES=2 by default; WORK=DIR keeps the files)
# The last line reads `ratio cohpack/lammps = X` (particle-steps per second, same scene).
set -euo pipefail
if ! command -v lmp >/dev/null 2>&1; then
    echo "LAMMPS not found: install it with \`apt-get install lammps\` (Debian) and rerun"
    exit 1
fi
cd "$(dirname "$0")/../.."

STEPS=${STEPS:-20000}
TILES=${TILES:-2}
WORK=${WORK:-$(mktemp -d -t cohpack-peers.XXXXXX)}
mkdir -p "$WORK"
export OMP_NUM_THREADS=1 RAYON_NUM_THREADS=1

echo "building cohpack (cargo build --release)" >&2
cargo build --release --quiet
COHPACK=target/release/cohpack

gzip -dc benches/data/rr-p1.json.gz > "$WORK/state.json"
"$COHPACK" peers --state "$WORK/state.json" --tiles "$TILES" --steps "$STEPS" --out "$WORK" \
    --export-only > "$WORK/scene.txt"

echo "running LAMMPS: $(command -v lmp) -in in.scene (serial, in $WORK)" >&2
(cd "$WORK" && lmp -in in.scene -log lammps.log -screen none)
echo "running LAMMPS: $(command -v lmp) -in in.cohesive (DMT, serial, in $WORK)" >&2
(cd "$WORK" && lmp -in in.cohesive -log lammps-cohesive.log -screen none)
echo "running cohpack peers (same scene, then the full model)" >&2
"$COHPACK" peers --state "$WORK/state.json" --tiles "$TILES" --steps "$STEPS" --out "$WORK" \
    --scene "$WORK/scene.json" > "$WORK/cohpack.txt"

# LAMMPS: "Loop time of T on 1 procs for S steps with N atoms", and the two thermo rows
# (step, atoms, contacts, virial pressure, kinetic energy, total mass) at step 0 and at the end.
loop=$(grep '^Loop time of' "$WORK/lammps.log")
lmp_seconds=$(awk '{print $4}' <<< "$loop")
lmp_procs=$(awk '{print $6}' <<< "$loop")
lmp_steps=$(awk '{print $9}' <<< "$loop")
lmp_atoms=$(awk '{print $12}' <<< "$loop")
thermo_of() { awk '/^ *Step +Atoms +v_contacts/{on=1; next} /^Loop time/{on=0} on && $1 ~ /^[0-9]+$/' "$1"; }
thermo=$(thermo_of "$WORK/lammps.log")
lmp_first=$(head -n1 <<< "$thermo")
lmp_last=$(tail -n1 <<< "$thermo")
coh_seconds=$(grep '^Loop time of' "$WORK/lammps-cohesive.log" | awk '{print $4}')
coh_thermo=$(thermo_of "$WORK/lammps-cohesive.log")
field() { tr ' ' '\n' <<< "$1" | sed -n "s/^$2=//p"; }
same=$(grep '^cohpack variant=no-adhesion' "$WORK/cohpack.txt")
full=$(grep '^cohpack variant=full-model' "$WORK/cohpack.txt")
cohesive=$(grep '^cohpack variant=cohesive' "$WORK/cohpack.txt")

lmp_rate=$(awk -v n="$lmp_atoms" -v s="$lmp_steps" -v t="$lmp_seconds" 'BEGIN{printf "%.4e", n*s/t}')
same_rate=$(field "$same" particle_steps_per_s)
full_rate=$(field "$full" particle_steps_per_s)

echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(getconf _NPROCESSORS_ONLN) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
echo "lammps: $(lmp -h | grep -m1 'Large-scale' | sed 's/^.*Simulator - //'), $lmp_procs proc(s), OMP_NUM_THREADS=1"
scene=$(grep "^scene " "$WORK/scene.txt")
echo "scene: N = $lmp_atoms disks, solid fraction $(field "$scene" phi) (compressed without adhesion for $(field "$scene" prepare_steps) steps to residual $(field "$scene" prepare_residual) F1), $lmp_steps steps, dt = $(field "$scene" dt) T0, files in $WORK"
echo
echo "same physics? (step 0, then step $lmp_steps; pressure = virial part, (sum F.l)/(2A))"
printf '%-28s %10s %16s %10s %16s %16s %14s\n' "" contacts_0 pressure_0 contacts_end pressure_end kinetic_end total_mass
read -r _ _ c0 p0 _ m0 <<< "$lmp_first"
read -r _ _ c1 p1 k1 _ <<< "$lmp_last"
printf '%-28s %10s %16s %10s %16s %16s %14s\n' "lammps" "$c0" "$p0" "$c1" "$p1" "$k1" "$m0"
printf '%-28s %10s %16s %10s %16s %16s %14s\n' "cohpack (same scene)" \
    "$(field "$same" contacts_start)" "$(field "$same" pressure_start)" "$(field "$same" contacts_end)" \
    "$(field "$same" pressure_end)" "$(field "$same" kinetic_end)" "$(field "$same" total_mass)"
printf '%-28s %10s %16s %10s %16s %16s %14s\n' "cohpack (full model)" \
    "$(field "$full" contacts_start)" "$(field "$full" pressure_start)" "$(field "$full" contacts_end)" \
    "$(field "$full" pressure_end)" "$(field "$full" kinetic_end)" "$(field "$full" total_mass)"
echo
echo "throughput (particle-steps per second, N = $lmp_atoms, one core each)"
lmp_cpu=$(grep -m1 '% CPU use' "$WORK/lammps.log" | awk '{print $1}')
printf '  %-52s %s  (%s s wall, %s CPU)\n' "lammps (pair granular, nve/sphere disc)" "$lmp_rate" \
    "$lmp_seconds" "$lmp_cpu"
printf '  %-52s %s  (%s s wall, %s CPU)\n' "cohpack, same scene (no adhesion)" "$same_rate" \
    "$(field "$same" seconds)" "$(field "$same" cpu_use)"
printf '  %-52s %s  (%s s wall, %s CPU)\n' "cohpack, full model (adhesion, stored history)" "$full_rate" \
    "$(field "$full" seconds)" "$(field "$full" cpu_use)"
echo "(CPU = the share of the wall time the process got: below 100 % the machine was busy)"
# The cohesive line: the adhesive state without its history, DMT in LAMMPS, the full law in cohpack.
coh_rate=$(awk -v n="$lmp_atoms" -v s="$lmp_steps" -v t="$coh_seconds" 'BEGIN{printf "%.4e", n*s/t}')
read -r _ _ cc0 cp0 _ _ <<< "$(head -n1 <<< "$coh_thermo")"
read -r _ _ cc1 cp1 ck1 _ <<< "$(tail -n1 <<< "$coh_thermo")"
echo
echo "cohesive line (the adhesive state at P* = 1 tiled, at rest, no history; not the same law, see README.md)"
printf '%-28s %10s %16s %10s %16s %16s %16s\n' "" contacts_0 pressure_0 contacts_end pressure_end kinetic_end particle_steps/s
printf '%-28s %10s %16s %10s %16s %16s %16s\n' "lammps (dmt)" "$cc0" "$cp0" "$cc1" "$cp1" "$ck1" "$coh_rate"
printf '%-28s %10s %16s %10s %16s %16s %16s\n' "cohpack (full law)" \
    "$(field "$cohesive" contacts_start)" "$(field "$cohesive" pressure_start)" \
    "$(field "$cohesive" contacts_end)" "$(field "$cohesive" pressure_end)" \
    "$(field "$cohesive" kinetic_end)" "$(field "$cohesive" particle_steps_per_s)"
awk -v a="$(field "$cohesive" particle_steps_per_s)" -v b="$coh_rate" \
    'BEGIN{printf "ratio cohpack-cohesive/lammps-dmt = %.3f (not the same law: beside the comparison)\n", a/b}'
echo

# A ratio only where both codes timed a loaded packing: each keeps its contacts within 5 %.
kept() { awk -v a="$1" -v b="$2" 'BEGIN{exit !(b >= 0.95 * a && b <= 1.05 * a)}'; }
if ! kept "$c0" "$c1" || ! kept "$(field "$same" contacts_start)" "$(field "$same" contacts_end)"; then
    echo "no ratio: the contacts changed by more than 5 % during the timed steps (lammps $c0 -> $c1," \
        "cohpack $(field "$same" contacts_start) -> $(field "$same" contacts_end)): the codes were not timed on a loaded packing"
    exit 2
fi
awk -v a="$full_rate" -v b="$lmp_rate" 'BEGIN{printf "ratio cohpack-full-model/lammps = %.3f\n", a/b}'
awk -v a="$same_rate" -v b="$lmp_rate" 'BEGIN{printf "ratio cohpack/lammps = %.3f\n", a/b}'
