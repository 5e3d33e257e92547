#!/usr/bin/env bash
# Side-by-side QS timing: LAMMPS (min_style cg, line forcezero, pair table linear
# 131072) versus jamflow qs (CG and FIRE) on the same N = 1024, phi = 0.836
# configuration, the same gamma0 = 5e-5 and number of steps, alternating ROUNDS
# times (this machine is noisy: quote the ratio of medians). Every jamflow step ends
# at E = 0 exactly (checked: unconverged_steps must be 0); LAMMPS ends every step on
# "force tolerance" (ftol 1e-12 on the 2-norm of its table forces).
# Usage: bash reference/qs/bench_qs.sh [STEPS=20] [ROUNDS=3]
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
steps="${1:-20}"; rounds="${2:-3}"
lmp="${JAMFLOW_LMP:-lmp}"
py="${JAMFLOW_PYTHON:-$repo/.venv/bin/python}"
cfg="$repo/golden/qs/n1024_phi0.836_seed1.data"
jam="${JAMFLOW_BIN:-$repo/target/release/jamflow}"
[ -x "$jam" ] || (cd "$repo" && cargo build --release --bin jamflow >/dev/null)
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
"$py" "$repo/reference/qs/make_tables.py" "$work/harm.table"
lammps_step() {
  "$lmp" -in "$repo/reference/qs/in.qs.lmp" -var data "$cfg" -var table "$work/harm.table" \
    -var ntab 131072 -var gamma0 5e-5 -var nsteps "$steps" -var line forcezero -var etol 0.0 \
    -var ftol 1e-12 -var maxiter 100000 -var maxeval 1000000 -var out "$work/d" \
    -log "$work/log.lammps" -screen none
  # minimisation loop time per step, and force evaluations per step
  awk '/Loop time of/ && $9 > 0 {t += $4} /Iterations, force evaluations/ {e += $NF; n++}
       END {printf "%.5f %.0f\n", t/n, e/n}' "$work/log.lammps"
}
jamflow_step() {
  rm -rf "$work/j"
  "$jam" qs "$cfg" --steps "$steps" --minimizer "$1" -o "$work/j" 2>/dev/null
  "$py" - "$work/j" <<'PY'
import json, sys
t = json.load(open(sys.argv[1] + "/timing.json")); s = json.load(open(sys.argv[1] + "/summary.json"))
assert s["unconverged_steps"] == 0, s["stop_reasons"]
print("%.5f %.0f %s" % (t["seconds_per_step"], s["force_evaluations_per_step"], s["stop_reasons"]))
PY
}
L=(); C=(); F=()
for r in $(seq "$rounds"); do
  read -r lt le < <(lammps_step); L+=("$lt")
  read -r ct ce cs < <(jamflow_step cg); C+=("$ct")
  read -r ft fe fs < <(jamflow_step fire); F+=("$ft")
  echo "round $r: LAMMPS $lt s/step ($le evals/step) | jamflow CG $ct s/step ($ce evals/step, $cs) | jamflow FIRE $ft s/step ($fe evals/step)"
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
ml=$(median "${L[@]}"); mc=$(median "${C[@]}"); mf=$(median "${F[@]}")
echo "median s/step: LAMMPS $ml, jamflow CG $mc, jamflow FIRE $mf"
awk -v l="$ml" -v c="$mc" -v f="$mf" 'BEGIN {printf "ratio LAMMPS/jamflow: CG %.1fx, FIRE %.2fx\n", l/c, l/f}'
