#!/usr/bin/env bash
# Side-by-side single-thread MD throughput (atom-steps/s): `jamflow md` versus
# LAMMPS on the same quenched configuration (DESIGN.md §7), sheared at
# γ̇ = 1e-4, ζ = 0.1, dt = 0.05, skin 0.3 (neighbour list checked every step,
# rebuilt at skin/2), starting from the streaming profile v = γ̇ y x̂.
#
# Cases (CASES): nu1 (drag ν = 1), nu23 (drag ν = 2/3), lf (LF pair damping).
# LAMMPS form, the fastest one that runs the same model (§7):
#   drag: `pair_style table linear NTAB` (r²-spaced table of E = (1 − r/σ)²,
#         F = (2/σ)(1 − r/σ), written here from the formula) + `fix nve` +
#         `fix deform xy erate remap v flip yes` + `fix addforce` with the
#         atom-style drag variables of `jamflow export-lammps` (src/export/md.rs;
#         for ν = 2/3 a faster equivalent form, see NU23_FORM below);
#   lf:   `pair_style granular` hooke k_n = 2/σ², η_n = ζ, `damping velocity`
#         (exact LF), same integrator and deform, no addforce.
#   GRANULAR_DRAG=1 also times granular hooke (exact force) + addforce for the
#   drag cases (column lmp_gran; informative, not used in the ratio).
# Sizes (SIZES): 1024 is golden/qs/n1024_phi0.836_seed1.data (φ = 0.836,
# quenched to E = 0); 16384 is that configuration replicated 4×4 by LAMMPS
# (`replicate 4 4 1` + `write_data`), and both codes read that same file.
#
# Timing. LAMMPS: "Loop time" of the run (set-up excluded). jamflow: `jamflow md`
# records no timing, so its time is that of a STEPS-step run minus that of a
# 1-step run of the same case (start-up, set-up force evaluation and output writing
# cancel), over STEPS − 1 steps. Both wall clock (the ratio asked for) and CPU time
# (LAMMPS: Loop time × its "% CPU use"; jamflow: user + sys of the process) are
# kept: on a shared machine the wall ratio swings by 20 % and more, the CPU ratio
# by a few %. Single thread (OMP_NUM_THREADS = RAYON_NUM_THREADS = 1, LAMMPS
# without mpirun). Each round runs every (case, size) once in each code,
# alternating which code goes first; the table gives the median over ROUNDS rounds
# of each code's atom-steps/s and their ratio (read the per-round lines too).
# Sanity: LAMMPS's "Dangerous builds" (column dang) must be 0; jamflow checks
# that it ran exactly STEPS steps.
#
# Usage: benches/md_side_by_side.sh
# Env: ROUNDS (3), STEPS_1K (20000), STEPS_16K (2500), CASES ("nu1 nu23 lf"),
#      SIZES ("1024 16384"; N must be 1024·k²), NTAB (2000), GRANULAR_DRAG (0),
#      NU23_FORM (eps | guard), CONFIG (the golden file), JSON_OUT (also write the
#      results as JSON there), JAMFLOW_BIN (use this binary instead of building),
#      JAMFLOW_LMP (lmp). Run time with the defaults: ≈ 35–60 s per round (the
#      longer runs since 2026-12-16: 500 steps at N = 16384 were ≈ 0.1 s of jamflow,
#      dominated by timer and start-up noise).
# Needs: lmp (LAMMPS), python3, cargo.
set -euo pipefail
shopt -s inherit_errexit
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
LMP="${JAMFLOW_LMP:-lmp}"
ROUNDS="${ROUNDS:-3}"
STEPS_1K="${STEPS_1K:-20000}"
STEPS_16K="${STEPS_16K:-2500}"
CASES="${CASES:-nu1 nu23 lf}"
SIZES="${SIZES:-1024 16384}"
NTAB="${NTAB:-2000}"
GRANULAR_DRAG="${GRANULAR_DRAG:-0}"
CONFIG="${CONFIG:-$repo/golden/qs/n1024_phi0.836_seed1.data}"
RATE=1e-4 ZETA=0.1 DT=0.05 SKIN=0.3
export OMP_NUM_THREADS=1 RAYON_NUM_THREADS=1
command -v "$LMP" >/dev/null || { echo "LAMMPS ($LMP) not found: run reference/setup.sh" >&2; exit 1; }
LVER="$("$LMP" -h | awk '/Large-scale/ && !f {sub(/.*Simulator - /, ""); print; f = 1}')"
[ -f "$CONFIG" ] || { echo "configuration $CONFIG not found" >&2; exit 1; }
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
if [ -n "${JAMFLOW_BIN:-}" ]; then
  jf="$JAMFLOW_BIN"
else
  cargo build --release --quiet --bin jamflow --manifest-path "$repo/Cargo.toml"
  # A private copy: other builds of the tree cannot swap the binary mid-measurement.
  cp "$repo/target/release/jamflow" "$work/jamflow"
  jf="$work/jamflow"
fi

# Pair table in r² spacing from the exact formula: E = (1 − r/σ)², F = (2/σ)(1 − r/σ).
python3 "$repo/benches/harmonic_table.py" "$work/harmonic.table" "$NTAB"

# Data files: N = 1024 as is; N = 16384 replicated 4×4 by LAMMPS, read by both codes.
cat > "$work/in.replicate" <<'EOF'
units lj
dimension 2
atom_style sphere
boundary p p p
read_data ${data}
replicate ${k} ${k} 1
write_data ${out} nocoeff
EOF
n0=$(awk '$2 == "atoms" {print $1; exit}' "$CONFIG")
declare -A DATA STEPS
for n in $SIZES; do
  k=$(python3 -c "import math,sys; n,n0=int(sys.argv[1]),int(sys.argv[2]); k=math.isqrt(n//n0); assert k*k*n0==n, 'N must be N0·k²'; print(k)" "$n" "$n0")
  if [ "$k" = 1 ]; then
    DATA[$n]="$CONFIG"
  else
    DATA[$n]="$work/rep$n.data"
    "$LMP" -in "$work/in.replicate" -var data "$CONFIG" -var k "$k" -var out "${DATA[$n]}" \
      -log none -screen none
  fi
  if [ "$n" -le 1024 ]; then STEPS[$n]="$STEPS_1K"; else STEPS[$n]="$STEPS_16K"; fi
done

# One deck for every LAMMPS form; the pair and dissipation blocks come as files.
cat > "$work/in.md" <<'EOF'
units lj
dimension 2
atom_style sphere
boundary p p p
comm_modify vel yes
read_data ${data}
include ${pairfile}
neighbor ${skin} bin
neigh_modify every 1 delay 0 check yes
timestep ${dt}
variable vstream atom ${rate}*(y-ylo)
velocity all set v_vstream 0.0 0.0 units box
fix integrate all nve
fix shear all deform 1 xy erate ${rate} remap v flip yes units box
include ${dissfile}
fix twod all enforce2d
thermo 0
run ${steps}
EOF
cat > "$work/pair.table" <<EOF
pair_style table linear $NTAB
pair_coeff 1 1 $work/harmonic.table S11
pair_coeff 1 2 $work/harmonic.table S12
pair_coeff 2 2 $work/harmonic.table S22
EOF
for eta in 0.0 "$ZETA"; do
  cat > "$work/pair.granular.$eta" <<EOF
pair_style granular
pair_coeff 1 1 hooke 2.0 $eta tangential linear_nohistory 0 0 damping velocity
pair_coeff 1 2 hooke 1.3888888888888888 $eta tangential linear_nohistory 0 0 damping velocity
pair_coeff 2 2 hooke 1.0204081632653061 $eta tangential linear_nohistory 0 0 damping velocity
EOF
done
: > "$work/diss.none"
cat > "$work/diss.nu1" <<EOF
variable cx atom vx-$RATE*(y-ylo)
variable fx atom -$ZETA*v_cx
variable fy atom -$ZETA*vy
fix drag all addforce v_fx v_fy 0.0
EOF
# ν = 2/3: F = −ζ c |c|^(ν−1) = −ζ c (c²)^h, h = (ν−1)/2. Default NU23_FORM=eps, the
# fastest variable form found (≈ 1.7× faster than the guarded one): (c² + 1e−300)^h,
# which equals (c²)^h in double precision for |c| > 1e−141 and gives F = 0 (not NaN)
# at c = 0 exactly (rattlers start at c = 0). NU23_FORM=guard uses the deck of
# `jamflow export-lammps`, exact at c = 0: (c² + [c² = 0])^h · [c² > 0].
NU23=0.6666666666666666
NU23_FORM="${NU23_FORM:-eps}"
H23=$(python3 -c "print(repr(0.5 * ($NU23 - 1.0)))")
case "$NU23_FORM" in
  eps) P23="(v_cx*v_cx+vy*vy+1e-300)^($H23)" ;;
  guard) P23="(v_c2+(v_c2==0.0))^($H23)*(v_c2>0.0)" ;;
  *) echo "NU23_FORM must be eps or guard" >&2; exit 1 ;;
esac
cat > "$work/diss.nu23" <<EOF
variable cx atom vx-$RATE*(y-ylo)
variable c2 atom v_cx*v_cx+vy*vy
variable p atom $P23
variable fx atom v_cx*(-$ZETA*v_p)
variable fy atom vy*(-$ZETA*v_p)
fix drag all addforce v_fx v_fy 0.0
EOF

# lammps FORM CASE N -> "loop_wall_s loop_cpu_s builds dangerous" (cpu = wall × "% CPU use")
lammps() {
  local pairfile dissfile
  case "$1" in
    table) pairfile="$work/pair.table"; dissfile="$work/diss.$2" ;;
    gran) pairfile="$work/pair.granular.0.0"; dissfile="$work/diss.$2" ;;
    lf) pairfile="$work/pair.granular.$ZETA"; dissfile="$work/diss.none" ;;
  esac
  "$LMP" -in "$work/in.md" -var data "${DATA[$3]}" -var pairfile "$pairfile" \
    -var dissfile "$dissfile" -var skin "$SKIN" -var dt "$DT" -var rate "$RATE" \
    -var steps "${STEPS[$3]}" -log none -screen "$work/lmp.out" >/dev/null 2>&1 \
    || { echo "LAMMPS failed ($1 $2 N=$3):"; tail -5 "$work/lmp.out"; exit 1; } >&2
  awk '/^Loop time of/ {t = $4} /% CPU use with/ {c = $1 + 0}
       /^Neighbor list builds/ {b = $NF} /^Dangerous builds/ {d = $NF}
       END {if (t == "" || c == "") exit 1; printf "%s %.6g %s %s\n", t, t * c / 100, b, d}' "$work/lmp.out"
}

# Wall and CPU (user + sys) seconds and peak RSS (kB) of a child process.
cat > "$work/timeit.py" <<'EOF'
import resource, subprocess, sys, time
out, err = open(sys.argv[1], "w"), open(sys.argv[2], "w")
r0 = resource.getrusage(resource.RUSAGE_CHILDREN); t0 = time.perf_counter()
rc = subprocess.call(sys.argv[3:], stdout=out, stderr=err)
t1 = time.perf_counter(); r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
print("%.6f %.6f %d" % (t1 - t0, cpu, r1.ru_maxrss))
sys.exit(rc)
EOF
cat > "$work/check_steps.py" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
assert s["steps"] == int(sys.argv[2]), f"jamflow ran {s['steps']} steps, wanted {sys.argv[2]}"
EOF
# jamflow_run CASE N STEPS -> "wall_s cpu_s maxrss_kb" of a whole `jamflow md` run
jamflow_run() {
  local model strain
  case "$1" in
    nu1) model=(--nu 1) ;;
    nu23) model=(--nu "$NU23") ;;
    lf) model=(--lf) ;;
  esac
  strain=$(python3 -c "print(repr($3 * $RATE * $DT))")
  rm -rf "$work/jf"
  python3 "$work/timeit.py" /dev/null "$work/jf.err" \
    "$jf" md "${DATA[$2]}" --rate "$RATE" --zeta "$ZETA" "${model[@]}" --dt "$DT" --skin "$SKIN" \
    --strain "$strain" -o "$work/jf" \
    || { echo "jamflow md failed ($1 N=$2):"; tail -5 "$work/jf.err"; exit 1; } >&2
  python3 "$work/check_steps.py" "$work/jf/summary.json" "$3" >&2 || exit 1
}
# jamflow CASE N -> "wall_s cpu_s setup_wall_s maxrss_kb": wall and CPU time of
# STEPS − 1 steps (a STEPS-step run minus a 1-step run); set-up = the 1-step run.
jamflow() {
  local fw fc fm ow oc om out
  out=$(jamflow_run "$1" "$2" "${STEPS[$2]}"); read -r fw fc fm <<< "$out"
  out=$(jamflow_run "$1" "$2" 1); read -r ow oc om <<< "$out"
  python3 -c "print('%.6f %.6f %.6f %d' % ($fw - $ow, $fc - $oc, $ow, $fm))"
}

echo "LAMMPS $LVER; $("$jf" --version); one thread; $(getconf _NPROCESSORS_ONLN) cores shared, load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "gamma_dot $RATE, zeta $ZETA, dt $DT, skin $SKIN; nu=2/3 variable form $NU23_FORM; steps: N<=1024 $STEPS_1K, else $STEPS_16K; ROUNDS $ROUNDS"
printf "%-5s %-6s %-3s %-6s | %-9s %-9s %-4s %-4s | %-9s %-9s %-8s | %-9s | %s\n" \
  case N rnd steps lmp_wall lmp_cpu bld dang jf_wall jf_cpu jf_setup lmp_gran "jf/lmp wall (cpu)"
raw="$work/raw.txt"; : > "$raw"
for r in $(seq "$ROUNDS"); do
  for n in $SIZES; do
    for c in $CASES; do
      form=table; [ "$c" = lf ] && form=lf
      if [ $(((r + ${#c}) % 2)) = 0 ]; then
        out=$(lammps "$form" "$c" "$n"); read -r lt lc lb ld <<< "$out"
        out=$(jamflow "$c" "$n"); read -r jt jc js jm <<< "$out"
      else
        out=$(jamflow "$c" "$n"); read -r jt jc js jm <<< "$out"
        out=$(lammps "$form" "$c" "$n"); read -r lt lc lb ld <<< "$out"
      fi
      gt=nan
      if [ "$GRANULAR_DRAG" = 1 ] && [ "$c" != lf ]; then out=$(lammps gran "$c" "$n"); read -r gt _ _ _ <<< "$out"; fi
      s="${STEPS[$n]}"
      echo "$c $n $r $s $lt $lc $lb $ld $jt $jc $js $jm $gt" >> "$raw"
      ratios=$(python3 -c "s=$s; print('%.2f (%.2f)' % (($lt/s)/($jt/(s-1)), ($lc/s)/($jc/(s-1))))")
      printf "%-5s %-6s %-3s %-6s | %-9.4g %-9.4g %-4s %-4s | %-9.4g %-9.4g %-8.3g | %-9.4g | %s\n" \
        "$c" "$n" "$r" "$s" "$lt" "$lc" "$lb" "$ld" "$jt" "$jc" "$js" "$gt" "$ratios"
    done
  done
done

python3 - "$raw" "${JSON_OUT:-}" "$NTAB" "$NU23_FORM" "$LVER" <<'EOF'
import json, statistics, sys
raw, out, ntab, nu23form, lver = sys.argv[1:6]
rows = {}
for line in open(raw):
    c, n, r, s, lt, lc, lb, ld, jt, jc, js, jm, gt = line.split()
    n, s = int(n), int(s)
    d = rows.setdefault((c, n), {"case": c, "n": n, "steps": s, "lmp_wall_s": [], "lmp_cpu_s": [],
                                 "lmp_builds": [], "lmp_dangerous": [], "jf_wall_s": [], "jf_cpu_s": [],
                                 "jf_setup_wall_s": [], "jf_maxrss_kb": [], "lmp_gran_wall_s": []})
    for k, v in (("lmp_wall_s", float(lt)), ("lmp_cpu_s", float(lc)), ("lmp_builds", int(lb)),
                 ("lmp_dangerous", int(ld)), ("jf_wall_s", float(jt)), ("jf_cpu_s", float(jc)),
                 ("jf_setup_wall_s", float(js)), ("jf_maxrss_kb", int(jm))):
        d[k].append(v)
    if gt != "nan":
        d["lmp_gran_wall_s"].append(float(gt))
names = {"nu1": "drag nu=1", "nu23": "drag nu=2/3", "lf": "LF"}
med = statistics.median
print()
print("Medians over rounds, atom-steps/s (LAMMPS: Loop time; jamflow: wall of STEPS-1 steps, set-up")
print("excluded); ratio = jamflow/LAMMPS of the medians; cpu = the same from CPU (user+sys) time;")
print("best = the same from each code's fastest round in CPU time (noise on a shared machine only")
print("ever slows a run down, so the fastest rounds are the least disturbed).")
print(f"{'case':<12} {'N':>6} {'LAMMPS form':<34} {'LAMMPS':>9} {'jamflow':>9} {'ratio':>6} {'cpu':>6} {'best':>6}  per-round (wall)")
res = {}
for (c, n), d in rows.items():
    s = d["steps"]
    lmp = [n * s / t for t in d["lmp_wall_s"]]
    jf = [n * (s - 1) / t for t in d["jf_wall_s"]]
    lmpc = [n * s / t for t in d["lmp_cpu_s"]]
    jfc = [n * (s - 1) / t for t in d["jf_cpu_s"]]
    form = "granular hooke+damping" if c == "lf" else f"table linear {ntab}+addforce"
    if c == "nu23":
        form += f" ({nu23form})"
    per = [b / a for a, b in zip(lmp, jf)]
    d.update(lammps_form=form, lmp_atom_steps_per_s=lmp, jf_atom_steps_per_s=jf,
             lmp_median=med(lmp), jf_median=med(jf), ratio=med(jf) / med(lmp),
             ratio_per_round=per, lmp_cpu_median=med(lmpc), jf_cpu_median=med(jfc),
             ratio_cpu=med(jfc) / med(lmpc), ratio_best_cpu=max(jfc) / max(lmpc))
    extra = ""
    if d["lmp_gran_wall_s"]:
        g = [n * s / t for t in d["lmp_gran_wall_s"]]
        d["lmp_gran_atom_steps_per_s"] = g
        d["lmp_gran_median"] = med(g)
        extra = f"  (granular+addforce {med(g):.3e}, ratio {med(jf)/med(g):.2f})"
    print(f"{names[c]:<12} {n:>6} {form:<34} {d['lmp_median']:>9.3e} {d['jf_median']:>9.3e} "
          f"{d['ratio']:>6.2f} {d['ratio_cpu']:>6.2f} {d['ratio_best_cpu']:>6.2f}  " + " ".join(f"{x:.2f}" for x in per) + extra)
    res[f"md_{c}_n{n}"] = d
    if any(d["lmp_dangerous"]):
        print(f"WARNING: LAMMPS reported dangerous neighbour-list builds for {c} N={n}")
if out:
    json.dump({"lammps_version": lver, "results": res}, open(out, "w"), indent=1)
EOF
