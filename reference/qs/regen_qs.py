#!/usr/bin/env python3
"""Regenerate golden/qs/: LAMMPS quasistatic-shear references for jamflow.

For each case (configuration, line search, steps) this runs reference/qs/in.qs.lmp
(`change_box all xy delta gamma0*L remap units box` + `minimize` with min_style cg
and `min_modify line quadratic|forcezero`, pair_style table linear N with the table
of reference/qs/make_tables.py) and writes golden/qs/lammps_<case>.json with:

- provenance: LAMMPS version line, the exact command, sha256 of deck, table
  script, table file and configuration, table parameters, wall time;
- per step: LAMMPS's (table) energy after the affine move and after the
  minimisation, its fnorm, stopping criterion, iterations and force evaluations;
  and, recomputed here from the dumped positions with the exact pair formula, the
  exact energy and largest overlap of the minimised state, Z after the affine move
  and after the minimisation, <Delta_y^2>, <|Delta|^2>, <|Delta|^(1+nu)> and
  <|Delta_y|^(1+nu)> (nu = 2/3, 1, 4/3), and the LF sum over the pairs overlapping
  after the affine move, sum (rhat.(Delta_i - Delta_j + y_ij xhat))^2;
- P(Delta_y): histograms on jamflow's default grid ([-50, 50) in 1000 bins of 0.1,
  same arithmetic as jamflow::observe::Histogram::add) for 10 contiguous blocks of
  steps (sparse: {bin: count}), for the block-permutation KS test of tests/qs_lammps.rs.

Delta_i = (r_i,after - r_i,before)/gamma0 - y_i,before xhat is computed from LAMMPS's
unwrapped coordinates xu, yu dumped right after change_box (affine state) and after
minimize (same box): Delta_i = (r_after_min - r_affine)/gamma0.

Configurations are jamflow's own (`jamflow init --n N --phi PHI --seed S --minimizer fire`) and are
kept in golden/qs/ as inputs. Usage: python3 reference/qs/regen_qs.py [--only NAME]
"""
import argparse
import datetime
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
from ase.neighborlist import primitive_neighbor_list

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
GOLDEN = os.path.join(REPO, "golden", "qs")
DECK = os.path.join(HERE, "in.qs.lmp")
MAKE_TABLES = os.path.join(HERE, "make_tables.py")
NTAB = 131072
RLO_FRAC = 0.8
GAMMA0 = 5e-5
NUS = [2.0 / 3.0, 1.0, 4.0 / 3.0]
HIST = (-50.0, 50.0, 1000)
BLOCKS = 10
ETOL, FTOL, MAXITER, MAXEVAL = "0.0", "1.0e-12", "100000", "1000000"

# name, N, phi, seed, line style, steps
CASES = [
    ("n1024_phi0.80_forcezero", 1024, "0.80", 1, "forcezero", 300),
    ("n1024_phi0.836_forcezero", 1024, "0.836", 1, "forcezero", 300),
    ("n1024_phi0.80_quadratic", 1024, "0.80", 1, "quadratic", 200),
    ("n1024_phi0.836_quadratic", 1024, "0.836", 1, "quadratic", 200),
]


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def lmp_binary():
    return os.environ.get("JAMFLOW_LMP") or shutil.which("lmp") or sys.exit("regen_qs: lmp not found")


def jamflow_binary():
    b = os.environ.get("JAMFLOW_BIN") or os.path.join(REPO, "target", "release", "jamflow")
    if not os.path.exists(b):
        subprocess.run(["cargo", "build", "--release", "--bin", "jamflow"], cwd=REPO, check=True)
    return b


def read_data(path):
    """Radius (by id order), side L, tilt from a jamflow data file."""
    with open(path) as f:
        lines = f.read().splitlines()
    L = tilt = None
    atoms = []
    section = None
    for ln in lines[1:]:
        t = ln.split("#")[0].split()
        if not t:
            continue
        if t[-2:] == ["xlo", "xhi"]:
            L = float(t[1]) - float(t[0])
        elif t[-3:] == ["xy", "xz", "yz"]:
            tilt = float(t[0])
        elif t[0][0].isalpha():
            section = t[0]
        elif section == "Atoms":
            atoms.append((int(t[0]), 0.5 * float(t[2])))
    atoms.sort()
    return np.array([r for _, r in atoms]), L, tilt


def read_dump(path):
    with open(path) as f:
        lines = f.read().splitlines()
    k = lines.index("ITEM: ATOMS id xu yu")
    a = np.array([[float(v) for v in ln.split()] for ln in lines[k + 1:]])
    a = a[np.argsort(a[:, 0])]
    return a[:, 1:3]


def pairs(pos, radius, L, tilt):
    """Unique overlapping-candidate pairs i<j with separation d = r_i - r_j (min image)."""
    cell = np.array([[L, 0.0, 0.0], [tilt, L, 0.0], [0.0, 0.0, 1.0]])
    p3 = np.column_stack([pos, np.zeros(len(pos))])
    cut = 2.0 * radius.max()
    i, j, D = primitive_neighbor_list("ijD", [True, True, False], cell, p3, cut, self_interaction=False)
    keep = i < j
    i, j, D = i[keep], j[keep], D[keep]
    d = -D[:, :2]  # ASE: D = r_j - r_i + shift
    r = np.sqrt((d * d).sum(1))
    sigma = radius[i] + radius[j]
    m = r < sigma
    return i[m], j[m], d[m], r[m], sigma[m]


def hist_index(x):
    lo, hi, bins = HIST
    k = np.floor((x - lo) / (hi - lo) * bins)
    return k


def run_case(name, n, phi, seed, line, steps, lmp, jam, tabfile, tabsha, work):
    data = os.path.join(GOLDEN, f"n{n}_phi{phi}_seed{seed}.data")
    if not os.path.exists(data):
        subprocess.run([jam, "init", "--n", str(n), "--phi", phi, "--seed", str(seed), "--minimizer", "fire", "-o", data], check=True)
    radius, L, tilt0 = read_data(data)
    out = os.path.join(work, name)
    os.makedirs(out, exist_ok=True)
    log = os.path.join(out, "log.lammps")
    cmd = [lmp, "-in", DECK, "-var", "data", data, "-var", "table", tabfile, "-var", "ntab", str(NTAB),
           "-var", "gamma0", repr(GAMMA0), "-var", "nsteps", str(steps), "-var", "line", line,
           "-var", "etol", ETOL, "-var", "ftol", FTOL, "-var", "maxiter", MAXITER, "-var", "maxeval", MAXEVAL,
           "-var", "out", os.path.join(out, "d"), "-log", log, "-screen", "none"]
    t0 = time.time()
    subprocess.run(cmd, check=True)
    wall = time.time() - t0
    text = open(log).read()
    version = re.search(r"LAMMPS \((.*?)\)", text).group(1)
    pre = {int(a): float(b) for a, b in re.findall(r"^QSPRE (\d+) (\S+)", text, re.M)}
    post = {int(a): (float(b), float(c)) for a, b, c in re.findall(r"^QSPOST (\d+) (\S+) (\S+)", text, re.M)}
    stops = re.findall(r"Stopping criterion = (.*)", text)
    iters = [(int(a), int(b)) for a, b in re.findall(r"Iterations, force evaluations = (\d+) (\d+)", text)]
    loops = [float(x) for x in re.findall(r"Loop time of (\S+) on 1 procs for \d+ steps", text)]
    min_loops = [t for t, s in zip(loops, re.findall(r"Loop time of \S+ on 1 procs for (\d+) steps", text)) if int(s) > 0 or True]
    assert len(stops) == steps and len(iters) == steps, (len(stops), len(iters))
    rec = {k: [] for k in ["step", "strain", "energy_affine_table", "energy_table", "fnorm_table", "stop",
                           "iterations", "evaluations", "energy_exact", "max_overlap_exact", "z_affine", "z",
                           "delta_y2", "delta2", "lf_sum", "lf_pairs"]}
    pw = {f"{nu:.4f}": [] for nu in NUS}
    pwy = {f"{nu:.4f}": [] for nu in NUS}
    block_len = steps // BLOCKS
    hists = [dict() for _ in range(BLOCKS)]
    under = over = 0
    for s in range(1, steps + 1):
        strain = s * GAMMA0
        tilt = L * (strain - np.floor(strain + 0.5))
        a = read_dump(os.path.join(out, f"d.pre.{s}"))
        b = read_dump(os.path.join(out, f"d.post.{s}"))
        delta = (b - a) / GAMMA0
        i, j, d, r, sg = pairs(a, radius, L, tilt)
        rhat = d / r[:, None]
        w = delta[i] - delta[j]
        w[:, 0] += d[:, 1]
        lf = float((((rhat * w).sum(1)) ** 2).sum())
        ip, jp, dp, rp, sp = pairs(b, radius, L, tilt)
        e_exact = float(((1.0 - rp / sp) ** 2).sum())
        rec["step"].append(s)
        rec["strain"].append(strain)
        rec["energy_affine_table"].append(pre[s])
        rec["energy_table"].append(post[s][0])
        rec["fnorm_table"].append(post[s][1])
        rec["stop"].append(stops[s - 1].strip())
        rec["iterations"].append(iters[s - 1][0])
        rec["evaluations"].append(iters[s - 1][1])
        rec["energy_exact"].append(e_exact)
        rec["max_overlap_exact"].append(float((1.0 - rp / sp).max()) if len(rp) else 0.0)
        rec["z_affine"].append(2.0 * len(i) / n)
        rec["z"].append(2.0 * len(ip) / n)
        d2 = (delta ** 2).sum(1)
        rec["delta_y2"].append(float((delta[:, 1] ** 2).mean()))
        rec["delta2"].append(float(d2.mean()))
        rec["lf_sum"].append(lf)
        rec["lf_pairs"].append(int(len(i)))
        for nu in NUS:
            pw[f"{nu:.4f}"].append(float((d2 ** (0.5 * (1 + nu))).mean()))
            pwy[f"{nu:.4f}"].append(float((np.abs(delta[:, 1]) ** (1 + nu)).mean()))
        blk = min((s - 1) // block_len, BLOCKS - 1)
        k = hist_index(delta[:, 1])
        under += int((k < 0).sum())
        over += int((k >= HIST[2]).sum())
        for kk in k[(k >= 0) & (k < HIST[2])].astype(int):
            hists[blk][kk] = hists[blk].get(kk, 0) + 1
    doc = {
        "provenance": {
            "generator": "reference/qs/regen_qs.py",
            "lammps_version": version,
            "command": " ".join(os.path.relpath(c, REPO) if os.path.isabs(c) and c.startswith(REPO) else c for c in cmd),
            "deck_sha256": sha256(DECK),
            "make_tables_sha256": sha256(MAKE_TABLES),
            "table_sha256": tabsha,
            "table": {"n": NTAB, "rlo_frac": RLO_FRAC, "style": "linear, RSQ spacing, exact at nodes"},
            "config": os.path.relpath(data, REPO),
            "config_sha256": sha256(data),
            "jamflow_init": f"jamflow init --n {n} --phi {phi} --seed {seed} --minimizer fire",
            "minimize": {"etol": ETOL, "ftol": FTOL, "maxiter": MAXITER, "maxeval": MAXEVAL,
                         "min_style": "cg", "line": line, "dmax": 0.1},
            "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "wall_seconds": wall,
            "lammps_minimize_loop_seconds": sum(t for t in loops if t > 1e-3),
        },
        "n": n, "phi": float(phi), "side": L, "gamma0": GAMMA0, "steps": steps, "line": line,
        "nus": {f"{nu:.4f}": nu for nu in NUS},
        "per_step": rec,
        "pow": pw, "pow_y": pwy,
        "hist": {"lo": HIST[0], "hi": HIST[1], "bins": HIST[2], "blocks": BLOCKS, "block_steps": block_len,
                 "under": under, "over": over,
                 "counts": [{str(k): v for k, v in sorted(h.items())} for h in hists]},
    }
    dest = os.path.join(GOLDEN, f"lammps_{name}.json")
    with open(dest + ".tmp", "w") as f:
        json.dump(doc, f, separators=(",", ":"))
        f.write("\n")
    os.replace(dest + ".tmp", dest)
    st = {}
    for x in rec["stop"]:
        st[x] = st.get(x, 0) + 1
    print(f"{name}: {wall:.1f} s, stops {st}, mean evals {np.mean(rec['evaluations']):.0f}, "
          f"max exact E {max(rec['energy_exact']):.3e}, median table E {np.median(rec['energy_table']):.3e}, "
          f"<Dy2> {np.mean(rec['delta_y2']):.4f}", file=sys.stderr)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", help="run only the case with this name")
    a = ap.parse_args()
    os.makedirs(GOLDEN, exist_ok=True)
    lmp, jam = lmp_binary(), jamflow_binary()
    with tempfile.TemporaryDirectory(prefix="jamflow-qs-") as work:
        tab = os.path.join(work, "harm.table")
        subprocess.run([sys.executable, MAKE_TABLES, tab, "--n", str(NTAB), "--rlo-frac", repr(RLO_FRAC)], check=True)
        tabsha = sha256(tab)
        for c in CASES:
            if a.only and c[0] != a.only:
                continue
            run_case(*c, lmp, jam, tab, tabsha, work)


if __name__ == "__main__":
    main()
