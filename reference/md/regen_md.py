#!/usr/bin/env python3
"""Regenerates golden/md/: MD reference data from LAMMPS on decks exported by jamflow.

    python3 reference/md/regen_md.py [--only GROUP ...] [--jobs J] [--keep-work]

GROUP is one of: traj (four trajectory cases), traj-lfgap (the trajectory case of LF
damping across gaps below 0.1), flipbug (the flip/remap-v case),
eta (the η(φ) and statistics runs at γ̇ = 3e-4), etalf (the LF η(φ) on its
small-rate plateau, γ̇ = 3e-6, with a plateau check at 1e-6), etalfgap (the η(φ)
of LF across gaps below 0.1 with the eta protocol; pair python makes these
LAMMPS runs ≈ 5× slower, ≈ 45 CPU-minutes in all). Default: all. With
--only the other groups' stored results are kept and the index is merged.
--jobs J runs up to J LAMMPS long runs at once (serial LAMMPS each; default 1).

Pipeline, every command run from the repository root (or, for lmp, from the deck
directory) and recorded in each case's provenance.json:
  1. `cargo build --release`; jamflow = target/release/jamflow.
  2. Inputs, written by jamflow only: `jamflow init --minimizer fire` (FIRE-quenched bidisperse
     packing), for the trajectory cases followed by `jamflow md` (a pre-shear with
     the case's own model from the streaming profile; its final.data carries the
     velocities and the accumulated strain). The flip/remap-v case moves that
     state rigidly in y (documented in flipbug_input below).
  3. `jamflow export-lammps INPUT md ... --init-velocity keep|streaming -o DECKDIR`:
     the deck (in.jamflow), data file and README. The deck is the only LAMMPS input.
  4. `lmp -in in.jamflow -var out lammps -log log.lammps -nocite -screen none` in
     DECKDIR (serial LAMMPS 29 Sep 2021).
  5. Reduction of the LAMMPS output into golden/md/<case>/ (small files):
     trajectories keep the dump itself; the long runs keep the thermo series of
     the window means of the total shear stress, the histogram of Δ_y = v_y/γ̇
     over the dumped frames and a per-frame indicator series (for the effective
     sample size of the KS test), plus a summary computed with the same blocking
     rule as jamflow (observe::BlockAverage).
Scratch files (dumps of the long runs, ~10 MB each) go to target/reference-md/ and
are removed unless --keep-work.

Needs only the Python standard library, LAMMPS ($JAMFLOW_LMP or `lmp`) and cargo.
"""
import argparse
import concurrent.futures
import datetime
import hashlib
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GOLDEN = os.path.join("golden", "md")
WORK = os.path.join("target", "reference-md")
JAMFLOW = os.path.join("target", "release", "jamflow")

# ----------------------------------------------------------------- case tables
ZETA = 0.1
DT = 0.05

# Trajectories: N = 128 at φ = 0.82 (below jamming), pre-sheared to strain 0.3 at
# γ̇ = 0.01 with the case's model, then 2000 steps (strain 0.3 → 1.3: one tilt flip
# at γ = 0.5, dozens of boundary crossings).
TRAJ = dict(n=128, phi=0.82, seed=7, rate=0.01, pre_strain=0.3, steps=2000, dump_every=100,
            thermo_every=10)
TRAJ_MODELS = [("traj_nu0.667", "nu=0.6666666666666666"), ("traj_nu1", "nu=1"),
               ("traj_nu1.333", "nu=1.3333333333333333"), ("traj_lf", "lf")]
# LF damping across surface gaps below 0.1 (`--lf --lf-gap 0.1`, the paper's damping
# between neighbouring particles): the same trajectory protocol; the deck overlays
# pair python (exact harmonic force) and granular damping on radii enlarged by 0.05.
TRAJ_LFGAP_MODELS = [("traj_lfgap", "lf-gap=0.1")]

# Flip/remap-v: N = 64 at φ = 0.80, ν = 1, pre-sheared to strain 0.4995 at γ̇ = 0.01,
# then moved rigidly in y so that the particle with the largest upward peculiar
# velocity among those near the top sits just below y = L: it crosses y = L on
# step 1, before any neighbour rebuild, and the tilt crosses L/2 on step 2, so the
# flip is applied on step 3 with that atom outside the box.
FLIPBUG = dict(n=64, phi=0.80, seed=5, rate=0.01, pre_strain=0.4995, steps=6, dump_every=1,
               thermo_every=1, model="nu=1")

# Long runs: N = 256, ζ = 0.1, ν = 1 and LF, strain 8 (the first 1 discarded), at
# γ̇ = 3e-4 for every φ, and at 1e-4 and 1e-3 for the highest φ (plateau check).
ETA = dict(n=256, seed=11, strain=8.0, transient=1.0, frames=500, windows=1000)
ETA_PHIS = [0.78, 0.79, 0.80, 0.81, 0.82]
ETA_RATE = 3e-4
ETA_PLATEAU = [1e-4, 1e-3]
ETA_MODELS = [("nu1", "nu=1"), ("lf", "lf")]
# LF on its small-rate plateau (σ ∝ γ̇ below ≈ 1e-5 at N = 256; at 3e-4 it is in
# the inertial regime, σ ∝ γ̇²): the same packings, γ̇ = 3e-6 for every φ, strain 1
# (the first 0.3 discarded), and 1e-6 at the highest φ (plateau check).
ETALF = dict(n=256, seed=11, strain=1.0, transient=0.3, frames=500, windows=1000)
ETALF_RATE = 3e-6
ETALF_PLATEAU = [1e-6]
# LF damping across gaps below 0.1 (`--lf-gap 0.1`): Newtonian at these rates (η
# flat from γ̇ = 1e-3 to 1e-6 at N = 256, φ = 0.83), so the ETA protocol as is:
# γ̇ = 3e-4 for every φ, 1e-4 and 1e-3 at the highest φ (plateau check).
ETALFGAP_MODEL = ("lfgap", "lf-gap=0.1")
# Histogram of Δ_y for the KS test: the jamflow test uses the same spec.
HIST = dict(lo=-20.0, hi=20.0, bins=4000)


def eta_cases():
    out = []
    for phi in ETA_PHIS:
        for tag, model in ETA_MODELS:
            out.append((phi, ETA_RATE, tag, model))
    for rate in ETA_PLATEAU:
        for tag, model in ETA_MODELS:
            out.append((ETA_PHIS[-1], rate, tag, model))
    return out


def etalf_cases():
    return [(phi, ETALF_RATE, "lf", "lf") for phi in ETA_PHIS] + \
        [(ETA_PHIS[-1], rate, "lf", "lf") for rate in ETALF_PLATEAU]


def etalfgap_cases():
    tag, model = ETALFGAP_MODEL
    return [(phi, ETA_RATE, tag, model) for phi in ETA_PHIS] + \
        [(ETA_PHIS[-1], rate, tag, model) for rate in ETA_PLATEAU]


def eta_name(phi, rate, tag):
    return f"eta_{tag}_phi{phi:.2f}_rate{rate:.0e}"


# ----------------------------------------------------------------------- tools


def find_lmp():
    lmp = os.environ.get("JAMFLOW_LMP") or shutil.which("lmp")
    if not lmp:
        sys.exit("regen_md: LAMMPS not found (set JAMFLOW_LMP or install with bash reference/setup.sh)")
    return lmp


def sha256(path):
    with open(os.path.join(REPO, path), "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def run(argv, log, cwd=REPO, shown_cwd="<repo>"):
    t0 = time.time()
    p = subprocess.run(argv, cwd=cwd, capture_output=True, text=True)
    dt = time.time() - t0
    log.append({"argv": list(argv), "cwd": shown_cwd, "returncode": p.returncode, "seconds": round(dt, 2)})
    if p.returncode != 0:
        raise RuntimeError(f"command failed ({p.returncode}): {' '.join(argv)}\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
    return p.stdout + p.stderr, dt


def model_args(model):
    if model == "lf":
        return ["--zeta", repr(ZETA), "--lf"]
    if model.startswith("lf-gap="):
        return ["--zeta", repr(ZETA), "--lf", "--lf-gap", model.split("=")[1]]
    return ["--zeta", repr(ZETA), "--nu", model.split("=")[1]]


def fold(g):
    f = g - math.floor(g + 0.5)
    return f + 1.0 if f < -0.5 else (f - 1.0 if f >= 0.5 else f)


# ------------------------------------------------------------- LAMMPS outputs


def read_thermo(path):
    """(header, rows) of the last thermo block of a LAMMPS log."""
    header, rows, inside = [], [], False
    with open(path) as fh:
        for line in fh:
            t = line.split()
            if t and t[0] == "Step":
                header, rows, inside = t, [], True
                continue
            if inside:
                try:
                    v = [float(x) for x in t]
                except ValueError:
                    inside = False
                    continue
                if len(v) == len(header) and v:
                    rows.append(v)
                else:
                    inside = False
    return header, rows


def dump_frames(path):
    """Yields (step, L, xy, {id: (x, y, vx, vy)}) for every frame of a dump."""
    with open(path) as fh:
        while True:
            line = fh.readline()
            if not line:
                return
            if line.strip() != "ITEM: TIMESTEP":
                continue
            step = int(fh.readline())
            fh.readline()
            n = int(fh.readline())
            fh.readline()
            bx = [float(v) for v in fh.readline().split()]
            by = [float(v) for v in fh.readline().split()]
            fh.readline()
            cols = fh.readline().split()[2:]
            ix, iy, ivx, ivy, iid = (cols.index(c) for c in ("x", "y", "vx", "vy", "id"))
            xy = bx[2]
            side = (bx[1] - max(0.0, xy)) - (bx[0] - min(0.0, xy))
            atoms = {}
            for _ in range(n):
                t = fh.readline().split()
                atoms[int(t[iid])] = (float(t[ix]), float(t[iy]), float(t[ivx]), float(t[ivy]))
            yield step, side, xy, atoms


def lammps_warnings(log_path):
    with open(log_path) as fh:
        return sorted({l.strip() for l in fh if "WARNING" in l})


class Block:
    """Streaming mean with Flyvbjerg–Petersen blocking (jamflow's BlockAverage rule:
    the largest standard error over levels with >= 16 blocks)."""

    def __init__(self):
        self.n, self.s, self.levels = 0, 0.0, []

    def push(self, x):
        self.n += 1
        self.s += x
        k = 0
        while True:
            if len(self.levels) == k:
                self.levels.append([None, 0, 0.0, 0.0])  # carry, count, mean, m2
            lev = self.levels[k]
            lev[1] += 1
            d = x - lev[2]
            lev[2] += d / lev[1]
            lev[3] += d * (x - lev[2])
            if lev[0] is None:
                lev[0] = x
                return
            x = 0.5 * (lev[0] + x)
            lev[0] = None
            k += 1

    def mean(self):
        return self.s / self.n if self.n else float("nan")

    def error(self):
        errs = [math.sqrt(l[3] / (l[1] - 1) / l[1]) for l in self.levels if l[1] >= 16]
        if errs:
            return max(errs)
        l = self.levels[0] if self.levels else None
        return math.sqrt(l[3] / (l[1] - 1) / l[1]) if l and l[1] >= 2 else float("nan")


# ------------------------------------------------------------------ the cases


def export_and_run(tools, data, model, rate, steps, dump_every, thermo_every, init_velocity, deckdir, log):
    full = os.path.join(REPO, deckdir)
    if os.path.isdir(full):
        shutil.rmtree(full)
    run([tools["jamflow"], "export-lammps", data, "md", f"--rate={rate!r}", *model_args(model),
         "--dt", repr(DT), "--steps", str(steps), "--dump-every", str(dump_every),
         "--thermo-every", str(thermo_every), "--init-velocity", init_velocity, "-o", deckdir], log)
    _, seconds = run([tools["lmp"], "-in", "in.jamflow", "-var", "out", "lammps", "-log", "log.lammps",
                      "-nocite", "-screen", "none"], log, cwd=full, shown_cwd=deckdir)
    return seconds


def provenance(tools, name, description, inputs, log, extra):
    for entry in log:
        if "argv" not in entry:
            continue
        if entry["argv"][0] == tools["lmp"]:
            entry["argv"][0] = "lmp"
        elif entry["argv"][0] == tools["jamflow"]:
            entry["argv"][0] = JAMFLOW
    return {
        "case": name,
        "description": description,
        "input": inputs,
        "created_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "tools": {"lammps": tools["lammps_version"], "lmp": "lmp = " + tools["lmp"],
                  "jamflow_git": tools["git"], "platform": platform.platform(),
                  "python": platform.python_version()},
        "commands": log,
        **extra,
    }


def write_json(path, obj):
    with open(os.path.join(REPO, path), "w") as fh:
        json.dump(obj, fh, indent=1, ensure_ascii=False)
        fh.write("\n")


def fresh_dir(path):
    full = os.path.join(REPO, path)
    if os.path.isdir(full):
        shutil.rmtree(full)
    os.makedirs(full)


def pre_sheared(tools, spec, model, tag, log):
    """jamflow init + jamflow md pre-shear; returns the final.data path."""
    work = os.path.join(WORK, f"pre_{tag}")
    os.makedirs(os.path.join(REPO, work), exist_ok=True)
    q = os.path.join(work, "quenched.data")
    run([tools["jamflow"], "init", "--n", str(spec["n"]), "--phi", repr(spec["phi"]), "--seed",
         str(spec["seed"]), "--minimizer", "fire", "-o", q], log)
    out = os.path.join(work, "md")
    if os.path.isdir(os.path.join(REPO, out)):
        shutil.rmtree(os.path.join(REPO, out))
    run([tools["jamflow"], "md", q, f"--rate={spec['rate']!r}", *model_args(model), "--dt", repr(DT),
         "--strain", repr(spec["pre_strain"]), "--sample-every", "100", "-o", out], log)
    return os.path.join(out, "final.data")


def copy_thermo(deckdir, dest):
    header, rows = read_thermo(os.path.join(REPO, deckdir, "log.lammps"))
    keep = ["Step", "Xy", "c_pv[1]", "c_pv[2]", "c_pv[4]", "c_pt[4]"]
    idx = [header.index(k) for k in keep]
    with open(os.path.join(REPO, dest), "w") as fh:
        fh.write("step,xy,pxx_virial,pyy_virial,pxy_virial,pxy_total\n")
        for r in rows:
            fh.write(",".join([str(int(r[idx[0]]))] + [repr(r[i]) for i in idx[1:]]) + "\n")


def regen_traj(tools, name, model, group="traj"):
    gdir = os.path.join(GOLDEN, name)
    fresh_dir(gdir)
    log = []
    final = pre_sheared(tools, TRAJ, model, name, log)
    data = os.path.join(gdir, "input.data")
    shutil.copyfile(os.path.join(REPO, final), os.path.join(REPO, data))
    deck = os.path.join(WORK, name)
    seconds = export_and_run(tools, data, model, TRAJ["rate"], TRAJ["steps"], TRAJ["dump_every"],
                             TRAJ["thermo_every"], "keep", deck, log)
    shutil.copyfile(os.path.join(REPO, deck, "lammps.dump"), os.path.join(REPO, gdir, "lammps.dump"))
    shutil.copyfile(os.path.join(REPO, deck, "in.jamflow"), os.path.join(REPO, gdir, "in.jamflow"))
    extra_files = {}
    py = os.path.join(REPO, deck, "jamflow_harmonic.py")
    if os.path.exists(py):  # the pair python module of an LF-gap deck
        shutil.copyfile(py, os.path.join(REPO, gdir, "jamflow_harmonic.py"))
        extra_files["jamflow_harmonic.py"] = sha256(os.path.join(gdir, "jamflow_harmonic.py"))
    copy_thermo(deck, os.path.join(gdir, "lammps_thermo.csv"))
    desc = (f"trajectory: N = {TRAJ['n']}, φ = {TRAJ['phi']}, {model}, ζ = {ZETA}, γ̇ = {TRAJ['rate']}, "
            f"dt = {DT}, {TRAJ['steps']} steps from a jamflow pre-shear to strain {TRAJ['pre_strain']}")
    prov = provenance(tools, name, desc, {**TRAJ, "model": model, "zeta": ZETA, "dt": DT}, log, {
        "lammps_seconds": round(seconds, 2),
        "lammps_warnings": lammps_warnings(os.path.join(REPO, deck, "log.lammps")),
        "sha256": {"input.data": sha256(data), "in.jamflow": sha256(os.path.join(gdir, "in.jamflow")),
                   "lammps.dump": sha256(os.path.join(gdir, "lammps.dump")), **extra_files,
                   "reference/md/regen_md.py": sha256(os.path.join("reference", "md", "regen_md.py"))},
        "outputs": {"lammps.dump": "LAMMPS dump every dump_every steps: id type x y vx vy (lab frame, %.17g)",
                    "lammps_thermo.csv": "LAMMPS thermo every thermo_every steps: tilt, virial pressure, total pxy",
                    "in.jamflow": "the exported deck LAMMPS ran"},
    })
    write_json(os.path.join(gdir, "provenance.json"), prov)
    return {"name": name, "group": group, "model": model, "lammps_seconds": round(seconds, 2)}


def flipbug_input(src, dst, rate, log):
    """Rigid y translation of a jamflow data file (documented in FLIPBUG): all atoms
    y += δ, wrapped with the remap-v rule (y −= L, x −= tilt, v_x −= γ̇L), lab
    velocities v_x += γ̇δ so that every peculiar velocity is unchanged. The chosen
    atom is the one with the largest c_y among those with y > L − 1.5 whose path
    to y = L is clear; δ puts it at L − c_y·dt/4 (it crosses y = L on step 1)."""
    lines = open(os.path.join(REPO, src)).read().splitlines()
    side = tilt = None
    for l in lines:
        t = l.split()
        if t[-2:] == ["xlo", "xhi"]:
            side = float(t[1]) - float(t[0])
        if t[-3:] == ["xy", "xz", "yz"]:
            tilt = float(t[0])
    a = lines.index("Atoms # sphere")
    v = lines.index("Velocities")
    atoms = {}
    for l in lines[a + 2:v - 1]:
        t = l.split()
        atoms[int(t[0])] = t
    vels = {}
    for l in lines[v + 2:]:
        t = l.split()
        if len(t) == 7:
            vels[int(t[0])] = t
    best = None
    for i, t in atoms.items():
        y = float(t[5])
        cy = float(vels[i][2])
        if y > side - 1.5 and cy > 0 and (best is None or cy > best[1]):
            best = (i, cy, y)
    i, cy, y = best
    delta = side - 0.25 * cy * DT - y
    out = []
    for l in lines[:a + 2]:
        out.append(l.replace("jamflow", "jamflow (rigidly moved in y by reference/md/regen_md.py)", 1)
                   if l is lines[0] else l)
    for k in sorted(atoms):
        t = list(atoms[k])
        x, yy = float(t[4]), float(t[5]) + delta
        vx = float(vels[k][1]) + rate * delta
        while yy >= side:
            yy -= side
            x -= tilt
            vx -= rate * side
        while yy < 0.0:
            yy += side
            x += tilt
            vx += rate * side
        t[4], t[5] = repr(x), repr(yy)
        vels[k][1] = repr(vx)
        out.append(" ".join(t))
    out += ["", "Velocities", ""]
    out += [" ".join(vels[k]) for k in sorted(vels)]
    with open(os.path.join(REPO, dst), "w") as fh:
        fh.write("\n".join(out) + "\n")
    return {"moved_atom_id": i, "c_y": cy, "delta_y": delta, "y_after": side - 0.25 * cy * DT}


def regen_flipbug(tools):
    name = "flip_remap_bug"
    gdir = os.path.join(GOLDEN, name)
    fresh_dir(gdir)
    log = []
    final = pre_sheared(tools, FLIPBUG, FLIPBUG["model"], name, log)
    data = os.path.join(gdir, "input.data")
    moved = flipbug_input(final, data, FLIPBUG["rate"], log)
    log.append({"python": "flipbug_input", "from": final, "to": data, **moved})
    deck = os.path.join(WORK, name)
    seconds = export_and_run(tools, data, FLIPBUG["model"], FLIPBUG["rate"], FLIPBUG["steps"],
                             FLIPBUG["dump_every"], FLIPBUG["thermo_every"], "keep", deck, log)
    for f in ("lammps.dump", "in.jamflow"):
        shutil.copyfile(os.path.join(REPO, deck, f), os.path.join(REPO, gdir, f))
    copy_thermo(deck, os.path.join(gdir, "lammps_thermo.csv"))
    desc = ("LAMMPS fix deform flip + remap v: on the step that applies a flip, FixDeform::pre_exchange "
            "remaps an atom that left the box across y = L since the last rebuild with Domain::remap, "
            "which does not shift v_x by -γ̇L (Domain::pbc would); the atom keeps a peculiar velocity "
            "+γ̇L. jamflow wraps with the shift.")
    prov = provenance(tools, name, desc, {**FLIPBUG, "zeta": ZETA, "dt": DT, **moved}, log, {
        "lammps_seconds": round(seconds, 2),
        "lammps_warnings": lammps_warnings(os.path.join(REPO, deck, "log.lammps")),
        "sha256": {"input.data": sha256(data), "in.jamflow": sha256(os.path.join(gdir, "in.jamflow")),
                   "lammps.dump": sha256(os.path.join(gdir, "lammps.dump"))},
    })
    write_json(os.path.join(gdir, "provenance.json"), prov)
    return {"name": name, "group": "flipbug", "moved_atom_id": moved["moved_atom_id"],
            "lammps_seconds": round(seconds, 2)}


def eta_input(tools, phi, spec, inputs_done):
    """The quenched packing of a long run (`jamflow init`), made once per φ; returns
    its path and the commands that made it."""
    inputs = os.path.join(GOLDEN, "eta", "inputs")
    os.makedirs(os.path.join(REPO, inputs), exist_ok=True)
    data = os.path.join(inputs, f"n{spec['n']}_phi{phi:.2f}.data")
    if data not in inputs_done:
        log = []
        run([tools["jamflow"], "init", "--n", str(spec["n"]), "--phi", repr(phi), "--seed", str(spec["seed"]),
             "--minimizer", "fire", "-o", data], log)
        inputs_done[data] = log
    return data, list(inputs_done[data])


def regen_eta(tools, phi, rate, tag, model, inputs_done, spec=ETA, group="eta"):
    name = eta_name(phi, rate, tag)
    gdir = os.path.join(GOLDEN, "eta", name)
    fresh_dir(gdir)
    data, log = eta_input(tools, phi, spec, inputs_done)
    steps = math.ceil(spec["strain"] / (rate * DT) - 1e-9)
    dump_every = max(1, steps // spec["frames"])
    thermo_every = max(1, steps // spec["windows"])
    deck = os.path.join(WORK, name)
    seconds = export_and_run(tools, data, model, rate, steps, dump_every, thermo_every, "streaming", deck, log)
    shutil.copyfile(os.path.join(REPO, deck, "in.jamflow"), os.path.join(REPO, gdir, "in.jamflow"))
    # Steady state: jamflow's Observer starts at the first step whose strain has grown
    # by `transient` (strain after step n = γ0 + γ̇ dt n).
    steady = math.ceil(spec["transient"] / (rate * DT) - 1e-9)
    header, rows = read_thermo(os.path.join(REPO, deck, "log.lammps"))
    ist, iv, it = header.index("Step"), header.index("f_avg[3]"), header.index("f_avg[4]")
    sig, sig_el = Block(), Block()
    with open(os.path.join(REPO, gdir, "sigma.csv"), "w") as fh:
        fh.write("step,pxy_virial_mean,pxy_total_mean\n")
        for r in rows:
            step = int(r[ist])
            if step == 0:
                continue  # no window ends at step 0
            fh.write(f"{step},{r[iv]!r},{r[it]!r}\n")
            if step - thermo_every + 1 >= steady:
                sig.push(-r[it])
                sig_el.push(-r[iv])
    # Δ_y = v_y/γ̇ over the dumped frames of the steady state.
    lo, hi, bins = HIST["lo"], HIST["hi"], HIST["bins"]
    counts = [0] * bins
    under = over = 0
    frames = []
    all_abs = []
    d2 = Block()
    for step, side, xy, atoms in dump_frames(os.path.join(REPO, deck, "lammps.dump")):
        if step < steady or step % dump_every:
            continue
        vals = [a[3] / rate for a in atoms.values()]
        frames.append((step, vals))
        for x in vals:
            if not x >= lo:
                under += 1
            elif x >= hi:
                over += 1
            else:
                counts[min(int(((x - lo) / (hi - lo)) * bins), bins - 1)] += 1
            all_abs.append(abs(x))
        d2.push(sum(x * x for x in vals) / len(vals))
    all_abs.sort()
    median_abs = all_abs[len(all_abs) // 2]
    with open(os.path.join(REPO, gdir, "frames.csv"), "w") as fh:
        fh.write("step,mean_delta_y2,fraction_abs_below_median\n")
        for step, vals in frames:
            frac = sum(1 for x in vals if abs(x) < median_abs) / len(vals)
            fh.write(f"{step},{sum(x * x for x in vals) / len(vals)!r},{frac!r}\n")
    with open(os.path.join(REPO, gdir, "hist.csv"), "w") as fh:
        fh.write(f"# lo={lo!r} hi={hi!r} bins={bins} under={under} over={over}\n")
        fh.write("bin,count\n")
        for k, c in enumerate(counts):
            if c:
                fh.write(f"{k},{c}\n")
    nu = 1.0
    summary = {
        "phi": phi, "rate": rate, "model": model, "zeta": ZETA, "dt": DT, "n": spec["n"], "steps": steps,
        "strain": spec["strain"], "transient": spec["transient"], "steady_from_step": steady,
        "dump_every": dump_every, "thermo_every": thermo_every, "windows": sig.n, "frames": len(frames),
        "shear_stress": sig.mean(), "shear_stress_err": sig.error(),
        "shear_stress_el": sig_el.mean(), "shear_stress_el_err": sig_el.error(),
        "eta": sig.mean() / rate ** nu, "eta_err": sig.error() / rate ** nu,
        "delta_y2": d2.mean(), "delta_y2_err": d2.error(), "median_abs_delta_y": median_abs,
        "histogram": {**HIST, "under": under, "over": over},
    }
    write_json(os.path.join(gdir, "summary.json"), summary)
    prov = provenance(tools, name, f"long run: N = {spec['n']}, φ = {phi}, {model}, ζ = {ZETA}, γ̇ = {rate}, "
                      f"strain {spec['strain']} (transient {spec['transient']}), from the streaming profile",
                      {"phi": phi, "rate": rate, "model": model, **spec}, log, {
                          "lammps_seconds": round(seconds, 2),
                          "lammps_warnings": lammps_warnings(os.path.join(REPO, deck, "log.lammps")),
                          "sha256": {os.path.basename(data): sha256(data),
                                     "in.jamflow": sha256(os.path.join(gdir, "in.jamflow")),
                                     "lammps.dump (not kept)": hashlib.sha256(
                                         open(os.path.join(REPO, deck, "lammps.dump"), "rb").read()).hexdigest()},
                          "outputs": {
                              "sigma.csv": "thermo f_avg[3], f_avg[4]: means of the virial and total P_xy over "
                                           "the thermo_every steps ending at `step` (σ = −P_xy)",
                              "hist.csv": "counts of Δ_y = v_y/γ̇ over the steady frames (nonzero bins; "
                                          "bin k = ⌊(x−lo)/(hi−lo)·bins⌋, jamflow's rule)",
                              "frames.csv": "per steady frame: mean Δ_y², fraction of |Δ_y| below the LAMMPS "
                                            "median of |Δ_y| (for the effective sample size)",
                              "summary.json": "LAMMPS means and blocking errors (jamflow's rule)"},
                      })
    write_json(os.path.join(gdir, "provenance.json"), prov)
    print(f"regen_md: {name}: η = {summary['eta']:.4g} ± {summary['eta_err']:.2g}, "
          f"{steps} steps, LAMMPS {seconds:.1f} s", file=sys.stderr)
    return {"name": name, "group": group, "phi": phi, "rate": rate, "model": model,
            "eta": summary["eta"], "eta_err": summary["eta_err"], "lammps_seconds": round(seconds, 2)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", choices=["traj", "traj-lfgap", "flipbug", "eta", "etalf",
                                                      "etalfgap"])
    ap.add_argument("--jobs", type=int, default=1, help="LAMMPS long runs at once")
    ap.add_argument("--keep-work", action="store_true", help="keep target/reference-md/")
    a = ap.parse_args(argv)
    groups = set(a.only) if a.only else {"traj", "traj-lfgap", "flipbug", "eta", "etalf", "etalfgap"}

    lmp = find_lmp()
    helptext = subprocess.run([lmp, "-h"], capture_output=True, text=True).stdout
    lammps_version = next((l.strip() for l in helptext.splitlines() if "Large-scale" in l), "unknown")
    print(f"regen_md: {lammps_version}", file=sys.stderr)
    subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=REPO, check=True)
    git = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=REPO, capture_output=True,
                         text=True).stdout.strip() or "unknown"
    tools = {"lmp": lmp, "jamflow": os.path.join(REPO, JAMFLOW), "lammps_version": lammps_version, "git": git}
    os.makedirs(os.path.join(REPO, WORK), exist_ok=True)
    os.makedirs(os.path.join(REPO, GOLDEN), exist_ok=True)

    index_path = os.path.join(REPO, GOLDEN, "index.json")
    old = []
    if a.only and os.path.exists(index_path):
        with open(index_path) as fh:
            old = [c for c in json.load(fh)["cases"] if c["group"] not in groups]
    done = []
    t0 = time.time()
    if "traj" in groups:
        for name, model in TRAJ_MODELS:
            done.append(regen_traj(tools, name, model))
            print(f"regen_md: {name} done", file=sys.stderr)
    if "traj-lfgap" in groups:
        for name, model in TRAJ_LFGAP_MODELS:
            done.append(regen_traj(tools, name, model, "traj-lfgap"))
            print(f"regen_md: {name} done", file=sys.stderr)
    if "flipbug" in groups:
        done.append(regen_flipbug(tools))
    long_runs = []
    if "eta" in groups:
        long_runs += [(c, ETA, "eta") for c in eta_cases()]
    if "etalf" in groups:
        long_runs += [(c, ETALF, "etalf") for c in etalf_cases()]
    if "etalfgap" in groups:
        long_runs += [(c, ETA, "etalfgap") for c in etalfgap_cases()]
    inputs_done = {}
    for (phi, _, _, _), spec, _ in long_runs:
        eta_input(tools, phi, spec, inputs_done)  # serially, before any parallel run

    def long_run(item):
        (phi, rate, tag, model), spec, group = item
        r = regen_eta(tools, phi, rate, tag, model, inputs_done, spec, group)
        if not a.keep_work:
            shutil.rmtree(os.path.join(REPO, WORK, eta_name(phi, rate, tag)), ignore_errors=True)
        return r

    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        done += list(pool.map(long_run, long_runs))
    cases = sorted(old + done, key=lambda c: (c["group"], c["name"]))
    total = sum(c["lammps_seconds"] for c in cases)
    write_json(os.path.join(GOLDEN, "index.json"), {
        "cases": cases, "lammps": lammps_version, "lammps_seconds_total": round(total, 1),
        "wall_seconds_this_run": round(time.time() - t0, 1), "jamflow_git": git,
        "histogram": HIST, "traj": TRAJ, "flipbug": FLIPBUG, "eta": {**ETA, "phis": ETA_PHIS, "rate": ETA_RATE,
                                                                     "plateau_rates": ETA_PLATEAU},
        "etalf": {**ETALF, "phis": ETA_PHIS, "rate": ETALF_RATE, "plateau_rates": ETALF_PLATEAU},
        "etalfgap": {**ETA, "phis": ETA_PHIS, "rate": ETA_RATE, "plateau_rates": ETA_PLATEAU,
                     "model": ETALFGAP_MODEL[1]}})
    if not a.keep_work:
        for name, _ in TRAJ_MODELS + TRAJ_LFGAP_MODELS:
            shutil.rmtree(os.path.join(REPO, WORK, name), ignore_errors=True)
    print(f"regen_md: {len(cases)} cases, LAMMPS time {total:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    sys.dont_write_bytecode = True
    main()
