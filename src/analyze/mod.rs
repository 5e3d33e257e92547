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
//!   types are checked against it when the dump has a `type` column). With both,
//!   the data file is checked against every frame in the same way (atom count,
//!   ids, types) and its radii against the `radius` column per id (relative
//!   [`RADIUS_TOLERANCE`]: a dump printed with LAMMPS's default `%g` agrees);
//!   the frames' radii are the column's, their types the data file's.
//! - The columns the analysis reads (`type`, `x y` or `xu yu`, `vx vy`,
//!   `radius`) are the same in every frame: a frame that drops or adds one (e.g.
//!   a later frame without `radius`, which would otherwise enter the averages
//!   with no energy and no elastic stress) is an error naming it and its
//!   `ITEM: ATOMS` line. Their order and any other columns may change.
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
//! # MD mode (`Mode::Md`: drag `F = −ζ c|c|^(ν−1)`, or with `lf` the LF pair damping)
//! - Model: drag with exponent `ν` (default 1), or (`lf`, `jamflow analyze --lf`,
//!   the model of `jamflow md --lf`) pairwise normal damping of contacts,
//!   `f^d_ij(on i) = −ζ r̂_ij (r̂_ij·v_ij)`, no drag, `ν = 1` in `η` and `⟨|Δ|^(1+ν)⟩`.
//!   `lf` excludes a `ν` other than the default (as `jamflow md`'s `--nu | --lf`).
//! - Time step `dt`: from the frames' `ITEM: TIME` (`Δt/Δstep` of the first two;
//!   `jamflow md` dumps and `export-lammps` decks write it, LAMMPS with
//!   `dump_modify ID time yes`), every later frame checked against it (relative
//!   10⁻⁹) and `--dt`, if given, too; dumps without times need `--dt`. An unknown
//!   time step is an error naming the first frame, never a default.
//! - Rate `γ̇`: one rule for a given and an inferred rate. The strain per
//!   timestep of the first two frames is that of every later pair of frames
//!   (relative 10⁻⁶, [`RATE_TOLERANCE`]; an error naming the frame where it
//!   changes). When it is not zero, `γ̇ = (strain per timestep)/dt`: inferred so
//!   without `--rate`, and a given rate must agree with it to the same 10⁻⁶ (an
//!   error naming both rates and the second frame). `--rate` alone sets `γ̇` only
//!   when the tilts cannot: a single frame, or a box whose tilt never changes
//!   (an unsheared box: then a later frame whose tilt changes is an error).
//! - Per frame: `c_i = v_i − γ̇ (y_i − y_lo) x̂` with the dumped `y` (wrapped input:
//!   the `y` that matches LAMMPS's `remap v` velocity, and the position LAMMPS's
//!   forces saw). Unwrapped input is first wrapped into the dumped box; that is
//!   exact for atoms inside the box, while an atom that LAMMPS had not yet
//!   re-wrapped (between rebuilds, within one skin of `y_lo`/`y_hi`) gets `c_x` off
//!   by `∓γ̇L` and its position off by `γ̇L dt` in the force box below; `c_y`,
//!   hence `P(Δ_y)` and `⟨Δ_y²⟩`, never depends on positions. Prefer `x y` for MD.
//! - `Δ = c/γ̇`: `P(Δ_y)`, `⟨Δ_y²⟩`, `⟨|Δ|^(1+ν)⟩`, `⟨|Δ|²⟩` over every analysed frame;
//!   kinetic stress `−(1/A)Σ c_x c_y`, `K_pec`.
//! - Force box: the forces of a dumped step are evaluated in the box those forces
//!   saw, strain `γ − δγ` with `δγ` the strain per timestep of the interval ending
//!   at the frame (from the tilts; `γ̇ dt` for a single frame): LAMMPS and jamflow
//!   compute the forces of a step before `fix deform` advances the tilt, and dump
//!   after it ([`crate::observe::Sample::force_strain`]). The exception is the
//!   setup frame, timestep 0 (the first frame of `jamflow md --dump-every`, and of
//!   a LAMMPS `dump` at the start of a `run` from step 0): its forces were
//!   computed by the setup (LAMMPS's `Verlet::setup`, jamflow's
//!   [`crate::dynamics::Md::new`]) in its own box, strain `γ`. A run that starts
//!   at another timestep (after `reset_timestep` or a restart) has its setup
//!   frame taken as an end-of-step frame: drop it with `--transient-frames 1`.
//!   This reproduces LAMMPS's `compute pressure NULL virial` and jamflow's `Sample`
//!   at the dumped steps to rounding (for LF, their conservative part: see
//!   below); in the dumped box instead, pairs across `y = L` would be displaced
//!   by `γ̇L dt`, comparable to the overlaps at small rates (a 10 % bias of `σ_el`
//!   at φ = 0.80, γ̇ = 10⁻³, dt = 0.05).
//! - Drag, with radii: the exact harmonic energy, the elastic virial `W_ab = Σ
//!   r_ij,a f_ij,b` ([`crate::potential::evaluate`], exact for this model: no
//!   forces need to be dumped), `Z`, the largest overlap, in the force box; drag
//!   power `Γ = (ζ/A) Σ|c_i|^(1+ν)` at the dumped (full-step) velocities (jamflow's
//!   own `dissipation` is the applied power at half-step velocities: equal in the
//!   mean up to `O(dt)`). Without radii the keys of the energy, the elastic
//!   stress, `σ`, `η` and `Z` are left out of the summary.
//! - LF (needs radii: an error naming the frame otherwise): the frame, in the
//!   force box, with the lab-frame velocities `v_i = c_i + γ̇ y_i x̂` of its wrapped
//!   positions, is evaluated by the MD engine's own code
//!   ([`crate::dynamics::Md::sample_at`]: the pair kernel and sample of every MD
//!   step), so energy, `Z`, the virial `W_ab` (conservative plus dissipative
//!   pair forces, as LAMMPS's granular virial), its dissipative part `W^d_xy`
//!   (`shear_stress_diss = −W^d_xy/A`) and
//!   `Γ = (ζ/A) Σ (r̂_ij·v_ij)²` over the damped pairs (gap below `--lf-gap`,
//!   contacts without it) are those of jamflow's runs, with the
//!   Lees–Edwards corrected `v_ij = c_i − c_j + γ̇ y_ij x̂ = v_i − v_j − n_y γ̇L x̂`
//!   (`n_y` the image index). They are taken at the dumped (full-step)
//!   velocities, where the applied power `dissipation` and `dissipation_formula`
//!   coincide to rounding; jamflow's and LAMMPS's own samples of a step see the
//!   half-step velocities in the dissipative forces, so `Γ` and `σ_diss` agree
//!   with them in the mean up to `O(dt)` (1–2 % at dt = 0.05 for γ̇ = 10⁻³,
//!   ζ = 1, N = 256, φ = 0.84 and for γ̇ = 10⁻², ζ = 0.5, N = 128, φ = 0.85),
//!   except at the setup frame, where the forces saw the dumped
//!   velocities: there they agree to rounding. The conservative parts agree to
//!   rounding at every frame. A box too small for the MD pair list is refused
//!   (the MD kernel has no all-images fallback).
//! - `σ = σ_el + σ_kin` (`σ_el` with the LF dissipative virial) and `η = ⟨σ⟩/γ̇^ν`,
//!   sampled at the dumped frames.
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
//!
//! # Layout
//! This file: the options, the entry point [`analyze`] and what both modes
//! share; `stream.rs`: the frames of several files as one trajectory
//! ([`FrameStream`], [`unfold`]); `md.rs` and `qs.rs`: the two modes.

mod md;
mod qs;
mod stream;

use md::analyze_md;
use qs::analyze_qs;
pub use qs::qs_step;
pub use stream::{unfold, FrameOrigin, FrameStream, Loaded};

use crate::error::{Error, Result};
use crate::geometry::{ShearBox, Vec2};
use crate::neighbors::{Method, NeighborList};
use crate::observe::{BlockedHistogram, Histogram, HistogramSpec};
use crate::potential::{evaluate, Evaluation, Harmonic};
use crate::qs::observe::QsObserveConfig;
use crate::qs::LfPairs;
use crate::system::System;
use serde::Serialize;
use std::path::PathBuf;

/// Relative tolerance of the strain-per-step consistency checks (every pair of
/// frames against the first two, and a given rate against the tilts).
pub const RATE_TOLERANCE: f64 = 1e-6;

/// Relative tolerance of a dump's `radius` column against the data file's radii
/// (LAMMPS's default `%g` prints six significant digits).
pub const RADIUS_TOLERANCE: f64 = 1e-5;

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
    /// Shear rate (MD); `None`: inferred from the tilt. Checked against the
    /// tilts when they change (module doc).
    pub rate: Option<f64>,
    /// Time step (MD): checked against the dumps' `ITEM: TIME` when they have
    /// it, needed when they do not.
    pub dt: Option<f64>,
    /// Friction coefficient ζ (MD: Γ; QS: η_QS).
    pub zeta: f64,
    /// MD: the drag exponent (one value); QS: the exponents of `η_QS(ν)`.
    pub nus: Vec<f64>,
    /// MD: the frames are of the LF model (pairwise normal damping of contacts,
    /// `jamflow md --lf`) instead of drag; `nus` must then be the default `[1]`.
    pub lf: bool,
    /// Frames dropped at the start (MD: not averaged; QS: the first step used
    /// is between frames `K+1` and `K+2`).
    pub transient_frames: usize,
    /// LF pair set (QS), or with `lf` the damping gap of the MD frames
    /// ([`LfPairs::Gap`]; [`LfPairs::Overlap`]: contacts only).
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
            lf: false,
            transient_frames: 0,
            lf_pairs: LfPairs::Overlap,
            histogram: HistogramSpec::default(),
        }
    }

    /// Checks the options on their own (before any file is read): finite values,
    /// one ν in MD (the default 1 with `lf`), and no option the mode would ignore
    /// (`lf_pairs` other than [`LfPairs::Overlap`] in MD without `lf`; `rate`,
    /// `dt`, `lf` in QS).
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
                if let (LfPairs::Gap(h), false) = (self.lf_pairs, self.lf) {
                    return Err(Error::param(
                        "lf gap",
                        h,
                        "--lf-gap in MD mode is the damping gap of the LF model and needs --lf (in QS mode it is the pair set of η_QS,LF)",
                    ));
                }
                if self.lf && self.nus != [1.0] {
                    return Err(Error::param(
                        "nu",
                        format!("{:?}", self.nus),
                        "--lf and --nu exclude each other (as in `jamflow md`): the LF model has no drag exponent, and η = σ/γ̇",
                    ));
                }
                if let Some(r) = self.rate {
                    crate::observe::viscosity_scale(r, self.nus[0], "--rate")?;
                }
            }
            Mode::Qs => {
                if self.lf {
                    return Err(Error::param(
                        "lf",
                        true,
                        "--lf is only for MD mode; QS mode always reports the LF prediction η_QS,LF",
                    ));
                }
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

/// Radii and types of a frame: its `radius` column, else `particles`; with both,
/// `particles` checked against the column (module doc: the column's radii, the
/// data file's types).
fn radii_of(f: &Loaded, particles: Option<&Particles>) -> Result<Option<(Vec<f64>, Vec<u32>)>> {
    let column = f.frame.radius.as_ref();
    if let Some(r) = column {
        if let Some(k) = r.iter().position(|&x| x.is_nan() || x <= 0.0) {
            return Err(f
                .origin
                .error(format!("atom id {} has radius {}", f.frame.id[k], r[k])));
        }
    }
    let Some(p) = particles else {
        return Ok(column.map(|r| (r.clone(), f.frame.kind.iter().map(|&k| k.max(1)).collect())));
    };
    if p.radius.len() != f.frame.id.len() {
        return Err(f.origin.error(format!(
            "{} atoms, the data file {} has {}",
            f.frame.id.len(),
            p.source.display(),
            p.radius.len()
        )));
    }
    let mut radius = Vec::with_capacity(f.frame.id.len());
    let mut kind = Vec::with_capacity(f.frame.id.len());
    for (k, &id) in f.frame.id.iter().enumerate() {
        let i = (id as usize).wrapping_sub(1);
        if id == 0 || i >= p.radius.len() {
            return Err(f.origin.error(format!(
                "atom id {id} is not in the data file {} (ids 1..={})",
                p.source.display(),
                p.radius.len()
            )));
        }
        if f.frame.kind[k] != 0 && f.frame.kind[k] != p.kind[i] {
            return Err(f.origin.error(format!(
                "atom id {id} has type {} in the dump but {} in the data file {}",
                f.frame.kind[k],
                p.kind[i],
                p.source.display()
            )));
        }
        let r = match column {
            Some(c) if (c[k] - p.radius[i]).abs() > RADIUS_TOLERANCE * p.radius[i] => {
                return Err(f.origin.error(format!(
                    "atom id {id} has radius {} in the dump but {} in the data file {} (relative tolerance {RADIUS_TOLERANCE:e})",
                    c[k],
                    p.radius[i],
                    p.source.display()
                )));
            }
            Some(c) => c[k],
            None => p.radius[i],
        };
        radius.push(r);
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
    /// Time step of the frames (MD).
    pub dt: Option<f64>,
    /// `ITEM: TIME` (the dumps' times) or `--dt`.
    pub dt_source: Option<String>,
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
    /// `P(Δ_y)` in blocks of consecutive frames (`p_delta_y_blocks.csv`);
    /// the whole histogram is [`Analysis::histogram`].
    pub blocked: BlockedHistogram,
    pub provenance: Provenance,
}

impl Analysis {
    /// `P(Δ_y)` (`p_delta_y.csv`).
    pub fn histogram(&self) -> Histogram {
        self.blocked.total()
    }
}

/// The result: `doc` (a summary object) with the provenance added under `analyze`.
fn analysis(
    mut doc: serde_json::Value,
    blocked: &BlockedHistogram,
    prov: Provenance,
) -> Result<Analysis> {
    let prov_doc = serde_json::to_value(&prov).map_err(json_err)?;
    doc.as_object_mut()
        .expect("a struct serialises to an object")
        .insert("analyze".into(), prov_doc);
    Ok(Analysis {
        summary: doc,
        blocked: blocked.clone(),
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
        dt_source: None,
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
    prov.first_timestep = Some(first.frame.timestep);
    prov.last_timestep = Some(last_ts);
    prov.coordinates = if first.frame.unwrapped {
        "xu yu"
    } else {
        "x y"
    }
    .into();
}

fn radii_label(first: &Loaded, particles: Option<&Particles>) -> String {
    match (first.frame.radius.is_some(), particles) {
        (true, None) => "dump column radius".into(),
        (true, Some(p)) => format!(
            "dump column radius, checked against the data file {}",
            p.source.display()
        ),
        (false, Some(p)) => format!("data file {}", p.source.display()),
        (false, None) => "none".into(),
    }
}

fn json_err(e: serde_json::Error) -> Error {
    Error::Blowup(format!("summary serialisation failed: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Writes two MD frames of 4 atoms (rows on lines 10..=13 and 23..=26) with
    /// `edit` applied to the text, and analyses them with `opts`.
    fn analyze_text(
        edit: impl FnOnce(String) -> String,
        opts: &Options,
    ) -> (tempfile::TempDir, PathBuf, Result<Analysis>) {
        let dir = tempfile::tempdir().unwrap();
        let mut s = System::bidisperse(4, 0.5, 1).unwrap();
        let mut text = String::new();
        crate::io::dump::write_frame(&mut text, &s, 0, None);
        s.shear_affinely(1e-3);
        crate::io::dump::write_frame(&mut text, &s, 10, None);
        let p = dir.path().join("t.dump");
        std::fs::write(&p, edit(text)).unwrap();
        // The frames carry no ITEM: TIME: MD analyses are given the time step.
        let mut opts = opts.clone();
        if opts.mode == Mode::Md && opts.dt.is_none() {
            opts.dt = Some(0.05);
        }
        let r = analyze(std::slice::from_ref(&p), &opts, None, &mut |_| {});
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

    /// Drops the last column (`radius`) of frame `frame` (1 or 2) of the
    /// `analyze_text` frames: its `ITEM: ATOMS` line (9 or 22) and its rows.
    fn drop_radius(text: String, frame: usize) -> String {
        let rows = if frame == 1 { 9..13 } else { 22..26 };
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        lines[rows.start - 1] = lines[rows.start - 1].replace(" radius", "");
        for l in &mut lines[rows] {
            *l = l.rsplit_once(' ').unwrap().0.to_string();
        }
        lines.join("\n") + "\n"
    }

    #[test]
    fn columns_must_stay_the_same_across_frames() {
        // Frame 2 drops `radius`: refused on its ITEM: ATOMS line (22), not
        // averaged with zero energy and stress.
        for mode in [Mode::Md, Mode::Qs] {
            let (_d, p, r) = analyze_text(|t| drop_radius(t, 2), &Options::new(mode));
            let e = r.unwrap_err().to_string();
            assert!(
                e.contains(&format!("{}:22:", p.display())) && e.contains("frame 2"),
                "{e}"
            );
            assert!(
                e.contains(&format!(
                    "columns differ from the first frame's ({}:9): `radius` missing",
                    p.display()
                )),
                "{e}"
            );
        }
        // Added in frame 2, and unwrapped coordinates in frame 2 only.
        let md = Options::new(Mode::Md);
        let (_d, _p, r) = analyze_text(|t| drop_radius(t, 1), &md);
        let e = r.unwrap_err().to_string();
        assert!(e.contains(":22:") && e.contains("`radius` added"), "{e}");
        let (_d, _p, r) = analyze_text(
            |t| {
                let (a, b) = t.split_at(t.find("ITEM: TIMESTEP\n10").unwrap());
                a.to_string() + &b.replacen(" x y z ", " xu yu z ", 1)
            },
            &md,
        );
        let e = r.unwrap_err().to_string();
        assert!(e.contains("`xu yu` instead of `x y`"), "{e}");
        // The same columns in another order are fine.
        let (_d, _p, r) = analyze_text(
            |t| {
                let (a, b) = t.split_at(t.find("ITEM: TIMESTEP\n10").unwrap());
                let b: String = b
                    .lines()
                    .map(|l| {
                        let mut w: Vec<&str> = l.split(' ').collect();
                        let row = w.len() == 9 && !l.starts_with("ITEM");
                        if row || l.starts_with("ITEM: ATOMS") {
                            let k = w.len() - 9;
                            w.swap(k, k + 1); // id ↔ type
                        }
                        w.join(" ") + "\n"
                    })
                    .collect();
                a.to_string() + &b
            },
            &md,
        );
        r.unwrap();
    }

    #[test]
    fn lf_frames_need_radii_and_the_md_mode() {
        let mut lf = Options::new(Mode::Md);
        lf.lf = true;
        // The tilts' rate: a strain of 10⁻³ over 10 steps of 0.05.
        lf.rate = Some(2e-3);
        // Four atoms: too small a box for the MD pair list, refused naming the frame.
        let (_d, p, r) = analyze_text(|t| t, &lf);
        let e = r.unwrap_err().to_string();
        assert!(
            e.contains(&format!("{}:1:", p.display()))
                && e.contains("frame 1")
                && e.contains("MD engine")
                && e.contains("too small"),
            "{e}"
        );
        let (_d, p, r) = analyze_text(|t| drop_radius(drop_radius(t, 1), 2), &lf);
        let e = r.unwrap_err().to_string();
        assert!(
            e.contains(&format!("{}:1:", p.display()))
                && e.contains("frame 1")
                && e.contains("LF frames need radii"),
            "{e}"
        );
        lf.nus = vec![2.0];
        let e = lf.validate().unwrap_err().to_string();
        assert!(e.contains("--lf and --nu exclude each other"), "{e}");
        let mut q = Options::new(Mode::Qs);
        q.lf = true;
        let e = q.validate().unwrap_err().to_string();
        assert!(e.contains("--lf is only for MD mode"), "{e}");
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
        assert!(e.contains("needs --lf"), "{e}");
        o.lf = true; // the damping gap of LF frames
        o.validate().unwrap();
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
