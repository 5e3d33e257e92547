//! `jamflow md CONFIG.data --rate R --zeta Z (--nu NU | --lf) [--dt DT] --strain S
//! [--transient S0] [--checkpoint-every K] [--dump-every K] [--resume] -o DIR`: one
//! sheared MD run.
//!
//! Contract:
//! - Reads a LAMMPS data file, starts (by default) from the streaming profile
//!   `v = γ̇ y x̂` (`--init-velocity keep` keeps the file's velocities), runs until
//!   the strain has grown by `S` (`⌈S/(|γ̇| dt)⌉` steps, at most [`MAX_STEPS`]),
//!   averaging after `S0`.
//! - Refused before anything is written: invalid parameters (among them an
//!   unstable dissipative update, [`crate::dynamics::MdParams::validate`]), a
//!   strain below one step, a viscosity scale `|γ̇|^ν` outside the normal floats
//!   ([`crate::observe::viscosity_scale`]), and a fresh run into a directory
//!   that already holds one ([`crate::checkpoint::prepare_run_dir`]).
//! - Warned about on stderr when the run starts and listed in `summary.json`'s
//!   `warnings`: parameters under which the dissipative update is stable but an
//!   artefact of dt ([`crate::dynamics::MdParams::warnings`]), and a steady window
//!   too short for error bars ([`MIN_STEADY_SAMPLES`], [`MIN_PARTICLE_SAMPLES`],
//!   [`RunConfig::steady_samples_at_least`]; the run itself is fine, e.g. for
//!   timing or a trajectory, but its error bars are null).
//! - Writes into `DIR`. Streamed (appended through a buffer, [`crate::io::appended`],
//!   so memory does not grow with the run): `timeseries.csv` (a header
//!   [`TIMESERIES_HEADER`], then a row at step 0 and every `--sample-every`
//!   steps) and, with `--dump-every K`, the trajectory `traj.dump`
//!   ([`crate::io::trajectory`]: LAMMPS text dump frames at step 0 and every `K`
//!   steps, each headed by `ITEM: TIME` = step · dt; a frame's state is built
//!   only at those steps). Atomically (temporary file, fsync, rename): `checkpoint.bin` every
//!   `--checkpoint-every` steps and at the end, `p_delta_y.csv`
//!   ([`crate::observe::Histogram::to_csv`]: the histogram of `Δ_y = c_y/γ̇`, see
//!   [`crate::observe`]) with its blocks of consecutive samples in
//!   `p_delta_y_blocks.csv` ([`crate::observe::BlockedHistogram`]), and `final.data` (the last configuration) at the end,
//!   and last `summary.json` ([`crate::observe::Summary`], the run configuration
//!   and the run's warnings, e.g. an energy ledger that does not close,
//!   [`warnings`]): its presence marks a finished run.
//! - Order at every checkpoint: the streamed files are flushed and fsynced
//!   first, the checkpoint written second, so the rows and frames up to the
//!   checkpoint's step are on disk whenever the checkpoint is; a kill in between
//!   leaves only records past the checkpoint, which a resume cuts.
//! - `--resume` continues from `DIR/checkpoint.bin` bit for bit. The checkpoint
//!   holds the run settings and a fingerprint of the configuration file; only
//!   `--strain` (extending the run, never below the steps done) and
//!   `--checkpoint-every` may change, and the configuration file must have the
//!   same content. The time series and the trajectory dump must hold every row
//!   and frame up to the checkpoint's step, in order (an error naming the file
//!   and the first missing record otherwise: they cannot be regenerated), and are
//!   cut back to it before appending, so they end byte-identical to an
//!   uninterrupted run's. Then `summary.json` is removed (durably,
//!   [`crate::checkpoint::mark_unfinished`]) before the first step: a run
//!   extended with a larger `--strain` is unfinished until it ends again.
//! - A termination signal ([`crate::interrupt`]) stops the run before its next
//!   step: the streamed files and the checkpoint are written for the step
//!   reached, `summary.json` is not written, and the error is
//!   [`crate::interrupt::Interrupted`].
//! - A blow-up ([`crate::Error::Blowup`]) syncs the streamed files (they keep
//!   the rows up to the failing step), writes the newest state that passed the
//!   guard to `DIR/last_good.data`, then fails naming step and particle. A later
//!   fresh run in `DIR` removes that `last_good.data` and the failed run's other
//!   outputs before its first step (unless it starts from that very file), and
//!   so does a `--resume` for `last_good.data`
//!   ([`crate::checkpoint::prepare_run_dir`], [`crate::checkpoint::mark_unfinished`]):
//!   a directory never holds a blow-up's state beside another run's results.
//! - stdout gets one result line; a closed pipe ends the command quietly with
//!   success, any other write error is an error.

use crate::checkpoint::{self, Checkpoint};
use crate::dynamics::{set_streaming_velocities, Dissipation, Md, MdParams};
use crate::error::readable;
use crate::io::appended::{Appended, Column, Layout};
use crate::io::atomic::write_atomic;
use crate::io::data::{read_data, write_data};
use crate::io::streams::{StreamSpec, Streams};
use crate::observe::{ObserveConfig, Observer, Sample, Summary};
use anyhow::{bail, Context};
use indicatif::ProgressBar;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// How the run starts its velocities.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
pub enum InitVelocity {
    /// `v_i = γ̇ y_i x̂` (zero peculiar velocity).
    Streaming,
    /// The data file's velocities (lab frame).
    Keep,
}

/// `--lf [--lf-gap H]`, the LF model's flags, shared by `md`, `flowcurve` (in
/// [`RunArgs`]) and `export-lammps md`, with their one rule
/// ([`LfArgs::gap`]).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct LfArgs {
    /// Pairwise normal damping of contacts (LF) instead of drag.
    #[arg(long)]
    pub lf: bool,
    /// LF: also damp the pairs whose surface gap r − σ_ij is below H ≥ 0 (the
    /// paper's damping "between neighbouring particles"; default 0: contacts only).
    #[arg(long, value_name = "H")]
    pub lf_gap: Option<f64>,
}

impl LfArgs {
    /// The LF damping gap with `--lf` (0 without `--lf-gap`), `None` without
    /// it; `--lf-gap` without `--lf` is refused (clap cannot require a flag
    /// that defaults to false).
    pub fn gap(&self) -> anyhow::Result<Option<f64>> {
        match (self.lf, self.lf_gap) {
            (true, gap) => Ok(Some(gap.unwrap_or(0.0))),
            (false, None) => Ok(None),
            (false, Some(_)) => bail!("--lf-gap is the damping gap of the LF model: it needs --lf"),
        }
    }
}

/// The run settings shared by `jamflow md` and `jamflow flowcurve` (one
/// definition of the flags and of their conversion, [`RunArgs::config`]).
#[derive(Debug, Clone, clap::Args)]
#[command(group(clap::ArgGroup::new("model").required(true).args(["nu", "lf"])))]
pub struct RunArgs {
    /// Friction coefficient ζ ≥ 0. Refused when ζ·dt ≥ 2 (drag ν = 1) or ≥ 1
    /// (LF): the explicit dissipative update diverges; warned when ζ·dt > 1 (ν = 1:
    /// the friction over-corrects, reversing a velocity's sign every step) or
    /// ≥ 1/6 (LF).
    #[arg(long)]
    pub zeta: f64,
    /// Drag exponent ν > 0: F = −ζ c |c|^(ν−1). For ν ≠ 1 the explicit update
    /// (as LAMMPS's) maps |c| = c₂ = (ζ dt/2)^(1/(1−ν)) to −c: for ν < 1 peculiar
    /// velocities do not decay below c₂ (a 2-cycle; warned when c₂/|γ̇| > 0.1),
    /// for ν > 1 faster ones diverge.
    #[arg(long)]
    pub nu: Option<f64>,
    #[command(flatten)]
    pub lf: LfArgs,
    /// Time step.
    #[arg(long, default_value_t = 0.05)]
    pub dt: f64,
    /// Strain to run (from the start of the run). For error bars the steady
    /// window after --transient needs at least 32 steps (σ is averaged every
    /// step) and 2 samples of the per-particle observables (every
    /// --sample-every steps): ⌈S/(|γ̇| dt)⌉ − ⌈S0/(|γ̇| dt)⌉ ≥ 32; a shorter run
    /// is warned about and its error bars are null.
    #[arg(long)]
    pub strain: f64,
    /// Strain discarded before averaging.
    #[arg(long, default_value_t = 0.0)]
    pub transient: f64,
    /// Write a checkpoint every K steps (0: only at the end).
    #[arg(long, default_value_t = 0)]
    pub checkpoint_every: u64,
    /// Continue from the checkpoint in the output directory.
    #[arg(long)]
    pub resume: bool,
    /// Time-series row and per-particle observables every M steps.
    #[arg(long, default_value_t = 10)]
    pub sample_every: u64,
    /// Verlet skin.
    #[arg(long, default_value_t = crate::quench::DEFAULT_SKIN)]
    pub skin: f64,
    /// Append a LAMMPS text dump frame to `traj.dump` at step 0 and every K steps
    /// (0: no dump).
    #[arg(long, default_value_t = 0)]
    pub dump_every: u64,
}

impl RunArgs {
    /// The validated run of `config` at shear rate `rate`.
    pub fn config(
        &self,
        config: &Path,
        rate: f64,
        init_velocity: InitVelocity,
    ) -> anyhow::Result<RunConfig> {
        let dissipation = match (self.nu, self.lf.gap()?) {
            (Some(nu), None) => Dissipation::Drag {
                zeta: self.zeta,
                nu,
            },
            (None, Some(gap)) => Dissipation::Lf {
                zeta: self.zeta,
                gap,
            },
            _ => bail!("give exactly one of --nu NU and --lf"),
        };
        let mut params = MdParams::new(self.dt, rate, dissipation);
        params.skin = self.skin;
        params.validate()?;
        let cfg = RunConfig {
            config: config.to_path_buf(),
            params,
            strain: self.strain,
            transient: self.transient,
            checkpoint_every: self.checkpoint_every,
            sample_every: self.sample_every,
            dump_every: self.dump_every,
            init_velocity,
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

/// Arguments of `jamflow md`.
#[derive(Debug, Clone, clap::Args)]
pub struct MdArgs {
    /// LAMMPS data file (atom_style sphere) with the starting configuration.
    pub config: PathBuf,
    /// Shear rate γ̇ (non-zero).
    #[arg(long, allow_hyphen_values = true)]
    pub rate: f64,
    #[command(flatten)]
    pub run: RunArgs,
    /// Initial velocities.
    #[arg(long, value_enum, default_value_t = InitVelocity::Streaming)]
    pub init_velocity: InitVelocity,
    /// Output directory (created if missing).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// Everything that defines a run (stored in `summary.json` and the checkpoint).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// The configuration file, recorded as text (a path that is not UTF-8 is
    /// recorded with U+FFFD for its invalid bytes; a resume compares the file's
    /// content, never this path).
    #[serde(serialize_with = "lossy_path")]
    pub config: PathBuf,
    pub params: MdParams,
    pub strain: f64,
    pub transient: f64,
    pub checkpoint_every: u64,
    pub sample_every: u64,
    /// Trajectory dump interval (0: none). Absent in checkpoints made before it
    /// existed, which had no dump.
    #[serde(default)]
    pub dump_every: u64,
    pub init_velocity: InitVelocity,
}

/// Serialises a path as text, lossily where it is not UTF-8 (serde refuses
/// such a path, which would make a run into or from any non-UTF-8 path fail
/// when it writes its checkpoint or summary).
fn lossy_path<S: serde::Serializer>(p: &Path, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&p.to_string_lossy())
}

impl RunConfig {
    /// Validates the arguments of `jamflow md` into a configuration.
    pub fn from_args(a: &MdArgs) -> anyhow::Result<Self> {
        a.run.config(&a.config, a.rate, a.init_velocity)
    }

    /// Checks the run-level settings (rate ≠ 0, strain, transient, sampling). A
    /// steady window below [`MIN_STEADY_SAMPLES`] steps or
    /// [`MIN_PARTICLE_SAMPLES`] per-particle samples is not an error (timing and
    /// trajectory runs are short on purpose) but a warning of
    /// [`RunConfig::warnings`]: its error bars are null.
    pub fn validate(&self) -> anyhow::Result<()> {
        if self.params.rate == 0.0 {
            bail!("--rate must be non-zero (the run length is given as a strain)");
        }
        if !(self.strain.is_finite() && self.strain > 0.0) {
            bail!(
                "--strain must be finite and positive, got {}",
                readable(self.strain)
            );
        }
        if !(self.transient.is_finite() && self.transient >= 0.0 && self.transient < self.strain) {
            bail!(
                "--transient must lie in [0, strain) = [0, {}), got {}",
                readable(self.strain),
                readable(self.transient)
            );
        }
        if self.sample_every == 0 {
            bail!("--sample-every must be ≥ 1");
        }
        crate::observe::viscosity_scale(self.params.rate, self.params.dissipation.nu(), "--rate")?;
        let step_strain = self.params.rate.abs() * self.params.dt;
        if self.strain < step_strain * (1.0 - 1e-9) {
            bail!(
                "--strain {} is less than the strain of one step, |rate| × dt = {step_strain:e}",
                readable(self.strain)
            );
        }
        let steps = self.strain / (self.params.rate.abs() * self.params.dt);
        if !(steps <= MAX_STEPS as f64) {
            bail!(
                "--strain {} at |rate| × dt = {:e} needs {:e} steps, more than the largest \
                 supported run of 2^53 = {MAX_STEPS} steps (step counts and times are \
                 exact up to it)",
                readable(self.strain),
                self.params.rate.abs() * self.params.dt,
                steps
            );
        }
        Ok(())
    }

    /// Lower bounds on the steady samples of the run: `(σ samples, per-particle
    /// samples)`. With `h = |γ̇| dt` and `T` = [`RunConfig::total_steps`], the
    /// steps averaged are `k0 … T`, where `k0` is the first step with
    /// `|γ_k − γ_0| ≥ S0` (step 0 itself is never averaged): `k0 = ⌈S0/h⌉`, or one
    /// more where the rounding of the strain difference lands just below an
    /// exact multiple, and 1 for `S0 = 0`; so `k0 ≤ ⌈S0/h⌉ + 1`. σ is averaged
    /// every step: at least `T − ⌈S0/h⌉` samples; the per-particle observables
    /// every `M` = `--sample-every` steps: at least `⌊T/M⌋ − ⌊⌈S0/h⌉/M⌋` (the
    /// multiples of `M` in `[⌈S0/h⌉ + 1, T]`). Call after the step count is known
    /// to be at most [`MAX_STEPS`].
    pub fn steady_samples_at_least(&self) -> (u64, u64) {
        let h = self.params.rate.abs() * self.params.dt;
        let t = self.total_steps();
        let before = ((self.transient / h).ceil() as u64).min(t);
        let m = self.sample_every.max(1);
        (t - before, t / m - before / m)
    }

    /// [`crate::dynamics::MdParams::warnings`] of the run's parameters and a
    /// steady window too short for error bars (printed when the run starts,
    /// listed in `summary.json`).
    pub fn warnings(&self) -> Vec<String> {
        let mut out = self.params.warnings();
        let (sigma, particle) = self.steady_samples_at_least();
        if sigma < MIN_STEADY_SAMPLES || particle < MIN_PARTICLE_SAMPLES {
            let h = self.params.rate.abs() * self.params.dt;
            let first = (self.transient / h).ceil();
            let need = MIN_STEADY_SAMPLES
                .max(MIN_PARTICLE_SAMPLES.saturating_mul(self.sample_every))
                as f64;
            out.push(format!(
                "--strain {} with --transient {} leaves too short a steady window for error \
                 bars: at least {sigma} steps (σ, η: {MIN_STEADY_SAMPLES} needed) and {particle} \
                 samples of the per-particle observables every --sample-every {} steps \
                 ({MIN_PARTICLE_SAMPLES} needed), so some error bars will be missing (null); \
                 for statistics run to --strain ≥ {:e}, discard less, or sample more often",
                readable(self.strain),
                readable(self.transient),
                self.sample_every,
                (first + need) * h
            ));
        }
        out
    }

    /// Steps for the whole run: `⌈S/(|γ̇| dt)⌉` (at most [`MAX_STEPS`] once
    /// [`RunConfig::validate`] has passed).
    pub fn total_steps(&self) -> u64 {
        let s = self.strain / (self.params.rate.abs() * self.params.dt);
        (s - 1e-9).ceil().max(1.0) as u64
    }
}

/// Largest run, in steps: `2^53`, below which every step number and
/// `step × dt` is exact in f64.
pub const MAX_STEPS: u64 = 1 << 53;

/// Fewest steady steps a run may average (σ and η are averaged every step; at
/// least 2 values give an error bar, 32 give two blocking levels of
/// [`crate::observe::MIN_BLOCKS`] blocks). Fewer are warned about
/// ([`RunConfig::warnings`], [`RunConfig::steady_samples_at_least`]); their error
/// bars are null.
pub const MIN_STEADY_SAMPLES: u64 = 32;

/// Fewest steady samples of the per-particle observables (`⟨Δ_y²⟩`,
/// `⟨|Δ|^(1+ν)⟩`, `P(Δ_y)`, taken every `--sample-every` steps): 2, the fewest
/// with an error bar.
pub const MIN_PARTICLE_SAMPLES: u64 = 2;

/// Columns of `timeseries.csv`.
pub const TIMESERIES_HEADER: &str = "step,time,strain,sigma,sigma_el,sigma_kin,sigma_diss,p_xx,p_yy,p_xy,\
dissipation,dissipation_formula,e_pot,k_pec,z,max_overlap,ledger_work,ledger_dissipated,ledger_delta_energy,ledger_residual";

/// `timeseries.csv` as an appended file: the header, then one line per row
/// whose first field is its step, then 19 floats ([`timeseries_row`]; a resume
/// checks every kept row against these columns).
const TIMESERIES: Layout = Layout::csv("time series", TIMESERIES_HEADER, 0, &TIMESERIES_COLUMNS);

/// What each column of [`TIMESERIES_HEADER`] holds: the step, then floats.
const TIMESERIES_COLUMNS: [Column; 20] = {
    let mut c = [Column::Float; 20];
    c[0] = Column::Count;
    c
};

fn timeseries_row(out: &mut String, s: &Sample, md: &Md) {
    let p = s.pressure();
    let l = md.ledger();
    let _ = writeln!(
        out,
        "{},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?}",
        s.step,
        s.time,
        s.strain,
        s.sigma(),
        s.sigma_el(),
        s.sigma_kin(),
        s.sigma_diss(),
        p[(0, 0)],
        p[(1, 1)],
        p[(0, 1)],
        s.dissipation,
        s.dissipation_formula,
        s.energy,
        s.kinetic,
        s.z(),
        s.max_overlap,
        l.work(),
        l.dissipated(),
        l.delta_energy(),
        l.residual()
    );
}

/// Appends the row of `md`'s current step to `series` (`buf`: reused scratch).
fn append_row(series: &mut Appended, buf: &mut String, md: &Md) -> anyhow::Result<()> {
    buf.clear();
    timeseries_row(buf, md.sample(), md);
    Ok(series.append(buf.as_bytes())?)
}

#[derive(Serialize)]
struct SummaryFile<'a> {
    #[serde(flatten)]
    summary: &'a Summary,
    config: &'a RunConfig,
    /// [`warnings`] of the run.
    warnings: Vec<String>,
}

/// Largest `|residual/W|` of the energy ledger before a run is flagged: 50× the
/// bound `tests/md_ledger.rs` asserts at the default dt (2e−4 … 8e−4).
pub const LEDGER_WARN: f64 = 1e-2;

/// What makes a finished run's numbers suspect (listed in `summary.json` and
/// printed on stderr): an energy ledger that does not close (the time step is
/// too large for the run, or the dissipation too stiff for it).
///
/// Without shear work (`W = 0`: a run too short to book a step — a 1-step
/// timing run, the ledger starts after the first step — or one whose stress
/// stays 0, e.g. a single disk or disks that never touch), `residual/W` is
/// undefined (NaN in [`Summary`], `null` in `summary.json`); the residual is
/// then measured against the largest of `|D|` and `|Δ(K_pec + U)|`, and a
/// ledger that books nothing at all (all three 0) closes exactly.
pub fn warnings(s: &Summary) -> Vec<String> {
    let l = &s.ledger;
    let mut out = Vec::new();
    let dt_advice = format!(
        "the time step dt = {} is probably too large for this run, so its averages are \
         unreliable",
        readable(s.dt)
    );
    if l.work != 0.0 {
        let r = l.relative_residual;
        if !(r.abs() <= LEDGER_WARN) {
            out.push(format!(
                "the energy ledger does not close: residual/W = {r:.3e} (|·| > \
                 {LEDGER_WARN:e}); {dt_advice}"
            ));
        }
    } else {
        let scale = l.dissipated.abs().max(l.delta_energy.abs());
        if !(l.residual.abs() <= LEDGER_WARN * scale) {
            out.push(format!(
                "the energy ledger does not close: no shear work (W = 0), residual = {:.3e} \
                 against D = {:.3e}, Δ(K_pec + U) = {:.3e} (|residual| > {LEDGER_WARN:e} of \
                 the larger); {dt_advice}",
                l.residual, l.dissipated, l.delta_energy
            ));
        }
    }
    out
}

/// The ledger's closure for the result line: `residual/W`, or without shear
/// work (`W = 0`, where the ratio is undefined; [`warnings`]) the absolute
/// residual.
fn ledger_closure(l: &crate::observe::LedgerSummary) -> String {
    if l.work != 0.0 {
        format!("ledger residual/W = {:.2e}", l.relative_residual)
    } else {
        format!(
            "ledger residual = {:.2e} (no shear work: W = 0)",
            l.residual
        )
    }
}

/// The end-of-run outputs (the streamed files are synced by the last
/// checkpoint), `summary.json` last.
fn write_outputs(dir: &Path, cfg: &RunConfig, md: &Md, obs: &Observer) -> anyhow::Result<Summary> {
    let summary = obs.summary(md);
    let json = serde_json::to_string_pretty(&SummaryFile {
        summary: &summary,
        config: cfg,
        warnings: cfg
            .warnings()
            .into_iter()
            .chain(warnings(&summary))
            .collect(),
    })?;
    obs.blocked_histogram().write_files(dir)?;
    let title = format!("jamflow md step {}", md.step_count());
    write_data(&dir.join("final.data"), &md.system(), &title)?;
    // Last: its presence marks the run as complete (`reproduce` skips such jobs).
    write_atomic(&dir.join("summary.json"), json.as_bytes())?;
    Ok(summary)
}

/// What a checkpoint must agree with to be resumed (its `extra`, as JSON).
#[derive(Serialize, Deserialize)]
struct ResumeKey {
    run: RunConfig,
    /// [`crate::checkpoint::fnv1a`] of the configuration file's bytes.
    config_fnv1a: u64,
}

/// Refuses to resume `saved` with `now` unless they differ only in the strain
/// (which may extend the run, not cut it below `done` steps), the checkpoint
/// interval and the configuration file's path (its content must be the same).
fn check_resume(saved: &ResumeKey, now: &RunConfig, fnv: u64, done: u64) -> anyhow::Result<()> {
    if saved.config_fnv1a != fnv {
        bail!(
            "the checkpoint was made from another configuration file than {} \
             (its content differs)",
            now.config.display()
        );
    }
    let norm = |c: &RunConfig| RunConfig {
        config: PathBuf::new(),
        strain: 0.0,
        checkpoint_every: 0,
        ..c.clone()
    };
    if norm(&saved.run) != norm(now) {
        bail!(
            "the checkpoint's run settings differ from the command line's (only --strain, \
             --checkpoint-every and the path of the same configuration may change): {}",
            super::differences(&norm(&saved.run), &norm(now))
        );
    }
    if now.total_steps() < done {
        bail!(
            "the checkpoint has {done} steps, more than --strain {} gives ({} steps)",
            readable(now.strain),
            now.total_steps()
        );
    }
    Ok(())
}

/// Writes the checkpoint of the current step, after the streamed files are on
/// disk up to it (module doc: a checkpoint never refers to rows or frames that
/// are not on disk).
fn save_checkpoint(
    dir: &Path,
    key: &ResumeKey,
    md: &Md,
    obs: &Observer,
    streams: &mut Streams,
) -> anyhow::Result<()> {
    streams.sync()?;
    let extra = serde_json::to_string(key)?;
    checkpoint::save(
        &dir.join("checkpoint.bin"),
        &Checkpoint::capture(md, obs, extra),
    )?;
    Ok(())
}

/// Runs one configuration into `dir` (shared with `flowcurve`). `progress`, if
/// given, is advanced by steps.
pub fn execute(
    cfg: &RunConfig,
    resume: bool,
    dir: &Path,
    progress: Option<&ProgressBar>,
) -> anyhow::Result<Summary> {
    let bytes = std::fs::read(&cfg.config).map_err(|e| crate::Error::io(&cfg.config, e))?;
    let key = ResumeKey {
        run: cfg.clone(),
        config_fnv1a: checkpoint::fnv1a(&bytes),
    };
    let ckpt_path = dir.join("checkpoint.bin");
    let dump_path = dir.join("traj.dump");
    let series_path = dir.join("timeseries.csv");
    let mut row = String::new();
    let (mut md, mut obs) = if resume {
        let ck = checkpoint::load(&ckpt_path)
            .with_context(|| format!("--resume needs {}", ckpt_path.display()))?;
        let saved: ResumeKey = serde_json::from_str(&ck.extra).with_context(|| {
            format!("{}: no run settings in the checkpoint", ckpt_path.display())
        })?;
        check_resume(&saved, cfg, key.config_fnv1a, ck.state.step)
            .with_context(|| format!("cannot resume from {}", ckpt_path.display()))?;
        ck.restore()?
    } else {
        let (mut sys, _) = read_data(&cfg.config)?;
        if cfg.init_velocity == InitVelocity::Streaming {
            set_streaming_velocities(&mut sys, cfg.params.rate, None);
        }
        let md = Md::new(sys, cfg.params)
            .with_context(|| format!("starting the run from {}", cfg.config.display()))?;
        let ocfg = ObserveConfig {
            transient_strain: cfg.transient,
            every: cfg.sample_every,
            ..Default::default()
        };
        let obs = Observer::new(ocfg, md.strain())?;
        (md, obs)
    };
    checkpoint::prepare_run_dir(dir, resume, &cfg.config)?;
    let step = md.step_count();
    let spec = StreamSpec {
        series: &series_path,
        every: cfg.sample_every,
        layout: &TIMESERIES,
        dump: &dump_path,
        dump_every: cfg.dump_every,
        dump_dt: Some(cfg.params.dt),
    };
    let mut streams = if resume {
        let streams = Streams::resume(&spec, md.system().len(), step, &ckpt_path)?;
        checkpoint::mark_unfinished(dir)?;
        streams
    } else {
        let mut streams = Streams::create(&spec, &md.system(), step)?;
        append_row(&mut streams.series, &mut row, &md)?;
        streams
    };
    for w in cfg.warnings() {
        let msg = format!("jamflow: warning: {}: {w}", dir.display());
        match progress {
            Some(p) => p.suspend(|| eprintln!("{msg}")),
            None => eprintln!("{msg}"),
        }
    }
    let total = cfg.total_steps();
    if let Some(p) = progress {
        p.set_length(total);
        p.set_position(md.step_count().min(total));
    }
    while md.step_count() < total {
        if crate::interrupt::requested() {
            save_checkpoint(dir, &key, &md, &obs, &mut streams)?;
            return Err(crate::interrupt::Interrupted {
                step: md.step_count(),
                total,
                checkpoint: ckpt_path.display().to_string(),
            }
            .into());
        }
        if let Err(e) = md.step() {
            // The rows and frames up to the failing step stay on disk.
            let e = streams.fail(anyhow::Error::new(e));
            if let Some(good) = md.last_good() {
                let title = format!("jamflow md last good state, step {}", good.step);
                write_data(&dir.join("last_good.data"), &good.system(), &title)?;
            }
            return Err(e.context(format!(
                "MD run in {} stopped; the last good state is in last_good.data",
                dir.display()
            )));
        }
        obs.observe(&md);
        let step = md.step_count();
        if streams.series.due(step) {
            append_row(&mut streams.series, &mut row, &md)?;
        }
        streams.record_frame(step, || md.system())?;
        if cfg.checkpoint_every > 0 && step % cfg.checkpoint_every == 0 && step < total {
            save_checkpoint(dir, &key, &md, &obs, &mut streams)?;
        }
        if let Some(p) = progress {
            if step % 256 == 0 {
                p.set_position(step);
            }
        }
    }
    save_checkpoint(dir, &key, &md, &obs, &mut streams)?;
    let summary = write_outputs(dir, cfg, &md, &obs)?;
    if let Some(p) = progress {
        p.set_position(total);
    }
    Ok(summary)
}

/// A progress bar on stderr, hidden when stderr is not a terminal.
pub fn progress_bar(len: u64, label: &str) -> ProgressBar {
    super::progress::bar(
        len,
        "{prefix:>14} [{elapsed_precise}] {wide_bar} {pos}/{len} steps (eta {eta})",
        label,
    )
}

/// Runs `jamflow md`.
pub fn run(args: &MdArgs) -> anyhow::Result<()> {
    let cfg = RunConfig::from_args(args)?;
    let bar = progress_bar(cfg.total_steps(), "md");
    let summary = execute(&cfg, args.run.resume, &args.output, Some(&bar))?;
    bar.finish_and_clear();
    for w in warnings(&summary) {
        eprintln!("jamflow md: warning: {w}");
    }
    let line = format!(
        "eta = {:.6e} ± {:.2e}, <sigma> = {:.6e} ± {:.2e}, <Gamma> = {:.6e}, Z = {:.3}, {} ({})",
        summary.eta,
        summary.eta_err,
        summary.shear_stress,
        summary.shear_stress_err,
        summary.dissipation,
        summary.z,
        ledger_closure(&summary.ledger),
        args.output.join("summary.json").display()
    );
    super::print_stdout(&line)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::minimize::Fire;
    use crate::system::System;

    fn args(dir: &Path, data: &Path) -> MdArgs {
        MdArgs {
            config: data.to_path_buf(),
            rate: 1e-2,
            run: RunArgs {
                zeta: 1.0,
                nu: Some(1.0),
                lf: LfArgs::default(),
                dt: 0.05,
                strain: 0.6,
                transient: 0.2,
                checkpoint_every: 0,
                resume: false,
                sample_every: 10,
                skin: 0.3,
                dump_every: 50,
            },
            init_velocity: InitVelocity::Streaming,
            output: dir.to_path_buf(),
        }
    }

    #[test]
    fn the_rows_the_writer_prints_pass_the_resume_check() {
        assert_eq!(
            TIMESERIES_HEADER.split(',').count(),
            TIMESERIES_COLUMNS.len()
        );
        let mut sys = System::bidisperse(32, 0.8, 3).unwrap();
        crate::quench::quench(&mut sys, &Fire::default()).unwrap();
        set_streaming_velocities(&mut sys, 1e-2, None);
        let params = MdParams::new(0.05, 1e-2, Dissipation::Drag { zeta: 1.0, nu: 1.0 });
        let mut md = Md::new(sys, params).unwrap();
        let mut row = String::new();
        for _ in 0..20 {
            row.clear();
            timeseries_row(&mut row, md.sample(), &md);
            TIMESERIES.check_row(row.trim_end()).unwrap();
            md.step().unwrap();
        }
        assert!(TIMESERIES.check_row(&row.replacen(',', ",,", 1)).is_err());
    }

    #[test]
    fn without_shear_work_the_ledger_is_judged_by_its_residual() {
        let mut sys = System::bidisperse(32, 0.8, 3).unwrap();
        crate::quench::quench(&mut sys, &Fire::default()).unwrap();
        let md = Md::new(sys, MdParams::new(0.05, 1e-2, Dissipation::None)).unwrap();
        let obs = Observer::new(ObserveConfig::default(), md.strain()).unwrap();
        let mut s = obs.summary(&md);
        let l = &mut s.ledger;
        (l.work, l.dissipated, l.delta_energy, l.residual) = (0.0, 0.0, 0.0, 0.0);
        l.relative_residual = f64::NAN;
        // Nothing booked: closes exactly, and the result line says why no ratio.
        assert!(warnings(&s).is_empty());
        assert_eq!(
            ledger_closure(&s.ledger),
            "ledger residual = 0.00e0 (no shear work: W = 0)"
        );
        // Dissipation without shear work: judged against D and ΔE.
        let l = &mut s.ledger;
        (l.dissipated, l.delta_energy, l.residual) = (2.0, -2.0 + 1e-9, 1e-9);
        assert!(warnings(&s).is_empty());
        s.ledger.residual = 0.1;
        let w = warnings(&s);
        assert!(
            w.len() == 1 && w[0].contains("no shear work (W = 0)"),
            "{w:?}"
        );
        // With shear work, residual/W as before.
        s.ledger.work = 1.0;
        s.ledger.relative_residual = 0.1;
        assert!(warnings(&s)[0].contains("residual/W = 1.000e-1"));
        assert!(ledger_closure(&s.ledger).starts_with("ledger residual/W = 1.00e-1"));
    }

    #[test]
    fn run_writes_outputs_and_resume_is_bit_identical() {
        let tmp = tempfile::tempdir().unwrap();
        let mut sys = System::bidisperse(64, 0.8, 3).unwrap();
        crate::quench::quench(&mut sys, &Fire::default()).unwrap();
        let data = tmp.path().join("start.data");
        write_data(&data, &sys, "test").unwrap();

        let full = tmp.path().join("full");
        run(&args(&full, &data)).unwrap();
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(full.join("summary.json")).unwrap())
                .unwrap();
        for key in [
            "eta",
            "eta_err",
            "shear_stress",
            "shear_stress_err",
            "dissipation",
            "z",
        ] {
            assert!(summary[key].is_number(), "summary.json lacks {key}");
        }
        for key in ["work", "dissipated", "delta_energy", "residual"] {
            assert!(
                summary["ledger"][key].is_number(),
                "summary.json lacks ledger.{key}"
            );
        }
        let series = std::fs::read_to_string(full.join("timeseries.csv")).unwrap();
        assert!(series.starts_with(TIMESERIES_HEADER));
        assert_eq!(
            series.lines().count(),
            2 + 1200 / 10,
            "header, step 0, one row per 10 steps"
        );
        assert!(
            std::fs::read_to_string(full.join("p_delta_y.csv"))
                .unwrap()
                .lines()
                .count()
                > 100
        );

        // Half the run, then resume to the full strain.
        let part = tmp.path().join("part");
        let mut a = args(&part, &data);
        a.run.strain = 0.3;
        a.run.checkpoint_every = 200;
        run(&a).unwrap();
        let mut b = args(&part, &data);
        b.run.resume = true;
        run(&b).unwrap();
        let dump = std::fs::read_to_string(full.join("traj.dump")).unwrap();
        assert_eq!(
            dump.matches("ITEM: TIMESTEP\n").count(),
            1 + 1200 / 50,
            "a frame at step 0 and every 50 steps"
        );
        assert_eq!(dump.lines().count(), 25 * (11 + 64), "timed frames");
        assert!(dump.starts_with("ITEM: TIME\n0.0\nITEM: TIMESTEP\n0\n"));
        assert!(dump.contains("ITEM: TIME\n2.5\nITEM: TIMESTEP\n50\n"));
        for f in [
            "summary.json",
            "timeseries.csv",
            "p_delta_y.csv",
            "final.data",
            "traj.dump",
        ] {
            let (x, y) = (
                std::fs::read(full.join(f)).unwrap(),
                std::fs::read(part.join(f)).unwrap(),
            );
            if f == "summary.json" {
                // Only the recorded command line differs (checkpoint_every).
                let mut x: serde_json::Value = serde_json::from_slice(&x).unwrap();
                let mut y: serde_json::Value = serde_json::from_slice(&y).unwrap();
                x.as_object_mut().unwrap().remove("config");
                y.as_object_mut().unwrap().remove("config");
                assert_eq!(x, y);
            } else {
                assert_eq!(x, y, "{f} differs after resume");
            }
        }
        // Resume with other parameters is refused.
        let mut c = args(&part, &data);
        c.run.resume = true;
        c.run.dt = 0.04;
        let e = format!("{:#}", run(&c).unwrap_err());
        assert!(
            e.contains("cannot resume") && e.contains("run settings differ"),
            "{e}"
        );
    }

    #[test]
    fn bad_arguments_are_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("x.data");
        let mut a = args(tmp.path(), &p);
        a.run.transient = 0.7;
        assert!(RunConfig::from_args(&a).is_err());
        let mut a = args(tmp.path(), &p);
        a.rate = 0.0;
        assert!(RunConfig::from_args(&a).is_err());
        let mut a = args(tmp.path(), &p);
        a.run.lf.lf = true;
        assert!(RunConfig::from_args(&a).is_err());
        let mut a = args(tmp.path(), &p);
        a.run.zeta = -1.0;
        assert!(RunConfig::from_args(&a).is_err());
        // ζ dt = 2 for ν = 1 drag: the friction update diverges.
        let mut a = args(tmp.path(), &p);
        a.run.zeta = 40.0;
        let e = format!("{:#}", RunConfig::from_args(&a).unwrap_err());
        assert!(e.contains("zeta") && e.contains("ζ·dt = 2"), "{e}");
    }

    #[test]
    fn a_steady_window_below_the_minimum_is_warned_about() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("x.data");
        // Exact dyadics: h = |γ̇| dt = 1/32, 64 steps; --transient 1 = 32 steps.
        let mut a = args(tmp.path(), &p);
        (a.rate, a.run.dt, a.run.strain, a.run.sample_every) = (0.5, 0.0625, 2.0, 16);
        a.run.transient = 1.0;
        let cfg = RunConfig::from_args(&a).unwrap();
        assert_eq!(cfg.total_steps(), 64);
        assert_eq!(
            cfg.steady_samples_at_least(),
            (32, 2),
            "at least steps 33…64; 48 and 64"
        );
        assert!(cfg.warnings().is_empty(), "{:?}", cfg.warnings());
        let warning = |a: &MdArgs| RunConfig::from_args(a).unwrap().warnings().join("; ");
        // One step more of transient: 31 steady steps.
        a.run.transient = 33.0 / 32.0;
        let e = warning(&a);
        assert!(
            e.contains("at least 31 steps")
                && e.contains("32 needed")
                && e.contains("--strain ≥ 2.03125"),
            "{e}"
        );
        // Enough steps, but one per-particle sample (every 32 steps).
        a.run.transient = 1.0;
        a.run.sample_every = 32;
        let e = warning(&a);
        assert!(e.contains("1 samples of the per-particle"), "{e}");
        // No transient: every step 1…T is steady.
        a.run.transient = 0.0;
        let cfg = RunConfig::from_args(&a).unwrap();
        assert_eq!(cfg.steady_samples_at_least(), (64, 2));
    }
}
