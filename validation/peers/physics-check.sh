#!/usr/bin/env bash
# Do LAMMPS and cohpack integrate the same physics? Short runs (STEPS, default 200: before the two
# trajectories can drift apart) of the scene of run.sh, with and without rolling resistance and the
# normal dashpot, comparing contacts, virial pressure and kinetic energy at the last step.
#
# Usage: WORK=DIR validation/peers/run.sh; then validation/peers/physics-check.sh DIR
set -euo pipefail
if ! command -v lmp >/dev/null 2>&1; then
    echo "LAMMPS not found: install it with \`apt-get install lammps\` (Debian) and rerun"
    exit 1
fi
cd "$(dirname "$0")/../.."
WORK=${1:?usage: physics-check.sh WORK_DIR_OF_RUN_SH}
STEPS=${STEPS:-200}
export OMP_NUM_THREADS=1 RAYON_NUM_THREADS=1
field() { tr ' ' '\n' <<< "$1" | sed -n "s/^$2=//p"; }
printf '%-8s %-6s %-8s %10s %16s %16s\n' mu_R zeta code contacts pressure kinetic
for case in "0.005 0.5" "0 0.5" "0.005 0" "0 0"; do
    read -r mu zeta <<< "$case"
    dir="$WORK/check-$mu-$zeta"
    mkdir -p "$dir"
    line=$(target/release/cohpack peers --state "$WORK/state.json" --scene "$WORK/scene.json" \
        --steps "$STEPS" --out "$dir" --rolling-friction "$mu" --damping-ratio "$zeta" \
        | grep '^cohpack variant=no-adhesion')
    (cd "$dir" && lmp -in in.scene -log lammps.log -screen none)
    read -r _ _ c p k _ <<< "$(awk '/^ *Step +Atoms +v_contacts/{on=1; next} /^Loop time/{on=0} \
        on && $1 ~ /^[0-9]+$/' "$dir/lammps.log" | tail -n1)"
    printf '%-8s %-6s %-8s %10s %16s %16s\n' "$mu" "$zeta" lammps "$c" "$p" "$k"
    printf '%-8s %-6s %-8s %10s %16s %16s\n' "$mu" "$zeta" cohpack "$(field "$line" contacts_end)" \
        "$(field "$line" pressure_end)" "$(field "$line" kinetic_end)"
done
