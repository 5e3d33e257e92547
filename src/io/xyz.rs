//! Extended XYZ in ASE's dialect.
//!
//! Contract: line 1 is N; line 2 is
//! `Lattice="L 0 0 t L 0 0 0 1" Properties=species:S:1:pos:R:3:radius:R:1:id:I:1 pbc="T T F" strain=γ`
//! (nine lattice numbers, `L_z = 1`, folded tilt `t`); one row per particle ordered
//! by id with species `H` (type 1) or `He` (any other type), `z = 0`. ASE's
//! `ase.io.read(..., format="extxyz")` gives the same cell, positions and radii.

use crate::io::exact;
use crate::system::System;
use std::fmt::Write as _;

/// The extended-XYZ text of `sys`.
pub fn write_extxyz_string(sys: &System) -> String {
    let l = exact(sys.cell.side());
    let t = exact(sys.cell.tilt());
    let mut s = String::new();
    let _ = writeln!(s, "{}", sys.len());
    let _ = writeln!(
        s,
        "Lattice=\"{l} 0.0 0.0 {t} {l} 0.0 0.0 0.0 1.0\" Properties=species:S:1:pos:R:3:radius:R:1:id:I:1 pbc=\"T T F\" strain={}",
        exact(sys.cell.strain())
    );
    for i in 0..sys.len() {
        let species = if sys.kind[i] == 1 { "H" } else { "He" };
        let p = sys.pos[i];
        let _ = writeln!(
            s,
            "{species} {} {} 0.0 {} {}",
            exact(p.x),
            exact(p.y),
            exact(sys.radius[i]),
            i + 1
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_has_nine_lattice_numbers() {
        let s = System::bidisperse(4, 0.5, 2).unwrap();
        let text = write_extxyz_string(&s);
        let header = text.lines().nth(1).unwrap();
        let lat = header.split('"').nth(1).unwrap();
        assert_eq!(lat.split_whitespace().count(), 9);
        assert_eq!(text.lines().count(), 6);
    }
}
