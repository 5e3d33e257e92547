//! LAMMPS text dumps (`dump custom`) with a triclinic box, written as LAMMPS does.
//!
//! Contract: `ITEM: BOX BOUNDS xy xz yz pp pp pp` with the *bounding-box* convention
//! `xlo_bound = xlo + min(0, xy)`, `xhi_bound = xhi + max(0, xy)` (xz = yz = 0 in
//! 2D), the folded tilt, columns `id type x y z vx vy vz radius`, rows ordered by
//! id. Positions are jamflow's (wrapped into `[0, L)²`, equivalent to LAMMPS's
//! parallelogram modulo the lattice). Floats in shortest round-trip form.
//!
//! [`DumpReader`] streams frames from any `BufRead` (memory independent of the
//! number of frames). It accepts orthogonal and triclinic bounds, columns in any
//! order among `id type x y xu yu vx vy radius …`, and reports malformed or
//! truncated input as an error naming the frame (1-based), line and field.

use crate::error::{Error, Result};
use crate::geometry::{ShearBox, Vec2};
use crate::io::exact;
use crate::system::System;
use std::fmt::Write as _;
use std::io::BufRead;
use std::path::PathBuf;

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

/// One frame read from a dump.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// `ITEM: TIMESTEP` value.
    pub timestep: u64,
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
    buf: String,
}

impl<R: BufRead> DumpReader<R> {
    /// A reader over `input`; `file` names it in errors.
    pub fn new(input: R, file: impl Into<PathBuf>) -> Self {
        Self {
            input,
            file: file.into(),
            line: 0,
            frame: 0,
            buf: String::new(),
        }
    }

    fn err(&self, field: &str, reason: impl Into<String>) -> Error {
        Error::Parse {
            file: self.file.clone(),
            line: self.line,
            field: format!("frame {}: {field}", self.frame),
            reason: reason.into(),
        }
    }

    /// Next line (trimmed), `None` at end of input.
    fn next_line(&mut self) -> Result<Option<&str>> {
        self.buf.clear();
        let n = self
            .input
            .read_line(&mut self.buf)
            .map_err(|e| Error::io(self.file.clone(), e))?;
        if n == 0 {
            return Ok(None);
        }
        self.line += 1;
        Ok(Some(self.buf.trim()))
    }

    fn expect_line(&mut self, what: &str) -> Result<String> {
        match self.next_line()? {
            Some(l) => Ok(l.to_string()),
            None => Err(self.err(what, "unexpected end of file (truncated frame)")),
        }
    }

    fn numbers(&self, line: &str, what: &str, min: usize) -> Result<Vec<f64>> {
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|t| {
                t.parse::<f64>()
                    .map_err(|_| self.err(what, format!("`{t}` is not a number")))
            })
            .collect::<Result<_>>()?;
        if v.len() < min || v.iter().any(|x| !x.is_finite()) {
            return Err(self.err(what, format!("expected {min} finite numbers in `{line}`")));
        }
        Ok(v)
    }

    /// Reads the next frame; `Ok(None)` at a clean end of input.
    pub fn next_frame(&mut self) -> Result<Option<Frame>> {
        let first = loop {
            match self.next_line()? {
                None => return Ok(None),
                Some("") => continue,
                Some(l) => break l.to_string(),
            }
        };
        self.frame += 1;
        if first != "ITEM: TIMESTEP" {
            return Err(self.err(
                "ITEM: TIMESTEP",
                format!("expected `ITEM: TIMESTEP`, found `{first}`"),
            ));
        }
        let l = self.expect_line("timestep")?;
        let timestep = l
            .parse::<u64>()
            .map_err(|_| self.err("timestep", format!("`{l}` is not a step number")))?;
        let l = self.expect_line("ITEM: NUMBER OF ATOMS")?;
        if l != "ITEM: NUMBER OF ATOMS" {
            return Err(self.err("ITEM: NUMBER OF ATOMS", format!("found `{l}`")));
        }
        let l = self.expect_line("number of atoms")?;
        let n = l
            .parse::<usize>()
            .map_err(|_| self.err("number of atoms", format!("`{l}` is not a count")))?;
        let l = self.expect_line("ITEM: BOX BOUNDS")?;
        if !l.starts_with("ITEM: BOX BOUNDS") {
            return Err(self.err("ITEM: BOX BOUNDS", format!("found `{l}`")));
        }
        let triclinic = l.contains("xy");
        let want = if triclinic { 3 } else { 2 };
        let lx = self.expect_line("x bounds")?;
        let bx = self.numbers(&lx, "x bounds", want)?;
        let ly = self.expect_line("y bounds")?;
        let by = self.numbers(&ly, "y bounds", want)?;
        let lz = self.expect_line("z bounds")?;
        self.numbers(&lz, "z bounds", want)?;
        let tilt = if triclinic { bx[2] } else { 0.0 };
        // Undo the bounding-box convention: xlo = xlo_bound − min(0, xy), xhi = xhi_bound − max(0, xy).
        let xlo = bx[0] - tilt.min(0.0);
        let xhi = bx[1] - tilt.max(0.0);
        let side = xhi - xlo;
        if !(side > 0.0) || ((by[1] - by[0]) - side).abs() > 1e-9 * side {
            return Err(self.err(
                "box bounds",
                format!("box must be square, got {side} × {}", by[1] - by[0]),
            ));
        }
        let l = self.expect_line("ITEM: ATOMS")?;
        let cols: Vec<String> = match l.strip_prefix("ITEM: ATOMS") {
            Some(c) => c.split_whitespace().map(str::to_string).collect(),
            None => return Err(self.err("ITEM: ATOMS", format!("found `{l}`"))),
        };
        let col = |name: &str| cols.iter().position(|c| c == name);
        let (ix, iy, unwrapped) = match (col("x"), col("y"), col("xu"), col("yu")) {
            (_, _, Some(a), Some(b)) => (a, b, true),
            (Some(a), Some(b), _, _) => (a, b, false),
            _ => return Err(self.err("ITEM: ATOMS", "needs columns `x y` or `xu yu`")),
        };
        let id_col = col("id").ok_or_else(|| self.err("ITEM: ATOMS", "needs an `id` column"))?;
        let (ty, vx, vy, rad) = (col("type"), col("vx"), col("vy"), col("radius"));
        let mut f = Frame {
            timestep,
            side,
            tilt,
            origin: Vec2::new(xlo, by[0]),
            id: Vec::with_capacity(n),
            kind: Vec::with_capacity(n),
            pos: Vec::with_capacity(n),
            unwrapped,
            vel: (vx.is_some() && vy.is_some()).then(|| Vec::with_capacity(n)),
            radius: rad.map(|_| Vec::with_capacity(n)),
        };
        for _ in 0..n {
            let l = self.expect_line("atom row")?;
            let t: Vec<&str> = l.split_whitespace().collect();
            if t.len() != cols.len() {
                return Err(self.err(
                    "atom row",
                    format!("expected {} columns, got {}", cols.len(), t.len()),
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
            let id = t[id_col]
                .parse::<u64>()
                .map_err(|_| self.err("id", format!("`{}` is not an id", t[id_col])))?;
            f.id.push(id);
            f.kind.push(match ty {
                Some(k) => t[k]
                    .parse::<u32>()
                    .map_err(|_| self.err("type", format!("`{}` is not a type", t[k])))?,
                None => 0,
            });
            f.pos.push(Vec2::new(num(ix, "x")?, num(iy, "y")?));
            if let (Some(v), Some(a), Some(b)) = (f.vel.as_mut(), vx, vy) {
                v.push(Vec2::new(num(a, "vx")?, num(b, "vy")?));
            }
            if let (Some(r), Some(k)) = (f.radius.as_mut(), rad) {
                r.push(num(k, "radius")?);
            }
        }
        Ok(Some(f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_through_reader() {
        let mut s = System::bidisperse(6, 0.7, 9).unwrap();
        s.shear_affinely(-0.37);
        s.vel[2] = Vec2::new(0.25, -1e-30);
        let mut out = String::new();
        write_frame(&mut out, &s, 3);
        write_frame(&mut out, &s, 4);
        let mut r = DumpReader::new(out.as_bytes(), "mem.dump");
        let f = r.next_frame().unwrap().unwrap();
        assert_eq!(f.timestep, 3);
        assert_eq!(f.side, s.cell.side());
        assert_eq!(f.tilt, s.cell.tilt());
        assert_eq!(f.pos, s.pos);
        assert_eq!(f.vel.as_ref().unwrap(), &s.vel);
        assert_eq!(f.radius.as_ref().unwrap(), &s.radius);
        assert_eq!(r.next_frame().unwrap().unwrap().timestep, 4);
        assert!(r.next_frame().unwrap().is_none());
    }

    #[test]
    fn truncated_dump_names_frame_and_line() {
        let s = System::bidisperse(4, 0.7, 9).unwrap();
        let mut out = String::new();
        write_frame(&mut out, &s, 0);
        write_frame(&mut out, &s, 1);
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
