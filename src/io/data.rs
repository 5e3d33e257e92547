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
//! - The packing fraction `Σπr²/L²` is at most
//!   [`crate::system::MAX_PACKING_FRACTION`] (an error at the `xlo xhi` line).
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

use crate::error::{Error, Result};
use crate::geometry::{fold_strain, ShearBox, Vec2};
use crate::io::{atomic::write_atomic, exact};
use crate::system::{check_packing_fraction, unresolved_coordinate, System};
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
            let tok = tok.unwrap_or_default();
            return Err(self.err(line, field, format!("`{tok}` is not finite")));
        }
        Ok(x)
    }
}

/// The reason of an error, without the parameter name and value
/// ([`Error::InvalidParameter`]) or file and line ([`Error::Parse`]) it carries.
fn reason_of(e: Error) -> String {
    match e {
        Error::InvalidParameter { reason, .. } | Error::Parse { reason, .. } => reason,
        other => other.to_string(),
    }
}

/// The title's record of the accumulated strain, `… strain = γ` (module doc).
const TITLE_STRAIN: &str = "strain = ";

/// Header keywords of LAMMPS's `read_data`, each with the number of values that
/// precede it. The first six are read; the others are recognised (so that a bad
/// value is reported at its line) and refused.
const HEADER_KEYWORDS: &[(&str, usize)] = &[
    ("atoms", 1),
    ("atom types", 1),
    ("xlo xhi", 2),
    ("ylo yhi", 2),
    ("zlo zhi", 2),
    ("xy xz yz", 3),
    ("bonds", 1),
    ("angles", 1),
    ("dihedrals", 1),
    ("impropers", 1),
    ("bond types", 1),
    ("angle types", 1),
    ("dihedral types", 1),
    ("improper types", 1),
    ("extra bond per atom", 1),
    ("extra angle per atom", 1),
    ("extra dihedral per atom", 1),
    ("extra improper per atom", 1),
    ("extra special per atom", 1),
    ("ellipsoids", 1),
    ("lines", 1),
    ("triangles", 1),
    ("bodies", 1),
    ("avec", 3),
    ("bvec", 3),
    ("cvec", 3),
    ("abc origin", 3),
];

/// The header keyword a line's tokens end with, whatever its values are (`nan`,
/// `abc`, … included, so that they are reported as bad values, not taken for a
/// section), with its number of values.
fn header_keyword(toks: &[&str]) -> Option<(&'static str, usize)> {
    HEADER_KEYWORDS.iter().copied().find(|(kw, _)| {
        let kw: Vec<&str> = kw.split(' ').collect();
        toks.len() >= kw.len() && toks[toks.len() - kw.len()..] == kw[..]
    })
}

/// Sections of LAMMPS's `read_data` that jamflow does not need: skipped (rows up
/// to the next keyword line). Any other name but `Atoms` and `Velocities` is an
/// error, as in LAMMPS (`Unknown identifier in data file`).
const SKIPPED_SECTIONS: &[&str] = &[
    "Masses",
    "Pair Coeffs",
    "PairIJ Coeffs",
    "Bond Coeffs",
    "Angle Coeffs",
    "Dihedral Coeffs",
    "Improper Coeffs",
    "BondBond Coeffs",
    "BondAngle Coeffs",
    "MiddleBondTorsion Coeffs",
    "EndBondTorsion Coeffs",
    "AngleTorsion Coeffs",
    "AngleAngleTorsion Coeffs",
    "BondBond13 Coeffs",
    "AngleAngle Coeffs",
    "Bonds",
    "Angles",
    "Dihedrals",
    "Impropers",
    "Ellipsoids",
    "Lines",
    "Triangles",
    "Bodies",
    "Atom Type Labels",
    "Bond Type Labels",
    "Angle Type Labels",
    "Dihedral Type Labels",
    "Improper Type Labels",
];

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
    let h = parse_header(&p, &lines)?;
    let k = h.end;
    let n = h
        .natoms
        .ok_or_else(|| p.err(k.min(lines.len()), "atoms", "header has no `N atoms` line"))?;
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
    let ntypes = h.ntypes.ok_or_else(|| {
        p.err(
            k.min(lines.len()),
            "atom types",
            "header has no `T atom types` line",
        )
    })?;
    let (xlo, xhi) = h.x.ok_or_else(|| p.err(k, "xlo xhi", "missing box line"))?;
    let (ylo, yhi) = h.y.ok_or_else(|| p.err(k, "ylo yhi", "missing box line"))?;
    let side = xhi - xlo;
    if !(side > 0.0) || ((yhi - ylo) - side).abs() > 1e-12 * side {
        return Err(p.err(
            h.line_of("ylo yhi"),
            "xlo xhi / ylo yhi",
            format!(
                "box must be a square of positive side, got {side:e} × {:e}",
                yhi - ylo
            ),
        ));
    }
    let tilt = h.tilt;
    if tilt.1 != 0.0 || tilt.2 != 0.0 {
        return Err(p.err(h.tilt_line, "xz yz", "a 2D box needs xz = yz = 0"));
    }
    let (strain, strain_from_title) = title_strain(&p, &title, side, tilt.0)?;
    let cell = ShearBox::new(side, strain)?;

    let origin = Vec2::new(xlo, ylo);
    let atoms = parse_sections(&p, &lines, k, n, ntypes, origin)?;
    let Atoms {
        pos,
        line: atom_line,
        radius,
        kind,
        vel,
        had_velocities,
    } = atoms;
    // The resolution rule of `System::new`, reported at the row it concerns.
    if let Some(u) = unresolved_coordinate(&pos, &radius, cell.side()) {
        let (name, lo) = [("x", xlo), ("y", ylo)][u.axis];
        let reason = format!("{:?} {} (measured from {name}lo)", u.value + lo, u.reason);
        return Err(p.err(atom_line[u.index], name, reason));
    }
    // The packing-fraction rule of `System::new`, reported at the box line.
    check_packing_fraction(&radius, side)
        .map_err(|e| p.err(h.line_of("xlo xhi"), "xlo xhi", reason_of(e)))?;
    let sys = System::new(cell, pos, vel, radius, kind)?;
    // The resolution rule of affine strains, for the tilt read as the strain
    // `xy/L`: the strain taken when the title has none. The title's accumulated
    // strain is not held to it (module doc).
    let tilt_strain = tilt.0 / side;
    sys.check_affine_strain("xy/L", tilt_strain).map_err(|e| {
        let reason = reason_of(e);
        p.err(
            h.tilt_line,
            "xy",
            format!(
                "the tilt {:?} is a strain xy/L = {tilt_strain:?} in this box of side {side:?}: \
                 {reason}",
                tilt.0
            ),
        )
    })?;
    Ok((
        sys,
        DataExtras {
            title,
            strain_from_title,
            had_velocities,
        },
    ))
}

/// The header lines of a data file as read, before the checks of [`parse_data`].
struct Header {
    natoms: Option<usize>,
    ntypes: Option<u32>,
    x: Option<(f64, f64)>,
    y: Option<(f64, f64)>,
    /// `xy xz yz` (zero without that line) and its line.
    tilt: (f64, f64, f64),
    tilt_line: usize,
    /// Each header keyword read, with its line (1-based).
    seen: Vec<(&'static str, usize)>,
    /// Index of the first line after the header.
    end: usize,
}

impl Header {
    /// The line of header keyword `kw`, or the end of the header without it.
    fn line_of(&self, kw: &str) -> usize {
        self.seen
            .iter()
            .find(|(s, _)| *s == kw)
            .map_or(self.end, |e| e.1)
    }
}

/// Reads the header: from the second line to the first that is not a header
/// line (a section keyword); a repeated, malformed or unsupported header line
/// is an error at its line.
fn parse_header(p: &Parser, lines: &[&str]) -> Result<Header> {
    let mut h = Header {
        natoms: None,
        ntypes: None,
        x: None,
        y: None,
        tilt: (0.0, 0.0, 0.0),
        tilt_line: 0,
        seen: Vec::new(),
        end: 1,
    };
    let mut k = 1;
    while k < lines.len() {
        let c = content(lines[k]);
        let ln = k + 1;
        if c.is_empty() {
            k += 1;
            continue;
        }
        let toks: Vec<&str> = c.split_whitespace().collect();
        let Some((kw, nvals)) = header_keyword(&toks) else {
            if c.starts_with(|ch: char| ch.is_ascii_alphabetic()) {
                break; // the first section keyword
            }
            return Err(p.err(ln, "header", format!("unsupported header line `{c}`")));
        };
        if let Some(&(_, first)) = h.seen.iter().find(|(s, _)| *s == kw) {
            return Err(p.err(
                ln,
                kw,
                format!("repeats the `{kw}` header line of line {first}"),
            ));
        }
        h.seen.push((kw, ln));
        let vals = &toks[..toks.len() - kw.split(' ').count()];
        if vals.len() > nvals {
            return Err(p.err(
                ln,
                kw,
                format!(
                    "`{c}`: expected {nvals} value(s) before `{kw}`, got {}",
                    vals.len()
                ),
            ));
        }
        let v = |i: usize| vals.get(i).copied();
        match kw {
            "atoms" => h.natoms = Some(p.num(v(0), ln, "atoms")?),
            "atom types" => {
                let t: u32 = p.num(v(0), ln, "atom types")?;
                if t == 0 {
                    return Err(p.err(ln, "atom types", "must be at least 1"));
                }
                h.ntypes = Some(t);
            }
            "xlo xhi" => h.x = Some((p.float(v(0), ln, "xlo")?, p.float(v(1), ln, "xhi")?)),
            "ylo yhi" => h.y = Some((p.float(v(0), ln, "ylo")?, p.float(v(1), ln, "yhi")?)),
            "zlo zhi" => {
                let (zlo, zhi) = (p.float(v(0), ln, "zlo")?, p.float(v(1), ln, "zhi")?);
                if !(zlo < zhi) {
                    return Err(p.err(
                        ln,
                        "zlo zhi",
                        format!("zlo = {zlo} must be below zhi = {zhi}"),
                    ));
                }
            }
            "xy xz yz" => {
                h.tilt = (
                    p.float(v(0), ln, "xy")?,
                    p.float(v(1), ln, "xz")?,
                    p.float(v(2), ln, "yz")?,
                );
                h.tilt_line = ln;
            }
            _ => {
                return Err(p.err(
                    ln,
                    kw,
                    format!(
                        "header line `{c}` is not supported: jamflow reads atom_style sphere \
                         without molecular topology or bonus data"
                    ),
                ))
            }
        }
        k += 1;
    }
    h.end = k;
    Ok(h)
}

/// The accumulated strain: the title's `strain = γ` when it folds to the tilt
/// `xy` (jamflow's title convention: the writer appends it, so the last
/// occurrence is the one it wrote; once claimed, it must hold a number), else
/// `xy/L`. Also whether it came from the title.
fn title_strain(p: &Parser, title: &str, side: f64, xy: f64) -> Result<(f64, bool)> {
    if let Some(pos) = title.rfind(TITLE_STRAIN) {
        let tok = title[pos + TITLE_STRAIN.len()..].split_whitespace().next();
        let g = p.float(tok, 1, "strain").map_err(|e| {
            p.err(
                1,
                "strain",
                format!(
                    "{} (the title's `{TITLE_STRAIN}…` is jamflow's record of the accumulated \
                     strain and needs a finite number)",
                    reason_of(e)
                ),
            )
        })?;
        if (side * fold_strain(g) - xy).abs() <= 1e-9 * side {
            return Ok((g, true));
        }
    }
    Ok((xy / side, false))
}

/// The per-atom data of the sections, indexed by id − 1.
struct Atoms {
    /// Positions measured from `(xlo, ylo)`.
    pos: Vec<Vec2>,
    /// The line of each atom's `Atoms` row.
    line: Vec<usize>,
    radius: Vec<f64>,
    kind: Vec<u32>,
    /// Zero without a `Velocities` section.
    vel: Vec<Vec2>,
    had_velocities: bool,
}

/// Reads the sections from line index `k` on: `Atoms` (required) and
/// `Velocities` (optional), each once with exactly `n` rows; LAMMPS's other
/// sections are skipped ([`SKIPPED_SECTIONS`]), any other is an error.
fn parse_sections(
    p: &Parser,
    lines: &[&str],
    mut k: usize,
    n: usize,
    ntypes: u32,
    origin: Vec2,
) -> Result<Atoms> {
    let mut pos = vec![None::<Vec2>; n];
    let mut atom_line = vec![0usize; n];
    let mut radius = vec![0.0; n];
    let mut kind = vec![0u32; n];
    let mut vel = vec![Vec2::zeros(); n];
    let (mut seen_atoms, mut had_velocities) = (false, false);
    let mut sections: Vec<(String, usize)> = Vec::new();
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
        if let Some((_, first)) = sections.iter().find(|(s, _)| *s == section) {
            return Err(p.err(
                header_line,
                "section",
                format!("repeats the `{section}` section of line {first}"),
            ));
        }
        sections.push((section.clone(), header_line));
        k += 1;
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
                for (ln, t) in section_rows(p, lines, &mut k, n, "Atoms", header_line)? {
                    let (id, ty, r, at) = atom_row(p, ln, &t, &pos, ntypes)?;
                    pos[id - 1] = Some(at - origin);
                    atom_line[id - 1] = ln;
                    radius[id - 1] = r;
                    kind[id - 1] = ty;
                }
                seen_atoms = true;
            }
            "Velocities" => {
                let mut seen = vec![false; n];
                for (ln, t) in section_rows(p, lines, &mut k, n, "Velocities", header_line)? {
                    let (id, v) = velocity_row(p, ln, &t, &seen)?;
                    seen[id - 1] = true;
                    vel[id - 1] = v;
                }
                had_velocities = true;
            }
            name if SKIPPED_SECTIONS.contains(&name) => {
                // A LAMMPS section jamflow does not need: its rows until the next
                // keyword line.
                while k < lines.len() {
                    let c = content(lines[k]);
                    if c.starts_with(|ch: char| ch.is_ascii_alphabetic()) {
                        break;
                    }
                    k += 1;
                }
            }
            name => {
                return Err(p.err(
                    header_line,
                    "section",
                    format!(
                        "unknown section `{name}` (jamflow reads `Atoms` and `Velocities` and \
                         skips the other sections of LAMMPS's read_data: {})",
                        SKIPPED_SECTIONS.join(", ")
                    ),
                ))
            }
        }
    }
    if !seen_atoms {
        return Err(p.err(lines.len(), "Atoms", "no `Atoms` section"));
    }
    Ok(Atoms {
        pos: pos
            .into_iter()
            .map(|p| p.expect("every id 1..=N was seen exactly once"))
            .collect(),
        line: atom_line,
        radius,
        kind,
        vel,
        had_velocities,
    })
}

/// The `n` non-empty rows of the section whose keyword is on line
/// `header_line`, from line index `k` on (left after the last row), each with
/// its line and tokens; fewer than `n` rows before the next keyword or the end
/// is an error.
fn section_rows<'a>(
    p: &Parser,
    lines: &[&'a str],
    k: &mut usize,
    n: usize,
    what: &str,
    header_line: usize,
) -> Result<Vec<(usize, Vec<&'a str>)>> {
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
            format!(
                "section `{what}` (line {header_line}) has {} rows, the header declares {n} atoms",
                out.len()
            ),
        ));
    }
    Ok(out)
}

/// One `Atoms` row of atom_style sphere, `id type diameter density x y z
/// [ix iy iz]`: id in 1..=n and not yet in `pos` (n = its length), type in 1..=ntypes, diameter > 0, unit mass
/// (4/3 π r³ ρ = 1), finite coordinates, integer image flags (ignored: the
/// positions are wrapped by the box). Returns id, type, radius and (x, y).
fn atom_row(
    p: &Parser,
    ln: usize,
    t: &[&str],
    pos: &[Option<Vec2>],
    ntypes: u32,
) -> Result<(usize, u32, f64, Vec2)> {
    let n = pos.len();
    if t.len() != 7 && t.len() != 10 {
        return Err(p.err(
            ln,
            "Atoms row",
            format!(
                "expected 7 or 10 fields (id type diameter density x y z [ix iy iz]), got {}",
                t.len()
            ),
        ));
    }
    let id: usize = p.num(Some(t[0]), ln, "id")?;
    if id == 0 || id > n {
        return Err(p.err(ln, "id", format!("{id} is outside 1..={n}")));
    }
    if pos[id - 1].is_some() {
        return Err(p.err(ln, "id", format!("duplicate id {id}")));
    }
    let ty: u32 = p.num(Some(t[1]), ln, "type")?;
    if ty == 0 || ty > ntypes {
        return Err(p.err(
            ln,
            "type",
            format!(
                "{ty} is outside 1..={ntypes} (the header declares \
                 `{ntypes} atom types`)"
            ),
        ));
    }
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
            format!("gives mass {mass} (4/3 π r³ ρ); jamflow's model has unit masses"),
        ));
    }
    let x = p.float(Some(t[4]), ln, "x")?;
    let y = p.float(Some(t[5]), ln, "y")?;
    p.float(Some(t[6]), ln, "z")?;
    for (f, name) in t.iter().skip(7).zip(["ix", "iy", "iz"]) {
        let _: i64 = p.num(Some(f), ln, name)?;
    }
    Ok((id, ty, 0.5 * d, Vec2::new(x, y)))
}

/// One `Velocities` row of atom_style sphere, `id vx vy vz wx wy wz`: id in
/// 1..=n and not yet `seen` (n = its length), every field finite. Returns id
/// and (vx, vy).
fn velocity_row(p: &Parser, ln: usize, t: &[&str], seen: &[bool]) -> Result<(usize, Vec2)> {
    let n = seen.len();
    if t.len() != 7 {
        return Err(p.err(
            ln,
            "Velocities row",
            format!("expected 7 fields (id vx vy vz wx wy wz), got {}", t.len()),
        ));
    }
    let id: usize = p.num(Some(t[0]), ln, "id")?;
    if id == 0 || id > n || seen[id - 1] {
        return Err(p.err(ln, "id", format!("{id} is outside 1..={n} or repeated")));
    }
    let v = Vec2::new(
        p.float(Some(t[1]), ln, "vx")?,
        p.float(Some(t[2]), ln, "vy")?,
    );
    for (f, name) in t[3..].iter().zip(["vz", "wx", "wy", "wz"]) {
        p.float(Some(f), ln, name)?;
    }
    Ok((id, v))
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
