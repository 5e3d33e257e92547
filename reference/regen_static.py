#!/usr/bin/env python3
"""Regenerates golden/static/: static reference values from LAMMPS and ASE.

    python3 reference/regen_static.py [--only CASE ...] [--keep-going]

For every case in CASES below this script
  1. writes the input configuration golden/static/<case>/input.data, either with
     `jamflow init` (quenched bidisperse packings; built with `cargo build
     --release`, run as target/release/jamflow) or by hand (adversarial geometries,
     written below with repr() floats so every coordinate is exactly the double
     it names);
  2. runs LAMMPS deck (a) reference/static/in.granular.lmp: exact forces, the
     virial pressure tensor and contact counts (pair granular hooke);
  3. runs LAMMPS deck (b) reference/static/in.table.lmp: the total energy with
     pair_style table linear, on the table written by make_table.py (regenerated
     into target/reference-static/, never committed; its sha256 is recorded);
  4. runs the ASE script reference/static/ase_static.py on the data file: the
     overlapping (pair, image) list from ase.neighborlist.primitive_neighbor_list;
  5. writes provenance.json (tool versions, exact command lines, sha256 of the
     input, decks, scripts and table), and finally golden/static/index.json.
The reference values come from LAMMPS and ASE only; jamflow only generates inputs.

Tools: LAMMPS = $JAMFLOW_LMP or `lmp` on PATH; Python with ASE = $JAMFLOW_PYTHON
or <repo>/.venv/bin/python (bash reference/setup.sh installs both). The script
itself needs only the standard library. Every command runs with the repository
root as working directory, so the recorded command lines replay from there.
A case LAMMPS or ASE refuses is reported and dropped (with --keep-going) and
listed under "dropped" in index.json; without --keep-going the script stops.
"""
import argparse
import datetime
import hashlib
import json
import math
import os
import platform
import shutil
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STATIC = os.path.join("reference", "static")
GOLDEN = os.path.join("golden", "static")
TABLE_DIR = os.path.join("target", "reference-static")
TABLE = os.path.join(TABLE_DIR, "harmonic.table")

sys.dont_write_bytecode = True  # no __pycache__ in reference/static/
sys.path.insert(0, os.path.join(REPO, STATIC))
import make_table  # noqa: E402  (reference/static/make_table.py)

SMALL, LARGE = 0.5, 0.7


def find_lmp():
    lmp = os.environ.get("JAMFLOW_LMP") or shutil.which("lmp")
    if not lmp:
        sys.exit("regen_static: LAMMPS not found (set JAMFLOW_LMP or install with bash reference/setup.sh)")
    return lmp


def find_python():
    py = os.environ.get("JAMFLOW_PYTHON") or os.path.join(REPO, ".venv", "bin", "python")
    if not (os.path.isfile(py) and os.access(py, os.X_OK)):
        sys.exit(f"regen_static: Python with ASE not found at {py} (set JAMFLOW_PYTHON or run bash reference/setup.sh)")
    return py


def sha256(path):
    with open(os.path.join(REPO, path), "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def run(argv, log):
    """Runs argv in the repository root; records it; returns stdout."""
    p = subprocess.run(argv, cwd=REPO, capture_output=True, text=True)
    log.append({"argv": argv, "cwd": "<repo>", "returncode": p.returncode})
    if p.returncode != 0:
        raise RuntimeError(f"command failed ({p.returncode}): {' '.join(argv)}\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
    return p.stdout + p.stderr


def warnings_of(text):
    return sorted({line.strip() for line in text.splitlines() if "WARNING" in line})


# ---------------------------------------------------------------- hand-built inputs


def unit_mass_density(r):
    """ρ with 4/3 π r³ ρ = 1 (LAMMPS read_data's 3D rule, also in 2D)."""
    return 1.0 / (4.0 / 3.0 * math.pi * r * r * r)


def data_text(title, side, tilt, atoms):
    """A jamflow-style atom_style sphere data file; atoms = [(radius, type, x, y)]."""
    lines = [title, "", f"{len(atoms)} atoms", "2 atom types", "",
             f"0.0 {side!r} xlo xhi", f"0.0 {side!r} ylo yhi", "-0.5 0.5 zlo zhi",
             f"{tilt!r} 0.0 0.0 xy xz yz", "", "Atoms # sphere", ""]
    for k, (r, t, x, y) in enumerate(atoms, start=1):
        lines.append(f"{k} {t} {2.0 * r!r} {unit_mass_density(r)!r} {x!r} {y!r} 0.0")
    lines += ["", "Velocities", ""]
    lines += [f"{k} 0.0 0.0 0.0 0.0 0.0 0.0" for k in range(1, len(atoms) + 1)]
    return "\n".join(lines) + "\n"


def below(x):
    """The largest double below x."""
    return math.nextafter(x, -math.inf)


def hand_edges_tilt_plus_half():
    """L = 4, tilt exactly +L/2 (the unfolded limit; jamflow folds it to −L/2).
    Particles on x = 0, y = 0 and at y = nextafter(L, 0); pair (1,2) exactly at
    contact (d = 1.0 = σ, not overlapping); pair (3,6) 1e−12 inside contact."""
    L = 4.0
    atoms = [
        (SMALL, 1, 0.0, 0.0),          # 1: corner
        (SMALL, 1, 1.0, 0.0),          # 2: on y = 0, d(1,2) = 1.0 = σ exactly
        (LARGE, 2, 0.0, 1.1),          # 3: on x = 0, overlaps 1 (d = 1.1 < 1.2)
        (LARGE, 2, 2.5, below(L)),     # 4: y just below L (meets images across y = L)
        (SMALL, 1, 3.3, 2.2),          # 5
        (LARGE, 2, 0.0, 1.1 + (1.4 - 1e-12)),  # 6: d(3,6) = 1.4 − 1e−12
    ]
    assert 1.0 - 0.0 == 2 * SMALL
    return L, 0.5 * L, atoms, None


def hand_exact_contacts():
    """L = 4, tilt 0: exact contacts (d = σ exactly, no overlap) inside the box and
    across x = L, and pairs 1e−12 inside contact inside the box and across y = L."""
    L = 4.0
    atoms = [
        (SMALL, 1, 0.0, 0.5),            # 1
        (SMALL, 1, 3.0, 0.5),            # 2: image distance to 1 is 1.0 = σ exactly
        (LARGE, 2, 0.0, 2.0),            # 3
        (LARGE, 2, 2 * LARGE, 2.0),      # 4: d(3,4) = 1.4 = σ exactly
        (SMALL, 1, 2.5, 3.0),            # 5
        (LARGE, 2, 2.5, 3.0 - (SMALL + LARGE) + 1e-12),  # 6: d(5,6) = 1.2 − 1e−12
        (SMALL, 1, 3.5, 0.0),            # 7: on y = 0
        (SMALL, 1, 3.5, L - (1.0 - 1e-12)),  # 8: image distance to 7 is 1 − 1e−12
    ]
    assert abs((3.0 - L) - 0.0) == 1.0 and 2 * LARGE - 0.0 == LARGE + LARGE
    return L, 0.0, atoms, 0.0


def hand_self_image():
    """L = 1.3 < σ_22 = 1.4: the large disk overlaps its own images (±a, ±b) and the
    small one meets several images of the large one; tilt 0.37 L."""
    L = 1.3
    atoms = [(LARGE, 2, 0.3, 0.4), (SMALL, 1, 0.95, 1.0)]
    return L, 0.37 * L, atoms, 0.37


def hand_tilt_minus_half():
    """L = 3, tilt exactly −L/2 (what jamflow writes at γ = ±½), particles on
    x = 0, y = 0 and just below y = L and x = L."""
    L = 3.0
    atoms = [
        (SMALL, 1, 0.0, 0.0),
        (LARGE, 2, 2.0, below(L)),
        (SMALL, 1, below(L), 1.5),
        (LARGE, 2, 0.7, 1.2),
    ]
    return L, -0.5 * L, atoms, 0.5


# ------------------------------------------------------------------------- cases
# kind "init": jamflow init arguments; kind "hand": a builder above.
CASES = [
    ("n2_phi0.90_unsheared", "init", dict(n=2, phi=0.90, seed=1),
     "N = 2 in L = 1.61: each disk meets several images of the other"),
    ("n2_phi0.90_strain0.3", "init", dict(n=2, phi=0.90, seed=1, strain=0.3),
     "N = 2 tiny box, sheared"),
    ("n4_phi0.90_strain-0.2", "init", dict(n=4, phi=0.90, seed=2, strain=-0.2),
     "N = 4 tiny box, negative strain"),
    ("n16_phi0.85_unsheared", "init", dict(n=16, phi=0.85, seed=3), "N = 16 jammed, force balance"),
    ("n16_phi0.80_strain0.5", "init", dict(n=16, phi=0.80, seed=4, strain=0.5),
     "γ = +½ exactly: tilt −L/2 after the fold"),
    ("n64_phi0.84_strain-0.5", "init", dict(n=64, phi=0.84, seed=4, strain=-0.5),
     "γ = −½ exactly: tilt −L/2"),
    ("n64_phi0.90_strain100000.25", "init", dict(n=64, phi=0.90, seed=5, strain=100000.25),
     "huge strain 1e5 + 0.25: tilt folded to L/4"),
    ("n256_phi0.80_strain0.07", "init", dict(n=256, phi=0.80, seed=6, strain=0.07),
     "below jamming, contacts made by an affine shear"),
    ("n256_phi0.843_unsheared", "init", dict(n=256, phi=0.843, seed=5), "near φ_c, force balance"),
    ("n256_phi0.88_strain-3.75", "init", dict(n=256, phi=0.88, seed=7, strain=-3.75),
     "negative strain with flips: folded tilt +L/4"),
    ("n1024_phi0.86_strain0.03", "init", dict(n=1024, phi=0.86, seed=6, strain=0.03), "N = 1024 sheared"),
    ("n1024_phi0.80_unsheared", "init", dict(n=1024, phi=0.80, seed=7),
     "N = 1024 below jamming: only marginal contacts left by the quench"),
    ("hand_edges_tilt_plus_half", "hand", hand_edges_tilt_plus_half, None),
    ("hand_exact_contacts", "hand", hand_exact_contacts, None),
    ("hand_self_image", "hand", hand_self_image, None),
    ("hand_tilt_minus_half", "hand", hand_tilt_minus_half, None),
]
EXCLUDED = {
    "coincident centres": "pair granular divides by r: LAMMPS returns NaN forces and "
    "virial (checked by hand: two disks at the same point give fx = fy = -nan); "
    "jamflow's documented rule (+x̂ for i < j) has no LAMMPS counterpart, so no golden case",
}


def make_input(name, kind, spec, desc, jamflow, log):
    case_dir = os.path.join(GOLDEN, name)
    data = os.path.join(case_dir, "input.data")
    if kind == "init":
        argv = [jamflow, "init", "--n", str(spec["n"]), "--phi", repr(spec["phi"]),
                "--seed", str(spec["seed"]), "--minimizer", "fire"]
        if "strain" in spec:
            argv += [f"--strain={spec['strain']!r}"]
        argv += ["-o", data]
        run(argv, log)
        log[-1]["argv"][0] = "target/release/jamflow"
        os.chmod(os.path.join(REPO, data), 0o644)
        return data, desc, {"generator": "jamflow init", **spec}
    side, tilt, atoms, strain = spec()
    doc = " ".join(spec.__doc__.split())
    title = f"LAMMPS data file (jamflow golden, hand-built by reference/regen_static.py: {name})"
    if strain is not None:
        title += f" strain = {strain!r}"
    with open(os.path.join(REPO, data), "w") as fh:
        fh.write(data_text(title, side, tilt, atoms))
    return data, doc, {"generator": "reference/regen_static.py " + spec.__name__,
                       "side": side, "tilt": tilt, "n": len(atoms)}


def check_granular(case_dir, n):
    """Sanity of LAMMPS's output (finite numbers, all atoms)."""
    with open(os.path.join(REPO, case_dir, "lammps_granular.forces.dump")) as fh:
        rows = fh.read().split("ITEM: ATOMS")[1].splitlines()[1:]
    if len(rows) != n:
        raise RuntimeError(f"LAMMPS dump has {len(rows)} rows, expected {n}")
    for line in rows:
        for v in line.split()[2:]:
            if not math.isfinite(float(v)):
                raise RuntimeError(f"LAMMPS returned a non-finite value: {line}")


def regen_case(name, kind, spec, desc, tools, table_info):
    case_dir = os.path.join(GOLDEN, name)
    full = os.path.join(REPO, case_dir)
    if os.path.isdir(full):
        shutil.rmtree(full)
    os.makedirs(full)
    log = []
    data, doc, inputs = make_input(name, kind, spec, desc, tools["jamflow"], log)
    n = int(next(l.split()[0] for l in open(os.path.join(REPO, data)) if l.strip().endswith("atoms")))
    out_g = os.path.join(case_dir, "lammps_granular")
    out_t = os.path.join(case_dir, "lammps_table")
    screen_g = run([tools["lmp"], "-in", os.path.join(STATIC, "in.granular.lmp"), "-var", "data", data,
                    "-var", "out", out_g, "-log", "none", "-nocite"], log)
    check_granular(case_dir, n)
    screen_t = run([tools["lmp"], "-in", os.path.join(STATIC, "in.table.lmp"), "-var", "data", data,
                    "-var", "table", TABLE, "-var", "ntab", str(table_info["n"]),
                    "-var", "out", out_t, "-log", "none", "-nocite"], log)
    run([tools["python"], os.path.join(STATIC, "ase_static.py"), data, "--format", "data", "--pairs",
         "-o", os.path.join(case_dir, "ase_pairs.json")], log)
    for entry in log:
        if entry["argv"][0] == tools["lmp"]:
            entry["argv"][0] = "lmp"
        elif entry["argv"][0] == tools["python"]:
            entry["argv"][0] = "python"
    prov = {
        "case": name,
        "description": doc,
        "input": inputs,
        "created_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "tools": {"lammps": tools["lammps_version"], "lmp": "lmp = " + tools["lmp"],
                  "ase": tools["ase_version"], "numpy": tools["numpy_version"],
                  "python": "python = " + tools["python"], "jamflow_git": tools["git"],
                  "platform": platform.platform()},
        "commands": log,
        "lammps_warnings": {"granular": warnings_of(screen_g), "table": warnings_of(screen_t)},
        "table": table_info,
        "sha256": {
            "input.data": sha256(data),
            "reference/static/in.granular.lmp": sha256(os.path.join(STATIC, "in.granular.lmp")),
            "reference/static/in.table.lmp": sha256(os.path.join(STATIC, "in.table.lmp")),
            "reference/static/ase_static.py": sha256(os.path.join(STATIC, "ase_static.py")),
            "reference/static/make_table.py": sha256(os.path.join(STATIC, "make_table.py")),
            "reference/regen_static.py": sha256(os.path.join("reference", "regen_static.py")),
            "table": table_info["sha256"],
        },
        "outputs": {
            "lammps_granular.forces.dump": "deck (a): id type x y fx fy mass radius c_contact, by id",
            "lammps_granular.virial.txt": "deck (a): virial pressure pxx pyy pxy and the box",
            "lammps_table.energy.txt": "deck (b): total pair energy (table linear in r^2)",
            "ase_pairs.json": "ASE primitive_neighbor_list: pairs with d < r_i + r_j, one row per (pair, image)",
        },
    }
    with open(os.path.join(full, "provenance.json"), "w") as fh:
        json.dump(prov, fh, indent=1, ensure_ascii=False)
        fh.write("\n")
    return n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="regenerate only these cases")
    ap.add_argument("--keep-going", action="store_true", help="drop (and record) a case a tool refuses")
    a = ap.parse_args(argv)

    lmp, python = find_lmp(), find_python()
    helptext = subprocess.run([lmp, "-h"], capture_output=True, text=True).stdout
    lammps_version = next((l.strip() for l in helptext.splitlines() if "Large-scale" in l), "unknown")
    ase_version, numpy_version = subprocess.run(
        [python, "-c", "import ase, numpy; print(ase.__version__, numpy.__version__)"],
        capture_output=True, text=True, check=True).stdout.split()
    print(f"regen_static: {lammps_version}; ASE {ase_version}", file=sys.stderr)
    subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=REPO, check=True)
    git = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=REPO, capture_output=True,
                         text=True).stdout.strip() or "unknown"
    tools = {"lmp": lmp, "python": python, "jamflow": os.path.join(REPO, "target", "release", "jamflow"),
             "lammps_version": lammps_version, "ase_version": ase_version,
             "numpy_version": numpy_version, "git": git}

    os.makedirs(os.path.join(REPO, TABLE_DIR), exist_ok=True)
    digest = make_table.write_table(os.path.join(REPO, TABLE))
    table_info = {"path": TABLE, "n": make_table.DEFAULT_N,
                  "inner_fraction": make_table.DEFAULT_INNER_FRACTION,
                  "sections": {k: s for k, s in make_table.SIGMAS}, "sha256": digest,
                  "command": f"python3 {STATIC}/make_table.py {TABLE} --n {make_table.DEFAULT_N} "
                             f"--inner-fraction {make_table.DEFAULT_INNER_FRACTION}"}
    print(f"regen_static: table {TABLE} sha256 {digest}", file=sys.stderr)

    index_path = os.path.join(REPO, GOLDEN, "index.json")
    old = {}
    if a.only and os.path.exists(index_path):
        with open(index_path) as fh:
            old = {c["name"]: c for c in json.load(fh)["cases"]}
    os.makedirs(os.path.join(REPO, GOLDEN), exist_ok=True)
    done, dropped = [], []
    for name, kind, spec, desc in CASES:
        if a.only and name not in a.only:
            if name in old:
                done.append(old[name])
            continue
        try:
            n = regen_case(name, kind, spec, desc, tools, table_info)
            done.append({"name": name, "n": n})
            print(f"regen_static: {name}: N = {n}", file=sys.stderr)
        except RuntimeError as e:
            if not a.keep_going:
                raise
            shutil.rmtree(os.path.join(REPO, GOLDEN, name), ignore_errors=True)
            dropped.append({"name": name, "reason": str(e)[:2000]})
            print(f"regen_static: DROPPED {name}: {e}", file=sys.stderr)
    known = {c[0] for c in CASES}
    for entry in os.listdir(os.path.join(REPO, GOLDEN)):
        if os.path.isdir(os.path.join(REPO, GOLDEN, entry)) and entry not in known:
            shutil.rmtree(os.path.join(REPO, GOLDEN, entry))
    with open(index_path, "w") as fh:
        json.dump({"cases": done, "dropped": dropped, "excluded": EXCLUDED,
                   "lammps": lammps_version, "ase": ase_version, "table": table_info},
                  fh, indent=1, ensure_ascii=False)
        fh.write("\n")
    print(f"regen_static: {len(done)} cases in {GOLDEN}, {len(dropped)} dropped", file=sys.stderr)


if __name__ == "__main__":
    main()
