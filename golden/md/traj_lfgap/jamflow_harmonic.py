"""Exact harmonic soft-disk pair for LAMMPS's `pair_style python` (jamflow export).

For r < sigma_IJ = (d_I + d_J)/2: E = (1 - r/sigma)^2 and the force on i is
(2/sigma)(1 - r/sigma) r_hat_ij (DESIGN.md section 1, epsilon = 1); zero beyond.
The per-type diameters d_I are the element names of the pair_coeff line:

    pair_coeff * * python jamflow_harmonic.Harmonic 1.0 1.4

(type 1: d = 1.0, type 2: d = 1.4). Written by `jamflow export-lammps` for
decks whose atom radii are enlarged for the LF damping gap (the granular
substyle then damps pairs across gaps), so the harmonic force cannot come
from the granular pair. Evaluated in double precision with the formula above:
it agrees with jamflow to a few ulps, not bit for bit.
"""

import math


class Harmonic(object):
    def __init__(self):
        self.units = "lj"
        self.diameter = {}

    def check_units(self, units):
        if units != self.units:
            raise Exception("jamflow_harmonic: units lj expected, got " + str(units))

    def map_coeff(self, name, ltype):
        self.diameter[ltype] = float(name)

    def sigma(self, itype, jtype):
        return 0.5 * (self.diameter[itype] + self.diameter[jtype])

    def compute_force(self, rsq, itype, jtype):
        """F/r (LAMMPS's fpair) at r^2 = rsq."""
        s = self.sigma(itype, jtype)
        if rsq >= s * s or rsq == 0.0:
            return 0.0
        r = math.sqrt(rsq)
        return (2.0 / s) * (1.0 - r / s) / r

    def compute_energy(self, rsq, itype, jtype):
        s = self.sigma(itype, jtype)
        if rsq >= s * s:
            return 0.0
        x = 1.0 - math.sqrt(rsq) / s
        return x * x
