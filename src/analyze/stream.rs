//! The frames of one or more LAMMPS text dumps as one trajectory (the "Input"
//! and "Strain" rules of [`super`]): rows sorted by id, positions relative to
//! `(xlo, ylo)`, the tilt unfolded into an accumulated strain, continuity
//! checked (same `N`, side and columns, `ITEM: TIME` in all frames or none,
//! timesteps in order), every error naming file, line and frame.

use crate::error::{Error, Result};
use crate::geometry::{ShearBox, Vec2};
use crate::io::dump::{DumpReader, Frame};
use std::cell::Cell;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::rc::Rc;

/// Where a frame starts: file, line of its `ITEM: TIMESTEP`, frame number in the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameOrigin {
    pub file: PathBuf,
    pub line: usize,
    pub frame: usize,
}

impl FrameOrigin {
    /// A parse error at this frame.
    pub fn error(&self, reason: impl Into<String>) -> Error {
        Error::Parse {
            file: self.file.clone(),
            line: self.line,
            field: format!("frame {}", self.frame),
            reason: reason.into(),
        }
    }
}

/// A frame ready for analysis: the frame as read with its rows sorted by id
/// (ids `1..=n`) and its positions relative to `(xlo, ylo)` (`frame.origin` is
/// then zero; positions are not wrapped), where it came from, and the
/// accumulated strain.
#[derive(Clone, Debug, PartialEq)]
pub struct Loaded {
    /// File, frame and line of the frame (for errors).
    pub origin: FrameOrigin,
    /// Accumulated (unfolded) strain; `frame.tilt` is the tilt as written.
    pub strain: f64,
    /// The frame, sorted and shifted.
    pub frame: Frame,
}

impl Loaded {
    /// The box of the frame.
    pub fn cell(&self) -> Result<ShearBox> {
        ShearBox::new(self.frame.side, self.strain)
    }
}

/// A `BufRead` that counts the bytes and newlines consumed (for the progress bar
/// and the line of a frame's start).
struct Counting<R> {
    inner: R,
    bytes: Rc<Cell<u64>>,
    lines: Rc<Cell<usize>>,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.bytes.set(self.bytes.get() + n as u64);
        let nl = buf[..n].iter().filter(|&&b| b == b'\n').count();
        self.lines.set(self.lines.get() + nl);
        Ok(n)
    }
}

impl<R: BufRead> BufRead for Counting<R> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        self.inner.fill_buf()
    }

    fn consume(&mut self, amt: usize) {
        // The buffer is already filled: this `fill_buf` does no I/O.
        let nl = match self.inner.fill_buf() {
            Ok(b) => b[..amt.min(b.len())]
                .iter()
                .filter(|&&c| c == b'\n')
                .count(),
            Err(_) => 0,
        };
        self.lines.set(self.lines.get() + nl);
        self.bytes.set(self.bytes.get() + amt as u64);
        self.inner.consume(amt);
    }
}

type Reader = DumpReader<Counting<BufReader<std::fs::File>>>;

/// State of the previous accepted frame (continuity checks, unfolding).
#[derive(Clone, Debug)]
struct Previous {
    timestep: u64,
    tilt: f64,
    strain: f64,
    side: f64,
}

/// The frames of several dump files as one trajectory (the rules of [`super`]).
pub struct FrameStream {
    files: Vec<PathBuf>,
    next_file: usize,
    reader: Option<Reader>,
    frame_in_file: usize,
    lines: Rc<Cell<usize>>,
    bytes_done: u64,
    bytes: Rc<Cell<u64>>,
    strict: bool,
    /// Atoms of the first frame.
    atoms: Option<usize>,
    /// Columns of the first frame, its file and `ITEM: ATOMS` line.
    columns: Option<(Columns, PathBuf, usize)>,
    /// Whether the first frame has `ITEM: TIME`.
    timed: Option<bool>,
    prev: Option<Previous>,
    /// Frames accepted so far.
    pub frames: u64,
    /// Repeated frames skipped at file boundaries.
    pub skipped: u64,
}

impl FrameStream {
    /// A stream over `files`; `strict`: timesteps must increase (MD), else they
    /// must not decrease (QS).
    pub fn new(files: &[PathBuf], strict: bool) -> Result<Self> {
        if files.is_empty() {
            return Err(Error::param("dump files", 0, "give at least one dump"));
        }
        Ok(Self {
            files: files.to_vec(),
            next_file: 0,
            reader: None,
            frame_in_file: 0,
            lines: Rc::new(Cell::new(0)),
            bytes_done: 0,
            bytes: Rc::new(Cell::new(0)),
            strict,
            atoms: None,
            columns: None,
            timed: None,
            prev: None,
            frames: 0,
            skipped: 0,
        })
    }

    /// The files, for errors about the trajectory as a whole: `a.dump`, or
    /// `a.dump … c.dump (3 files)`.
    pub fn describe(&self) -> String {
        match self.files.as_slice() {
            [one] => one.display().to_string(),
            [a, .., b] => format!(
                "{} … {} ({} files)",
                a.display(),
                b.display(),
                self.files.len()
            ),
            [] => String::new(),
        }
    }

    /// Bytes read so far, over all files.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_done + self.bytes.get()
    }

    fn current_file(&self) -> &Path {
        &self.files[self.next_file - 1]
    }

    /// The next frame of the trajectory, `None` at the end of the last file.
    pub fn next_frame(&mut self) -> Result<Option<Loaded>> {
        loop {
            if self.reader.is_none() {
                if self.next_file == self.files.len() {
                    return Ok(None);
                }
                let path = self.files[self.next_file].clone();
                let file = std::fs::File::open(&path).map_err(|e| Error::io(&path, e))?;
                self.bytes_done += self.bytes.get();
                self.bytes = Rc::new(Cell::new(0));
                self.lines = Rc::new(Cell::new(0));
                let counting = Counting {
                    inner: BufReader::with_capacity(1 << 16, file),
                    bytes: self.bytes.clone(),
                    lines: self.lines.clone(),
                };
                self.reader = Some(DumpReader::new(counting, &path));
                self.next_file += 1;
                self.frame_in_file = 0;
            }
            let start_line = self.lines.get() + 1;
            let next = self.reader.as_mut().expect("open reader").next_frame()?;
            let Some(frame) = next else {
                if self.frame_in_file == 0 {
                    return Err(Error::Parse {
                        file: self.current_file().to_path_buf(),
                        line: self.lines.get(),
                        field: "file".into(),
                        reason: "contains no frame".into(),
                    });
                }
                self.reader = None;
                continue;
            };
            self.frame_in_file += 1;
            let origin = FrameOrigin {
                file: self.current_file().to_path_buf(),
                line: start_line,
                frame: self.frame_in_file,
            };
            if let Some(p) = &self.prev {
                let ts = frame.timestep;
                if self.strict && ts == p.timestep && self.frame_in_file == 1 {
                    // A restarted run repeats its first frame: skip it.
                    self.skipped += 1;
                    continue;
                }
                if ts < p.timestep || (self.strict && ts == p.timestep) {
                    return Err(origin.error(format!(
                        "timestep {ts} does not {} the previous frame's ({}): give the files in trajectory order (e.g. `ls -v`)",
                        if self.strict { "follow" } else { "come at or after" },
                        p.timestep
                    )));
                }
            }
            return self.accept(frame, origin).map(Some);
        }
    }

    fn accept(&mut self, f: Frame, origin: FrameOrigin) -> Result<Loaded> {
        let n = f.id.len();
        if n == 0 {
            return Err(origin.error("the frame has no atoms"));
        }
        // The reader guarantees ids exactly 1..=n (each once, any row order), so
        // sorting gives the id order and equal counts mean equal id sets.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_unstable_by_key(|&k| f.id[k]);
        let id: Vec<u64> = order.iter().map(|&k| f.id[k]).collect();
        debug_assert!(id.iter().zip(1..).all(|(&a, b)| a == b), "ids 1..=n");
        match self.atoms {
            None => self.atoms = Some(n),
            Some(first) if first != n => {
                return Err(origin.error(format!("{n} atoms, the first frame had {first}")));
            }
            Some(_) => {}
        }
        let cols = Columns::of(&f);
        match &self.columns {
            None => self.columns = Some((cols, origin.file.clone(), f.atoms_line)),
            Some((first, file, line)) if *first != cols => {
                return Err(Error::Parse {
                    file: origin.file.clone(),
                    line: f.atoms_line,
                    field: format!("frame {}: ITEM: ATOMS", origin.frame),
                    reason: format!(
                        "the columns differ from the first frame's ({}:{line}): {}; every frame must have the same columns (`type`, `x y` or `xu yu`, `vx vy`, `radius`)",
                        file.display(),
                        first.difference(&cols)
                    ),
                });
            }
            Some(_) => {}
        }
        let timed = f.time.is_some();
        match self.timed {
            None => self.timed = Some(timed),
            Some(first) if first != timed => {
                return Err(origin.error(format!(
                    "the frame {} ITEM: TIME and the first frame {}: every frame must be timed alike",
                    if timed { "has" } else { "has no" },
                    if first { "has one" } else { "has none" }
                )));
            }
            Some(_) => {}
        }
        let side = f.side;
        let strain = match &self.prev {
            None => f.tilt / side,
            Some(p) => {
                if (side - p.side).abs() > 1e-9 * p.side {
                    return Err(origin.error(format!(
                        "box side {side} differs from the previous frame's {}: the box must keep its size",
                        p.side
                    )));
                }
                p.strain + unfold((f.tilt - p.tilt) / side)
            }
        };
        self.prev = Some(Previous {
            timestep: f.timestep,
            tilt: f.tilt,
            strain,
            side,
        });
        self.frames += 1;
        let o = f.origin;
        let pick = |v: &[Vec2]| -> Vec<Vec2> { order.iter().map(|&k| v[k]).collect() };
        let frame = Frame {
            timestep: f.timestep,
            time: f.time,
            side,
            tilt: f.tilt,
            origin: Vec2::zeros(),
            kind: order.iter().map(|&k| f.kind[k]).collect(),
            has_type: f.has_type,
            atoms_line: f.atoms_line,
            pos: order.iter().map(|&k| f.pos[k] - o).collect(),
            unwrapped: f.unwrapped,
            vel: f.vel.as_deref().map(pick),
            radius: f
                .radius
                .as_ref()
                .map(|r| order.iter().map(|&k| r[k]).collect()),
            id,
        };
        Ok(Loaded {
            origin,
            strain,
            frame,
        })
    }
}

/// Which of the columns the analysis reads a frame has (the same in every frame:
/// a `radius` column that later frames drop would leave them without energy and
/// stress, not with an error).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Columns {
    kind: bool,
    unwrapped: bool,
    vel: bool,
    radius: bool,
}

impl Columns {
    fn of(f: &Frame) -> Self {
        Self {
            kind: f.has_type,
            unwrapped: f.unwrapped,
            vel: f.vel.is_some(),
            radius: f.radius.is_some(),
        }
    }

    /// What `now` lacks or adds relative to `self`, e.g. `` `radius` missing ``.
    fn difference(&self, now: &Self) -> String {
        let mut parts = Vec::new();
        for (name, a, b) in [
            ("`type`", self.kind, now.kind),
            ("`vx vy`", self.vel, now.vel),
            ("`radius`", self.radius, now.radius),
        ] {
            if a != b {
                parts.push(format!("{name} {}", if a { "missing" } else { "added" }));
            }
        }
        if self.unwrapped != now.unwrapped {
            let name = |u: bool| if u { "`xu yu`" } else { "`x y`" };
            parts.push(format!(
                "{} instead of {}",
                name(now.unwrapped),
                name(self.unwrapped)
            ));
        }
        parts.join(", ")
    }
}

/// The strain increment of a tilt change `δ = Δxy/L` with flips removed:
/// `δ − round(δ)` ([`super`]: exact for increments below ½).
pub fn unfold(delta: f64) -> f64 {
    delta - delta.round()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unfold_removes_flips() {
        assert_eq!(unfold(0.01), 0.01);
        assert!((unfold(0.01 - 1.0) - 0.01).abs() < 1e-15);
        assert!((unfold(-0.01 + 1.0) + 0.01).abs() < 1e-15);
        assert!((unfold(0.3) - 0.3).abs() < 1e-15);
        assert!((unfold(0.7) + 0.3).abs() < 1e-15, "ambiguous beyond ½");
    }

    #[test]
    fn counting_reader_counts_consumed_lines() {
        let bytes = Rc::new(Cell::new(0));
        let lines = Rc::new(Cell::new(0));
        let mut r = Counting {
            inner: BufReader::with_capacity(4, &b"ab\ncd\n\nef"[..]),
            bytes: bytes.clone(),
            lines: lines.clone(),
        };
        let mut s = String::new();
        r.read_line(&mut s).unwrap();
        assert_eq!((lines.get(), bytes.get()), (1, 3));
        r.read_line(&mut s).unwrap();
        r.read_line(&mut s).unwrap();
        assert_eq!((lines.get(), bytes.get()), (3, 7));
        r.read_line(&mut s).unwrap();
        assert_eq!((lines.get(), bytes.get()), (3, 9));
    }
}
