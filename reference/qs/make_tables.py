#!/usr/bin/env python3
"""Write the LAMMPS `pair_style table linear N` file for jamflow's harmonic disks.

The pair energy is exact at every table node (DESIGN §1):
    E(r) = eps (1 - r/sigma)^2,   F(r) = -dE/dr = (2 eps/sigma)(1 - r/sigma),   r < sigma,
for the three type pairs sigma = 1.0 (1-1), 1.2 (1-2), 1.4 (2-2), keywords SIG11, SIG12, SIG22.

Nodes are spaced in r^2 (`N n RSQ rlo rhi` with rhi = sigma), exactly as LAMMPS recomputes
them, r_k = sqrt(rlo^2 + (rhi^2 - rlo^2) k/(n-1)), k = 0..n-1, so that with
`pair_style table linear n` and cutoff sigma LAMMPS uses the file values as they are
(no spline; `match = 1` in pair_table.cpp). Between nodes LAMMPS interpolates E and F/r
linearly in r^2: the table is *not* exact there. Its error, for a node spacing
h = (sigma^2 - rlo^2)/(n-1) in r^2, is at most h^2/(16 sigma^4) in E per pair away from
the cutoff, and in the last bin below sigma the tabulated energy is linear rather than
quadratic in (sigma^2 - r^2): a pair that overlaps by less than one bin has
E_table <= h^2/(4 sigma^4) instead of its exact (tiny) value. With the defaults
(n = 131072, rlo = 0.8 sigma) h = 2.75e-6 sigma^2 and the floor is 1.9e-12 per pair;
`--report` prints the measured errors on a fine grid.

Usage: make_tables.py OUT.table [--n 131072] [--rlo-frac 0.8] [--report]
Deterministic: the same arguments give a byte-identical file.
"""
import argparse
import sys

import numpy as np

PAIRS = [("SIG11", 1.0), ("SIG12", 1.2), ("SIG22", 1.4)]


def nodes(sigma, n, rlo_frac):
    rlo = rlo_frac * sigma
    k = np.arange(n, dtype=np.float64)
    rsq = rlo * rlo + (sigma * sigma - rlo * rlo) * k / (n - 1)
    r = np.sqrt(rsq)
    r[-1] = sigma  # exact: LAMMPS compares rhi == cutoff
    x = 1.0 - r / sigma
    return rlo, r, x * x, 2.0 / sigma * x


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--n", type=int, default=131072)
    ap.add_argument("--rlo-frac", type=float, default=0.8)
    ap.add_argument("--report", action="store_true")
    a = ap.parse_args()
    if a.n < 2 or not (0.0 < a.rlo_frac < 1.0):
        sys.exit("make_tables.py: need n >= 2 and 0 < rlo-frac < 1")
    with open(a.out, "w") as f:
        f.write("# jamflow harmonic disks: E = (1 - r/sigma)^2, F = (2/sigma)(1 - r/sigma); "
                f"reference/qs/make_tables.py --n {a.n} --rlo-frac {a.rlo_frac!r}\n")
        for key, sigma in PAIRS:
            rlo, r, e, fr = nodes(sigma, a.n, a.rlo_frac)
            f.write(f"\n{key}\nN {a.n} RSQ {rlo!r} {sigma!r}\n\n")
            rows = np.column_stack([np.arange(1, a.n + 1), r, e, fr])
            f.write("\n".join(f"{int(i)} {ri:.17g} {ei:.17g} {fi:.17g}" for i, ri, ei, fi in rows))
            f.write("\n")
            if a.report:
                rsq = r * r
                mid = 0.5 * (rsq[:-1] + rsq[1:])
                e_lin = 0.5 * (e[:-1] + e[1:])
                xm = 1.0 - np.sqrt(mid) / sigma
                err = np.abs(e_lin - xm * xm)
                print(f"{key}: h = {rsq[1]-rsq[0]:.3e}, max |dE| at bin midpoints = {err.max():.3e}, "
                      f"last-bin E_table = {e_lin[-1]:.3e} (exact {xm[-1]**2:.3e})", file=sys.stderr)


if __name__ == "__main__":
    main()
