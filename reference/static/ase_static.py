#!/usr/bin/env python3
"""ASE as an independent oracle for jamflow's geometry and file formats (deck (c)).

    ase_static.py FILE --format extxyz|data|lammps-dump-text [--pairs] [-o OUT.json]

Reads one configuration and prints (or writes to OUT.json) a JSON object with
  ase_version, format, n, cell (3×3, rows = lattice vectors), positions (N×3),
  ids (1-based, file order), radii (when the format carries them), and with
  --pairs the overlapping pairs.
Readers:
  extxyz            ase.io.read(FILE, format='extxyz'): jamflow's extended XYZ
                    (Lattice, pbc, per-atom `radius` and `id` columns);
  lammps-dump-text  ase.io.read(FILE, format='lammps-dump-text'): jamflow's or
                    LAMMPS's text dump (ASE keeps id/type/positions, drops other
                    non-c_/f_/v_ columns, so radii come from --radii-from);
  data              a LAMMPS `atom_style sphere` data file (ASE has no reader for
                    that style): a plain parser of the header box lines
                    (xlo xhi, ylo yhi, xy xz yz) and the `Atoms # sphere` rows
                    `id type diameter density x y z`, positions taken as written.
Pairs (--pairs): ase.neighborlist.primitive_neighbor_list('ijdDS', pbc=[True,
True, False], cell, positions, cutoff=radii, self_interaction=False), i.e. every
(pair, periodic image) with distance d < r_i + r_j (strict), self-images
included. ASE returns each pair twice, (i, j, S) and (j, i, −S); the output keeps
one of each: i < j, or i = j with S lexicographically positive. Each row is
  [id_i, id_j, d, Dx, Dy, Sx, Sy]  with  D = x_j − x_i + S·cell  (so the jamflow
separation r_i − r_j through that image is −D).
Every float is written as a JSON *string* holding Python's repr() (shortest
round-trip form), so any reader that parses decimal strings correctly recovers
the exact double; JSON numbers would do in principle, but serde_json's default
float parser (no `float_roundtrip` feature) may be off by one ulp.
"""
import argparse
import json
import sys

import ase
import ase.io
import numpy as np
from ase.neighborlist import primitive_neighbor_list


def read_sphere_data(path):
    """Box and atoms of a LAMMPS atom_style sphere data file (2D, xz = yz = 0)."""
    with open(path) as fh:
        lines = fh.read().splitlines()
    box = {"xy": 0.0}
    k = 1
    while k < len(lines):
        c = lines[k].split("#")[0].strip()
        if c and c[0].isalpha():
            break
        t = c.split()
        if t[-2:] == ["xlo", "xhi"]:
            box["xlo"], box["xhi"] = float(t[0]), float(t[1])
        elif t[-2:] == ["ylo", "yhi"]:
            box["ylo"], box["yhi"] = float(t[0]), float(t[1])
        elif t[-3:] == ["xy", "xz", "yz"]:
            box["xy"] = float(t[0])
            if float(t[1]) != 0.0 or float(t[2]) != 0.0:
                raise SystemExit(f"{path}: xz, yz must be 0")
        elif t[-1:] == ["atoms"]:
            n = int(t[0])
        k += 1
    rows = []
    while k < len(lines):
        c = lines[k].split("#")[0].strip()
        k += 1
        if c != "Atoms":
            continue
        while len(rows) < n:
            c = lines[k].split("#")[0].strip()
            k += 1
            if c:
                rows.append(c.split())
        break
    rows.sort(key=lambda t: int(t[0]))
    ids = [int(t[0]) for t in rows]
    radii = np.array([0.5 * float(t[2]) for t in rows])
    pos = np.array([[float(t[4]), float(t[5]), 0.0] for t in rows])
    lx = box["xhi"] - box["xlo"]
    ly = box["yhi"] - box["ylo"]
    pos[:, 0] -= box["xlo"]
    pos[:, 1] -= box["ylo"]
    cell = np.array([[lx, 0.0, 0.0], [box["xy"], ly, 0.0], [0.0, 0.0, 1.0]])
    return cell, pos, ids, radii


def load(path, fmt, radii_from=None):
    if fmt == "data":
        return read_sphere_data(path)
    atoms = ase.io.read(path, format=fmt)
    cell = np.array(atoms.cell[:])
    pos = np.array(atoms.get_positions())
    if "id" in atoms.arrays:
        ids = [int(i) for i in atoms.arrays["id"]]
    else:
        ids = list(range(1, len(atoms) + 1))
    radii = None
    if "radius" in atoms.arrays:
        radii = np.array(atoms.arrays["radius"], dtype=float)
    elif radii_from is not None:
        _, _, rid, rr = read_sphere_data(radii_from)
        by_id = dict(zip(rid, rr))
        radii = np.array([by_id[i] for i in ids])
    return cell, pos, ids, radii


def pairs(cell, pos, ids, radii):
    i, j, d, D, S = primitive_neighbor_list(
        "ijdDS", [True, True, False], cell, pos, cutoff=radii, self_interaction=False
    )
    out = []
    for a, b, dist, vec, s in zip(i, j, d, D, S):
        s = [int(x) for x in s]
        if a > b or (a == b and tuple(s) <= (0, 0, 0)):
            continue
        if s[2] != 0:
            raise SystemExit("ASE returned a shift along the non-periodic z axis")
        out.append([ids[a], ids[b], float(dist), float(vec[0]), float(vec[1]), s[0], s[1]])
    out.sort(key=lambda r: (r[0], r[1], r[5], r[6]))
    return out


def exact_floats(x):
    """Replaces every float by its repr() string (exact for any JSON reader)."""
    if isinstance(x, float):
        return repr(x)
    if isinstance(x, dict):
        return {k: exact_floats(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [exact_floats(v) for v in x]
    return x


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--format", required=True, choices=["extxyz", "data", "lammps-dump-text"])
    ap.add_argument("--pairs", action="store_true")
    ap.add_argument("--radii-from", help="data file giving the radii (for dumps)")
    ap.add_argument("-o", "--output")
    a = ap.parse_args(argv)
    cell, pos, ids, radii = load(a.file, a.format, a.radii_from)
    rep = {
        "ase_version": ase.__version__,
        "format": a.format,
        "n": len(ids),
        "cell": cell.tolist(),
        "positions": pos.tolist(),
        "ids": ids,
        "radii": None if radii is None else radii.tolist(),
    }
    if a.pairs:
        if radii is None:
            raise SystemExit("--pairs needs radii (extxyz/data, or --radii-from)")
        rep["pairs"] = pairs(cell, pos, ids, radii)
        rep["pair_columns"] = ["id_i", "id_j", "d", "Dx", "Dy", "Sx", "Sy"]
    text = json.dumps(exact_floats(rep))
    if a.output:
        with open(a.output, "w") as fh:
            fh.write(text + "\n")
    else:
        print(text)


if __name__ == "__main__":
    sys.exit(main())
