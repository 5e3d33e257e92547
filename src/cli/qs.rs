//! `jamflow qs CONFIG.data --steps K [--gamma0 G] [--minimizer cg|fire] [--zeta Z]
//! [--transient S] [--checkpoint-every K] [--dump-every K] [--resume] -o DIR`: a
//! quasistatic shear run ([`crate::qs`]) with its observables ([`crate::qs::observe`]).
//!
//! `--transient S` (strain, default 0: every step is averaged) leaves the start-up
//! transient out of the observables, as `jamflow md --transient` does, with one
//! difference at the boundary: the steps `k` whose accumulated strain since the
//! run's start, `k|γ₀|`, is `≤ S` are left out (MD keeps the step that reaches
//! `S` exactly)
//! ([`crate::qs::observe::transient_steps`]; at least one step must remain). They
//! stay in `steps.csv` and in the run's bookkeeping (`steps`, `unconverged_steps`,
//! stop reasons, force evaluations); `summary.json` gives `transient` (S),
//! `transient_steps` and `steps_observed`.
//!
//! Outputs in `DIR`. Streamed (appended through a buffer, [`crate::io::appended`],
//! so memory does not grow with the run):
//! - `steps.csv`: the header [`crate::qs::observe::CSV_HEADER`], then one row per
//!   step done (steps `1, 2, …`; [`crate::qs::observe::csv_row`]);
//! - with `--dump-every K`, `traj.dump` ([`crate::io::trajectory`]): the
//!   configuration at step 0 and after every `K`-th step as LAMMPS text dump
//!   frames (timestep = QS step).
//!
//! Written atomically ([`write_atomic`]):
//! - `p_delta_y.csv`: the histogram `P(Δ_y)` ([`crate::observe::Histogram::to_csv`]),
//!   and `p_delta_y_blocks.csv`, the same in blocks of consecutive steps
//!   ([`crate::observe::BlockedHistogram`]);
//! - `summary.json` (only when the run is complete, written last): run parameters and [`crate::qs::observe::QsSummary`]
//!   (`eta_qs` keyed by ν as `"0.6667"`, `"1"`, `"1.3333"`, each `{mean, err}`,
//!   with its blocking curve `eta_qs_blocking`; `eta_qs_lf` over the run's LF pair
//!   set and `eta_qs_lf_contacts` over its pairs overlapping after the affine
//!   move; `delta_y_rms`, `transient_steps`, `steps_observed`,
//!   `unconverged_steps`, `force_evaluations`, …);
//! - `final.data`: the configuration after the last step;
//! - `checkpoint.bin`: the complete run state (postcard, magic `JAMFLOWQ`,
//!   [`VERSION`]; the per-step rows are in `steps.csv`, not in the checkpoint);
//! - `timing.json`: wall-clock seconds (the only output that is not reproducible).
//!
//! `--steps K` is the total number of steps (≥ 1). `--resume` continues the run in `DIR`
//! from its checkpoint up to `K` steps; it refuses a checkpoint made from another
//! configuration file (FNV-1a fingerprint of its bytes) or with other parameters.
//! Steps depend only on the configuration (the neighbour list is rebuilt at every
//! step), so "2n steps" and "n steps, resume, n more" give identical bytes in every
//! output except `timing.json`. A step that does not converge is recorded and
//! counted (`unconverged_steps`); the run goes on. Checkpoints (`--checkpoint-every`)
//! write every output but `summary.json` for the step reached; so does a
//! termination signal ([`crate::interrupt`]) before the next step, which then
//! ends the run with [`crate::interrupt::Interrupted`]. At every checkpoint the
//! streamed files are flushed and fsynced first and the checkpoint written last,
//! so the rows and frames up to its step are on disk whenever it is (a kill in
//! between leaves only records past it). On `--resume`, `steps.csv` must hold
//! every row up to the checkpoint's step in order, and `traj.dump` (which needs
//! the same `K`) every frame (an error naming the file, line and first missing
//! record otherwise: they cannot be regenerated); both are cut back to that step
//! before appending, so they end byte-identical to an uninterrupted run's. Then
//! `summary.json` is removed ([`crate::checkpoint::mark_unfinished`]) before the
//! first step: a finished run extended with a larger `--steps` is unfinished
//! until it ends again. A step that fails (an error, not an unconverged
//! minimisation) syncs the streamed files, which keep the rows and frames of the
//! steps before it, and ends the run with the error. A checkpoint of format
//! version 4 (which carried the per-step rows too) or 5 is still read, the
//! rows dropped and the P(Δ_y) histogram kept without blocks (no jackknife
//! error for that run). The observer, transient
//! included, is part of the checkpoint, so a run resumed inside or after its
//! transient ends as an uninterrupted one; `--transient` may not change on
//! `--resume`. Standalone runs draw no progress bar; [`execute`] advances one
//! given by its caller (`jamflow reproduce`) by steps.

use crate::checkpoint;
use crate::error::Error;
use crate::io::appended::Layout;
use crate::io::atomic::write_atomic;
use crate::io::data::{read_data, write_data_string};
use crate::io::streams::{StreamSpec, Streams};
use crate::qs::observe::{
    csv_row, transient_steps, QsObserveConfig, QsObserver, QsObserverV5, QsSummary, CSV_COLUMNS,
    CSV_HEADER,
};
use crate::qs::{step, LfPairs, Minimizer, QsParams, StepRecord, DEFAULT_GAMMA0, DEFAULT_MARGIN};
use crate::system::System;
use anyhow::Context;
use indicatif::ProgressBar;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The minimiser of `--minimizer`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
pub enum MinimizerArg {
    /// Polak–Ribière conjugate gradients (the paper's choice).
    Cg,
    /// FIRE 2.0 (initial step 0.04 in `qs`, below the disks' stability bound;
    /// 0.1 in `init --minimizer fire`, as every reference configuration).
    Fire,
}

/// Arguments of `jamflow qs`.
#[derive(Debug, Clone, clap::Args)]
pub struct QsArgs {
    /// LAMMPS data file (atom_style sphere), e.g. from `jamflow init`.
    pub config: PathBuf,
    /// Total number of QS steps.
    #[arg(long)]
    pub steps: u64,
    /// Strain step γ₀.
    #[arg(long, default_value_t = DEFAULT_GAMMA0, allow_hyphen_values = true)]
    pub gamma0: f64,
    /// Minimiser.
    #[arg(long, value_enum, default_value_t = MinimizerArg::Cg)]
    pub minimizer: MinimizerArg,
    /// Friction coefficient ζ of the η_QS predictions.
    #[arg(long, default_value_t = 1.0)]
    pub zeta: f64,
    /// Strain discarded before averaging: steps whose accumulated strain since
    /// the run's start is ≤ S enter no observable (they stay in steps.csv).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub transient: f64,
    /// Write the checkpoint (and every output but summary.json) every K steps (0: at the end only).
    #[arg(long, default_value_t = 0)]
    pub checkpoint_every: u64,
    /// Continue the run in DIR from its checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Append the configuration to `traj.dump` (LAMMPS text dump) at step 0 and
    /// every K steps (0: no dump); K = 1 gives the frames `jamflow analyze --mode
    /// qs` reads as one QS step each.
    #[arg(long, default_value_t = 0)]
    pub dump_every: u64,
    /// Force tolerance on the 2-norm of the global force vector. Where it lies
    /// below the force's own rounding floor (large N) a step ends on
    /// `rounding_floor` (converged) instead.
    #[arg(long, default_value_t = 1e-12)]
    pub ftol: f64,
    /// Relative radius margin ε of the surrogate energy (0: true energy only).
    #[arg(long, default_value_t = DEFAULT_MARGIN)]
    pub margin: f64,
    /// Evaluation limit per minimisation.
    #[arg(long, default_value_t = 1_000_000)]
    pub max_evaluations: u64,
    /// LF pair set: pairs within this gap h after the affine move (default:
    /// overlapping pairs, h = 0); refused when the box cannot hold it (a cell
    /// list of reach 2 r_max + h needs 3×3 cells; the message gives the bound).
    #[arg(long)]
    pub lf_gap: Option<f64>,
    /// Drag exponents ν of η_QS(ν), comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_values_t = [2.0 / 3.0, 1.0, 4.0 / 3.0]
    )]
    pub nu: Vec<f64>,
    /// Output directory (created if missing).
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Checkpoint magic and version.
pub const MAGIC: [u8; 8] = *b"JAMFLOWQ";
/// Checkpoint format version (2: checksum; 3: the transient, the LF contact sums;
/// 4: the jammed-step count; 5: no per-step records, they are streamed to
/// `steps.csv`; 6: the P(Δ_y) histogram in blocks). Versions 4 and 5 are still
/// read ([`QsState::from_bytes`]).
pub const VERSION: u32 = 6;

/// `steps.csv` as an appended file: the header, then one row per step done
/// (the first at step 1) whose first field is its step.
const STEPS: Layout = Layout::csv("per-step table", CSV_HEADER, 1, &CSV_COLUMNS);

/// The complete state of a QS run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QsState {
    /// FNV-1a 64 of the configuration file's bytes.
    pub fingerprint: u64,
    pub params: QsParams,
    pub observe: QsObserveConfig,
    /// `--transient` S as given (its steps are in [`QsObserveConfig::transient_steps`]).
    pub transient: f64,
    pub system: System,
    /// Steps done.
    pub step: u64,
    pub observer: QsObserver,
}

/// A [`QsState`] of checkpoint format version 4: the same fields in the same
/// order, with the per-step records between `step` and `observer` and the
/// observer before blocks (postcard encodes a tuple as a struct).
type QsStateV4 = (
    u64,
    QsParams,
    QsObserveConfig,
    f64,
    System,
    u64,
    Vec<StepRecord>,
    QsObserverV5,
);

/// A [`QsState`] of checkpoint format version 5: the observer before blocks.
type QsStateV5 = (
    u64,
    QsParams,
    QsObserveConfig,
    f64,
    System,
    u64,
    QsObserverV5,
);

impl QsState {
    /// Checkpoint bytes ([`crate::checkpoint::seal`]ed postcard body).
    pub fn to_bytes(&self) -> crate::Result<Vec<u8>> {
        let body = postcard::to_stdvec(self)
            .map_err(|e| Error::Blowup(format!("checkpoint serialisation failed: {e}")))?;
        Ok(checkpoint::seal(&MAGIC, VERSION, &body))
    }

    /// Parses checkpoint bytes of [`VERSION`], or of version 4 (its per-step
    /// records, which `steps.csv` holds, are dropped) or 5 (versions 4 and 5:
    /// the P(Δ_y) histogram without blocks, which the run then keeps unblocked,
    /// [`crate::observe::BlockedHistogram::unblocked`]); `origin` names the file
    /// in errors.
    pub fn from_bytes(bytes: &[u8], origin: &Path) -> crate::Result<Self> {
        let corrupt = |e: postcard::Error| Error::Parse {
            file: origin.to_path_buf(),
            line: 0,
            field: "checkpoint".into(),
            reason: format!("corrupt body: {e}"),
        };
        let (version, body) =
            checkpoint::unseal_versions(bytes, &MAGIC, &[4, 5, VERSION], "QS", origin)?;
        let (fingerprint, params, observe, transient, system, step, observer) = match version {
            4 => {
                let (f, p, o, t, s, k, _records, obs): QsStateV4 =
                    postcard::from_bytes(body).map_err(corrupt)?;
                (f, p, o, t, s, k, obs)
            }
            5 => postcard::from_bytes::<QsStateV5>(body).map_err(corrupt)?,
            _ => return postcard::from_bytes(body).map_err(corrupt),
        };
        Ok(Self {
            fingerprint,
            params,
            observe,
            transient,
            system,
            step,
            observer: observer.into(),
        })
    }
}

/// The parameters the arguments stand for.
pub fn params(a: &QsArgs) -> anyhow::Result<(QsParams, QsObserveConfig)> {
    let minimizer = match a.minimizer {
        MinimizerArg::Cg => {
            let mut m = Minimizer::cg();
            if let Minimizer::Cg(c) = &mut m {
                c.criteria.ftol = a.ftol;
                c.criteria.max_evaluations = a.max_evaluations;
            }
            m
        }
        MinimizerArg::Fire => {
            let mut m = Minimizer::fire();
            if let Minimizer::Fire(f) = &mut m {
                f.ftol = a.ftol;
                f.max_evaluations = a.max_evaluations;
            }
            m
        }
    };
    let p = QsParams {
        gamma0: a.gamma0,
        minimizer,
        margin: a.margin,
        lf_pairs: match a.lf_gap {
            None => LfPairs::Overlap,
            Some(h) => LfPairs::Gap(h),
        },
        ..QsParams::default()
    };
    p.validate()?;
    let o = QsObserveConfig {
        zeta: a.zeta,
        nus: a.nu.clone(),
        transient_steps: transient_steps(a.transient, a.gamma0)
            .with_context(|| format!("--transient {}", crate::error::readable(a.transient)))?,
        ..QsObserveConfig::default()
    };
    if o.transient_steps >= a.steps {
        anyhow::bail!(
            "--transient {} covers {} steps of γ₀ = {:e}, not fewer than --steps {}: \
             no step would be averaged",
            a.transient,
            o.transient_steps,
            a.gamma0,
            a.steps
        );
    }
    Ok((p, o))
}

/// The `summary.json` document.
#[derive(Debug, Serialize)]
pub struct SummaryFile<'a> {
    pub config: String,
    pub phi: f64,
    pub side: f64,
    pub gamma0: f64,
    pub strain: f64,
    /// `--transient` S (strain; [`QsSummary::transient_steps`] steps).
    pub transient: f64,
    pub minimizer: &'static str,
    pub params: &'a QsParams,
    pub lf_pairs: String,
    #[serde(flatten)]
    pub summary: QsSummary,
}

/// The streamed files of a run in `a.output` ([`Streams`]: `steps.csv`, one
/// row per step from step 1, and `traj.dump` with `--dump-every`).
fn stream_spec<'a>(a: &QsArgs, steps: &'a Path, dump: &'a Path) -> StreamSpec<'a> {
    StreamSpec {
        series: steps,
        every: 1,
        layout: &STEPS,
        dump,
        dump_every: a.dump_every,
        dump_dt: None,
    }
}

/// The streams of a fresh run (the header, and the frame of step 0), or of a
/// run resumed at `st.step`, checked and cut back to it (module doc).
fn open_streams(a: &QsArgs, st: &QsState) -> anyhow::Result<Streams> {
    let (steps, dump) = (a.output.join("steps.csv"), a.output.join("traj.dump"));
    let spec = stream_spec(a, &steps, &dump);
    if a.resume {
        let ckpt = a.output.join("checkpoint.bin");
        Streams::resume(&spec, st.system.len(), st.step, &ckpt)
    } else {
        Streams::create(&spec, &st.system, 0)
    }
}

/// Appends the records of the step just done (`st.step`, its record `r`).
fn record(streams: &mut Streams, st: &QsState, r: &StepRecord) -> anyhow::Result<()> {
    let mut row = csv_row(r, st.system.len());
    row.push('\n');
    streams.series.append(row.as_bytes())?;
    streams.record_frame(st.step, || st.system.clone())
}

/// The state at the current step: the streams synced, then `p_delta_y.csv`,
/// `final.data` and `checkpoint.bin` last (written at every checkpoint, at an
/// interruption and at the end; module doc: a checkpoint never refers to rows or
/// frames that are not on disk).
fn write_state(a: &QsArgs, st: &QsState, streams: &mut Streams) -> anyhow::Result<()> {
    let dir = &a.output;
    streams.sync()?;
    st.observer.blocked_histogram().write_files(dir)?;
    let title = format!(
        "LAMMPS data file (jamflow {} qs: {} steps of gamma0 = {} from {})",
        env!("CARGO_PKG_VERSION"),
        st.step,
        st.params.gamma0,
        a.config.display()
    );
    write_atomic(
        &dir.join("final.data"),
        write_data_string(&st.system, &title).as_bytes(),
    )?;
    write_atomic(&dir.join("checkpoint.bin"), &st.to_bytes()?)?;
    Ok(())
}

/// The outputs of a finished run: [`write_state`], then `summary.json` last (its
/// presence marks the run as complete, e.g. for `reproduce`).
fn write_outputs(a: &QsArgs, st: &QsState, streams: &mut Streams) -> anyhow::Result<()> {
    write_state(a, st, streams)?;
    let doc = SummaryFile {
        config: a.config.display().to_string(),
        phi: st.system.packing_fraction(),
        side: st.system.cell.side(),
        gamma0: st.params.gamma0,
        strain: st.system.cell.strain(),
        transient: st.transient,
        minimizer: st.params.minimizer.name(),
        params: &st.params,
        lf_pairs: match st.params.lf_pairs {
            LfPairs::Overlap => "overlap after the affine move".into(),
            LfPairs::Gap(h) => format!("gap < {h} after the affine move"),
        },
        summary: st.observer.summary(),
    };
    let mut json = serde_json::to_string_pretty(&doc)?;
    json.push('\n');
    write_atomic(&a.output.join("summary.json"), json.as_bytes())?;
    Ok(())
}

/// What a resumed run must share with its checkpoint (named in the refusal).
#[derive(Debug, Serialize)]
struct Settings<'a> {
    params: &'a QsParams,
    observe: &'a QsObserveConfig,
    transient: f64,
}

/// Runs `jamflow qs` (no progress bar).
pub fn run(a: &QsArgs) -> anyhow::Result<()> {
    execute(a, None)
}

/// Runs `jamflow qs`, advancing `progress` (if given; length `--steps`) by steps.
pub fn execute(a: &QsArgs, progress: Option<&ProgressBar>) -> anyhow::Result<()> {
    if a.steps == 0 {
        anyhow::bail!("--steps must be ≥ 1 (the total number of QS steps), got 0");
    }
    let (params, observe) = params(a)?;
    let bytes = std::fs::read(&a.config).map_err(|e| Error::io(&a.config, e))?;
    let fingerprint = checkpoint::fnv1a(&bytes);
    let ckpt = a.output.join("checkpoint.bin");
    let mut st = if a.resume {
        let raw = std::fs::read(&ckpt).map_err(|e| Error::io(&ckpt, e))?;
        let st = QsState::from_bytes(&raw, &ckpt)?;
        if st.fingerprint != fingerprint {
            anyhow::bail!(
                "{}: the checkpoint was made from another configuration file than {}",
                ckpt.display(),
                a.config.display()
            );
        }
        if st.params != params || st.observe != observe || st.transient != a.transient {
            anyhow::bail!(
                "{}: the checkpoint has other parameters than the command line: {}",
                ckpt.display(),
                super::differences(
                    &Settings {
                        params: &st.params,
                        observe: &st.observe,
                        transient: st.transient,
                    },
                    &Settings {
                        params: &params,
                        observe: &observe,
                        transient: a.transient,
                    }
                )
            );
        }
        if st.step > a.steps {
            anyhow::bail!(
                "the checkpoint has {} steps, more than --steps {}",
                st.step,
                a.steps
            );
        }
        st
    } else {
        let (system, _) =
            read_data(&a.config).with_context(|| format!("reading {}", a.config.display()))?;
        let observer = QsObserver::new(observe.clone(), system.len(), system.cell.area())?;
        QsState {
            fingerprint,
            params,
            observe,
            transient: a.transient,
            system,
            step: 0,
            observer,
        }
    };
    // Refused before anything is written (qs::step checks it too).
    st.system
        .check_affine_strain("--gamma0", st.params.gamma0)?;
    crate::qs::check_lf_gap(&st.system, st.params.lf_pairs).context("--lf-gap")?;
    checkpoint::prepare_run_dir(&a.output, a.resume, &a.config)?;
    let mut streams = open_streams(a, &st)?;
    if a.resume {
        checkpoint::mark_unfinished(&a.output)?;
    }
    let start_step = st.step;
    if let Some(p) = progress {
        p.set_length(a.steps);
        p.set_position(st.step);
        p.reset_eta();
    }
    let t0 = Instant::now();
    while st.step < a.steps {
        if crate::interrupt::requested() {
            write_state(a, &st, &mut streams)?;
            return Err(crate::interrupt::Interrupted {
                step: st.step,
                total: a.steps,
                checkpoint: ckpt.display().to_string(),
            }
            .into());
        }
        let k = st.step + 1;
        let r = match step(&mut st.system, &st.params, k) {
            Ok(r) => r,
            Err(e) => {
                // The rows and frames of the steps before it stay on disk.
                let e = anyhow::Error::new(e).context(format!("QS step {k}"));
                return Err(streams.fail(e));
            }
        };
        st.observer.observe(&r);
        st.step = k;
        record(&mut streams, &st, &r.record)?;
        if !r.record.stop.converged() {
            eprintln!(
                "jamflow qs: step {k} did not converge: {} after {} evaluations (E = {:e})",
                r.record.stop, r.record.evaluations, r.record.energy
            );
        }
        if a.checkpoint_every > 0 && k % a.checkpoint_every == 0 && k < a.steps {
            write_state(a, &st, &mut streams)?;
        }
        if let Some(p) = progress {
            p.set_position(k);
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    write_outputs(a, &st, &mut streams)?;
    let done = st.step - start_step;
    let timing = serde_json::json!({
        "steps_run": done,
        "wall_seconds": wall,
        "seconds_per_step": if done > 0 { wall / done as f64 } else { f64::NAN },
    });
    write_atomic(
        &a.output.join("timing.json"),
        format!("{}\n", serde_json::to_string_pretty(&timing)?).as_bytes(),
    )?;
    let s = st.observer.summary();
    eprintln!(
        "jamflow qs: {} steps ({} this run, {:.4} s/step; {} averaged after a transient of {}), {} unconverged, {:.0} force evaluations/step, ⟨Δ_y²⟩^½ = {:.4}, wrote {}",
        st.step,
        done,
        if done > 0 { wall / done as f64 } else { 0.0 },
        s.steps_observed,
        s.transient_steps,
        s.unconverged_steps,
        s.force_evaluations_per_step,
        s.delta_y_rms.mean,
        a.output.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::minimize::Fire;

    /// A state after `steps` QS steps of 16 disks, and the steps' records.
    fn run(steps: u64) -> (QsState, Vec<StepRecord>) {
        let mut system = System::bidisperse(16, 0.84, 5).unwrap();
        crate::quench::quench(&mut system, &Fire::default()).unwrap();
        let observe = QsObserveConfig::default();
        let observer = QsObserver::new(observe.clone(), system.len(), system.cell.area()).unwrap();
        let mut st = QsState {
            fingerprint: 7,
            params: QsParams::default(),
            observe,
            transient: 0.0,
            system,
            step: 0,
            observer,
        };
        let mut records = Vec::new();
        for k in 1..=steps {
            let r = step(&mut st.system, &st.params, k).unwrap();
            st.observer.observe(&r);
            records.push(r.record);
            st.step = k;
        }
        (st, records)
    }

    #[test]
    fn the_rows_the_writer_prints_pass_the_resume_check() {
        assert_eq!(CSV_HEADER.split(',').count(), CSV_COLUMNS.len());
        let (st, records) = run(3);
        for r in &records {
            for stop in crate::minimize::Stop::ALL {
                let r = StepRecord { stop, ..*r };
                let row = csv_row(&r, st.system.len());
                STEPS.check_row(&row).unwrap();
            }
        }
        let row = csv_row(&records[0], st.system.len()).replacen(",", ",0,", 1);
        assert!(STEPS.check_row(&row).is_err());
    }

    #[test]
    fn version_4_and_5_checkpoints_are_read_without_their_records_and_blocks() {
        let (st, records) = run(3);
        let v4: QsStateV4 = (
            st.fingerprint,
            st.params,
            st.observe.clone(),
            st.transient,
            st.system.clone(),
            st.step,
            records,
            st.observer.to_v5(),
        );
        let bytes = checkpoint::seal(&MAGIC, 4, &postcard::to_stdvec(&v4).unwrap());
        let origin = Path::new("checkpoint.bin");
        let read = QsState::from_bytes(&bytes, origin).unwrap();
        // The same state, its histogram without blocks (the same total).
        let want = QsState {
            observer: QsObserver::from(st.observer.to_v5()),
            ..st.clone()
        };
        assert_eq!(read, want);
        assert_eq!(read.observer.histogram(), st.observer.histogram());
        assert!(read.observer.blocked_histogram().blocks().is_empty());
        // Written back as the current version, bit for bit that of the state.
        assert_eq!(read.to_bytes().unwrap(), want.to_bytes().unwrap());
        assert_eq!(
            QsState::from_bytes(&st.to_bytes().unwrap(), origin).unwrap(),
            st
        );
        // Version 5 (version 4 without the records) likewise.
        let (f, p, o, t, sys, k, _records, obs) = v4;
        let v5: QsStateV5 = (f, p, o, t, sys, k, obs);
        let b5 = checkpoint::seal(&MAGIC, 5, &postcard::to_stdvec(&v5).unwrap());
        assert_eq!(QsState::from_bytes(&b5, origin).unwrap(), want);
        // A damaged version-4 file is refused like any other.
        let mut bad = bytes.clone();
        bad[40] ^= 1;
        let e = QsState::from_bytes(&bad, origin).unwrap_err().to_string();
        assert!(e.contains("checksum"), "{e}");
        let mut other = bytes;
        other[8] = 3;
        let e = QsState::from_bytes(&other, origin).unwrap_err().to_string();
        assert!(e.contains("version 3"), "{e}");
    }
}
