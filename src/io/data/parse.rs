//! The reader of [`super`]'s data files: [`parse_data`] and its parts (header,
//! the title's strain, sections, rows), each error naming file, line and field
//! (the rules are the contract of [`super`]).

use super::DataExtras;
use crate::error::{Error, Result};
use crate::geometry::{fold_strain, ShearBox, Vec2};
use crate::system::{check_box, unresolved_coordinate, System};
use std::path::Path;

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
    // The box rule of `System::new` (packing fraction, a side f64 resolves,
    // no underflow), reported at the box line.
    check_box(&radius, side).map_err(|e| {
        p.err(
            h.line_of("xlo xhi"),
            "xlo xhi",
            format!("box of side {side:e}: {}", e.into_reason()),
        )
    })?;
    // The resolution rule of `System::new`, reported at the row it concerns.
    if let Some(u) = unresolved_coordinate(&pos, &radius, cell.side()) {
        let (name, lo) = [("x", xlo), ("y", ylo)][u.axis];
        let reason = format!("{:?} {} (measured from {name}lo)", u.value + lo, u.reason);
        return Err(p.err(atom_line[u.index], name, reason));
    }
    let sys = System::new(cell, pos, vel, radius, kind)?;
    // The resolution rule of affine strains, for the tilt read as the strain
    // `xy/L`: the strain taken when the title has none. The title's accumulated
    // strain is not held to it (module doc).
    let tilt_strain = tilt.0 / side;
    sys.check_affine_strain("xy/L", tilt_strain).map_err(|e| {
        let reason = e.into_reason();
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
                    e.into_reason()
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
