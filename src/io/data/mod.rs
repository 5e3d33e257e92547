//! LAMMPS data files, `atom_style sphere`, 2D.
//!
//! Written layout (read back exactly, floats in shortest round-trip form):
//! ```text
//! LAMMPS data file (jamflow 0.1.0) strain = 0.25
//!
//! 4 atoms
//! 2 atom types
//!
//! 0.0 3.2 xlo xhi
//! 0.0 3.2 ylo yhi
//! -0.5 0.5 zlo zhi
//! 0.8 0.0 0.0 xy xz yz
//!
//! Atoms # sphere
//!
//! id type diameter density x y z
//!
//! Velocities
//!
//! id vx vy vz wx wy wz
//! ```
//! Contract:
//! - Mass 1: the density column is `ρ = 1/(4/3 π r³)`, because LAMMPS's
//!   `read_data` turns density into mass as for a 3D sphere even in 2D. The reader
//!   computes `m = 4/3 π r³ ρ` and rejects masses that are not 1 (relative 1e−9).
//! - Header: a line is a header line when its tokens end with a header keyword
//!   of LAMMPS's `read_data` (`atoms`, `atom types`, `xlo xhi`, `ylo yhi`,
//!   `zlo zhi`, `xy xz yz`, and the topology, bonus-data and general-triclinic
//!   keywords, which are refused), whatever its values: `nan 0.0 0.0 xy xz yz`
//!   is a bad `xy` at its line, not the end of the header. The header ends at the
//!   first other line starting with a letter. Each keyword may appear once, with
//!   exactly its number of values; `N atoms` (N ≥ 1), `T atom types` (T ≥ 1) and
//!   the `x`/`y` box lines are required; `zlo < zhi` when given.
//! - The written tilt is the folded tilt; the accumulated strain, which a data file
//!   cannot hold, is kept in the title (`strain = γ`, the last occurrence). A title
//!   that contains `strain = ` must follow it with a finite number (else an error
//!   at line 1); a title without it is free text. The reader takes `γ` when it
//!   agrees with the tilt (`L·fold(γ) = xy` within 1e−9 L), otherwise `γ = xy/L`.
//! - Strain resolution: the tilt read as a strain `xy/L` obeys
//!   [`System::check_affine_strain`], the rule of `forces --strain` and
//!   `init --strain` (`|xy|` within ≈ 4.5·10⁶ smallest diameters); beyond it f64
//!   cannot resolve the tilt (`1e300 0.0 0.0 xy xz yz` would give a strain no
//!   shear can advance). The error names the tilt line and `xy`. The title's
//!   accumulated strain, which must reproduce the tilt, is not held to that
//!   bound: it is bookkeeping (its fold is exact and moves no particle), and a
//!   long run writes titles far beyond it.
//! - The box must be square with `xz = yz = 0`; positions are shifted so that
//!   `xlo = ylo = 0`, then wrapped; a coordinate so far outside the box that f64
//!   cannot wrap it to `RESOLUTION` (1e−9) of the smallest diameter is an error
//!   at its row ([`crate::system`]'s resolution rule). The `z` coordinate and image
//!   flags are ignored.
//! - The box obeys [`crate::system::check_box`], the rule of every system (an
//!   error at the `xlo xhi` line naming the side): the packing fraction
//!   `Σπr²/L²` is at most [`crate::system::MAX_PACKING_FRACTION`], the side is
//!   one f64 resolves to `RESOLUTION` of the smallest diameter (`L ≲ 4.5·10⁶`
//!   diameters: `0.0 1e160 xlo xhi` would give a box of area ∞, φ = 0 and zero
//!   or NaN stresses), and `Σπr²`, `L²`, `φ` do not underflow.
//! - Ids must be exactly `1..=N` (any order); particle `i` gets id `i + 1`. Atom
//!   types must lie in `1..=T`; they are kept as labels (each row's own diameter
//!   sets its size).
//! - Sections: `Atoms` (required) and `Velocities`, each at most once; the other
//!   sections LAMMPS's `read_data` knows (`Masses`, the `… Coeffs` sections,
//!   `Bonds`/`Angles`/`Dihedrals`/`Impropers`, `Ellipsoids`/`Lines`/`Triangles`/
//!   `Bodies`, the `… Type Labels` sections) are skipped; any other section name
//!   is an error, as in LAMMPS. Unknown header lines, missing or malformed fields,
//!   non-finite numbers, non-positive diameters and truncated sections are errors
//!   naming file, line and field.

mod parse;
pub use parse::parse_data;

use crate::error::{Error, Result};
use crate::io::{atomic::write_atomic, exact};
use crate::system::System;
use std::fmt::Write as _;
use std::path::Path;

/// What a data file holds besides the [`System`].
#[derive(Clone, Debug, PartialEq)]
pub struct DataExtras {
    /// First line of the file.
    pub title: String,
    /// Whether the accumulated strain came from a jamflow title (else `xy/L`).
    pub strain_from_title: bool,
    /// Whether the file had a `Velocities` section (else velocities are zero).
    pub had_velocities: bool,
}

/// Density that gives mass 1 for radius `r` under LAMMPS's 3D-sphere rule.
pub fn unit_mass_density(r: f64) -> f64 {
    1.0 / (4.0 / 3.0 * std::f64::consts::PI * r * r * r)
}

/// The data file for `sys` as a string.
pub fn write_data_string(sys: &System, title: &str) -> String {
    let l = sys.cell.side();
    let mut s = String::new();
    let title = title.replace(['\n', '\r'], " ");
    let _ = writeln!(s, "{title} strain = {}\n", exact(sys.cell.strain()));
    let ntypes = sys.kind.iter().copied().max().unwrap_or(1);
    let _ = writeln!(s, "{} atoms\n{} atom types\n", sys.len(), ntypes);
    let _ = writeln!(
        s,
        "0.0 {} xlo xhi\n0.0 {} ylo yhi\n-0.5 0.5 zlo zhi",
        exact(l),
        exact(l)
    );
    let _ = writeln!(
        s,
        "{} 0.0 0.0 xy xz yz\n\nAtoms # sphere\n",
        exact(sys.cell.tilt())
    );
    for i in 0..sys.len() {
        let r = sys.radius[i];
        let p = sys.pos[i];
        let _ = writeln!(
            s,
            "{} {} {} {} {} {} 0.0",
            i + 1,
            sys.kind[i],
            exact(2.0 * r),
            exact(unit_mass_density(r)),
            exact(p.x),
            exact(p.y)
        );
    }
    let _ = writeln!(s, "\nVelocities\n");
    for (i, v) in sys.vel.iter().enumerate() {
        let _ = writeln!(s, "{} {} {} 0.0 0.0 0.0 0.0", i + 1, exact(v.x), exact(v.y));
    }
    s
}

/// Writes `sys` to `path` atomically.
pub fn write_data(path: &Path, sys: &System, title: &str) -> Result<()> {
    write_atomic(path, write_data_string(sys, title).as_bytes())
}

/// Reads a data file from disk.
pub fn read_data(path: &Path) -> Result<(System, DataExtras)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let text = String::from_utf8(bytes).map_err(|e| Error::Parse {
        file: path.to_path_buf(),
        line: 0,
        field: "file".into(),
        reason: format!("not UTF-8 text ({e})"),
    })?;
    parse_data(&text, path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec2;

    fn sample() -> System {
        let mut s = System::bidisperse(8, 0.8, 5).unwrap();
        s.shear_affinely(1.7);
        for (i, v) in s.vel.iter_mut().enumerate() {
            *v = Vec2::new(0.1 * i as f64, -1e-20);
        }
        s
    }

    #[test]
    fn round_trip_is_exact() {
        let s = sample();
        let text = write_data_string(&s, "test");
        let (back, extras) = parse_data(&text, Path::new("mem")).unwrap();
        assert_eq!(back, s);
        assert!(extras.strain_from_title && extras.had_velocities);
    }

    #[test]
    fn errors_name_line_and_field() {
        let s = sample();
        let text = write_data_string(&s, "t");
        let lines: Vec<&str> = text.lines().collect();
        let atoms_line = lines.iter().position(|l| l.starts_with("Atoms")).unwrap() + 3;
        let mut broken: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        broken[atoms_line - 1] = "1 1 -1.0 0.5 1.0 1.0 0.0".into();
        let e = parse_data(&broken.join("\n"), Path::new("f.data"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("f.data:{atoms_line}")) && e.contains("diameter"),
            "{e}"
        );
        broken[atoms_line - 1] = "1 1 1.0 NaN 1.0 1.0 0.0".into();
        let e = parse_data(&broken.join("\n"), Path::new("f.data"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("density") && e.contains("not finite"), "{e}");
        let truncated: String = text
            .lines()
            .take(atoms_line + 2)
            .collect::<Vec<_>>()
            .join("\n");
        let e = parse_data(&truncated, Path::new("f.data"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("rows"), "{e}");
    }

    /// The sample written, with `edit` applied to its lines, parsed as `f.data`.
    fn parse_edited(edit: impl FnOnce(&mut Vec<String>)) -> Result<(System, DataExtras)> {
        let text = write_data_string(&sample(), "t");
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        edit(&mut lines);
        parse_data(&lines.join("\n"), Path::new("f.data"))
    }

    /// 1-based number of the first line of the sample containing `needle`.
    fn line_of(needle: &str) -> usize {
        let text = write_data_string(&sample(), "t");
        text.lines().position(|l| l.contains(needle)).unwrap() + 1
    }

    /// Asserts an error at `f.data:line` naming `field` and containing `needles`.
    fn fails_at(r: Result<(System, DataExtras)>, line: usize, field: &str, needles: &[&str]) {
        let e = r.expect_err("must be refused").to_string();
        assert!(
            e.starts_with(&format!("f.data:{line}: field `{field}`")),
            "{e}"
        );
        for n in needles {
            assert!(e.contains(n), "{n:?} not in {e}");
        }
    }

    fn set(lines: &mut [String], needle: &str, text: &str) {
        let i = lines.iter().position(|l| l.contains(needle)).unwrap();
        lines[i] = text.to_string();
    }

    #[test]
    fn header_lines_are_known_by_their_keywords_whatever_their_values() {
        let tl = line_of("xy xz yz");
        for bad in ["nan", "NaN", "-nan", "inf", "-inf", "abc", "1e400"] {
            let r = parse_edited(|l| set(l, "xy xz yz", &format!("{bad} 0.0 0.0 xy xz yz")));
            fails_at(r, tl, "xy", &[bad]);
        }
        let r = parse_edited(|l| set(l, "xy xz yz", "0.1 abc 0.0 xy xz yz"));
        fails_at(r, tl, "xz", &["abc", "not a valid number"]);
        let r = parse_edited(|l| set(l, "xy xz yz", "0.0 0.0 xy xz yz"));
        fails_at(r, tl, "yz", &["missing"]);
        let r = parse_edited(|l| set(l, "xy xz yz", "0.0 0.0 0.0 0.0 xy xz yz"));
        fails_at(r, tl, "xy xz yz", &["expected 3 value(s)", "got 4"]);
        let xl = line_of("xlo xhi");
        let r = parse_edited(|l| set(l, "xlo xhi", "NaN 3.0 xlo xhi"));
        fails_at(r, xl, "xlo", &["NaN", "not finite"]);
        // A box so small that the disks cover it thousands of times: refused at
        // the box line by the packing-fraction rule (not hours of image sums).
        let r = parse_edited(|l| {
            set(l, "xlo xhi", "0.0 0.001 xlo xhi");
            set(l, "ylo yhi", "0.0 0.001 ylo yhi");
        });
        fails_at(r, xl, "xlo xhi", &["packing fraction", "exceeds 4"]);
        // A box f64 cannot resolve (its area overflowed to ∞, so φ = 0 and every
        // stress 0 or NaN): refused at the box line, naming the side.
        for side in ["1e160", "4.6e6"] {
            let r = parse_edited(|l| {
                set(l, "xlo xhi", &format!("0.0 {side} xlo xhi"));
                set(l, "ylo yhi", &format!("0.0 {side} ylo yhi"));
            });
            fails_at(
                r,
                xl,
                "xlo xhi",
                &["box of side", "exceeds 4.504e6", "smallest diameter 1.0"],
            );
        }
        // A rectangle is reported at its `ylo yhi` line, a 3D tilt at its tilt line.
        let yl = line_of("ylo yhi");
        let r = parse_edited(|l| set(l, "ylo yhi", "0.0 7.0 ylo yhi"));
        fails_at(r, yl, "xlo xhi / ylo yhi", &["square"]);
        let r = parse_edited(|l| set(l, "xy xz yz", "0.0 0.1 0.0 xy xz yz"));
        fails_at(r, tl, "xz yz", &["xz = yz = 0"]);
        let al = line_of(" atoms");
        let r = parse_edited(|l| set(l, " atoms", "nan atoms"));
        fails_at(r, al, "atoms", &["`nan` is not a valid number"]);
        let r = parse_edited(|l| set(l, " atoms", "eight atoms"));
        fails_at(r, al, "atoms", &["eight"]);
        let tyl = line_of("atom types");
        let r = parse_edited(|l| set(l, "atom types", "abc atom types"));
        fails_at(r, tyl, "atom types", &["abc"]);
        // Recognised LAMMPS header keywords jamflow does not read are refused by name.
        let r = parse_edited(|l| set(l, "xy xz yz", "abc bonds"));
        fails_at(r, tl, "bonds", &["not supported"]);
        // Digits with no keyword, as before.
        let r = parse_edited(|l| set(l, "xy xz yz", "16 atomz"));
        fails_at(r, tl, "header", &["unsupported header line `16 atomz`"]);
    }

    #[test]
    fn repeated_header_lines_and_bad_z_bounds_are_refused() {
        let al = line_of(" atoms");
        let r = parse_edited(|l| l.insert(al, "16 atoms".into()));
        fails_at(
            r,
            al + 1,
            "atoms",
            &[&format!("repeats the `atoms` header line of line {al}")],
        );
        let tl = line_of("xy xz yz");
        let r = parse_edited(|l| l.insert(tl, "0.0 0.0 0.0 xy xz yz".into()));
        fails_at(r, tl + 1, "xy xz yz", &["repeats"]);
        let zl = line_of("zlo zhi");
        for (z, shown) in [
            ("0.5 -0.5", "0.5 must be below zhi = -0.5"),
            ("0.5 0.5", "0.5 must be below zhi = 0.5"),
        ] {
            let r = parse_edited(|l| set(l, "zlo zhi", &format!("{z} zlo zhi")));
            fails_at(r, zl, "zlo zhi", &[shown]);
        }
        // Any other z extent is fine, and so is none.
        assert!(parse_edited(|l| set(l, "zlo zhi", "-3 7 zlo zhi")).is_ok());
        assert!(parse_edited(|l| set(l, "zlo zhi", "")).is_ok());
    }

    #[test]
    fn atom_types_must_lie_in_the_declared_range() {
        let s = sample();
        let first_large = s.kind.iter().position(|&k| k == 2).unwrap();
        let row = line_of("Atoms") + 2 + first_large;
        let row_text = |ty: &str| {
            let text = write_data_string(&s, "t");
            let mut t: Vec<String> = text
                .lines()
                .nth(row - 1)
                .unwrap()
                .split(' ')
                .map(str::to_string)
                .collect();
            t[1] = ty.into();
            t.join(" ")
        };
        for ty in ["3", "0"] {
            let r = parse_edited(|l| l[row - 1] = row_text(ty));
            fails_at(
                r,
                row,
                "type",
                &[&format!("{ty} is outside 1..=2"), "`2 atom types`"],
            );
        }
        let r = parse_edited(|l| set(l, "atom types", "1 atom types"));
        fails_at(r, row, "type", &["2 is outside 1..=1"]);
        let tyl = line_of("atom types");
        let r = parse_edited(|l| set(l, "atom types", "0 atom types"));
        fails_at(r, tyl, "atom types", &["at least 1"]);
        let r = parse_edited(|l| set(l, "atom types", ""));
        let e = r.unwrap_err().to_string();
        assert!(
            e.contains("field `atom types`") && e.contains("no `T atom types` line"),
            "{e}"
        );
        // More declared types than used is valid LAMMPS, and the system is unchanged.
        let (back, _) = parse_edited(|l| set(l, "atom types", "5 atom types")).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn unknown_sections_are_refused_and_known_ones_skipped() {
        let vl = line_of("Velocities");
        let r = parse_edited(|l| set(l, "Velocities", "Foo"));
        fails_at(r, vl, "section", &["unknown section `Foo`", "Masses"]);
        let r = parse_edited(|l| set(l, "Velocities", "velocities"));
        fails_at(r, vl, "section", &["unknown section `velocities`"]);
        // A row that starts with a letter inside the header ends it: unknown too.
        let tl = line_of("xy xz yz");
        let r = parse_edited(|l| set(l, "xy xz yz", "nan 0.0 0.0 xy xz zy"));
        fails_at(
            r,
            tl,
            "section",
            &["unknown section `nan 0.0 0.0 xy xz zy`"],
        );
        // LAMMPS sections jamflow does not need are skipped, before or after Atoms.
        let (back, extras) = parse_edited(|l| {
            let at = l.iter().position(|x| x.starts_with("Atoms")).unwrap();
            for (k, t) in [
                "Masses",
                "",
                "1 1.0",
                "2 1.96",
                "",
                "Pair Coeffs # granular",
                "",
                "1 1 1.0",
                "",
            ]
            .into_iter()
            .enumerate()
            {
                l.insert(at + k, t.to_string());
            }
            l.extend(
                [
                    "",
                    "Bond Coeffs",
                    "",
                    "1 300.0 1.0",
                    "",
                    "Atom Type Labels",
                    "",
                    "1 A",
                    "2 B",
                ]
                .map(String::from),
            );
        })
        .unwrap();
        assert_eq!(back, sample());
        assert!(extras.had_velocities);
        // A section given twice is refused.
        let r = parse_edited(|l| {
            let v: Vec<String> = l[vl - 1..].to_vec();
            l.push(String::new());
            l.extend(v);
        });
        let e = r.unwrap_err().to_string();
        assert!(e.contains("repeats the `Velocities` section"), "{e}");
    }

    #[test]
    fn a_claimed_title_strain_must_be_a_finite_number() {
        for bad in ["nan", "abc", "inf", ""] {
            let r = parse_edited(|l| l[0] = format!("LAMMPS data file strain = {bad}"));
            fails_at(r, 1, "strain", &["accumulated strain"]);
        }
        // A title without the convention is free text: γ = xy/L.
        let s = sample();
        let (back, extras) =
            parse_edited(|l| l[0] = "LAMMPS data file via write_data".into()).unwrap();
        assert!(!extras.strain_from_title);
        assert_eq!(back.cell.strain(), s.cell.tilt() / s.cell.side());
        // The writer appends its `strain = γ`: the last occurrence is the one read.
        let text = write_data_string(&s, "t (from a run at strain = 0.3)");
        let (back, extras) = parse_data(&text, Path::new("f.data")).unwrap();
        assert!(extras.strain_from_title);
        assert_eq!(back, s);
    }

    #[test]
    fn tilts_beyond_f64_resolution_are_refused_at_their_line() {
        let s = sample();
        let (l, limit) = (s.cell.side(), s.resolved_extent() / s.cell.side());
        // The title's accumulated strain is not held to the bound (bookkeeping, its
        // fold exact): read when it agrees with the tilt.
        for g in [0.99 * limit, 2.0 * limit + 0.25, -3.0 * limit] {
            let mut t = s.clone();
            t.cell.set_strain(g);
            let text = write_data_string(&t, "t");
            let (back, extras) = parse_data(&text, Path::new("f.data")).unwrap();
            assert!(extras.strain_from_title && back.cell.strain() == g, "{g}");
        }
        // The tilt, read as the strain xy/L (no title strain).
        let tl = line_of("xy xz yz");
        for xy in [1e300, -2.0 * limit * l, 1e17] {
            let r = parse_edited(|lines| {
                lines[0] = "LAMMPS data file".into();
                set(lines, "xy xz yz", &format!("{xy:?} 0.0 0.0 xy xz yz"));
            });
            fails_at(r, tl, "xy", &[&format!("{xy:?}"), "xy/L", "must be ≤"]);
        }
        let (back, _) = parse_edited(|lines| {
            lines[0] = "LAMMPS data file".into();
            set(
                lines,
                "xy xz yz",
                &format!("{:?} 0.0 0.0 xy xz yz", 0.5 * limit * l),
            );
        })
        .unwrap();
        assert_eq!(back.cell.strain(), 0.5 * limit * l / l);
    }
}
