#!/usr/bin/env python3
"""Timing-only LAMMPS `pair_style table` file for the harmonic disks, from the
exact formula: sections S11, S12, S22 (sigma = 1.0, 1.2, 1.4), `N n RSQ 0.05sigma
sigma`, rows `k r E F` with E = (1 - r/sigma)^2, F = (2/sigma)(1 - r/sigma).

Used by benches/md_side_by_side.sh and benches/lammps_side_by_side.sh (plain
python3, no numpy, so the bench scripts need only LAMMPS and python3). The
golden-data tables are reference/static/make_table.py and
reference/qs/make_tables.py (exact at LAMMPS's nodes, with their error bounds).

Usage: harmonic_table.py OUT.table N
"""
import sys

path, n = sys.argv[1], int(sys.argv[2])
if n < 2:
    sys.exit("harmonic_table.py: N must be >= 2")
with open(path, "w") as f:
    for name, s in (("S11", 1.0), ("S12", 1.2), ("S22", 1.4)):
        lo = 0.05 * s
        f.write(f"{name}\nN {n} RSQ {lo!r} {s!r}\n\n")
        for k in range(n):
            r = (lo * lo + (s * s - lo * lo) * k / (n - 1)) ** 0.5
            x = 1 - r / s
            f.write(f"{k+1} {r!r} {x*x!r} {2*x/s!r}\n")
