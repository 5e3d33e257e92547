#!/usr/bin/env bash
# Side-by-side timing of the static pair computation: jamflow vs LAMMPS on the
# same configuration (N = 1024·k², φ = 0.836, strain 0.3, skin 0.3), single
# thread, alternating runs (ROUNDS rounds) so machine noise hits both alike.
#   LAMMPS granular hooke (exact harmonic force; no energy) and pair table linear
#   (tabulated, energy + force): `run STEPS` with no integrator, so forces are
#   computed every step and the list is never rebuilt ("Pair" time); and
#   `neigh_modify check no` for the build ("Neigh" time per step).
#   jamflow: `jamflow bench-forces` (energy + forces + virial + contacts).
# Usage: benches/lammps_side_by_side.sh [k ...]   (default: 1 4 16)
# Needs: lmp (LAMMPS), python3, cargo. Prints one line per case and round.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
LMP="${JAMFLOW_LMP:-lmp}"
ROUNDS="${ROUNDS:-3}"
command -v "$LMP" >/dev/null || { echo "LAMMPS ($LMP) not found: run reference/setup.sh" >&2; exit 1; }
cargo build --release --quiet --manifest-path "$repo/Cargo.toml"
jf="$repo/target/release/jamflow"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$jf" init --n 1024 --phi 0.836 --seed 1 --minimizer fire --strain 0.3 -o "$work/cfg.data" 2>/dev/null

# Pair tables in r² spacing from the exact formula (timing only: 2000 points).
python3 "$repo/benches/harmonic_table.py" "$work/harmonic.table" 2000

header='units lj
dimension 2
atom_style sphere
boundary p p p
comm_modify vel yes
box tilt large
read_data ${data}
replicate ${k} ${k} 1'
footer='neighbor 0.3 bin
neigh_modify every 1 delay 0 check ${check}
thermo 0
run ${steps}'
printf '%s\n%s\n%s\n' "$header" 'pair_style granular
pair_coeff 1 1 hooke 2.0 0.0 tangential linear_nohistory 0 0 damping velocity
pair_coeff 1 2 hooke 1.3888888888888888 0.0 tangential linear_nohistory 0 0 damping velocity
pair_coeff 2 2 hooke 1.0204081632653061 0.0 tangential linear_nohistory 0 0 damping velocity' "$footer" > "$work/in.granular"
printf '%s\n%s\n%s\n' "$header" 'pair_style table linear 2000
pair_coeff 1 1 ${table} S11
pair_coeff 1 2 ${table} S12
pair_coeff 2 2 ${table} S22' "$footer" > "$work/in.table"

lammps_time() { # form k check steps field -> seconds per step
  "$LMP" -in "$work/in.$1" -var data "$work/cfg.data" -var table "$work/harmonic.table" \
    -var k "$2" -var check "$3" -var steps "$4" -log none -screen "$work/out.txt" >/dev/null 2>&1 \
    || { echo "LAMMPS failed:"; tail -5 "$work/out.txt"; exit 1; } >&2
  awk -v f="$5" -v s="$4" '$1 == f && $2 == "|" { printf "%.6g", $3 / s }' "$work/out.txt"
}
ratio() { python3 -c "import sys; print('%.2f' % (float(sys.argv[1]) / float(sys.argv[2])))" "$1" "$2"; }
field() { python3 -c "import json,sys; print(json.loads(sys.argv[1])[sys.argv[2]])" "$1" "$2"; }

echo "LAMMPS $("$LMP" -h | grep -m1 Large-scale | sed 's/.*Simulator - //'); $("$jf" --version); one thread"
printf "%-8s %-5s %-11s %-11s %-11s %-8s %-8s | %-11s %-11s %-8s\n" \
  N round jf_eval_s lmp_gran_s lmp_tab_s gran/jf tab/jf jf_build_s lmp_nbld_s nbld/jf
ks="${*:-1 4 16}"
for k in $ks; do
  n=$((1024 * k * k))
  steps=$((4000 / (k * k) + 10))
  for r in $(seq "$ROUNDS"); do
    g=$(lammps_time granular "$k" yes "$steps" Pair)
    js=$("$jf" bench-forces "$work/cfg.data" --replicate "$k" --evaluations "$steps")
    t=$(lammps_time table "$k" yes "$steps" Pair)
    nb=$(lammps_time table "$k" no "$steps" Neigh)
    je=$(field "$js" seconds_per_evaluation)
    jb=$(field "$js" seconds_per_build)
    printf "%-8s %-5s %-11.4g %-11.4g %-11.4g %-8s %-8s | %-11.4g %-11.4g %-8s\n" "$n" "$r" "$je" "$g" "$t" \
      "$(ratio "$g" "$je")" "$(ratio "$t" "$je")" "$jb" "$nb" "$(ratio "$nb" "$jb")"
  done
done
