#!/usr/bin/env bash
# Re-measures every committed jamflow/LAMMPS performance ratio, single thread, with
# ROUNDS alternating rounds (ratios of medians; the machine is shared and noisy),
# writes them as JSON and compares each with benches/baseline.json. Every ratio is
# "how many times faster jamflow is" (higher is better):
#   md_{nu1,nu23,lf}_n{1024,16384}  MD atom-steps/s, jamflow / LAMMPS, from
#        benches/md_side_by_side.sh (table + addforce for drag, granular for LF);
#        both the wall-clock ratio (LAMMPS Loop time vs jamflow wall time) and the
#        CPU-time ratio are recorded;
#   qs_cg_n1024      QS s/step, LAMMPS CG (line forcezero) / jamflow CG, the logic of
#        reference/qs/bench_qs.sh (its deck and table; FIRE is not timed here), wall
#        and CPU (LAMMPS: minimisation Loop time × "% CPU use"; jamflow: process CPU
#        time of a QS_STEPS-step run minus a 1-step run);
#   static_pair_n{1024,16384}  one pair evaluation, fastest LAMMPS form (min of
#        granular and table) / jamflow bench-forces, from benches/lammps_side_by_side.sh
#        (its own cargo build; STATIC_ROUNDS rounds, as its runs are short).
# METRIC says which MD and QS ratio is checked: cpu (default: ratio of the median
# CPU times; on a quiet shared machine it stayed within a few % between runs while
# wall-clock ratios swung by 20 % and more), wall (median wall clock) or best (ratio
# of each code's fastest round in CPU time; on a noisy 2.0 GHz machine, 2026-12-16,
# single rounds ranged over a factor of 2 and `best` was no steadier than `cpu`).
# All three are recorded. Static ratios are wall-clock medians only (the codes' own
# timers).
# Exits 1 if any ratio is more than TOLERANCE (20 %) below its baseline, naming it,
# and the regression is confirmed: the flagged ratios (only those) are measured a
# second time, independently (CONFIRM=1, the default), and the check fails only if
# that measurement is below the same bound too. On the noisy machine of 2026-12-16
# single measurements of a ratio moved by up to 30 % (a burst of load from
# elsewhere), a real regression persists; both measurements are printed and kept
# (PERF_OUT and PERF_OUT with .confirm.json). Ratios also move between machines
# of one kind (same code: ν = 1 at N = 1024 5.6x on one, 4.0–5.1x on another), so the
# check prints LAMMPS's MD speed relative to the baseline's run and says when it
# differs by more than 1.5x (another machine: re-baseline there with --update).
# Usage: benches/perf_check.sh [--update]   (--update rewrites the baseline from
#        this measurement instead of checking; the old note is kept unless NOTE is set)
# Env: ROUNDS (3), STEPS_1K (20000), STEPS_16K (2500) MD steps, QS_STEPS (20),
#      STATIC_ROUNDS (max(ROUNDS, 5)), TOLERANCE (0.2), METRIC (best | cpu | wall), BASELINE
#      (benches/baseline.json), PERF_OUT (target/perf_check.json), NOTE (baseline note),
#      ONLY (measure and check only these ratios, e.g. "md_lf_n1024 qs_cg_n1024"),
#      CONFIRM (1: re-measure flagged ratios before failing; 0: fail at once),
#      JAMFLOW_LMP (lmp), JAMFLOW_PYTHON (.venv/bin/python, for the QS table).
# Run time with the defaults: ≈ 2 minutes on an idle machine, more when shared
# (≈ 7 minutes on the 2026-12-16 machine), plus the confirmation if one is needed.
set -euo pipefail
shopt -s inherit_errexit
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
update=0
for a in "$@"; do
  case "$a" in
    --update) update=1 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "unknown argument $a (use --update)" >&2; exit 2 ;;
  esac
done
export ROUNDS="${ROUNDS:-3}" STEPS_1K="${STEPS_1K:-20000}" STEPS_16K="${STEPS_16K:-2500}"
QS_STEPS="${QS_STEPS:-20}"
TOLERANCE="${TOLERANCE:-0.2}"
METRIC="${METRIC:-cpu}"
export STATIC_ROUNDS="${STATIC_ROUNDS:-$((ROUNDS > 5 ? ROUNDS : 5))}"
BASELINE="${BASELINE:-$repo/benches/baseline.json}"
PERF_OUT="${PERF_OUT:-$repo/target/perf_check.json}"
LMP="${JAMFLOW_LMP:-lmp}"
py="${JAMFLOW_PYTHON:-$repo/.venv/bin/python}"
[ -x "$py" ] || py=python3
export OMP_NUM_THREADS=1 RAYON_NUM_THREADS=1
command -v "$LMP" >/dev/null || { echo "LAMMPS ($LMP) not found: run reference/setup.sh" >&2; exit 1; }
case "$METRIC" in best|wall|cpu) ;; *) echo "METRIC must be best, cpu or wall" >&2; exit 2 ;; esac
[ "$QS_STEPS" -ge 2 ] || { echo "QS_STEPS must be ≥ 2" >&2; exit 2; }
CONFIRM="${CONFIRM:-1}"
ALL="md_nu1_n1024 md_nu1_n16384 md_nu23_n1024 md_nu23_n16384 md_lf_n1024 md_lf_n16384"
ALL="$ALL qs_cg_n1024 static_pair_n1024 static_pair_n16384"
ONLY="${ONLY:-$ALL}"
if [ "$update" = 1 ] && [ "$(tr ' ' '\n' <<< "$ONLY" | sort | xargs)" != "$(tr ' ' '\n' <<< "$ALL" | sort | xargs)" ]; then
  echo "--update needs every ratio measured (unset ONLY)" >&2; exit 2
fi
# What ONLY needs measured: MD cases × sizes, static replications, QS or not.
md_cases="" md_sizes="" static_k="" do_qs=0
for key in $ONLY; do
  case "$key" in
    md_*_n*) c="${key#md_}"; c="${c%_n*}"; n="${key##*_n}"
      [[ " $md_cases " == *" $c "* ]] || md_cases="$md_cases $c"
      [[ " $md_sizes " == *" $n "* ]] || md_sizes="$md_sizes $n" ;;
    static_pair_n1024) static_k="$static_k 1" ;;
    static_pair_n16384) static_k="$static_k 4" ;;
    qs_cg_n1024) do_qs=1 ;;
    *) echo "ONLY: unknown ratio $key (known: $ALL)" >&2; exit 2 ;;
  esac
done
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
t_start=$(date +%s)
load0="$(cut -d' ' -f1-3 /proc/loadavg)"

cargo build --release --quiet --bin jamflow --manifest-path "$repo/Cargo.toml"
cp "$repo/target/release/jamflow" "$work/jamflow"   # immune to concurrent rebuilds
jf="$work/jamflow"

if [ -n "$md_cases" ]; then
  echo "== MD (benches/md_side_by_side.sh; cases$md_cases, N$md_sizes) =="
  CASES="$md_cases" SIZES="$md_sizes" JAMFLOW_BIN="$jf" JSON_OUT="$work/md.json" \
    bash "$repo/benches/md_side_by_side.sh"
fi

: > "$work/static.txt"
if [ -n "$static_k" ]; then
  echo
  echo "== static pair computation (benches/lammps_side_by_side.sh$static_k, $STATIC_ROUNDS rounds) =="
  # shellcheck disable=SC2086 # the replication factors are separate arguments
  ROUNDS="$STATIC_ROUNDS" bash "$repo/benches/lammps_side_by_side.sh" $static_k | tee "$work/static.txt"
fi

[ "$do_qs" = 0 ] || printf '\n%s\n' "== QS, N = 1024, $QS_STEPS steps of gamma0 = 5e-5 (logic of reference/qs/bench_qs.sh, CG only) =="
cfg="$repo/golden/qs/n1024_phi0.836_seed1.data"
"$py" "$repo/reference/qs/make_tables.py" "$work/harm.table"
qs_lammps() {
  "$LMP" -in "$repo/reference/qs/in.qs.lmp" -var data "$cfg" -var table "$work/harm.table" \
    -var ntab 131072 -var gamma0 5e-5 -var nsteps "$QS_STEPS" -var line forcezero -var etol 0.0 \
    -var ftol 1e-12 -var maxiter 100000 -var maxeval 1000000 -var out "$work/d" \
    -log "$work/log.lammps" -screen none
  # per step: minimisation loop wall time, its CPU time (× "% CPU use"), force evaluations
  awk '/Loop time of/ {m = ($9 > 0); if (m) t += $4; lt = $4} /% CPU use with/ && m {c += lt * $1 / 100}
       /Iterations, force evaluations/ {e += $NF; n++}
       END {printf "%.6g %.6g %.0f\n", t/n, c/n, e/n}' "$work/log.lammps"
}
# jamflow qs STEPS -> "wall_s_per_step (its timing.json) evals_per_step process_cpu_s"
qs_jamflow_run() {
  rm -rf "$work/q"
  python3 - "$work/q" "$jf" qs "$cfg" --steps "$1" --minimizer cg -o "$work/q" <<'EOF'
import json, resource, subprocess, sys
subprocess.run(sys.argv[2:], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
r = resource.getrusage(resource.RUSAGE_CHILDREN)
t = json.load(open(sys.argv[1] + "/timing.json")); s = json.load(open(sys.argv[1] + "/summary.json"))
assert s["unconverged_steps"] == 0, s["stop_reasons"]
print("%.6g %.0f %.6f" % (t["seconds_per_step"], s["force_evaluations_per_step"], r.ru_utime + r.ru_stime))
EOF
}
# -> "wall_s_per_step cpu_s_per_step evals_per_step" (cpu: a QS_STEPS run minus a 1-step run)
qs_jamflow() {
  local out w e c c1
  out=$(qs_jamflow_run "$QS_STEPS"); read -r w e c <<< "$out"
  out=$(qs_jamflow_run 1); read -r _ _ c1 <<< "$out"
  python3 -c "print('%s %.6g %s' % ('$w', ($c - $c1) / ($QS_STEPS - 1), '$e'))"
}
: > "$work/qs.txt"
for r in $(seq "$ROUNDS"); do
  [ "$do_qs" = 1 ] || break
  if [ $((r % 2)) = 1 ]; then
    out=$(qs_lammps); read -r lt lc le <<< "$out"
    out=$(qs_jamflow); read -r ct cc ce <<< "$out"
  else
    out=$(qs_jamflow); read -r ct cc ce <<< "$out"
    out=$(qs_lammps); read -r lt lc le <<< "$out"
  fi
  echo "$lt $le $ct $ce $lc $cc" >> "$work/qs.txt"
  echo "round $r: LAMMPS $lt s/step (cpu $lc, $le evals/step) | jamflow CG $ct s/step (cpu $cc, $ce evals/step) | ratio $(python3 -c "print('%.2f (cpu %.2f)' % ($lt / $ct, $lc / $cc))")"
done

echo
status=0
python3 - "$work" "$BASELINE" "$PERF_OUT" "$update" "$TOLERANCE" "$METRIC" "$("$jf" --version)" \
  "$(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo unknown)$(git -C "$repo" diff --quiet HEAD 2>/dev/null || echo '+dirty')" \
  "$load0" "$(cut -d' ' -f1-3 /proc/loadavg)" "$(( $(date +%s) - t_start ))" "$QS_STEPS" "${NOTE:-}" \
  "$ONLY" <<'EOF' || status=$?
import datetime, json, math, os, statistics, sys
(work, baseline_path, out_path, update, tol, metric, jver, commit, load0, load1, secs,
 qs_steps, note, only) = sys.argv[1:15]
update, tol = update == "1", float(tol)
med = statistics.median
md = json.load(open(f"{work}/md.json")) if os.path.exists(f"{work}/md.json") else \
    {"results": {}, "lammps_version": None}
ratios, raw, ratios_wall, ratios_cpu, ratios_best = {}, {}, {}, {}, {}
for key, d in md["results"].items():
    ratios[key] = {"wall": d["ratio"], "cpu": d["ratio_cpu"], "best": d["ratio_best_cpu"]}[metric]
    ratios_wall[key], ratios_cpu[key], ratios_best[key] = d["ratio"], d["ratio_cpu"], d["ratio_best_cpu"]
    raw[key] = {k: d[k] for k in ("n", "steps", "lammps_form", "lmp_median", "jf_median",
                                   "ratio", "ratio_cpu", "ratio_best_cpu", "lmp_cpu_median",
                                   "jf_cpu_median",
                                   "ratio_per_round", "lmp_atom_steps_per_s",
                                   "jf_atom_steps_per_s", "jf_setup_wall_s", "jf_maxrss_kb",
                                   "lmp_builds", "lmp_dangerous")}
    raw[key]["units"] = "atom-steps/s (medians over rounds); setup in s"
# static: "N round jf_eval_s lmp_gran_s lmp_tab_s gran/jf tab/jf | jf_build_s lmp_nbld_s nbld/jf"
st = {}
for line in open(f"{work}/static.txt"):
    f = line.split()
    if len(f) == 11 and f[0].isdigit() and f[7] == "|":
        d = st.setdefault(int(f[0]), {"jf_eval_s": [], "lmp_gran_s": [], "lmp_table_s": [],
                                      "jf_build_s": [], "lmp_neigh_s": []})
        for k, v in zip(("jf_eval_s", "lmp_gran_s", "lmp_table_s"), f[2:5]):
            d[k].append(float(v))
        d["jf_build_s"].append(float(f[8])); d["lmp_neigh_s"].append(float(f[9]))
for n, d in sorted(st.items()):
    m = {k: med(v) for k, v in d.items()}
    fastest = min(m["lmp_gran_s"], m["lmp_table_s"])
    key = f"static_pair_n{n}"
    ratios[key] = ratios_wall[key] = ratios_cpu[key] = ratios_best[key] = fastest / m["jf_eval_s"]
    raw[key] = {"n": n, "units": "seconds per evaluation / per build (medians)",
                "lammps_fastest_form": "granular" if m["lmp_gran_s"] <= m["lmp_table_s"] else "table",
                **{f"{k}_median": v for k, v in m.items()}, "per_round": d,
                "build_ratio_lmp_over_jf": m["lmp_neigh_s"] / m["jf_build_s"]}
q = [list(map(float, l.split())) for l in open(f"{work}/qs.txt")]
if q:  # QS measured
    lq, jq = med(r[0] for r in q), med(r[2] for r in q)
    lqc, jqc = med(r[4] for r in q), med(r[5] for r in q)
    ratios_wall["qs_cg_n1024"], ratios_cpu["qs_cg_n1024"] = lq / jq, lqc / jqc
    ratios_best["qs_cg_n1024"] = min(r[4] for r in q) / min(r[5] for r in q)
    ratios["qs_cg_n1024"] = {"wall": lq / jq, "cpu": lqc / jqc,
                             "best": ratios_best["qs_cg_n1024"]}[metric]
    raw["qs_cg_n1024"] = {"n": 1024, "steps": int(qs_steps), "gamma0": 5e-5,
                          "units": "seconds per QS step (medians)",
                          "lammps_form": "min_style cg, line forcezero, ftol 1e-12, table linear 131072",
                          "lmp_s_per_step": lq, "jf_cg_s_per_step": jq,
                          "lmp_cpu_s_per_step": lqc, "jf_cg_cpu_s_per_step": jqc,
                          "lmp_evals_per_step": med(r[1] for r in q),
                          "jf_evals_per_step": med(r[3] for r in q), "per_round": q}
expected = only.split()
missing = [k for k in expected if k not in ratios]
measured = {
    "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
    "lammps_version": md["lammps_version"], "jamflow_version": jver, "git_commit": commit,
    "rounds": int(os.environ["ROUNDS"]), "md_steps": {"n1024": int(os.environ["STEPS_1K"]),
                                                     "n16384": int(os.environ["STEPS_16K"])},
    "md_metric": metric, "metric_note": "MD and QS ratios in `ratios` use md_metric "
    "(best: each code's fastest round, CPU time; cpu: medians of user+sys time of the timed "
    "loop; wall: medians of wall clock); static ratios are always wall-clock medians", "static_rounds": int(os.environ["STATIC_ROUNDS"]),
    "machine": {"cores_online": os.cpu_count(), "loadavg_start": load0, "loadavg_end": load1,
                "threads": 1},
    "run_seconds": int(secs),
    "ratios": ratios, "ratios_wall": ratios_wall, "ratios_cpu": ratios_cpu,
    "ratios_best": ratios_best, "raw": raw,
}
os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
json.dump(measured, open(out_path, "w"), indent=1)
print(f"wrote {out_path}")
if missing:
    print("missing measurements: " + ", ".join(missing)); sys.exit(1)
if update:
    old = {}
    if os.path.exists(baseline_path):
        old = json.load(open(baseline_path))
    measured["note"] = note or old.get("note", "")
    measured["tolerance"] = ("benches/perf_check.sh fails if a ratio in `ratios` falls more than "
                             "TOLERANCE (default 20 %) below this baseline")
    json.dump(measured, open(baseline_path, "w"), indent=1)
    open(baseline_path, "a").write("\n")
    print(f"baseline rewritten: {baseline_path}")
    for k in expected:
        print(f"  {k:<20} {ratios[k]:7.2f}   (wall {ratios_wall[k]:.2f})")
    sys.exit(0)
if not os.path.exists(baseline_path):
    print(f"no baseline {baseline_path}: run with --update"); sys.exit(1)
bj = json.load(open(baseline_path))
base = dict(bj["ratios"])
if bj.get("md_metric") != metric:  # compare like with like
    base.update(bj.get(f"ratios_{metric}", {}))
    print(f"note: the baseline was checked by {bj.get('md_metric')}; comparing {metric} ratios")
bad = []
print(f"checked ratios (jamflow faster by; MD metric {metric}; wall in brackets):")
print(f"{'':<22} {'baseline':>9} {'measured':>9} {'change':>8}")
for k in expected:
    b, m = base.get(k), ratios[k]
    if b is None:
        print(f"{k:<22} {'-':>9} {m:9.2f}   (not in baseline)"); continue
    flag = m < (1 - tol) * b
    print(f"{k:<22} {b:9.2f} {m:9.2f} {100*(m/b-1):+7.1f}%  ({ratios_wall[k]:.2f})"
          + ("  REGRESSION" if flag else ""))
    if flag:
        bad.append(k)
# Ratios move between machines of one kind (README: 5.6x on one, 4.0-5.1x on another
# for the same code), so say when this machine is not the baseline's: LAMMPS's own
# MD speed, same deck and configuration, is its fingerprint.
speed = [raw[k]["lmp_median"] / bj["raw"][k]["lmp_median"] for k in expected
         if k.startswith("md_") and k in bj.get("raw", {})]
if speed:
    g = math.exp(sum(math.log(x) for x in speed) / len(speed))
    print(f"LAMMPS MD here runs {g:.2f}x its speed when the baseline was measured")
    if not 1 / 1.5 < g < 1.5:
        print("note: a different machine from the baseline's; its jamflow/LAMMPS ratios may "
              "differ without any code change (re-baseline here with --update before "
              "reading a flag as a regression)")
if bad:
    open(f"{work}/flagged", "w").write(" ".join(bad))
    print(f"FAIL: more than {100*tol:.0f} % below baseline: " + ", ".join(bad)); sys.exit(1)
print(f"OK: every ratio within {100*tol:.0f} % of its baseline (or above)")
EOF
if [ "$status" != 0 ] && [ "$update" = 0 ] && [ "$CONFIRM" = 1 ] && [ -s "$work/flagged" ]; then
  flagged="$(cat "$work/flagged")"
  echo
  echo "== confirming: re-measuring $flagged (an independent measurement; the check fails only if it is below too) =="
  rm -rf "$work"
  trap - EXIT
  ONLY="$flagged" CONFIRM=0 PERF_OUT="${PERF_OUT%.json}.confirm.json" exec bash "$0"
fi
exit "$status"
