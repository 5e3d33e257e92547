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
//! - The written tilt is the folded tilt; the accumulated strain, which a data file
//!   cannot hold, is kept in the title (`strain = γ`). The reader takes it when it
//!   agrees with the tilt (`L·fold(γ) = xy` within 1e−9 L), otherwise `γ = xy/L`.
//! - The box must be square with `xz = yz = 0`; positions are shifted so that
//!   `xlo = ylo = 0`, then wrapped; a coordinate so far outside the box that f64
//!   cannot wrap it to `RESOLUTION` (1e−9) of the smallest diameter is an error
//!   at its row ([`crate::system`]'s resolution rule). The `z` coordinate and image
//!   flags are ignored.
//! - Ids must be exactly `1..=N` (any order); particle `i` gets id `i + 1`.
//! - Unknown sections (`Pair Coeffs`, …) are skipped; unknown header lines,
//!   missing or malformed fields, non-finite numbers, non-positive diameters and
//!   truncated sections are errors naming file, line and field.

use crate::error::{Error, Result};
use crate::geometry::{fold_strain, ShearBox, Vec2};
use crate::io::{atomic::write_atomic, exact};
use crate::system::{unresolved_coordinate, System};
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

struct Parser<'a> {
    file: &'a Path,
}

impl Parser<'_> {
    fn err(&self, line: usize, field: &str, reason: impl Into<String>) -> Error {
        Error::Parse {
            file: self.file.to_path_buf(),
            line,
            field: field.to_string(),
            reason: reason.into(),
        }
    }

    fn num<T: std::str::FromStr>(&self, tok: Option<&str>, line: usize, field: &str) -> Result<T> {
        let tok = tok.ok_or_else(|| self.err(line, field, "missing"))?;
        tok.parse::<T>()
            .map_err(|_| self.err(line, field, format!("`{tok}` is not a valid number")))
    }

    fn float(&self, tok: Option<&str>, line: usize, field: &str) -> Result<f64> {
        let x: f64 = self.num(tok, line, field)?;
        if !x.is_finite() {
            return Err(self.err(line, field, format!("`{x}` is not finite")));
        }
        Ok(x)
    }
}

/// Strips a `#` comment.
fn content(line: &str) -> &str {
    line.split('#').next().unwrap_or("").trim()
}

/// Parses the text of a data file; `origin` names the file in error messages.
pub fn parse_data(text: &str, origin: &Path) -> Result<(System, DataExtras)> {
    let p = Parser { file: origin };
    let lines: Vec<&str> = text.lines().collect();
    let title = lines.first().copied().unwrap_or("").to_string();
    if lines.is_empty() {
        return Err(p.err(1, "title", "empty file"));
    }
    let mut natoms: Option<usize> = None;
    let (mut x, mut y) = (None::<(f64, f64)>, None::<(f64, f64)>);
    let mut tilt = (0.0, 0.0, 0.0);
    let mut k = 1;
    // Header: until the first section keyword.
    while k < lines.len() {
        let c = content(lines[k]);
        let ln = k + 1;
        if c.is_empty() {
            k += 1;
            continue;
        }
        if c.starts_with(|ch: char| ch.is_ascii_alphabetic()) {
            break;
        }
        let toks: Vec<&str> = c.split_whitespace().collect();
        let kw = toks
            .iter()
            .filter(|t| t.starts_with(|ch: char| ch.is_ascii_alphabetic()))
            .cloned()
            .collect::<Vec<_>>()
            .join(" ");
        match kw.as_str() {
            "atoms" => natoms = Some(p.num(toks.first().copied(), ln, "atoms")?),
            "atom types" => {
                let _: u32 = p.num(toks.first().copied(), ln, "atom types")?;
            }
            "xlo xhi" => {
                x = Some((
                    p.float(toks.first().copied(), ln, "xlo")?,
                    p.float(toks.get(1).copied(), ln, "xhi")?,
                ))
            }
            "ylo yhi" => {
                y = Some((
                    p.float(toks.first().copied(), ln, "ylo")?,
                    p.float(toks.get(1).copied(), ln, "yhi")?,
                ))
            }
            "zlo zhi" => {
                p.float(toks.first().copied(), ln, "zlo")?;
                p.float(toks.get(1).copied(), ln, "zhi")?;
            }
            "xy xz yz" => {
                tilt = (
                    p.float(toks.first().copied(), ln, "xy")?,
                    p.float(toks.get(1).copied(), ln, "xz")?,
                    p.float(toks.get(2).copied(), ln, "yz")?,
                )
            }
            _ => return Err(p.err(ln, "header", format!("unsupported header line `{c}`"))),
        }
        k += 1;
    }
    let n =
        natoms.ok_or_else(|| p.err(k.min(lines.len()), "atoms", "header has no `N atoms` line"))?;
    if n == 0 {
        return Err(p.err(k, "atoms", "the file declares 0 atoms"));
    }
    // Every atom needs a line: a count beyond the file's length is rejected before
    // anything is allocated for it (found by the data_reader fuzzer).
    if n > lines.len() {
        return Err(p.err(
            k,
            "atoms",
            format!(
                "the header declares {n} atoms but the file has only {} lines",
                lines.len()
            ),
        ));
    }
    let (xlo, xhi) = x.ok_or_else(|| p.err(k, "xlo xhi", "missing box line"))?;
    let (ylo, yhi) = y.ok_or_else(|| p.err(k, "ylo yhi", "missing box line"))?;
    let side = xhi - xlo;
    if !(side > 0.0) || ((yhi - ylo) - side).abs() > 1e-12 * side {
        return Err(p.err(
            k,
            "xlo xhi / ylo yhi",
            format!(
                "box must be a square of positive side, got {side} × {}",
                yhi - ylo
            ),
        ));
    }
    if tilt.1 != 0.0 || tilt.2 != 0.0 {
        return Err(p.err(k, "xz yz", "a 2D box needs xz = yz = 0"));
    }
    let mut strain = tilt.0 / side;
    let mut strain_from_title = false;
    if let Some(pos) = title.find("strain = ") {
        if let Some(Ok(g)) = title[pos + 9..]
            .split_whitespace()
            .next()
            .map(str::parse::<f64>)
        {
            if g.is_finite() && (side * fold_strain(g) - tilt.0).abs() <= 1e-9 * side {
                strain = g;
                strain_from_title = true;
            }
        }
    }
    let cell = ShearBox::new(side, strain)?;

    let mut pos = vec![None::<Vec2>; n];
    let mut atom_line = vec![0usize; n];
    let mut radius = vec![0.0; n];
    let mut kind = vec![0u32; n];
    let mut vel = vec![Vec2::zeros(); n];
    let (mut seen_atoms, mut had_velocities) = (false, false);
    while k < lines.len() {
        let c = content(lines[k]);
        if c.is_empty() {
            k += 1;
            continue;
        }
        if !c.starts_with(|ch: char| ch.is_ascii_alphabetic()) {
            return Err(p.err(k + 1, "section", format!("unexpected data line `{c}` outside a section (more rows than the {n} atoms the header declares?)")));
        }
        let section = c.to_string();
        let hint = lines[k].split('#').nth(1).map(str::trim).unwrap_or("");
        let header_line = k + 1;
        k += 1;
        let rows = |k: &mut usize, what: &str| -> Result<Vec<(usize, Vec<&str>)>> {
            let mut out = Vec::with_capacity(n);
            while *k < lines.len() && out.len() < n {
                let c = content(lines[*k]);
                if !c.is_empty() {
                    if c.starts_with(|ch: char| ch.is_ascii_alphabetic()) {
                        break;
                    }
                    out.push((*k + 1, c.split_whitespace().collect()));
                }
                *k += 1;
            }
            if out.len() < n {
                return Err(p.err(
                    (*k).min(lines.len()).max(1),
                    what,
                    format!("section `{what}` (line {header_line}) has {} rows, the header declares {n} atoms", out.len()),
                ));
            }
            Ok(out)
        };
        match section.as_str() {
            "Atoms" => {
                if !hint.is_empty() && hint != "sphere" {
                    return Err(p.err(
                        header_line,
                        "Atoms",
                        format!(
                            "atom style `{hint}` is not supported; jamflow reads atom_style sphere"
                        ),
                    ));
                }
                for (ln, t) in rows(&mut k, "Atoms")? {
                    if t.len() != 7 && t.len() != 10 {
                        return Err(p.err(ln, "Atoms row", format!("expected 7 or 10 fields (id type diameter density x y z [ix iy iz]), got {}", t.len())));
                    }
                    let id: usize = p.num(Some(t[0]), ln, "id")?;
                    if id == 0 || id > n {
                        return Err(p.err(ln, "id", format!("{id} is outside 1..={n}")));
                    }
                    if pos[id - 1].is_some() {
                        return Err(p.err(ln, "id", format!("duplicate id {id}")));
                    }
                    let ty: u32 = p.num(Some(t[1]), ln, "type")?;
                    let d = p.float(Some(t[2]), ln, "diameter")?;
                    if d <= 0.0 {
                        return Err(p.err(ln, "diameter", format!("{d} must be positive")));
                    }
                    let rho = p.float(Some(t[3]), ln, "density")?;
                    let mass = 4.0 / 3.0 * std::f64::consts::PI * (0.5 * d).powi(3) * rho;
                    if (mass - 1.0).abs() > 1e-9 {
                        return Err(p.err(
                            ln,
                            "density",
                            format!(
                                "gives mass {mass} (4/3 π r³ ρ); jamflow's model has unit masses"
                            ),
                        ));
                    }
                    let px = p.float(Some(t[4]), ln, "x")? - xlo;
                    let py = p.float(Some(t[5]), ln, "y")? - ylo;
                    p.float(Some(t[6]), ln, "z")?;
                    for (f, name) in t.iter().skip(7).zip(["ix", "iy", "iz"]) {
                        let _: i64 = p.num(Some(f), ln, name)?;
                    }
                    pos[id - 1] = Some(Vec2::new(px, py));
                    atom_line[id - 1] = ln;
                    radius[id - 1] = 0.5 * d;
                    kind[id - 1] = ty;
                }
                seen_atoms = true;
            }
            "Velocities" => {
                let mut seen = vec![false; n];
                for (ln, t) in rows(&mut k, "Velocities")? {
                    if t.len() != 7 {
                        return Err(p.err(
                            ln,
                            "Velocities row",
                            format!("expected 7 fields (id vx vy vz wx wy wz), got {}", t.len()),
                        ));
                    }
                    let id: usize = p.num(Some(t[0]), ln, "id")?;
                    if id == 0 || id > n || seen[id - 1] {
                        return Err(p.err(
                            ln,
                            "id",
                            format!("{id} is outside 1..={n} or repeated"),
                        ));
                    }
                    seen[id - 1] = true;
                    vel[id - 1] = Vec2::new(
                        p.float(Some(t[1]), ln, "vx")?,
                        p.float(Some(t[2]), ln, "vy")?,
                    );
                    for (f, name) in t[3..].iter().zip(["vz", "wx", "wy", "wz"]) {
                        p.float(Some(f), ln, name)?;
                    }
                }
                had_velocities = true;
            }
            _ => {
                // Skip an unknown section: its rows until the next keyword line.
                while k < lines.len() {
                    let c = content(lines[k]);
                    if c.starts_with(|ch: char| ch.is_ascii_alphabetic()) {
                        break;
                    }
                    k += 1;
                }
            }
        }
    }
    if !seen_atoms {
        return Err(p.err(lines.len(), "Atoms", "no `Atoms` section"));
    }
    let pos: Vec<Vec2> = pos
        .into_iter()
        .map(|p| p.expect("every id 1..=N was seen exactly once"))
        .collect();
    // The resolution rule of `System::new`, reported at the row it concerns.
    if let Some(u) = unresolved_coordinate(&pos, &radius, cell.side()) {
        let (name, lo) = [("x", xlo), ("y", ylo)][u.axis];
        let reason = format!("{:?} {} (measured from {name}lo)", u.value + lo, u.reason);
        return Err(p.err(atom_line[u.index], name, reason));
    }
    let sys = System::new(cell, pos, vel, radius, kind)?;
    Ok((
        sys,
        DataExtras {
            title,
            strain_from_title,
            had_velocities,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
