#!/usr/bin/env python3
"""ASE cross-check of jamflow's minimisation end points: harmonic disks in a periodic,
tilted 2D cell, minimised with ase.optimize.FIRE.

The calculator (HarmonicDisks) is independent of jamflow: pairs from
ase.neighborlist.primitive_neighbor_list('ijD', pbc=[T, T, F], ...) over the cell
a = (L, 0, 0), b = (t, L, 0), c = (0, 0, 1); E = sum_pairs (1 - r/sigma)^2 (no 1/2),
F_i = sum_j (2/sigma)(1 - r/sigma) rhat_ij (DESIGN section 1). Radii come from the
ASE `radius` array.

Cases (N = 16-64, below and above jamming, tilted boxes): a start configuration is
drawn with numpy (seeded; uniform positions, N/2 disks of diameter 1 and 1.4) and
written as a jamflow/LAMMPS data file; ASE FIRE runs to max_i |F_i| < fmax (1e-14
below jamming, 1e-11 above); the end
point is written as a data file too. golden/qs/ase_fire.json records, per case, the
calculator's energy and forces at the start (jamflow must agree), the end state's
exact energy (0.0 exactly below jamming, when FIRE overshoots into the overlap-free
region), max |F_i|, the number of FIRE steps, and sha256 of the files.

Usage: ase_fire.py OUTDIR [--case NAME] [--json PATH]
(regenerate the golden with OUTDIR = golden/qs, ~30 s; the live test runs it with a
temporary directory and one case.)
"""
import argparse
import hashlib
import json
import math
import os
import sys

import ase
import numpy as np
from ase import Atoms
from ase.calculators.calculator import Calculator, all_changes
from ase.neighborlist import primitive_neighbor_list
from ase.optimize import FIRE

MAX_STEPS = 50000
# name, N, phi, seed, strain (tilt = L * strain), fmax. Below jamming fmax = 1e-14
# (ASE's test is max|F| < fmax, strict, so 0 would never stop; ASE's FIRE stalls
# near E ~ 1e-28 rather than reaching E = 0 exactly in some cases).
CASES = [
    ("n16_phi0.70", 16, 0.70, 1, 0.10, 1e-14),
    ("n32_phi0.80", 32, 0.80, 2, -0.20, 1e-14),
    ("n64_phi0.80", 64, 0.80, 3, 0.35, 1e-14),
    ("n32_phi0.90", 32, 0.90, 4, 0.25, 1e-11),
    ("n64_phi0.86", 64, 0.86, 5, -0.40, 1e-11),
]


class HarmonicDisks(Calculator):
    implemented_properties = ["energy", "forces"]

    def calculate(self, atoms=None, properties=("energy",), system_changes=all_changes):
        super().calculate(atoms, properties, system_changes)
        pos = self.atoms.get_positions()
        rad = self.atoms.arrays["radius"]
        cut = 2.0 * rad.max()
        i, j, D = primitive_neighbor_list("ijD", [True, True, False], self.atoms.get_cell()[:],
                                          pos, cut, self_interaction=False)
        r = np.sqrt((D * D).sum(1))
        sigma = rad[i] + rad[j]
        m = r < sigma
        i, j, D, r, sigma = i[m], j[m], D[m], r[m], sigma[m]
        x = 1.0 - r / sigma
        energy = 0.5 * float((x * x).sum())  # every pair appears as (i, j) and (j, i)
        # force on i from j: (2/sigma) x rhat_ij, rhat_ij = (r_i - r_j)/r = -D/r
        fij = -(2.0 / sigma * x / r)[:, None] * D
        forces = np.zeros_like(pos)
        np.add.at(forces, i, fij)
        forces[:, 2] = 0.0
        self.results = {"energy": energy, "forces": forces}


def start(n, phi, seed, strain):
    rng = np.random.default_rng(seed)
    rad = np.array([0.5] * (n // 2) + [0.7] * (n // 2))
    L = math.sqrt(float((math.pi * rad * rad).sum()) / phi)
    pos = rng.random((n, 2)) * L
    gamma = strain - math.floor(strain + 0.5)
    return rad, L, L * gamma, strain, pos


def atoms_of(rad, L, tilt, pos):
    a = Atoms(["H" if r < 0.6 else "He" for r in rad], positions=np.column_stack([pos, np.zeros(len(rad))]),
              cell=[[L, 0, 0], [tilt, L, 0], [0, 0, 1]], pbc=[True, True, False])
    a.new_array("radius", rad.copy())
    a.calc = HarmonicDisks()
    return a


def wrap2d(pos, L, tilt):
    """Wrap into [0, L)^2 as jamflow does: y first (x -= n_y t), then x."""
    p = pos.copy()
    ny = np.floor(p[:, 1] / L)
    p[:, 1] -= ny * L
    p[:, 0] -= ny * tilt
    p[:, 0] -= np.floor(p[:, 0] / L) * L
    return p


def write_data(path, rad, L, tilt, strain, pos, title):
    n = len(rad)
    L, tilt, strain = float(L), float(tilt), float(strain)
    with open(path, "w") as f:
        f.write(f"LAMMPS data file ({title}) strain = {strain!r}\n\n{n} atoms\n2 atom types\n\n")
        f.write(f"0.0 {L!r} xlo xhi\n0.0 {L!r} ylo yhi\n-0.5 0.5 zlo zhi\n{tilt!r} 0.0 0.0 xy xz yz\n\n")
        f.write("Atoms # sphere\n\n")
        for k in range(n):
            r = float(rad[k])
            rho = 1.0 / (4.0 / 3.0 * math.pi * r ** 3)
            f.write(f"{k + 1} {1 if r < 0.6 else 2} {2 * r!r} {rho!r} {float(pos[k, 0])!r} {float(pos[k, 1])!r} 0.0\n")


def sha256(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def run(name, n, phi, seed, strain, fmax_tol, outdir):
    rad, L, tilt, strain, pos = start(n, phi, seed, strain)
    pos = wrap2d(pos, L, tilt)
    s_path = os.path.join(outdir, f"ase_start_{name}.data")
    write_data(s_path, rad, L, tilt, strain, pos, f"ase_fire.py start {name} seed {seed}")
    a = atoms_of(rad, L, tilt, pos)
    e0 = a.get_potential_energy()
    f0 = a.get_forces()[:, :2].copy()
    opt = FIRE(a, logfile=None)
    converged = bool(opt.run(fmax=fmax_tol, steps=MAX_STEPS))
    end = wrap2d(a.get_positions()[:, :2], L, tilt)
    e_path = os.path.join(outdir, f"ase_final_{name}.data")
    write_data(e_path, rad, L, tilt, strain, end, f"ase_fire.py FIRE end point {name}")
    b = atoms_of(rad, L, tilt, end)
    e1 = b.get_potential_energy()
    f1 = b.get_forces()
    fmax = float(np.sqrt((f1 * f1).sum(1)).max())
    res = {
        "n": n, "phi": phi, "seed": seed, "strain": strain, "side": L, "tilt": tilt,
        "start": os.path.basename(s_path), "start_sha256": sha256(s_path),
        "final": os.path.basename(e_path), "final_sha256": sha256(e_path),
        "start_energy": e0, "start_forces": f0.tolist(),
        "final_energy": e1, "final_fmax": fmax, "fire_steps": int(opt.nsteps), "converged": converged,
        "fmax_tolerance": fmax_tol,
    }
    print(f"{name}: E0 {e0:.6e} -> E {e1:.3e}, fmax {fmax:.2e}, {opt.nsteps} FIRE steps, converged {converged}",
          file=sys.stderr)
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("outdir")
    ap.add_argument("--case")
    ap.add_argument("--json", help="output JSON (default OUTDIR/ase_fire.json)")
    a = ap.parse_args()
    os.makedirs(a.outdir, exist_ok=True)
    cases = {}
    for c in CASES:
        if a.case and c[0] != a.case:
            continue
        cases[c[0]] = run(*c, a.outdir)
    doc = {
        "provenance": {
            "generator": "reference/qs/ase_fire.py",
            "ase_version": ase.__version__, "numpy_version": np.__version__,
            "script_sha256": sha256(os.path.abspath(__file__)),
            "optimizer": "ase.optimize.FIRE (defaults: dt 0.1, maxstep 0.2), converged when max_i |F_i| < fmax",
        },
        "cases": cases,
    }
    dest = a.json or os.path.join(a.outdir, "ase_fire.json")
    with open(dest + ".tmp", "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    os.replace(dest + ".tmp", dest)


if __name__ == "__main__":
    main()
