//! LAMMPS text dumps (`dump custom`) with a triclinic box, written as LAMMPS does.
//!
//! Contract: `ITEM: BOX BOUNDS xy xz yz pp pp pp` with the *bounding-box* convention
//! `xlo_bound = xlo + min(0, xy)`, `xhi_bound = xhi + max(0, xy)` (xz = yz = 0 in
//! 2D), the folded tilt, columns `id type x y z vx vy vz radius`, rows ordered by
//! id. Positions are jamflow's (wrapped into `[0, L)²`, equivalent to LAMMPS's
//! parallelogram modulo the lattice). Floats in shortest round-trip form.

use crate::io::exact;
use crate::system::System;
use std::fmt::Write as _;

/// One dump frame of `sys` at `timestep`.
pub fn write_frame(out: &mut String, sys: &System, timestep: u64) {
    let l = sys.cell.side();
    let t = sys.cell.tilt();
    let _ = writeln!(
        out,
        "ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{}",
        sys.len()
    );
    let _ = writeln!(out, "ITEM: BOX BOUNDS xy xz yz pp pp pp");
    let _ = writeln!(
        out,
        "{} {} {}",
        exact(t.min(0.0)),
        exact(l + t.max(0.0)),
        exact(t)
    );
    let _ = writeln!(out, "0.0 {} 0.0\n-0.5 0.5 0.0", exact(l));
    let _ = writeln!(out, "ITEM: ATOMS id type x y z vx vy vz radius");
    for i in 0..sys.len() {
        let (p, v) = (sys.pos[i], sys.vel[i]);
        let _ = writeln!(
            out,
            "{} {} {} {} 0.0 {} {} 0.0 {}",
            i + 1,
            sys.kind[i],
            exact(p.x),
            exact(p.y),
            exact(v.x),
            exact(v.y),
            exact(sys.radius[i])
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_follow_lammps_convention() {
        let mut s = System::bidisperse(4, 0.5, 1).unwrap();
        s.shear_affinely(0.3);
        let mut out = String::new();
        write_frame(&mut out, &s, 7);
        let l = s.cell.side();
        let line = out.lines().nth(5).unwrap();
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(v, vec![0.0, l + s.cell.tilt(), s.cell.tilt()]);
        s.shear_affinely(-0.6);
        let mut out = String::new();
        write_frame(&mut out, &s, 7);
        let v: Vec<f64> = out
            .lines()
            .nth(5)
            .unwrap()
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        assert!(s.cell.tilt() < 0.0);
        assert_eq!(v, vec![s.cell.tilt(), l, s.cell.tilt()]);
    }
}
