//! Observables of LAMMPS text dumps, computed by the same observer code as
//! jamflow's own runs (`jamflow analyze`): MD frames go through
//! [`crate::observe::Observer::observe_state`], QS steps through
//! [`crate::qs::observe::QsObserver::observe`].
//!
//! # Input
//! - One or more text dumps ([`crate::io::dump::DumpReader`]), read frame by frame:
//!   several files are consecutive parts of one trajectory. A fixed number of
//!   frames is held at a time (the first, the current one and one of look-ahead),
//!   so memory does not depend on the number of frames.
//! - Orthogonal or triclinic boxes (bounding-box convention undone by the
//!   reader), periodic in x and y (`pp`), square, of fixed side; columns in any
//!   order; rows in any order (they are sorted by id); atom ids exactly `1..=N`,
//!   each once, with the same `N` in every frame (the reader names the row of an
//!   id outside `1..=N` or repeated).
//! - Coordinates `x y` (wrapped, as LAMMPS leaves them: an atom may sit slightly
//!   outside the box between neighbour rebuilds) or unwrapped `xu yu`. Image flags
//!   (`ix iy`) are accepted and not needed: everything that compares positions goes
//!   through the minimum image. Positions are taken relative to `(xlo, ylo)`, so
//!   `y − y_lo` is the height in the streaming profile.
//! - Radii: a `radius` column, else a data file (`--data`, matched by atom id;
//!   types are checked against it when the dump has a `type` column).
//! - Timesteps must increase from frame to frame (MD; a frame that repeats the
//!   previous timestep at the start of a new file, as a restarted LAMMPS run
//!   writes, is skipped) or not decrease (QS: a minimisation may take no
//!   iteration). Out-of-order files are an error (use `ls -v` for numbered files).
//! - Every input error names the file, the line and the frame; nothing is written
//!   unless the whole input was read.
//!
//! # Strain
//! The tilt of consecutive frames is unfolded: with `δ = (xy_k − xy_{k−1})/L`, the
//! strain increment is `δ − round(δ)` (a LAMMPS flip changes `xy` by `±L`). This is
//! exact as long as the strain between two frames is below ½ in magnitude (MD:
//! `|γ̇| dt K < ½` for a dump every `K` steps; QS: `|γ0| < ½`). The accumulated
//! strain starts at `xy_1/L`.
//!
//! # MD mode (`Mode::Md`, drag model `F = −ζ c|c|^(ν−1)`)
//! - Rate `γ̇`: given, or inferred as `(strain per timestep)/dt` from the first two
//!   frames (`dt` given, default 0.05 as in `jamflow md` and `export-lammps`); the
//!   inference is checked on every later pair of frames (relative 10⁻⁶) and fails
//!   with an error naming the frame when the strain per step changes (then give
//!   the rate).
//! - Per frame: `c_i = v_i − γ̇ (y_i − y_lo) x̂` with the dumped `y` (wrapped input:
//!   the `y` that matches LAMMPS's `remap v` velocity, and the position LAMMPS's
//!   forces saw). Unwrapped input is first wrapped into the dumped box; that is
//!   exact for atoms inside the box, while an atom that LAMMPS had not yet
//!   re-wrapped (between rebuilds, within one skin of `y_lo`/`y_hi`) gets `c_x` off
//!   by `∓γ̇L` and its position off by `γ̇L dt` in the force box below; `c_y`,
//!   hence `P(Δ_y)` and `⟨Δ_y²⟩`, never depends on positions. Prefer `x y` for MD.
//! - `Δ = c/γ̇`: `P(Δ_y)`, `⟨Δ_y²⟩`, `⟨|Δ|^(1+ν)⟩`, `⟨|Δ|²⟩` over every analysed frame;
//!   kinetic stress `−(1/A)Σ c_x c_y`, `K_pec`, drag power
//!   `Γ = (ζ/A) Σ|c_i|^(1+ν)` at the dumped (full-step) velocities (jamflow's own
//!   `dissipation` is the applied power at half-step velocities: equal in the mean
//!   up to `O(dt)`).
//! - With radii: the exact harmonic energy, the elastic virial `W_ab = Σ r_ij,a
//!   f_ij,b` ([`crate::potential::evaluate`], exact for this model: no forces need
//!   to be dumped), `Z`, the largest overlap. They are evaluated in the box the
//!   dumped step's forces saw, strain `γ − δγ` with `δγ` the strain per timestep
//!   of the interval ending at the frame (from the tilts; `γ̇ dt` for a single
//!   frame): LAMMPS and jamflow compute the forces of a step before `fix deform`
//!   advances the tilt, and dump after it ([`crate::observe::Sample::force_strain`]).
//!   This reproduces LAMMPS's `compute pressure NULL virial` and jamflow's `Sample`
//!   at the dumped steps to rounding; in the dumped box instead, pairs across
//!   `y = L` would be displaced by `γ̇L dt`, comparable to the overlaps at small
//!   rates (a 10 % bias of `σ_el` at φ = 0.80, γ̇ = 10⁻³, dt = 0.05). Hence
//!   `σ = σ_el + σ_kin` and `η = ⟨σ⟩/γ̇^ν`, sampled at the dumped frames.
//!   Without radii these keys are left out of the summary.
//! - Not available from dumps, left out: the energy ledger, list builds.
//!
//! # QS mode (`Mode::Qs`)
//! Consecutive frames `b`, `a` are the states before and after one QS step (e.g.
//! the `post` dumps of `export-lammps … qs`, or `jamflow qs` configurations):
//! - `γ0` = the unfolded strain increment between them (must be non-zero);
//! - affine move `r_i' = r_i,b + γ0 (y_i,b − y_lo) x̂` in the box of `a`;
//! - `Δ_i = mic_a(r_i,a − r_i')/γ0`, `mic_a` the minimum image in the box of `a`.
//!   Exact when the true non-affine displacement `γ0|Δ_i|` of the step is below
//!   `L/2` (the minimum image is exact for separations below `L/2`,
//!   [`crate::geometry`]), i.e. `|Δ_i| < L/(2|γ0|)`; independent of wrapping, image
//!   flags and flips (a re-imaged atom moves by a lattice vector);
//! - `η_QS(ν)`, `η_QS,LF` with the pair set of [`crate::qs::lf_pair_set`] on the
//!   affine configuration `r'` (`--lf-gap`), `⟨Δ_y²⟩`, `Z` after the affine move and
//!   after the step, the exact harmonic energies; the minimiser's bookkeeping
//!   (stop reasons, evaluations) is not in a dump and is left out.

use crate::dynamics::Dissipation;
use crate::error::{Error, Result};
use crate::geometry::{ShearBox, Vec2};
use crate::io::dump::{DumpReader, Frame};
use crate::minimize::{Outcome, Stop};
use crate::neighbors::{Method, NeighborList};
use crate::observe::{
    Histogram, HistogramSpec, LedgerSummary, ObserveConfig, Observer, RunFacts, Sample,
};
use crate::potential::{evaluate, Evaluation, Harmonic};
use crate::qs::observe::{QsObserveConfig, QsObserver};
use crate::qs::{lf_pair_set, LfPairs, StepRecord, StepResult};
use crate::system::System;
use serde::Serialize;
use std::cell::Cell;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::rc::Rc;

/// Default time step for the rate inference (that of `jamflow md`).
pub const DEFAULT_DT: f64 = 0.05;

/// Relative tolerance of the strain-per-step consistency check.
pub const RATE_TOLERANCE: f64 = 1e-6;

/// Skin of the QS pair lists (that of [`crate::qs::QsParams::default`]).
const QS_SKIN: f64 = 0.05;

/// What the frames are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// MD trajectory (positions and lab-frame velocities).
    Md,
    /// One frame per QS step.
    Qs,
}

/// Options of an analysis.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    pub mode: Mode,
    /// Shear rate (MD); `None`: inferred from the tilt.
    pub rate: Option<f64>,
    /// Time step for the rate inference (`None`: [`DEFAULT_DT`]).
    pub dt: Option<f64>,
    /// Friction coefficient ζ (MD: Γ; QS: η_QS).
    pub zeta: f64,
    /// MD: the drag exponent (one value); QS: the exponents of `η_QS(ν)`.
    pub nus: Vec<f64>,
    /// Frames dropped at the start (MD: not averaged; QS: the first step used
    /// is between frames `K+1` and `K+2`).
    pub transient_frames: usize,
    /// LF pair set (QS).
    pub lf_pairs: LfPairs,
    /// Binning of `P(Δ_y)`.
    pub histogram: HistogramSpec,
}

impl Options {
    /// Defaults for `mode` (ν = 1 for MD, 2/3, 1, 4/3 for QS, ζ = 1).
    pub fn new(mode: Mode) -> Self {
        Self {
            mode,
            rate: None,
            dt: None,
            zeta: 1.0,
            nus: match mode {
                Mode::Md => vec![1.0],
                Mode::Qs => QsObserveConfig::default().nus,
            },
            transient_frames: 0,
            lf_pairs: LfPairs::Overlap,
            histogram: HistogramSpec::default(),
        }
    }

    /// Checks the options on their own (before any file is read): finite values,
    /// one ν in MD, and no option the mode would ignore (`lf_pairs` other than
    /// [`LfPairs::Overlap`] in MD; `rate`, `dt` in QS).
    pub fn validate(&self) -> Result<()> {
        if let Some(r) = self.rate {
            if !(r.is_finite() && r != 0.0) {
                return Err(Error::param("rate", r, "must be finite and non-zero"));
            }
        }
        if let Some(dt) = self.dt {
            if !(dt.is_finite() && dt > 0.0) {
                return Err(Error::param("dt", dt, "must be finite and positive"));
            }
        }
        if !(self.zeta.is_finite() && self.zeta >= 0.0) {
            return Err(Error::param("zeta", self.zeta, "must be finite and ≥ 0"));
        }
        for &nu in &self.nus {
            crate::dynamics::check_nu(nu)?;
        }
        if self.mode == Mode::Md && self.nus.len() != 1 {
            return Err(Error::param(
                "nu",
                format!("{:?}", self.nus),
                "MD mode takes exactly one drag exponent",
            ));
        }
        if self.mode == Mode::Qs && self.nus.is_empty() {
            return Err(Error::param("nu", "[]", "QS mode needs at least one ν"));
        }
        let h = self.lf_pairs.gap();
        if !(h.is_finite() && h >= 0.0) {
            return Err(Error::param("lf gap", h, "must be finite and ≥ 0"));
        }
        match self.mode {
            Mode::Md => {
                if let LfPairs::Gap(h) = self.lf_pairs {
                    return Err(Error::param(
                        "lf gap",
                        h,
                        "--lf-gap is only for QS mode (the pair set of η_QS,LF); MD mode has no LF pair set",
                    ));
                }
                if let Some(r) = self.rate {
                    crate::observe::viscosity_scale(r, self.nus[0], "--rate")?;
                }
            }
            Mode::Qs => {
                if let Some(r) = self.rate {
                    return Err(Error::param(
                        "rate",
                        r,
                        "--rate is only for MD mode; QS mode takes its strain steps from the tilts",
                    ));
                }
                if let Some(dt) = self.dt {
                    return Err(Error::param(
                        "dt",
                        dt,
                        "--dt is only for MD mode (time and rate inference); QS steps have no time step",
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Per-particle constants from a data file, indexed by `id − 1`.
#[derive(Clone, Debug, PartialEq)]
pub struct Particles {
    /// Where they came from (named in errors and the summary).
    pub source: PathBuf,
    pub radius: Vec<f64>,
    pub kind: Vec<u32>,
}

impl Particles {
    /// The radii and types of a data file's system (particle `i` has id `i + 1`).
    pub fn from_system(sys: &System, source: impl Into<PathBuf>) -> Self {
        Self {
            source: source.into(),
            radius: sys.radius.clone(),
            kind: sys.kind.clone(),
        }
    }
}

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

/// A frame ready for analysis: rows sorted by id, positions relative to
/// `(xlo, ylo)` (not wrapped), the accumulated strain.
#[derive(Clone, Debug, PartialEq)]
pub struct Loaded {
    pub origin: FrameOrigin,
    pub timestep: u64,
    pub side: f64,
    /// Accumulated (unfolded) strain.
    pub strain: f64,
    pub id: Vec<u64>,
    pub kind: Vec<u32>,
    pub pos: Vec<Vec2>,
    pub unwrapped: bool,
    pub vel: Option<Vec<Vec2>>,
    pub radius: Option<Vec<f64>>,
}

impl Loaded {
    /// The box of the frame.
    pub fn cell(&self) -> Result<ShearBox> {
        ShearBox::new(self.side, self.strain)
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

/// The frames of several dump files as one trajectory (module doc).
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
        Ok(Loaded {
            origin,
            timestep: f.timestep,
            side,
            strain,
            kind: order.iter().map(|&k| f.kind[k]).collect(),
            pos: order.iter().map(|&k| f.pos[k] - o).collect(),
            unwrapped: f.unwrapped,
            vel: f.vel.as_deref().map(pick),
            radius: f
                .radius
                .as_ref()
                .map(|r| order.iter().map(|&k| r[k]).collect()),
            id,
        })
    }
}

/// The strain increment of a tilt change `δ = Δxy/L` with flips removed:
/// `δ − round(δ)` (module doc: exact for increments below ½).
pub fn unfold(delta: f64) -> f64 {
    delta - delta.round()
}

/// Radii and types of a frame: from its `radius` column, else from `particles`.
fn radii_of(f: &Loaded, particles: Option<&Particles>) -> Result<Option<(Vec<f64>, Vec<u32>)>> {
    if let Some(r) = &f.radius {
        if let Some(k) = r.iter().position(|&x| x.is_nan() || x <= 0.0) {
            return Err(f
                .origin
                .error(format!("atom id {} has radius {}", f.id[k], r[k])));
        }
        let kind = f.kind.iter().map(|&k| k.max(1)).collect();
        return Ok(Some((r.clone(), kind)));
    }
    let Some(p) = particles else { return Ok(None) };
    if p.radius.len() != f.id.len() {
        return Err(f.origin.error(format!(
            "{} atoms, the data file {} has {}",
            f.id.len(),
            p.source.display(),
            p.radius.len()
        )));
    }
    let mut radius = Vec::with_capacity(f.id.len());
    let mut kind = Vec::with_capacity(f.id.len());
    for (k, &id) in f.id.iter().enumerate() {
        let i = (id as usize).wrapping_sub(1);
        if id == 0 || i >= p.radius.len() {
            return Err(f.origin.error(format!(
                "atom id {id} is not in the data file {} (ids 1..={})",
                p.source.display(),
                p.radius.len()
            )));
        }
        if f.kind[k] != 0 && f.kind[k] != p.kind[i] {
            return Err(f.origin.error(format!(
                "atom id {id} has type {} in the dump but {} in the data file {}",
                f.kind[k],
                p.kind[i],
                p.source.display()
            )));
        }
        radius.push(p.radius[i]);
        kind.push(p.kind[i]);
    }
    Ok(Some((radius, kind)))
}

/// A system of the frame's positions (wrapped by [`System::new`]) in `cell`; a
/// refusal (e.g. a coordinate f64 cannot wrap) names the frame.
fn system_at(
    origin: &FrameOrigin,
    cell: ShearBox,
    pos: Vec<Vec2>,
    radius: &[f64],
    kind: &[u32],
) -> Result<System> {
    let n = pos.len();
    System::new(
        cell,
        pos,
        vec![Vec2::zeros(); n],
        radius.to_vec(),
        kind.to_vec(),
    )
    .map_err(|e| origin.error(e.to_string()))
}

/// Energy, forces, virial, contacts of `sys` (exact harmonic pair sum).
fn pair_sum(sys: &System, skin: f64) -> Result<Evaluation> {
    let list = NeighborList::new(sys, Method::Auto { skin })?;
    Ok(evaluate(sys, list.pairs(), Harmonic::default(), false))
}

/// Where the analysis came from (the `analyze` object of `summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Provenance {
    pub mode: Mode,
    pub files: Vec<String>,
    /// Frames read (after skipping repeated ones).
    pub frames: u64,
    /// Frames skipped because they repeated the previous timestep at a file start.
    pub repeated_frames_skipped: u64,
    pub transient_frames: usize,
    /// Frames (MD) or steps (QS) averaged.
    pub samples: u64,
    pub first_timestep: Option<u64>,
    pub last_timestep: Option<u64>,
    /// `x y` or `xu yu`.
    pub coordinates: String,
    /// Where the radii came from.
    pub radii: String,
    /// `--rate` or `inferred`.
    pub rate_source: Option<String>,
    /// Strain per timestep of the first two frames (MD).
    pub strain_per_step: Option<f64>,
    /// Time step used for the inference (MD).
    pub dt: Option<f64>,
    /// Smallest and largest QS strain step.
    pub gamma0_min: Option<f64>,
    pub gamma0_max: Option<f64>,
    /// The validity bound of the QS displacements, `L/(2|γ0|)` (largest `|Δ|`
    /// that the minimum image recovers).
    pub delta_bound: Option<f64>,
    /// Largest `|Δ_i|` seen (QS).
    pub delta_max: Option<f64>,
}

/// The result of an analysis: `summary.json` and the histogram.
#[derive(Clone, Debug)]
pub struct Analysis {
    /// The summary document (keys of `jamflow md`/`jamflow qs` where they coincide,
    /// plus `analyze`: the [`Provenance`]).
    pub summary: serde_json::Value,
    /// `P(Δ_y)`.
    pub histogram: Histogram,
    pub provenance: Provenance,
}

/// The result: `doc` (a summary object) with the provenance added under `analyze`.
fn analysis(
    mut doc: serde_json::Value,
    histogram: Histogram,
    prov: Provenance,
) -> Result<Analysis> {
    let prov_doc = serde_json::to_value(&prov).map_err(json_err)?;
    doc.as_object_mut()
        .expect("a struct serialises to an object")
        .insert("analyze".into(), prov_doc);
    Ok(Analysis {
        summary: doc,
        histogram,
        provenance: prov,
    })
}

/// Analyses `files` (module doc). `progress` is called with the bytes read so
/// far after every frame.
pub fn analyze(
    files: &[PathBuf],
    opts: &Options,
    particles: Option<&Particles>,
    progress: &mut dyn FnMut(u64),
) -> Result<Analysis> {
    opts.validate()?;
    let mut stream = FrameStream::new(files, opts.mode == Mode::Md)?;
    let prov = Provenance {
        mode: opts.mode,
        files: files.iter().map(|f| f.display().to_string()).collect(),
        frames: 0,
        repeated_frames_skipped: 0,
        transient_frames: opts.transient_frames,
        samples: 0,
        first_timestep: None,
        last_timestep: None,
        coordinates: String::new(),
        radii: "none".into(),
        rate_source: None,
        strain_per_step: None,
        dt: None,
        gamma0_min: None,
        gamma0_max: None,
        delta_bound: None,
        delta_max: None,
    };
    match opts.mode {
        Mode::Md => analyze_md(&mut stream, opts, particles, progress, prov),
        Mode::Qs => analyze_qs(&mut stream, opts, particles, progress, prov),
    }
}

fn set_common(prov: &mut Provenance, stream: &FrameStream, first: &Loaded, last_ts: u64) {
    prov.frames = stream.frames;
    prov.repeated_frames_skipped = stream.skipped;
    prov.first_timestep = Some(first.timestep);
    prov.last_timestep = Some(last_ts);
    prov.coordinates = if first.unwrapped { "xu yu" } else { "x y" }.into();
}

fn radii_label(first: &Loaded, particles: Option<&Particles>) -> String {
    if first.radius.is_some() {
        "dump column radius".into()
    } else if let Some(p) = particles {
        format!("data file {}", p.source.display())
    } else {
        "none".into()
    }
}

/// Keys of the MD summary that need radii (elastic stress, energy, Z).
const MD_RADIUS_KEYS: [&str; 14] = [
    "phi",
    "eta",
    "eta_err",
    "shear_stress",
    "shear_stress_err",
    "shear_stress_blocking",
    "shear_stress_el",
    "stress_power",
    "stress_power_err",
    "z",
    "z_err",
    "e_pot",
    "p_xx",
    "p_yy",
];

fn analyze_md(
    stream: &mut FrameStream,
    opts: &Options,
    particles: Option<&Particles>,
    progress: &mut dyn FnMut(u64),
    mut prov: Provenance,
) -> Result<Analysis> {
    let nu = opts.nus[0];
    let zeta = opts.zeta;
    let dt = opts.dt.unwrap_or(DEFAULT_DT);
    // One frame of look-ahead for the rate inference.
    let Some(first) = stream.next_frame()? else {
        return Err(Error::param(
            "dump files",
            stream.describe(),
            "hold no frame to analyse",
        ));
    };
    let mut pending = stream.next_frame()?;
    progress(stream.bytes_read());
    let strain_per_step = pending
        .as_ref()
        .map(|b| (b.strain - first.strain) / (b.timestep - first.timestep) as f64);
    let (rate, inferred) = match (opts.rate, strain_per_step) {
        (Some(r), _) => (r, false),
        (None, Some(s)) if s != 0.0 && s.is_finite() => (s / dt, true),
        (None, Some(_)) => {
            return Err(pending.as_ref().expect("two frames").origin.error(
                "no strain between the first two frames: the shear rate cannot be inferred; give --rate",
            ))
        }
        (None, None) => {
            return Err(first.origin.error(
                "a single frame: the shear rate cannot be inferred from the tilt; give --rate",
            ))
        }
    };
    if inferred {
        crate::observe::viscosity_scale(rate, nu, "inferred from the tilts").map_err(|e| {
            pending
                .as_ref()
                .expect("an inferred rate has two frames")
                .origin
                .error(e.to_string())
        })?;
    }
    prov.rate_source = Some(if inferred { "inferred" } else { "--rate" }.into());
    prov.strain_per_step = strain_per_step;
    prov.dt = (inferred || opts.dt.is_some()).then_some(dt);
    prov.radii = radii_label(&first, particles);
    let ocfg = ObserveConfig {
        transient_strain: 0.0,
        every: 1,
        histogram: opts.histogram,
    };
    let mut obs: Option<Observer> = None;
    let mut index = 0usize;
    let (mut last_ts, mut last_strain, mut last_check) = (first.timestep, first.strain, None);
    let mut phi = f64::NAN;
    let mut have_radii = false;
    let mut frame = Some(first.clone());
    let mut c = Vec::new();
    while let Some(f) = frame.take() {
        index += 1;
        // Strain per timestep of the interval ending here (the first frame: that
        // of the first interval; a single frame: γ̇ dt).
        let mut step_strain = strain_per_step.unwrap_or(rate * dt);
        if let (Some(s0), Some((ts, g))) = (strain_per_step, last_check) {
            let s: f64 = (f.strain - g) / (f.timestep - ts) as f64;
            if inferred && (s - s0).abs() > RATE_TOLERANCE * s0.abs() {
                return Err(f.origin.error(format!(
                    "strain per step {s:e} since the previous frame differs from {s0:e} (first two frames): the shear rate cannot be inferred; give --rate"
                )));
            }
            step_strain = s;
        }
        last_check = Some((f.timestep, f.strain));
        last_ts = f.timestep;
        last_strain = f.strain;
        if index > opts.transient_frames {
            let vel = f
                .vel
                .as_ref()
                .ok_or_else(|| f.origin.error("MD mode needs the velocity columns `vx vy`"))?;
            let n = f.pos.len();
            // Unwrapped input: wrapped into the dumped box (whose tilt the
            // unwrapped coordinates carry), module doc.
            let mut pos = f.pos.clone();
            if f.unwrapped {
                let dumped = f.cell()?;
                for r in &mut pos {
                    dumped.wrap_position(r);
                }
            }
            // The box the dumped step's forces were evaluated in (module doc).
            let force_strain = f.strain - step_strain;
            let cell = ShearBox::new(f.side, force_strain)?;
            let area = cell.area();
            c.clear();
            let (mut kxx, mut kxy, mut kyy, mut pow) = (0.0, 0.0, 0.0, 0.0);
            for (r, v) in pos.iter().zip(vel) {
                let ci = v - ShearBox::streaming(rate, r.y);
                kxx += ci.x * ci.x;
                kxy += ci.x * ci.y;
                kyy += ci.y * ci.y;
                let c2 = ci.norm_squared();
                pow += if nu == 1.0 {
                    c2
                } else {
                    c2.powf(0.5 * (1.0 + nu))
                };
                c.push(ci);
            }
            let gamma = zeta * pow / area;
            let mut sample = Sample {
                step: f.timestep,
                time: f.timestep as f64 * dt,
                strain: f.strain,
                force_strain,
                n,
                area,
                rate,
                energy: 0.0,
                kinetic: 0.5 * (kxx + kyy),
                virial: [0.0; 3],
                virial_diss_xy: 0.0,
                kinetic_tensor: [kxx, kxy, kyy],
                dissipation: gamma,
                dissipation_formula: gamma,
                contacts: 0,
                max_overlap: 0.0,
            };
            if let Some((radius, kind)) = radii_of(&f, particles)? {
                have_radii = true;
                let sys = system_at(&f.origin, cell, pos, &radius, &kind)?;
                phi = sys.packing_fraction();
                let ev = pair_sum(&sys, 0.0)?;
                sample.energy = ev.energy;
                sample.virial = [ev.virial[(0, 0)], ev.virial[(0, 1)], ev.virial[(1, 1)]];
                sample.contacts = ev.contacts as u64;
                sample.max_overlap = ev.max_overlap;
            }
            let o = match obs.as_mut() {
                Some(o) => o,
                None => obs.insert(Observer::new(ocfg, f.strain)?),
            };
            o.observe_state(&sample, nu, c.iter().copied());
        }
        frame = match pending.take() {
            Some(p) => {
                pending = stream.next_frame()?;
                Some(p)
            }
            None => None,
        };
        progress(stream.bytes_read());
    }
    let Some(obs) = obs else {
        return Err(Error::param(
            "transient-frames",
            opts.transient_frames,
            format!(
                "drops every frame ({} read from {})",
                stream.frames,
                stream.describe()
            ),
        ));
    };
    set_common(&mut prov, stream, &first, last_ts);
    let summary = obs.summary_of(&RunFacts {
        n: first.id.len(),
        phi,
        rate,
        dt: prov.dt.unwrap_or(f64::NAN),
        dissipation: Dissipation::Drag { zeta, nu },
        steps: last_ts,
        strain: last_strain,
        list_builds: 0,
        ledger: LedgerSummary {
            from_step: None,
            work: f64::NAN,
            dissipated: f64::NAN,
            delta_energy: f64::NAN,
            residual: f64::NAN,
            relative_residual: f64::NAN,
            dissipated_formula: f64::NAN,
            residual_formula: f64::NAN,
        },
    });
    prov.samples = summary.steady_samples;
    let mut doc = serde_json::to_value(&summary).map_err(json_err)?;
    let map = doc
        .as_object_mut()
        .expect("a struct serialises to an object");
    map.remove("ledger");
    map.remove("list_builds");
    if !have_radii {
        for k in MD_RADIUS_KEYS {
            map.remove(k);
        }
    }
    analysis(doc, obs.histogram().clone(), prov)
}

fn json_err(e: serde_json::Error) -> Error {
    Error::Blowup(format!("summary serialisation failed: {e}"))
}

/// Keys of a `jamflow qs` summary that only the minimiser knows.
const QS_MINIMIZER_KEYS: [&str; 5] = [
    "unconverged_steps",
    "stop_reasons",
    "force_evaluations",
    "force_evaluations_per_step",
    "iterations",
];

/// One QS step from the frames before (`b`) and after (`a`) it (module doc).
pub fn qs_step(
    b: &Loaded,
    a: &Loaded,
    radius: &[f64],
    kind: &[u32],
    lf_pairs: LfPairs,
    index: u64,
) -> Result<StepResult> {
    let gamma0 = a.strain - b.strain;
    if gamma0 == 0.0 {
        return Err(a
            .origin
            .error("no strain since the previous frame: QS mode needs one frame per QS step"));
    }
    let cell = a.cell()?;
    let affine: Vec<Vec2> = b
        .pos
        .iter()
        .map(|r| Vec2::new(r.x + ShearBox::affine_shift(gamma0, r.y), r.y))
        .collect();
    let inv = 1.0 / gamma0;
    let delta: Vec<Vec2> = a
        .pos
        .iter()
        .zip(&affine)
        .map(|(ra, r0)| cell.minimum_image(ra - r0) * inv)
        .collect();
    let sys_affine = system_at(&a.origin, cell, affine, radius, kind)?;
    let ev = pair_sum(&sys_affine, QS_SKIN)?;
    let (energy_affine, contacts_affine, max_overlap_affine) =
        (ev.energy, ev.contacts as u64, ev.max_overlap);
    let lf = lf_pair_set(&sys_affine, lf_pairs)?;
    let sys_after = system_at(&a.origin, cell, a.pos.clone(), radius, kind)?;
    let ev = pair_sum(&sys_after, QS_SKIN)?;
    // A dump holds no minimiser bookkeeping: zero counts, and the stop keys are
    // left out of the summary.
    let none = Outcome {
        stop: Stop::ZeroEnergy,
        iterations: 0,
        evaluations: 0,
        energy: ev.energy,
        max_force: 0.0,
        force_norm: 0.0,
        curvatures: 0,
    };
    let record = StepRecord::new(
        index,
        a.strain,
        (energy_affine, contacts_affine, max_overlap_affine),
        &ev,
        &delta,
        &lf,
        &none,
    );
    Ok(StepResult { record, delta, lf })
}

fn analyze_qs(
    stream: &mut FrameStream,
    opts: &Options,
    particles: Option<&Particles>,
    progress: &mut dyn FnMut(u64),
    mut prov: Provenance,
) -> Result<Analysis> {
    let mut first: Option<Loaded> = None;
    let mut prev: Option<Loaded> = None;
    let mut consts: Option<(Vec<f64>, Vec<u32>)> = None;
    let mut obs: Option<QsObserver> = None;
    let mut index = 0usize;
    let (mut last_ts, mut last_strain) = (0, f64::NAN);
    let (mut g_min, mut g_max, mut g_sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    let mut d_max = 0.0f64;
    let mut steps = 0u64;
    while let Some(f) = stream.next_frame()? {
        progress(stream.bytes_read());
        index += 1;
        last_ts = f.timestep;
        last_strain = f.strain;
        if first.is_none() {
            prov.radii = radii_label(&f, particles);
            first = Some(f.clone());
        }
        if index <= opts.transient_frames {
            continue;
        }
        let (radius, kind) = match radii_of(&f, particles)? {
            Some(rk) => rk,
            None => {
                return Err(f.origin.error(
                    "QS mode needs radii: give --data CONFIG.data or dump the `radius` column",
                ))
            }
        };
        if let Some((r0, _)) = &consts {
            if let Some(k) = (0..r0.len()).find(|&k| r0[k] != radius[k]) {
                return Err(f.origin.error(format!(
                    "atom id {} changed its radius from {} to {}",
                    f.id[k], r0[k], radius[k]
                )));
            }
        }
        if let Some(b) = prev.take() {
            steps += 1;
            let r = qs_step(&b, &f, &radius, &kind, opts.lf_pairs, steps)?;
            g_sum += f.strain - b.strain;
            let g = (f.strain - b.strain).abs();
            g_min = g_min.min(g);
            g_max = g_max.max(g);
            d_max = d_max.max(r.record.delta_max);
            let o = match obs.as_mut() {
                Some(o) => o,
                None => {
                    let cfg = QsObserveConfig {
                        zeta: opts.zeta,
                        nus: opts.nus.clone(),
                        histogram: opts.histogram,
                    };
                    obs.insert(QsObserver::new(cfg, f.id.len(), f.cell()?.area())?)
                }
            };
            o.observe(&r);
        }
        consts = Some((radius, kind));
        prev = Some(f);
    }
    let first =
        first.ok_or_else(|| Error::param("dump files", stream.describe(), "hold no frame"))?;
    let Some(obs) = obs else {
        return Err(Error::param(
            "dump files",
            format!("{} ({} frames)", stream.describe(), stream.frames),
            format!(
                "QS mode needs at least two frames after the {} transient ones",
                opts.transient_frames
            ),
        ));
    };
    set_common(&mut prov, stream, &first, last_ts);
    prov.samples = steps;
    prov.gamma0_min = Some(g_min);
    prov.gamma0_max = Some(g_max);
    prov.delta_bound = Some(first.side / (2.0 * g_max));
    prov.delta_max = Some(d_max);
    let (radius, _) = consts.expect("radii of the frames");
    let area = first.side * first.side;
    let phi = crate::system::disk_area(&radius) / area;
    let summary = obs.summary();
    let mut doc = serde_json::to_value(&summary).map_err(json_err)?;
    let map = doc
        .as_object_mut()
        .expect("a struct serialises to an object");
    for k in QS_MINIMIZER_KEYS {
        map.remove(k);
    }
    map.insert("phi".into(), phi.into());
    map.insert("side".into(), first.side.into());
    map.insert("gamma0".into(), (g_sum / steps as f64).into());
    map.insert("strain".into(), last_strain.into());
    map.insert(
        "lf_pairs".into(),
        match opts.lf_pairs {
            LfPairs::Overlap => "overlap after the affine move".to_string(),
            LfPairs::Gap(h) => format!("gap < {h} after the affine move"),
        }
        .into(),
    );
    analysis(doc, obs.histogram().clone(), prov)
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

    /// Writes two MD frames of 4 atoms (rows on lines 10..=13 and 23..=26) with
    /// `edit` applied to the text, and analyses them with `opts`.
    fn analyze_text(
        edit: impl FnOnce(String) -> String,
        opts: &Options,
    ) -> (tempfile::TempDir, PathBuf, Result<Analysis>) {
        let dir = tempfile::tempdir().unwrap();
        let mut s = System::bidisperse(4, 0.5, 1).unwrap();
        let mut text = String::new();
        crate::io::dump::write_frame(&mut text, &s, 0);
        s.shear_affinely(1e-3);
        crate::io::dump::write_frame(&mut text, &s, 10);
        let p = dir.path().join("t.dump");
        std::fs::write(&p, edit(text)).unwrap();
        let r = analyze(std::slice::from_ref(&p), opts, None, &mut |_| {});
        (dir, p, r)
    }

    #[test]
    fn bad_ids_are_named_on_their_row_and_frame() {
        let md = Options::new(Mode::Md);
        // The row of id 2 (line 11) says 1.
        let (_d, p, r) = analyze_text(|t| t.replacen("\n2 ", "\n1 ", 1), &md);
        let e = r.unwrap_err().to_string();
        assert!(
            e.contains(&format!("{}:11:", p.display())) && e.contains("frame 1"),
            "{e}"
        );
        assert!(
            e.contains("atom id 1 appears twice (first on line 10)"),
            "{e}"
        );
        // An id outside 1..=N in frame 1 (line 12), not a mismatch in frame 2.
        let (_d, p, r) = analyze_text(|t| t.replacen("\n3 ", "\n999 ", 1), &md);
        let e = r.unwrap_err().to_string();
        assert!(
            e.contains(&format!("{}:12:", p.display())) && e.contains("frame 1"),
            "{e}"
        );
        assert!(e.contains("atom id 999 is outside 1..=4"), "{e}");
        let (_d, _p, r) = analyze_text(|t| t, &md);
        r.unwrap();
    }

    #[test]
    fn a_drag_exponent_outside_the_domain_is_refused() {
        let mut o = Options::new(Mode::Md);
        o.nus = vec![1e300];
        let (_d, _p, r) = analyze_text(|t| t, &o);
        let e = r.unwrap_err().to_string();
        assert!(e.contains("`nu` = 1e300") && e.contains("(0, 10]"), "{e}");
    }

    #[test]
    fn viscosity_scale_must_be_a_normal_float() {
        assert_eq!(
            crate::observe::viscosity_scale(-1e-3, 1.0, "--rate").unwrap(),
            1e-3
        );
        assert!(
            (crate::observe::viscosity_scale(1e-3, 2.0, "--rate").unwrap() - 1e-6).abs() < 1e-20
        );
        for (rate, nu) in [
            (1e-3, 1e300),
            (1e-3, 103.0),
            (1e3, 400.0),
            (0.5, 1050.0),
            (0.5, 1075.0),
        ] {
            let e = crate::observe::viscosity_scale(rate, nu, "--rate")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("`nu`") && e.contains("--rate") && e.contains("normal"),
                "{e}"
            );
        }
    }

    #[test]
    fn options_are_validated() {
        let mut o = Options::new(Mode::Md);
        o.nus = vec![1.0, 2.0];
        assert!(o.validate().is_err());
        let mut o = Options::new(Mode::Md);
        o.rate = Some(0.0);
        assert!(o.validate().is_err());
        let mut o = Options::new(Mode::Qs);
        o.lf_pairs = LfPairs::Gap(-1.0);
        assert!(o.validate().is_err());
        assert!(Options::new(Mode::Qs).validate().is_ok());
        // Options the mode would ignore are refused.
        let mut o = Options::new(Mode::Md);
        o.lf_pairs = LfPairs::Gap(0.1);
        let e = o.validate().unwrap_err().to_string();
        assert!(e.contains("--lf-gap is only for QS mode"), "{e}");
        let mut o = Options::new(Mode::Qs);
        o.lf_pairs = LfPairs::Gap(0.1);
        o.validate().unwrap();
        o.rate = Some(1e-3);
        assert!(o
            .validate()
            .unwrap_err()
            .to_string()
            .contains("--rate is only for MD"));
        let mut o = Options::new(Mode::Qs);
        o.dt = Some(0.05);
        assert!(o
            .validate()
            .unwrap_err()
            .to_string()
            .contains("--dt is only for MD"));
        // A given rate whose |γ̇|^ν underflows.
        let mut o = Options::new(Mode::Md);
        o.rate = Some(1e-40);
        o.nus = vec![10.0];
        let e = o.validate().unwrap_err().to_string();
        assert!(
            e.contains("`nu` = 10") && e.contains("1e-40 (--rate)"),
            "{e}"
        );
        o.nus = vec![2.0];
        o.validate().unwrap();
    }
}
