//! LAMMPS text dumps (`dump custom`) with a triclinic box, written as LAMMPS does.
//!
//! Contract: an optional `ITEM: TIME` (MD frames), then `ITEM: TIMESTEP`;
//! `ITEM: BOX BOUNDS xy xz yz pp pp pp` with the *bounding-box* convention
//! `xlo_bound = xlo + min(0, xy)`, `xhi_bound = xhi + max(0, xy)` (xz = yz = 0 in
//! 2D), the folded tilt, columns `id type x y z vx vy vz radius`, rows ordered by
//! id. Positions are jamflow's (wrapped into `[0, L)²`, equivalent to LAMMPS's
//! parallelogram modulo the lattice). Floats in shortest round-trip form.
//!
//! [`DumpReader`] streams frames from any `BufRead` (memory independent of the
//! number of frames). It accepts orthogonal (`ITEM: BOX BOUNDS BX BY BZ`, two
//! numbers a line) and triclinic (`ITEM: BOX BOUNDS xy xz yz BX BY BZ`, three
//! numbers a line, `xz = yz = 0`) bounds, an optional `ITEM: TIME` (finite) before
//! `ITEM: TIMESTEP` (`dump_modify time yes`; jamflow's MD dumps have it, its QS
//! dumps do not), columns in any order among
//! `id type x y xu yu vx vy radius …`, and reports malformed or truncated input as
//! an error naming the frame (1-based), line and field. Rules checked per frame:
//! - every line valid UTF-8 (LAMMPS writes ASCII; lines are read as bytes, so an
//!   invalid byte is named with its line, frame and column, not as a bare I/O
//!   error);
//! - boundary flags `BX = BY = pp` (jamflow's box is periodic in x and y; `BZ` is
//!   not checked: a 2D LAMMPS run is periodic in z anyway);
//! - a square box of finite positive side (`xhi − xlo = yhi − ylo` to 10⁻⁹
//!   relative) and a finite strain `xy/L`, named on the y line;
//! - atom ids exactly `1..=N` (`N` = `NUMBER OF ATOMS`), each once, in any row
//!   order: an id outside is named on its row, a repeated id on its second row.

use crate::error::{Error, Result};
use crate::geometry::{ShearBox, Vec2};
use crate::io::exact;
use crate::system::System;
use std::fmt::Write as _;
use std::io::BufRead;
use std::path::PathBuf;

/// One dump frame of `sys` at `timestep`, headed by `ITEM: TIME` when `time` is
/// given (MD frames: `time = step · dt`, LAMMPS's `dump_modify time yes`).
pub fn write_frame(out: &mut String, sys: &System, timestep: u64, time: Option<f64>) {
    let l = sys.cell.side();
    let t = sys.cell.tilt();
    if let Some(time) = time {
        let _ = writeln!(out, "ITEM: TIME\n{}", exact(time));
    }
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

/// One frame read from a dump.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// `ITEM: TIMESTEP` value.
    pub timestep: u64,
    /// `ITEM: TIME` value, if the frame has one (LAMMPS: `dump_modify time yes`).
    pub time: Option<f64>,
    /// Box side `L` (square boxes only).
    pub side: f64,
    /// Tilt `xy` as written (not folded).
    pub tilt: f64,
    /// `xlo`, `ylo` of the box (positions below are *not* shifted).
    pub origin: Vec2,
    /// Atom ids, in file order.
    pub id: Vec<u64>,
    /// Atom types (0 when absent).
    pub kind: Vec<u32>,
    /// Whether the frame has a `type` column.
    pub has_type: bool,
    /// Line of the frame's `ITEM: ATOMS` header (errors about its columns).
    pub atoms_line: usize,
    /// Positions (`x y`, or unwrapped `xu yu` when `unwrapped`).
    pub pos: Vec<Vec2>,
    /// Whether `pos` came from `xu yu`.
    pub unwrapped: bool,
    /// Velocities if `vx vy` were present.
    pub vel: Option<Vec<Vec2>>,
    /// Radii if `radius` was present.
    pub radius: Option<Vec<f64>>,
}

impl Frame {
    /// The box of this frame with strain `xy/L`.
    pub fn cell(&self) -> Result<ShearBox> {
        ShearBox::new(self.side, self.tilt / self.side)
    }
}

/// Streaming reader of LAMMPS text dumps.
pub struct DumpReader<R> {
    input: R,
    file: PathBuf,
    line: usize,
    frame: usize,
    buf: Vec<u8>,
}

/// The columns of a frame's `ITEM: ATOMS` line (indices into a row).
struct Columns {
    count: usize,
    /// The line of `ITEM: ATOMS`.
    line: usize,
    id: usize,
    x: usize,
    y: usize,
    /// `xu yu` rather than `x y`.
    unwrapped: bool,
    ty: Option<usize>,
    vx: Option<usize>,
    vy: Option<usize>,
    radius: Option<usize>,
}

impl<R: BufRead> DumpReader<R> {
    /// A reader over `input`; `file` names it in errors.
    pub fn new(input: R, file: impl Into<PathBuf>) -> Self {
        Self {
            input,
            file: file.into(),
            line: 0,
            frame: 0,
            buf: Vec::new(),
        }
    }

    fn err(&self, field: &str, reason: impl Into<String>) -> Error {
        self.err_at(self.line, field, reason)
    }

    fn err_at(&self, line: usize, field: &str, reason: impl Into<String>) -> Error {
        Error::Parse {
            file: self.file.clone(),
            line,
            field: format!("frame {}: {field}", self.frame),
            reason: reason.into(),
        }
    }

    /// Next line (trimmed), `None` at end of input. Lines are read as bytes and
    /// must be UTF-8: an invalid byte is an error naming the line, the frame and
    /// the byte's column.
    fn next_line(&mut self) -> Result<Option<&str>> {
        self.buf.clear();
        let n = self
            .input
            .read_until(b'\n', &mut self.buf)
            .map_err(|e| Error::io(self.file.clone(), e))?;
        if n == 0 {
            return Ok(None);
        }
        self.line += 1;
        match std::str::from_utf8(&self.buf) {
            Ok(l) => Ok(Some(l.trim())),
            Err(e) => {
                let at = e.valid_up_to();
                Err(self.err(
                    "text",
                    format!(
                        "invalid UTF-8 (byte 0x{:02x} at column {}): a LAMMPS text dump is ASCII",
                        self.buf[at],
                        at + 1
                    ),
                ))
            }
        }
    }

    fn expect_line(&mut self, what: &str) -> Result<String> {
        match self.next_line()? {
            Some(l) => Ok(l.to_string()),
            None => Err(self.err(what, "unexpected end of file (truncated frame)")),
        }
    }

    /// Exactly `count` finite numbers (a bounds line).
    fn numbers(&self, line: &str, what: &str, count: usize) -> Result<Vec<f64>> {
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|t| {
                t.parse::<f64>()
                    .map_err(|_| self.err(what, format!("`{t}` is not a number")))
            })
            .collect::<Result<_>>()?;
        if v.len() != count || v.iter().any(|x| !x.is_finite()) {
            return Err(self.err(what, format!("expected {count} finite numbers in `{line}`")));
        }
        Ok(v)
    }

    /// Reads the next frame; `Ok(None)` at a clean end of input.
    pub fn next_frame(&mut self) -> Result<Option<Frame>> {
        // Counted before its first line is read, so that an error there (or in
        // a blank line before it) names this frame.
        self.frame += 1;
        let first = loop {
            match self.next_line()? {
                None => {
                    self.frame -= 1;
                    return Ok(None);
                }
                Some("") => continue,
                Some(l) => break l.to_string(),
            }
        };
        let (time, timestep) = self.time_and_timestep(&first)?;
        let l = self.expect_line("ITEM: NUMBER OF ATOMS")?;
        if l != "ITEM: NUMBER OF ATOMS" {
            return Err(self.err("ITEM: NUMBER OF ATOMS", format!("found `{l}`")));
        }
        let l = self.expect_line("number of atoms")?;
        let count_line = self.line;
        let n = l
            .parse::<usize>()
            .map_err(|_| self.err("number of atoms", format!("`{l}` is not a count")))?;
        let (side, tilt, origin) = self.bounds()?;
        let cols = self.columns()?;
        // Capacity from the header only up to a bound: a corrupt count must be an
        // error at the end of the file, not an allocation failure.
        let cap = n.min(MAX_PREALLOC);
        let first_row = self.line + 1;
        let mut f = Frame {
            timestep,
            time,
            side,
            tilt,
            origin,
            id: Vec::with_capacity(cap),
            kind: Vec::with_capacity(cap),
            has_type: cols.ty.is_some(),
            atoms_line: cols.line,
            pos: Vec::with_capacity(cap),
            unwrapped: cols.unwrapped,
            vel: (cols.vx.is_some() && cols.vy.is_some()).then(|| Vec::with_capacity(cap)),
            radius: cols.radius.map(|_| Vec::with_capacity(cap)),
        };
        for row in 0..n {
            self.atom_row(&mut f, &cols, row, n, count_line)?;
        }
        // Every id is in 1..=n and there are n rows: each appears once unless one
        // repeats (the row `k` is on line `first_row + k`).
        let mut seen = vec![0usize; n];
        for (k, &id) in f.id.iter().enumerate() {
            let slot = &mut seen[id as usize - 1];
            if *slot != 0 {
                let first = first_row + *slot - 1;
                return Err(self.err_at(
                    first_row + k,
                    "id",
                    format!("atom id {id} appears twice (first on line {first}): the ids must be 1..={n}, each once"),
                ));
            }
            *slot = k + 1;
        }
        Ok(Some(f))
    }

    /// The frame's `ITEM: TIME` (optional, before `ITEM: TIMESTEP`; `first` is
    /// the frame's first line) and its timestep.
    fn time_and_timestep(&mut self, first: &str) -> Result<(Option<f64>, u64)> {
        let time = if first == "ITEM: TIME" {
            let l = self.expect_line("time")?;
            let t = l
                .parse::<f64>()
                .ok()
                .filter(|t| t.is_finite())
                .ok_or_else(|| self.err("time", format!("`{l}` is not a finite time")))?;
            let l = self.expect_line("ITEM: TIMESTEP")?;
            if l != "ITEM: TIMESTEP" {
                return Err(self.err(
                    "ITEM: TIMESTEP",
                    format!("expected `ITEM: TIMESTEP` after the frame's time, found `{l}`"),
                ));
            }
            Some(t)
        } else if first == "ITEM: TIMESTEP" {
            None
        } else {
            return Err(self.err(
                "ITEM: TIMESTEP",
                format!("expected `ITEM: TIMESTEP` (or `ITEM: TIME` before it), found `{first}`"),
            ));
        };
        let l = self.expect_line("timestep")?;
        let timestep = l
            .parse::<u64>()
            .map_err(|_| self.err("timestep", format!("`{l}` is not a step number")))?;
        Ok((time, timestep))
    }

    /// `ITEM: BOX BOUNDS` and its three lines: the square box's side, its tilt
    /// `xy` and its lower corner, with LAMMPS's bounding-box convention undone
    /// (`xlo = xlo_bound − min(0, xy)`, `xhi = xhi_bound − max(0, xy)`); `xz`,
    /// `yz` must be 0 and the strain `xy/L` finite ([`ShearBox::new`]).
    fn bounds(&mut self) -> Result<(f64, f64, Vec2)> {
        let l = self.expect_line("ITEM: BOX BOUNDS")?;
        let triclinic = self.box_header(&l)?;
        let want = if triclinic { 3 } else { 2 };
        let lx = self.expect_line("x bounds")?;
        let bx = self.numbers(&lx, "x bounds", want)?;
        let tilt = if triclinic { bx[2] } else { 0.0 };
        let xlo = bx[0] - tilt.min(0.0);
        let xhi = bx[1] - tilt.max(0.0);
        let side = xhi - xlo;
        let ly = self.expect_line("y bounds")?;
        let by = self.numbers(&ly, "y bounds", want)?;
        if triclinic && by[2] != 0.0 {
            return Err(self.err(
                "y bounds",
                format!("tilt xz = {} must be 0 (a 2D box)", by[2]),
            ));
        }
        if !(side.is_finite() && side > 0.0) || ((by[1] - by[0]) - side).abs() > 1e-9 * side {
            return Err(self.err(
                "box bounds",
                format!(
                    "box must be a square of finite positive side, got {side:e} × {:e}",
                    by[1] - by[0]
                ),
            ));
        }
        // The box the frame stands for (finite strain xy/L), refused here with
        // the frame and line rather than later without them.
        if let Err(e) = ShearBox::new(side, tilt / side) {
            return Err(self.err("box bounds", e.to_string()));
        }
        let lz = self.expect_line("z bounds")?;
        let bz = self.numbers(&lz, "z bounds", want)?;
        if triclinic && bz[2] != 0.0 {
            return Err(self.err(
                "z bounds",
                format!("tilt yz = {} must be 0 (a 2D box)", bz[2]),
            ));
        }
        Ok((side, tilt, Vec2::new(xlo, by[0])))
    }

    /// `ITEM: ATOMS` and its columns: distinct names, `id`, and `x y` or
    /// `xu yu` (unwrapped, preferred when both are there); `type`, `vx vy` and
    /// `radius` optional.
    fn columns(&mut self) -> Result<Columns> {
        let l = self.expect_line("ITEM: ATOMS")?;
        let names: Vec<String> = match l.strip_prefix("ITEM: ATOMS") {
            Some(c) => c.split_whitespace().map(str::to_string).collect(),
            None => return Err(self.err("ITEM: ATOMS", format!("found `{l}`"))),
        };
        for (k, c) in names.iter().enumerate() {
            if let Some(j) = names[..k].iter().position(|x| x == c) {
                return Err(self.err(
                    "ITEM: ATOMS",
                    format!(
                        "column `{c}` appears twice (columns {} and {})",
                        j + 1,
                        k + 1
                    ),
                ));
            }
        }
        let col = |name: &str| names.iter().position(|c| c == name);
        let (x, y, unwrapped) = match (col("x"), col("y"), col("xu"), col("yu")) {
            (_, _, Some(a), Some(b)) => (a, b, true),
            (Some(a), Some(b), _, _) => (a, b, false),
            _ => return Err(self.err("ITEM: ATOMS", "needs columns `x y` or `xu yu`")),
        };
        let id = col("id").ok_or_else(|| self.err("ITEM: ATOMS", "needs an `id` column"))?;
        Ok(Columns {
            count: names.len(),
            line: self.line,
            id,
            x,
            y,
            unwrapped,
            ty: col("type"),
            vx: col("vx"),
            vy: col("vy"),
            radius: col("radius"),
        })
    }

    /// Reads atom row `row` (0-based) of `n` into `f`: as many fields as
    /// `cols` names, an id in 1..=n, finite numbers. `count_line` is the line
    /// of the atom count (named when rows run out).
    fn atom_row(
        &mut self,
        f: &mut Frame,
        cols: &Columns,
        row: usize,
        n: usize,
        count_line: usize,
    ) -> Result<()> {
        let l = self.expect_line("atom row")?;
        if l.starts_with("ITEM:") {
            return Err(self.err(
                "atom row",
                format!("found `{l}` where atom row {} of {n} was expected: fewer rows than NUMBER OF ATOMS (line {count_line}) says", row + 1),
            ));
        }
        let t: Vec<&str> = l.split_whitespace().collect();
        if t.len() != cols.count {
            return Err(self.err(
                "atom row",
                format!(
                    "expected {} columns (as named by ITEM: ATOMS on line {}), got {}",
                    cols.count,
                    cols.line,
                    t.len()
                ),
            ));
        }
        let num = |k: usize, name: &str| -> Result<f64> {
            let x = t[k]
                .parse::<f64>()
                .map_err(|_| self.err(name, format!("`{}` is not a number", t[k])))?;
            if x.is_finite() {
                Ok(x)
            } else {
                Err(self.err(name, format!("`{}` is not finite", t[k])))
            }
        };
        let id = t[cols.id]
            .parse::<u64>()
            .map_err(|_| self.err("id", format!("`{}` is not an id", t[cols.id])))?;
        if id == 0 || id > n as u64 {
            return Err(self.err(
                "id",
                format!("atom id {id} is outside 1..={n} (NUMBER OF ATOMS): the ids must be 1..=N, each once"),
            ));
        }
        f.id.push(id);
        f.kind.push(match cols.ty {
            Some(k) => t[k]
                .parse::<u32>()
                .map_err(|_| self.err("type", format!("`{}` is not a type", t[k])))?,
            None => 0,
        });
        f.pos.push(Vec2::new(num(cols.x, "x")?, num(cols.y, "y")?));
        if let (Some(v), Some(a), Some(b)) = (f.vel.as_mut(), cols.vx, cols.vy) {
            v.push(Vec2::new(num(a, "vx")?, num(b, "vy")?));
        }
        if let (Some(r), Some(k)) = (f.radius.as_mut(), cols.radius) {
            r.push(num(k, "radius")?);
        }
        Ok(())
    }

    /// Checks an `ITEM: BOX BOUNDS` line: `[xy xz yz] BX BY BZ`, with `x` and `y`
    /// periodic (`pp`); `z` may be anything. Returns whether the box is triclinic.
    fn box_header(&self, l: &str) -> Result<bool> {
        let what = "ITEM: BOX BOUNDS";
        let Some(rest) = l.strip_prefix(what) else {
            return Err(self.err(what, format!("found `{l}`")));
        };
        let t: Vec<&str> = rest.split_whitespace().collect();
        let triclinic = t.len() >= 3 && t[..3] == ["xy", "xz", "yz"];
        let flags = if triclinic { &t[3..] } else { &t[..] };
        let form = "expected `ITEM: BOX BOUNDS [xy xz yz] pp pp pp` (boundary flags of x, y, z)";
        if flags.len() != 3 {
            return Err(self.err(what, format!("{form}, found `{l}`")));
        }
        for (axis, flag) in ["x", "y"].iter().zip(flags) {
            if *flag != "pp" {
                return Err(self.err(
                    what,
                    format!("boundary `{flag}` in {axis}: jamflow's sheared box needs periodic x and y (`pp`)"),
                ));
            }
        }
        Ok(triclinic)
    }
}

/// Rows reserved from a frame's `NUMBER OF ATOMS` before they are read.
const MAX_PREALLOC: usize = 1 << 16;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_through_reader() {
        let mut s = System::bidisperse(6, 0.7, 9).unwrap();
        s.shear_affinely(-0.37);
        s.vel[2] = Vec2::new(0.25, -1e-30);
        let mut out = String::new();
        write_frame(&mut out, &s, 3, None);
        write_frame(&mut out, &s, 4, Some(0.2));
        let mut r = DumpReader::new(out.as_bytes(), "mem.dump");
        let f = r.next_frame().unwrap().unwrap();
        assert_eq!((f.timestep, f.time), (3, None));
        assert_eq!(f.side, s.cell.side());
        assert_eq!(f.tilt, s.cell.tilt());
        assert_eq!(f.pos, s.pos);
        assert_eq!(f.vel.as_ref().unwrap(), &s.vel);
        assert_eq!(f.radius.as_ref().unwrap(), &s.radius);
        let g = r.next_frame().unwrap().unwrap();
        assert_eq!((g.timestep, g.time), (4, Some(0.2)));
        assert_eq!(g.pos, s.pos);
        assert!(r.next_frame().unwrap().is_none());
    }

    #[test]
    fn a_bad_time_item_names_its_line() {
        let s = System::bidisperse(4, 0.7, 9).unwrap();
        let mut good = String::new();
        write_frame(&mut good, &s, 0, None);
        write_frame(&mut good, &s, 10, Some(0.5));
        let first = 9 + 4; // lines of the first frame (untimed)
        for (from, to, line, want) in [
            (
                "ITEM: TIME\n0.5\n",
                "ITEM: TIME\nnan\n",
                first + 2,
                "`nan` is not a finite time",
            ),
            (
                "ITEM: TIME\n0.5\n",
                "ITEM: TIME\n0.5 s\n",
                first + 2,
                "`0.5 s` is not a finite time",
            ),
            (
                "ITEM: TIME\n0.5\nITEM: TIMESTEP",
                "ITEM: TIME\n0.5\nITEM: TIMESTEPS",
                first + 3,
                "after the frame's time",
            ),
        ] {
            let bad = good.replacen(from, to, 1);
            let mut r = DumpReader::new(bad.as_bytes(), "t.dump");
            r.next_frame().unwrap().unwrap();
            let e = r.next_frame().unwrap_err().to_string();
            assert!(
                e.contains(&format!("t.dump:{line}")) && e.contains("frame 2") && e.contains(want),
                "{e}"
            );
        }
    }

    #[test]
    fn truncated_dump_names_frame_and_line() {
        let s = System::bidisperse(4, 0.7, 9).unwrap();
        let mut out = String::new();
        write_frame(&mut out, &s, 0, None);
        write_frame(&mut out, &s, 1, None);
        let cut: String = out
            .lines()
            .take(9 + 9 + 2)
            .map(|l| format!("{l}\n"))
            .collect();
        let e = DumpReader::new(cut.as_bytes(), "t.dump")
            .next_frame()
            .and_then(|_| {
                let mut r = DumpReader::new(cut.as_bytes(), "t.dump");
                r.next_frame()?;
                r.next_frame()
            });
        let msg = e.unwrap_err().to_string();
        assert!(
            msg.contains("t.dump:20") && msg.contains("frame 2"),
            "{msg}"
        );
    }

    #[test]
    fn bounds_follow_lammps_convention() {
        let mut s = System::bidisperse(4, 0.5, 1).unwrap();
        s.shear_affinely(0.3);
        let mut out = String::new();
        write_frame(&mut out, &s, 7, None);
        let l = s.cell.side();
        let line = out.lines().nth(5).unwrap();
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(v, vec![0.0, l + s.cell.tilt(), s.cell.tilt()]);
        s.shear_affinely(-0.6);
        let mut out = String::new();
        write_frame(&mut out, &s, 7, None);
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

    /// Two frames of 4 atoms (`write_frame`: 9 header lines + 4 rows each; frame 2
    /// starts on line 14, its rows are lines 23..=26) with `edit` applied to the
    /// lines (0-based), and the error of reading them all.
    fn read_error(edit: impl FnOnce(&mut Vec<String>)) -> String {
        let mut s = System::bidisperse(4, 0.5, 2).unwrap();
        let mut out = String::new();
        write_frame(&mut out, &s, 0, None);
        s.shear_affinely(0.01);
        write_frame(&mut out, &s, 10, None);
        let mut lines: Vec<String> = out.lines().map(str::to_string).collect();
        edit(&mut lines);
        let text = lines.join("\n") + "\n";
        let mut r = DumpReader::new(text.as_bytes(), "e.dump");
        loop {
            match r.next_frame() {
                Ok(Some(_)) => continue,
                Ok(None) => panic!("accepted:\n{text}"),
                Err(e) => return e.to_string(),
            }
        }
    }

    /// Replaces the first token of line `k` (an atom row's id).
    fn set_id(lines: &mut [String], k: usize, id: &str) {
        let rest = lines[k].split_once(' ').unwrap().1.to_string();
        lines[k] = format!("{id} {rest}");
    }

    #[test]
    fn a_box_of_infinite_side_or_strain_is_named_on_its_y_line() {
        // Lines 6–7 are the x and y bounds of frame 1.
        let e = read_error(|l| {
            l[5] = "-1e308 1e308 0.0".into();
            l[6] = "-1e308 1e308 0.0".into();
        });
        assert!(
            e.contains("e.dump:7:") && e.contains("finite positive side"),
            "{e}"
        );
        // A finite side so small that the strain xy/L overflows.
        let e = read_error(|l| {
            l[5] = "-1e-3 1e-320 -1e-3".into();
            l[6] = "0.0 1e-320 0.0".into();
        });
        assert!(e.contains("e.dump:7:") && e.contains("strain"), "{e}");
    }

    #[test]
    fn repeated_id_is_named_on_its_second_row() {
        // Frame 2, id 3 (line 25) becomes 1 (line 23).
        let e = read_error(|l| set_id(l, 24, "1"));
        assert!(e.contains("e.dump:25:") && e.contains("frame 2: id"), "{e}");
        assert!(
            e.contains("atom id 1 appears twice (first on line 23)"),
            "{e}"
        );
    }

    #[test]
    fn id_outside_one_to_n_is_named_on_its_row() {
        for bad in ["999", "5", "0"] {
            let e = read_error(|l| set_id(l, 10, bad));
            assert!(e.contains("e.dump:11:") && e.contains("frame 1: id"), "{e}");
            assert!(
                e.contains(&format!("atom id {bad} is outside 1..=4")),
                "{e}"
            );
        }
        // Rows in any order are fine.
        let mut s = System::bidisperse(4, 0.5, 2).unwrap();
        s.shear_affinely(0.1);
        let mut out = String::new();
        write_frame(&mut out, &s, 0, None);
        let mut lines: Vec<&str> = out.lines().collect();
        lines[9..].reverse();
        let text = lines.join("\n") + "\n";
        let f = DumpReader::new(text.as_bytes(), "r.dump")
            .next_frame()
            .unwrap()
            .unwrap();
        assert_eq!(f.id, vec![4, 3, 2, 1]);
    }

    #[test]
    fn box_must_be_periodic_in_x_and_y() {
        for (flags, axis) in [
            ("ff pp pp", "`ff` in x"),
            ("pp fs pp", "`fs` in y"),
            ("mm mm pp", "`mm` in x"),
        ] {
            let e = read_error(|l| l[17] = format!("ITEM: BOX BOUNDS xy xz yz {flags}"));
            assert!(
                e.contains("e.dump:18:") && e.contains("frame 2: ITEM: BOX BOUNDS"),
                "{e}"
            );
            assert!(e.contains(axis) && e.contains("periodic x and y"), "{e}");
        }
        // Missing or extra flags, LAMMPS's general-triclinic `abc origin` form.
        for header in [
            "ITEM: BOX BOUNDS",
            "ITEM: BOX BOUNDS xy xz yz",
            "ITEM: BOX BOUNDS xy xz yz pp pp pp pp",
            "ITEM: BOX BOUNDS abc origin pp pp pp",
        ] {
            let e = read_error(|l| l[4] = header.to_string());
            assert!(e.contains("e.dump:5:") && e.contains("pp pp pp"), "{e}");
        }
        // z is not checked.
        let mut s = System::bidisperse(4, 0.5, 2).unwrap();
        s.shear_affinely(0.2);
        let mut out = String::new();
        write_frame(&mut out, &s, 0, None);
        let text = out.replace("pp pp pp", "pp pp fm");
        let f = DumpReader::new(text.as_bytes(), "z.dump")
            .next_frame()
            .unwrap()
            .unwrap();
        assert_eq!(f.tilt, s.cell.tilt());
    }

    #[test]
    fn bounds_lines_are_exact_and_two_dimensional() {
        // A tilt on an orthogonal header would be ignored: refused.
        let e = read_error(|l| l[4] = "ITEM: BOX BOUNDS pp pp pp".into());
        assert!(
            e.contains("e.dump:6:") && e.contains("expected 2 finite"),
            "{e}"
        );
        let e = read_error(|l| l[18].push_str(" 0.0"));
        assert!(
            e.contains("e.dump:19:") && e.contains("frame 2: x bounds`: expected 3 finite"),
            "{e}"
        );
        let e = read_error(|l| l[6] = "0.0 9 0.25".into());
        assert!(e.contains("e.dump:7:") && e.contains("xz = 0.25"), "{e}");
        let e = read_error(|l| l[7] = "-0.5 0.5 1e-3".into());
        assert!(e.contains("e.dump:8:") && e.contains("yz = 0.001"), "{e}");
        let e = read_error(|l| l[6] = "0.0 3.0 0.0".into());
        assert!(e.contains("e.dump:7:") && e.contains("square"), "{e}");
    }

    #[test]
    fn invalid_utf8_is_named_with_its_line_and_frame() {
        // One 0xff byte in frame 2: in an atom row (line 24, after `2 1 `), and
        // in its `ITEM: TIMESTEP` line (line 14: the frame is counted from its
        // first line on).
        let mut s = System::bidisperse(4, 0.5, 2).unwrap();
        let mut out = String::new();
        write_frame(&mut out, &s, 0, None);
        s.shear_affinely(0.01);
        write_frame(&mut out, &s, 10, None);
        for (line, col) in [(24usize, 5usize), (14, 1)] {
            let mut bytes = Vec::new();
            for (k, l) in out.lines().enumerate() {
                let mut l = l.as_bytes().to_vec();
                if k + 1 == line {
                    l.insert(col - 1, 0xff);
                }
                bytes.extend_from_slice(&l);
                bytes.push(b'\n');
            }
            let mut r = DumpReader::new(&bytes[..], "u.dump");
            r.next_frame().unwrap().unwrap();
            let e = r.next_frame().unwrap_err();
            assert!(matches!(e, Error::Parse { .. }), "{e:?}");
            let e = e.to_string();
            assert!(
                e.contains(&format!("u.dump:{line}:")) && e.contains("frame 2"),
                "{e}"
            );
            assert!(
                e.contains(&format!("invalid UTF-8 (byte 0xff at column {col})")),
                "{e}"
            );
        }
    }

    #[test]
    fn header_and_row_count_mismatches_name_their_lines() {
        let e = read_error(|l| l[8].push_str(" vx"));
        assert!(
            e.contains("e.dump:9:") && e.contains("column `vx` appears twice (columns 6 and 10)"),
            "{e}"
        );
        let e = read_error(|l| l[8].push_str(" c_extra"));
        assert!(
            e.contains("e.dump:10:")
                && e.contains("expected 10 columns (as named by ITEM: ATOMS on line 9), got 9"),
            "{e}"
        );
        // A count larger than the rows: the next frame's header is not a row, and
        // a huge count is not allocated up front.
        for count in ["5", "99999999999999999"] {
            let e = read_error(|l| l[3] = count.into());
            assert!(
                e.contains("e.dump:14:") && e.contains("frame 1: atom row"),
                "{e}"
            );
            assert!(e.contains("found `ITEM: TIMESTEP` where atom row 5"), "{e}");
            assert!(e.contains("NUMBER OF ATOMS (line 4)"), "{e}");
        }
    }
}
