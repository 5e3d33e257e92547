#!/usr/bin/env python3
"""Timing-only LAMMPS `pair_style table` file for the harmonic disks, from the
exact formula: sections S11, S12, S22 (sigma = 1.0, 1.2, 1.4), `N n RSQ 0.05sigma
rhi`, rows `k r E F` with E = (1 - r/sigma)^2, F = (2/sigma)(1 - r/sigma) for
r < sigma and 0 beyond.

The r^2 nodes are those of a table ending at sigma (n - 1 nodes from
(0.05 sigma)^2 to sigma^2) plus one more node, rhi^2 = sigma^2 + one spacing,
with E = F = 0: the decks give no cutoff, so LAMMPS cuts at rhi. Why: LAMMPS's
linear table computes the bin of r^2 < cut^2 in floating point and stops with
"Pair distance > table outer cutoff" when a pair within rounding of cut^2 lands
in the last bin. A table ending at sigma meets that for pairs at exact contact,
which quenched E = 0 packings are full of (it stopped the N = 1 048 576 run of
md_side_by_side.sh); nothing accumulates at rhi. Below sigma the nodes and
values are those of the table ending at sigma, so the interpolation is the same.

Used by benches/md_side_by_side.sh and benches/lammps_side_by_side.sh (plain
python3, no numpy, so the bench scripts need only LAMMPS and python3). The
golden-data tables are reference/static/make_table.py and
reference/qs/make_tables.py (exact at LAMMPS's nodes, with their error bounds).

Usage: harmonic_table.py OUT.table N
"""
import sys

path, n = sys.argv[1], int(sys.argv[2])
if n < 3:
    sys.exit("harmonic_table.py: N must be >= 3")
with open(path, "w") as f:
    for name, s in (("S11", 1.0), ("S12", 1.2), ("S22", 1.4)):
        lo = 0.05 * s
        step = (s * s - lo * lo) / (n - 2)
        rhi = (s * s + step) ** 0.5
        f.write(f"{name}\nN {n} RSQ {lo!r} {rhi!r}\n\n")
        for k in range(n):
            r = (lo * lo + step * k) ** 0.5 if k < n - 1 else rhi
            x = max(0.0, 1 - r / s)
            f.write(f"{k+1} {r!r} {x*x!r} {2*x/s!r}\n")
